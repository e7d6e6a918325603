"""Sliding-mode fractional observer of paper 4 (smfo2023, eq. 32-40).

The SMCO of :mod:`mavobs.observers.smco` with its integration replaced by a Riemann-Liouville
fractional integral of order alpha (eq. 40): x^_F = x^_F(0) + I^alpha { F x^_F + G u -
Gl e_yF + Gnl v_F } with v_F of eq. 39 (the same unit-vector injection on e_yF = x^_F - y).
The paper never prints alpha: it is a parameter (alpha = 1 gives back the SMCO, bit for bit,
tested). Discretisation: Grunwald-Letnikov with ``memory`` samples, see
:mod:`mavobs.observers.fractional` (scheme, truncation error bound, variable dt). The
disturbance estimate is the same eq. 24 filter of v_F.

The order. Definition 3 (eq. 35) defines the RL integral for any alpha >= 0 (I^0 f = f);
the observer accepts 0 <= alpha < ALPHA_MAX = 2. The scheme I^alpha = I^1 D^(1-alpha) holds
for every real alpha (the GL weights of D^beta, c_k = (-1)^k binom(beta, k), summed give the
integral's weights Gamma(k + alpha)/(Gamma(alpha) k!) whatever the sign of beta = 1 - alpha),
but a finite memory can only represent it while c_k fades with k:

- 0 < alpha < 1 (beta in (0, 1)): c_k ~ -k^(-1-beta) / Gamma(-beta), summable: the
  truncation bound of :mod:`mavobs.observers.fractional`;
- alpha = 0 (beta = 1): c = (1, -1, 0, ...), x_n = x_0 + g_(n-1), eq. 35's I^0 f = f; exact for
  memory >= 2;
- 1 < alpha < 2 (beta in (-1, 0)): c_k = Gamma(k + alpha - 1)/(Gamma(alpha - 1) k!) > 0 (the
  integral weights of order alpha - 1), decreasing like k^(alpha - 2) / Gamma(alpha - 1): they
  fade but are not summable, so the tail dropped after n steps is at most h^alpha sup|g|
  (W_(n-1) - W_(L-1)), W_k = sum_(j<=k) c_j = Gamma(k + alpha)/(Gamma(alpha) k!)
  (:meth:`SMFO.truncation_bound` with ``steps``): with L = 1000 and n = 10^4 (250 s at 25 ms)
  0.0023 of h^alpha sup|g| at alpha = 1.001, 0.025 at 1.01, 0.18 at 1.05;
- alpha >= 2 (beta <= -1): c_k no longer fades (c_k = 1 at alpha = 2, growing above): the
  oldest sample of the memory weighs the most, and cutting it is not an approximation.

The memory holds the right-hand side g at each sub-step in a ring buffer (memory, 12); a
step costs one numba dot over it, never a copy of the history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.model import state as S
from mavobs.model.validate import ConfigError
from mavobs.observers.fractional import gl_derivative_weights, truncation_bound
from mavobs.observers.smco import SMCO, SMCOConfig

#: memory cap: the ring buffer holds 12 float64 per sample plus one GL weight: 104 bytes a
#: sample, so 1e6 samples (at Ts = 25 ms, 7 hours of history) are 104 MB
MEMORY_MAX = 1_000_000
_MEM_BYTES = 104
#: memory rows (12 multiply-adds each) summed per second of telemetry: memory / max_substep_s
#: at most 4e7 (the memory cap with the shipped 25 ms sub-step; about 5e8 multiply-adds a
#: second once the memory is full)
WORK_MAX = 4e7
#: the order's upper bound (excluded): at alpha >= 2 the memory's GL weights no longer fade
ALPHA_MAX = 2.0


@dataclass(frozen=True)
class SMFOConfig(SMCOConfig):
    """SMCO's fields plus alpha (order of the RL integral, 0 <= alpha < ALPHA_MAX, Definition
    3; see the module docstring for the bound) and memory (samples)."""

    alpha: float = 0.95
    memory: int = 1000

    def __post_init__(self):
        super().__post_init__()
        if not 0.0 <= self.alpha < ALPHA_MAX:
            raise ConfigError(
                f"smfo.alpha: must be in 0..{ALPHA_MAX:g} (0 included, {ALPHA_MAX:g} excluded: "
                f"paper 4 Definition 3 takes alpha >= 0, and the finite memory cannot hold an "
                f"integral of order {ALPHA_MAX:g} or more), got {self.alpha}")
        if not 1 <= self.memory <= MEMORY_MAX:
            raise ConfigError(
                f"smfo.memory: must be 1..{MEMORY_MAX} samples (the ring buffer costs "
                f"{_MEM_BYTES} bytes a sample: {MEMORY_MAX} is "
                f"{MEMORY_MAX * _MEM_BYTES // 10**6} MB), got {self.memory}")
        if self.memory / self.max_substep_s > WORK_MAX:
            raise ConfigError(
                f"smfo.memory: {self.memory} samples with max_substep_s {self.max_substep_s:g} s "
                f"is {self.memory / self.max_substep_s:.3g} memory rows summed per second of "
                f"telemetry, above {WORK_MAX:g} (every sub-step sums the whole memory): "
                f"lower memory or raise max_substep_s")


class SMFO(SMCO):
    """Sliding-mode fractional observer (paper 4 eq. 32-40). See module docstring."""

    name = "smfo"
    config_cls = SMFOConfig
    default_mask = S.MASK_FULL

    def _reset_memory(self) -> None:
        # the ring buffer of past right-hand sides and the GL weights (fractional.py)
        cfg = self.config
        self._alpha = float(cfg.alpha)
        if getattr(self, "_buf", None) is None or self._buf.shape[0] != cfg.memory:
            self._buf = np.zeros((cfg.memory, S.N_STATE))
        self._weights = gl_derivative_weights(1.0 - self._alpha, cfg.memory)
        self._ring = np.array([-1, 0], dtype=np.int64)

    def truncation_bound(self, h: float, g_max: float = 1.0, steps: int | None = None) -> float:
        """Per-step truncation error bound of the memory: for 0 < alpha <= 1
        fractional.truncation_bound; alpha = 0: 0 from memory 2 on (g_max at memory 1);
        1 < alpha < 2: the dropped tail after ``steps`` steps, h^alpha g_max (W_(steps-1) -
        W_(L-1)) with W the integral weights of order alpha - 1 (inf without ``steps``: the
        tail is not summable)."""
        a, L = float(self.config.alpha), int(self.config.memory)
        if a == 0.0:
            return 0.0 if L >= 2 else float(g_max)
        if a <= 1.0:
            return truncation_bound(a, L, h, g_max)
        if steps is None:
            return math.inf
        if steps <= L:
            return 0.0

        def W(k):                      # sum_{j<=k} c_j = Gamma(k + a)/(Gamma(a) Gamma(k + 1))
            return math.exp(math.lgamma(k + a) - math.lgamma(a) - math.lgamma(k + 1))
        return h**a * g_max * (W(steps - 1) - W(L - 1))
