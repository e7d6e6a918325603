"""``--truth PATH``: a CSV of the true state, inputs and disturbances, decimated to a rate.

Columns (model frame of mavobs.model.state: world NWU, body FLU, Z-Y-X Euler, Euler rates):
``t_s``, the 12 states by name, the 5 inputs (``thrust_n, tau_x_nm, tau_y_nm, tau_z_nm,
omega_r_rad_s``, after input-channel disturbances), rotor speeds ``w1..w4`` (papers' rotors,
rad/s), the wrench disturbance ``fx_n, fy_n, fz_n`` (world NWU) ``tx_nm, ty_nm, tz_nm`` (body),
the input-channel disturbance ``xi_u1, xi_tx, xi_ty, xi_tz``, the wind ``wind_n, wind_w, wind_u``
(m/s, NWU), ``mode`` (ArduCopter number) and ``armed``.
"""

from __future__ import annotations

import csv

from mavobs.errors import UserError
from mavobs.model.state import INPUT_NAMES, STATE_NAMES
from sim_vehicle import kernel as K

COLUMNS = (["t_s", *STATE_NAMES, *INPUT_NAMES, "w1", "w2", "w3", "w4",
            "fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm",
            "xi_u1", "xi_tx", "xi_ty", "xi_tz", "wind_n", "wind_w", "wind_u", "mode", "armed"])


class TruthWriter:
    def __init__(self, path: str, rate_hz: float = 50.0):
        if not rate_hz > 0:
            raise UserError(f"--truth-rate {rate_hz}: must be > 0")
        try:
            self.f = open(path, "w", newline="")
        except OSError as exc:
            raise UserError(f"--truth {path}: cannot write ({exc.strerror})") from None
        self.w = csv.writer(self.f)
        self.w.writerow(COLUMNS)
        self.period_us = max(1, int(round(1e6 / rate_hz)))
        self.next_us = 0
        self.rows = 0

    def write(self, t_us: int, sim) -> None:
        p = sim.plant
        c = p.cst
        row = [t_us * 1e-6, *p.x, *c[K.S_U:K.S_U + 5], *p.w, *c[K.S_DIST:K.S_DIST + 6],
               *c[K.S_XI:K.S_XI + 4], *p.env[K.E_WIND:K.E_WIND + 3], sim.ap.mode, int(sim.ap.armed)]
        self.w.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row])
        self.rows += 1
        self.next_us = (t_us // self.period_us + 1) * self.period_us

    def close(self) -> None:
        if not self.f.closed:
            self.f.close()
