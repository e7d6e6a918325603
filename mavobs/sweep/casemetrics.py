"""The metrics of one sweep case (one row of RESULTS), from its error series. Pure numpy.

Both kinds of case reduce to the same series: the tracking error ``e = x_pos - ref_pos`` (m,
world NWU) on the controlled samples and the position estimation error ``x_hat_pos - x_pos``
(m), each (N, 3) at times ``t`` (N,) in seconds. RMS is :func:`mavobs.metrics.rms` over the
samples at or after ``score_from_s``; the 3-D figures are the RMS / max of the error's norm;
``settling_s`` is :func:`mavobs.metrics.convergence_time` of the tracking error norm to
``settle_tol_m`` (inf: never within the record).
"""

from __future__ import annotations

import math

import numpy as np

from mavobs import metrics

#: the metric columns of every row, in order (units in the names; settling_s may be inf, NaN
#: where a case produced no sample, e.g. a flight that never took off)
METRICS = (
    "tracking_rms_m", "track_rms_x_m", "track_rms_y_m", "track_rms_z_m", "track_max_m",
    "estimate_rms_m", "est_rms_x_m", "est_rms_y_m", "est_rms_z_m", "est_max_m",
    "settling_s",
)
#: columns every row has after the metrics: the number of faults, their text ("; "-joined),
#: and the case's own wall seconds on its worker
TAIL = ("n_faults", "faults", "wall_s")


def nan_metrics() -> dict:
    return {k: math.nan for k in METRICS}


def from_errors(t, track_err, est_err, settle_tol_m: float, score_from_s: float = 0.0) -> dict:
    """The METRICS of a case: ``t`` (N,) s, ``track_err`` and ``est_err`` (N, 3) m (rows with
    NaN, e.g. uncontrolled samples of a flight, are left out of that series)."""
    t = np.asarray(t, dtype=float)
    out = nan_metrics()
    keep = t >= score_from_s - 1e-12
    for prefix, err, total, peak in (("track", track_err, "tracking_rms_m", "track_max_m"),
                                     ("est", est_err, "estimate_rms_m", "est_max_m")):
        e = np.asarray(err, dtype=float)
        sel = keep & np.all(np.isfinite(e), axis=1)
        if not sel.any():
            continue
        es = e[sel]
        per = metrics.rms(es)
        for k, axis in enumerate("xyz"):
            out[f"{prefix}_rms_{axis}_m"] = float(per[k])
        norm = np.linalg.norm(es, axis=1)
        out[total] = float(metrics.rms(norm))
        out[peak] = float(np.max(norm))
        if prefix == "track":
            out["settling_s"] = float(metrics.convergence_time(t[sel], es, settle_tol_m))
    return out
