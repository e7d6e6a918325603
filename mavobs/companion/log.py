"""The companion's CSV log: one row per observer step.

Columns: ``t_s`` (autopilot time), ``segment``, measured channels ``y_<state>`` (the observer's
mask only), estimates ``x_<state>``, covariance diagonal ``P_<state>`` (empty for deterministic
observers), disturbance estimate ``d0..d11`` (empty where the observer has none), reference
``ref_x, ref_y, ref_z, ref_yaw`` and the setpoint sent on this row (``sp_*``; empty when none),
the input u handed to the observer (``u_<input>``), hover throttle in use, and link statistics (messages received, out-of-order, duplicates, gaps).
Numbers are plain decimals, model frame (NWU, z up), SI.
"""

from __future__ import annotations

import numpy as np

from mavobs.errors import UserError
from mavobs.model import state as S

N_DIST = 12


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
        self.rows = 0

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
        self.f.write(",".join(vals) + "\n")
        self.rows += 1

    def close(self) -> None:
        try:
            self.f.close()
        except OSError:
            pass
