"""Sliding-mode fractional observer of paper 4 (smfo2023, eq. 32-40).

The SMCO of :mod:`mavobs.observers.smco` with its integration replaced by a Riemann-Liouville
fractional integral of order alpha (eq. 40): x^_F = x^_F(0) + I^alpha { F x^_F + G u -
Gl e_yF + Gnl v_F } with v_F of eq. 39 (the same unit-vector injection on e_yF = x^_F - y).
The paper never prints alpha: it is a parameter (alpha = 1 gives back the SMCO, bit for bit,
tested). Discretisation: Grunwald-Letnikov with ``memory`` samples, see
:mod:`mavobs.observers.fractional` (scheme, truncation error bound, variable dt). The
disturbance estimate is the same eq. 24 filter of v_F.

The memory holds the right-hand side g at each sub-step in a ring buffer (memory, 12); a
step costs one numba dot over it, never a copy of the history.
"""

from __future__ import annotations

from dataclasses import dataclass

from mavobs import config as _config
from mavobs.model import state as S
from mavobs.observers.fractional import GLIntegral, truncation_bound
from mavobs.observers.smco import SMCO, SMCOConfig


@dataclass(frozen=True)
class SMFOConfig(SMCOConfig):
    """SMCO's fields plus alpha (order of the RL integral, (0, 1]) and memory (samples)."""

    alpha: float = 0.95
    memory: int = 1000

    def __post_init__(self):
        super().__post_init__()
        if not 0.0 < self.alpha <= 1.0:
            raise _config.ConfigError(f"smfo.alpha: must be in (0, 1], got {self.alpha}")
        if self.memory < 1:
            raise _config.ConfigError(f"smfo.memory: must be >= 1 sample, got {self.memory}")


class SMFO(SMCO):
    """Sliding-mode fractional observer (paper 4 eq. 32-40). See module docstring."""

    name = "smfo"
    default_mask = S.MASK_FULL

    @staticmethod
    def _config_cls():
        return SMFOConfig

    def _reset_memory(self) -> None:
        if not hasattr(self, "_gl"):
            self._gl = GLIntegral(self.config.alpha, self.config.memory, S.N_STATE)
        self._gl.reset()

    def _advance(self, x, g, h):
        return x + self._gl.increment(g, h)

    def _snapshot(self, n_push: int):
        # only the (usually one) ring slots this step will overwrite, not the history
        gl = self._gl
        idx = [(gl._head + 1 + k) % gl.memory for k in range(min(n_push, gl.memory))]
        return gl._head, gl._count, idx, gl._buf[idx].copy()

    def _restore(self, snap) -> None:
        head, count, idx, rows = snap
        self._gl._head, self._gl._count = head, count
        self._gl._buf[idx] = rows

    def truncation_bound(self, h: float, g_max: float = 1.0) -> float:
        """Per-step truncation error bound of the memory (see fractional.truncation_bound)."""
        return truncation_bound(self.config.alpha, self.config.memory, h, g_max)
