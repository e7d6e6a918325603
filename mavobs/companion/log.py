"""The companion's CSV log: one row per observer step.

Columns: ``t_s`` (autopilot time), ``segment``, measured channels ``y_<state>`` (the observer's
mask only), estimates ``x_<state>``, covariance diagonal ``P_<state>`` (empty for deterministic
observers), disturbance estimate ``d0..d11`` (empty where the observer has none), reference
``ref_x, ref_y, ref_z, ref_yaw`` and the setpoint sent on this row (``sp_*``; empty when none),
the input u handed to the observer (``u_<input>``), hover throttle in use, and link statistics (messages received, out-of-order, duplicates, gaps).
Numbers are plain decimals, model frame (NWU, z up), SI.
"""

from __future__ import annotations

import time

import numpy as np

from mavobs.errors import UserError
from mavobs.model import state as S

N_DIST = 12
#: rows are handed to the OS at least this often (wall s): a kill -9 loses at most the last
#: interval's rows, and the file always ends on a whole row
FLUSH_S = 1.0


def _f(v) -> str:
    return "" if v is None or not np.isfinite(v) else f"{float(v):.6g}"


class CsvLog:
    def __init__(self, path: str, mask: np.ndarray, link=None):
        self.path = path
        self.mask = np.asarray(mask, dtype=bool)
        self.link = link
        try:
            self.f = open(path, "w", newline="")
        except OSError as exc:
            raise UserError(f"cannot write log {path}: {exc.strerror or exc}") from None
        self.meas_idx = np.flatnonzero(self.mask)
        cols = ["t_s", "segment"]
        cols += [f"y_{S.STATE_NAMES[i]}" for i in self.meas_idx]
        cols += [f"x_{n}" for n in S.STATE_NAMES]
        cols += [f"P_{n}" for n in S.STATE_NAMES]
        cols += [f"d{i}" for i in range(N_DIST)]
        cols += ["ref_x", "ref_y", "ref_z", "ref_yaw"]
        cols += ["sp_qw", "sp_qx", "sp_qy", "sp_qz", "sp_p", "sp_q", "sp_r", "sp_thrust_norm",
                 "sp_thrust_n", "sp_roll_model", "sp_pitch_model", "sp_yaw_model"]
        cols += [f"u_{n}" for n in S.INPUT_NAMES]
        cols += ["hover_norm", "rx", "out_of_order", "duplicates", "gaps"]
        self.f.write(",".join(cols) + "\n")
        self.f.flush()
        self.rows = 0
        self._pending: list[str] = []
        self._flush_at = time.monotonic() + FLUSH_S

    def row(self, loop, m, est, sp) -> None:
        vals = [f"{m.t_us * 1e-6:.6f}", str(m.segment)]
        vals += [_f(m.values[i]) for i in self.meas_idx]
        vals += [_f(v) for v in est.x]
        vals += [_f(v) for v in np.diag(est.P)] if est.P is not None else [""] * S.N_STATE
        d = [] if est.disturbance is None else list(np.ravel(est.disturbance))[:N_DIST]
        vals += [_f(v) for v in d] + [""] * (N_DIST - len(d))
        if sp is not None:
            r = loop.last_ref
            vals += ([_f(r.pos_m[0]), _f(r.pos_m[1]), _f(r.pos_m[2]), _f(r.yaw_rad)]
                     if r is not None else [""] * 4)
            vals += [_f(v) for v in sp.q_ned_frd] + [_f(v) for v in sp.body_rates_frd]
            vals += [_f(sp.thrust_norm), _f(sp.thrust_n)] + [_f(v) for v in sp.att_model_rad]
        else:
            vals += [""] * 16
        u = loop.last_u
        vals += [_f(v) for v in u] if u is not None else [""] * S.N_INPUT
        vals.append(_f(loop.hover.value) if loop.hover is not None else "")
        st = loop.builder.stats
        rx = self.link.stats.rx if self.link is not None else ""
        vals += [str(rx), str(st.out_of_order), str(st.duplicates), str(st.gaps)]
        self._pending.append(",".join(vals) + "\n")
        self.rows += 1
        now = time.monotonic()
        if now >= self._flush_at:
            self._flush_at = now + FLUSH_S
            self.flush()

    def tick(self) -> None:
        """Flush when the interval is over (call it also while no rows come)."""
        now = time.monotonic()
        if now >= self._flush_at:
            self._flush_at = now + FLUSH_S
            self.flush()

    def flush(self) -> None:
        """Write the pending rows in one write and hand them to the OS."""
        if not self._pending:
            return
        try:
            self.f.write("".join(self._pending))
            self.f.flush()
        except (OSError, ValueError):
            pass
        self._pending.clear()

    def close(self) -> None:
        self.flush()
        try:
            self.f.close()
        except OSError:
            pass
