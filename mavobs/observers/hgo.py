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

from mavobs.model import state as S
from mavobs.observers._common import (channel_vector, mask_or_default, positive,
                                      resolve_config, resolve_vehicle)
from mavobs.observers._injection import InjectionObserver


@dataclass(frozen=True)
class HGOConfig:
    """eps (s, dimensionless time scale), a1, a2: six per-channel values in state.CHANNELS
    order (phi, theta, psi, x, y, z) or one scalar for all."""

    eps: float = 0.05
    a1: tuple[float, ...] | float = 2.0
    a2: tuple[float, ...] | float = 1.0
    substep_eps: float = 0.25
    source: str = ""

    def __post_init__(self):
        positive(self.eps, "hgo.eps")
        positive(self.substep_eps, "hgo.substep_eps")
        channel_vector(self.a1, "hgo.a1")
        channel_vector(self.a2, "hgo.a2")


class HGO(InjectionObserver):
    """High-gain observer (paper 1 eq. 22-28). See module docstring."""

    name = "hgo"
    default_mask = S.MASK_POSE

    def __init__(self, config: HGOConfig | None = None, vehicle="ireaco2013", mask=None):
        self.config = cfg = resolve_config(HGOConfig, "hgo", config)
        a1 = channel_vector(cfg.a1, "hgo.a1")
        a2 = channel_vector(cfg.a2, "hgo.a2")
        k1 = a1 / cfg.eps                  # eq. 28: K1 = a1 / eps
        k2 = a2 / cfg.eps**2               #         K2 = a2 / eps^2
        self._setup(resolve_vehicle(vehicle), mask_or_default(mask, self.default_mask),
                    k1, k2, mode=0, boundary=[1.0] * 6, h_max=cfg.substep_eps * cfg.eps)
