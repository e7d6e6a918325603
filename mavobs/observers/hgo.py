"""High-gain observer of paper 1 (ireaco2013, eq. 22-28).

Model copy plus a linear correction on the measured outputs (angles and positions; rates and
velocities are estimated). Per channel pair (q, dq), eq. 27-28:

    de_q  = e_dq - K1 e_q,    de_dq = g(x, x^) - K2 e_q,    K1 = a1/eps,  K2 = a2/eps^2

so the linear part of the error has characteristic polynomial s^2 + (a1/eps) s + a2/eps^2,
poles at (1/eps) times the roots of s^2 + a1 s + a2: eps << 1 makes the error decay
faster, and an unknown bounded acceleration d leaves a steady error e_q = d eps^2/a2,
e_dq = a1 d eps/a2 (both shrink with eps: the oracle of the tests). Paper 1 prints neither
eps nor a1, a2; configs/observers/hgo.toml documents our choice.

Contract: :mod:`mavobs.observers.base`. Integration: RK4 sub-steps of at most
``substep_eps`` * eps seconds over the real dt (the correction is stiff for small eps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs.model import state as S
from mavobs.model.validate import ConfigError
from mavobs.observers._common import (channel_vector, in_range, mask_or_default,
                                      check_config, check_vehicle)
from mavobs.observers._injection import InjectionObserver


#: accepted eps (s) and substep_eps (see HGOConfig)
EPS_RANGE_S = (1e-3, 10.0)
SUBSTEP_EPS_RANGE = (0.01, 0.5)
#: |lambda h| RK4 stays stable at on the real axis (2.785), with margin
RK4_STABLE = 2.5


@dataclass(frozen=True)
class HGOConfig:
    """eps (s, dimensionless time scale), a1, a2: six per-channel values in state.CHANNELS
    order (phi, theta, psi, x, y, z) or one scalar for all.

    Ranges (refused otherwise, one line): eps in EPS_RANGE_S, 1 ms .. 10 s: poles at
    -(roots of s^2 + a1 s + a2)/eps, so eps = 1 ms is 1000 1/s, as fast as the fastest
    telemetry we ask for (1 kHz); a faster observer only copies the samples and multiplies
    their noise by 1/eps^2, and the RK4 sub-step substep_eps * eps shrinks with it.
    substep_eps in 0.01..0.5, and the fastest error pole times the
    sub-step within RK4's real-axis stability limit (2.78, with margin: 2.5)."""

    eps: float = 0.05
    a1: tuple[float, ...] | float = 2.0
    a2: tuple[float, ...] | float = 1.0
    substep_eps: float = 0.25
    source: str = ""

    def __post_init__(self):
        in_range(self.eps, *EPS_RANGE_S, "hgo.eps", "s",
                 "error poles at -1/eps, up to the 1 kHz telemetry rate")
        in_range(self.substep_eps, *SUBSTEP_EPS_RANGE, "hgo.substep_eps", "",
                 "RK4 sub-step as a fraction of eps")
        a1 = channel_vector(self.a1, "hgo.a1")
        a2 = channel_vector(self.a2, "hgo.a2")
        # fastest pole of s^2 + a1 s + a2 (in units of 1/eps) times the sub-step (in eps)
        fastest = max(float(np.max(np.abs(np.roots([1.0, p, q])))) for p, q in zip(a1, a2))
        if fastest * self.substep_eps > RK4_STABLE:
            raise ConfigError(
                f"hgo.substep_eps: {self.substep_eps:g} times the fastest error pole "
                f"{fastest:g}/eps (a1, a2) is {fastest * self.substep_eps:g}, above RK4's "
                f"stability limit {RK4_STABLE:g}: lower substep_eps or a1, a2")


class HGO(InjectionObserver):
    """High-gain observer (paper 1 eq. 22-28). See module docstring."""

    name = "hgo"
    config_cls = HGOConfig
    default_mask = S.MASK_POSE

    def __init__(self, config: HGOConfig | None = None, vehicle=None, mask=None):
        self.config = cfg = check_config(HGOConfig, "hgo", config)
        a1 = channel_vector(cfg.a1, "hgo.a1")
        a2 = channel_vector(cfg.a2, "hgo.a2")
        k1 = a1 / cfg.eps                  # eq. 28: K1 = a1 / eps
        k2 = a2 / cfg.eps**2               #         K2 = a2 / eps^2
        self._setup(check_vehicle(vehicle), mask_or_default(mask, self.default_mask),
                    k1, k2, mode=0, boundary=[1.0] * 6, h_max=cfg.substep_eps * cfg.eps)
