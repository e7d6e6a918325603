"""Hold a fixed position and heading (paper 2's experiment: target (2, 2, 2), level, from t = 0)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.controllers.base import Reference
from mavobs.trajectories.base import check_time, reference


@dataclass(frozen=True)
class Hold:
    """Constant reference: ``pos_m`` (3,) world NWU, ``yaw_rad``; every derivative zero."""

    pos_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    duration_s: float = math.inf

    def __post_init__(self):
        if not (np.all(np.isfinite(self.pos_m)) and math.isfinite(self.yaw_rad)):
            raise ValueError("hold: position and yaw must be finite")

    def sample(self, t: float) -> Reference:
        check_time(t)
        return reference(self.pos_m, yaw=self.yaw_rad)
