"""Sliding-mode observer of paper 1 (ireaco2013, eq. 29-33).

Same structure as the HGO with a sign injection (eq. 31, 33; the text's "size"/"sige" are
OCR garbling of sign): per channel pair (q, dq)

    dq^  = dq^ + lambda1 sign(e_q),       ddq^ = f_dq(x^, u) + lambda2 sign(e_q)

Error (e = x - x^): de_q = e_dq - lambda1 sign(e_q), de_dq = g - lambda2 sign(e_q).
Step 1 (eq. 32): V1 = e_q^2/2, dV1 = e_q e_dq - lambda1 |e_q| < 0 while lambda1 > |e_dq|,
so e_q reaches the surface e_q = 0 within t1 <= |e_q(0)| / (lambda1 - max|e_dq|). (During
reaching e_dq moves by lambda2 per second; if it arrives with |e_dq| > lambda1 the error
crosses the surface and reaches it again: it stays once |e_dq| < lambda1, tested.)
Step 2: on the surface the equivalent injection is sign(e_q)_eq = e_dq / lambda1, so
de_dq = g - (lambda2/lambda1) e_dq: e_dq decays at the rate lambda2/lambda1, which must
dominate |g| (the text's condition lambda2/lambda1 > |g1|; it says "finite time", the
derivation gives exponential decay).

``boundary_layer`` (per channel, in the units of q; 0 = off, the default) replaces sign by
sat(e/phi) to curb chattering. In discrete sub-steps of h the sign injection chatters in a
band of about lambda1 * h on e_q.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs.model import state as S
from mavobs.model.validate import ConfigError, as_array
from mavobs.observers._common import (channel_vector, mask_or_default, substep_s,
                                      check_config, check_vehicle)
from mavobs.observers._injection import InjectionObserver


@dataclass(frozen=True)
class SMOConfig:
    """lambda1 (units of dq, must exceed the rate/velocity error), lambda2 (units of ddq);
    six per-channel values in state.CHANNELS order (phi, theta, psi, x, y, z) or a scalar.
    boundary_layer 0 = pure sign (paper); > 0 = saturation width."""

    lambda1: tuple[float, ...] | float = 2.0
    lambda2: tuple[float, ...] | float = 20.0
    boundary_layer: tuple[float, ...] | float = 0.0
    max_substep_s: float = 0.002
    source: str = ""

    def __post_init__(self):
        channel_vector(self.lambda1, "smo.lambda1")
        channel_vector(self.lambda2, "smo.lambda2")
        substep_s(self.max_substep_s, "smo.max_substep_s")
        b = as_array(self.boundary_layer, 6, "smo.boundary_layer")
        if np.any(b < 0):
            raise ConfigError("smo.boundary_layer: must be >= 0 (0 = off)")


class SMO(InjectionObserver):
    """Sliding-mode observer (paper 1 eq. 29-33). See module docstring."""

    name = "smo"
    config_cls = SMOConfig
    default_mask = S.MASK_POSE

    def __init__(self, config: SMOConfig | None = None, vehicle=None, mask=None):
        self.config = cfg = check_config(SMOConfig, "smo", config)
        l1 = channel_vector(cfg.lambda1, "smo.lambda1")
        l2 = channel_vector(cfg.lambda2, "smo.lambda2")
        bl = as_array(cfg.boundary_layer, 6, "smo.boundary_layer")
        if np.any(bl > 0) and not np.all(bl > 0):
            raise ConfigError("smo.boundary_layer: set it for all channels or none")
        mode = 2 if np.all(bl > 0) else 1
        self._setup(check_vehicle(vehicle), mask_or_default(mask, self.default_mask),
                    l1, l2, mode=mode, boundary=np.where(bl > 0, bl, 1.0),
                    h_max=cfg.max_substep_s)

    def reaching_time_bound(self, e_q0, e_dq_max, channel: int) -> float:
        """Step-1 bound t1 <= |e_q(0)| / (lambda1 - max|e_dq|) for channel ``channel`` of
        state.CHANNELS (inf if lambda1 does not dominate)."""
        l1 = channel_vector(self.config.lambda1, "smo.lambda1")[channel]
        margin = l1 - abs(e_dq_max)
        return abs(e_q0) / margin if margin > 0 else float("inf")
