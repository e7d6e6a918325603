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

import numpy as np

from mavobs import config as _config
from mavobs.model import state as S

from mavobs.observers.fractional import gl_derivative_weights, truncation_bound
from mavobs.observers.smco import SMCO, SMCOConfig


#: memory cap: the ring buffer holds 12 float64 per sample plus one GL weight: 104 bytes a
#: sample, so 1e6 samples (at Ts = 25 ms, 7 hours of history) are 104 MB; 1e9 was an 89 GiB
#: MemoryError
MEMORY_MAX = 1_000_000
_MEM_BYTES = 104
#: memory rows (12 multiply-adds each) summed per second of telemetry: memory / max_substep_s
#: at most 4e7 (the memory cap with the shipped 25 ms sub-step; about 5e8 multiply-adds a
#: second once the memory is full)
WORK_MAX = 4e7


@dataclass(frozen=True)
class SMFOConfig(SMCOConfig):
    """SMCO's fields plus alpha (order of the RL integral, (0, 1]) and memory (samples)."""

    alpha: float = 0.95
    memory: int = 1000

    def __post_init__(self):
        super().__post_init__()
        if not 0.0 < self.alpha <= 1.0:
            raise _config.ConfigError(f"smfo.alpha: must be in (0, 1], got {self.alpha}")
        if not 1 <= self.memory <= MEMORY_MAX:
            raise _config.ConfigError(
                f"smfo.memory: must be 1..{MEMORY_MAX} samples (the ring buffer costs "
                f"{_MEM_BYTES} bytes a sample: {MEMORY_MAX} is "
                f"{MEMORY_MAX * _MEM_BYTES // 10**6} MB), got {self.memory}")
        if self.memory / self.max_substep_s > WORK_MAX:
            raise _config.ConfigError(
                f"smfo.memory: {self.memory} samples with max_substep_s {self.max_substep_s:g} s "
                f"is {self.memory / self.max_substep_s:.3g} memory rows summed per second of "
                f"telemetry, above {WORK_MAX:g} (every sub-step sums the whole memory): "
                f"lower memory or raise max_substep_s")


class SMFO(SMCO):
    """Sliding-mode fractional observer (paper 4 eq. 32-40). See module docstring."""

    name = "smfo"
    default_mask = S.MASK_FULL

    @staticmethod
    def _config_cls():
        return SMFOConfig

    def _reset_memory(self) -> None:
        # the ring buffer of past right-hand sides and the GL weights (fractional.py)
        cfg = self.config
        self._alpha = float(cfg.alpha)
        if getattr(self, "_buf", None) is None or self._buf.shape[0] != cfg.memory:
            self._buf = np.zeros((cfg.memory, S.N_STATE))
        self._weights = gl_derivative_weights(1.0 - self._alpha, cfg.memory)
        self._ring = np.array([-1, 0], dtype=np.int64)

    def truncation_bound(self, h: float, g_max: float = 1.0) -> float:
        """Per-step truncation error bound of the memory (see fractional.truncation_bound)."""
        return truncation_bound(self.config.alpha, self.config.memory, h, g_max)
