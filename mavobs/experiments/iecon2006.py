"""Paper 3 (iecon2006): the coupled discrete-time controller and observer on the vertical helix
``Xref = 0.2 cos(0.12 k)``, ``Yref = 0.2 sin(0.12 k)``, ``Zref = 0.01 k - 0.1``, ``psi_ref = pi/4``
at Ts = 1/14 s (section IV.B); positions and Euler angles measured, velocities estimated.

The vehicle starts at rest at the origin; the observer starts off (positions [-10, -10, 10] cm,
velocities 0.08 m/s, angles (psi, theta, phi) = (8, 10, 10) deg, rates 0.48 rad/s, the
paper's initial conditions). Controller and observer run at Ts. The runs with noise corrupt
the measurements with zero-mean Gaussian noise of standard deviation
``noise_rel / noise_amplitude_sigmas`` times each measured value, over ``ci_seeds`` seeds
(mapped with :func:`mavobs.experiments.envelope.pmap`, so ``--workers`` spreads them).

The claims of the paper (Sec. IV.B, Figs. 2-4), tested on the paper's plant, the Euler model
x(k+1) = x(k) + Ts f(x, u) of eq. 11 (the system Theorem 1 is stated for,
:mod:`mavobs.experiments.iecon2006_loop`), over the paper's horizon:

- ``estimation-before-tracking``: "the estimation error converges to zero rapidly with respect
  to the tracking error" (Fig. 3): the times after which the position estimation and tracking
  error norms stay within ``conv_frac`` of their initial values (:func:`metrics.convergence_time`);
- ``helix-tracked``: the helix tracked (Figs. 2-3): RMS position error over the second half;
- ``velocity-estimates``: the linear and angular velocity estimates converge to the actual
  ones (Fig. 4);
- ``noise-tracking``: "good performance and robustness ... in the presence of noisy
  measurements": the RMS position error under noise, its 95 % interval over the seeds;
- ``noise-convergence``: the errors still converge under the noise: the estimation and
  tracking errors settle (RMS over the second half) within ``conv_frac`` of their initial
  norms, the 95 % interval over the seeds;
- ``theorem1-exponential``: Theorem 1's exponential convergence to zero of both errors: from
  one quarter of the run to the next the error's peak falls at least at half the rate of the
  slowest designed pole (:func:`slowest_pole`, 0.80), or it is at numerical zero.

The numbers the paper does not print (horizon, what the noise's "amplitude" is, the
convergence band, the two pass marks) are the readings of configs/experiments/iecon2006.toml,
each with its justification; ``--envelope`` sweeps them.

On the paper's plant the controller runs the paper's attitude prediction, the Euler form
(``paper_attitude_prediction = "euler"``, eq. 5-7, exact on that model); the shipped
controller config's held-torque form ("zoh", mavobs/controllers/iecon2006.py) is made for
held-input continuous plants.

Beyond the paper (not counted): the two rows under noise on the paper's plant with the
held-torque form (``paper-zoh-*``), the paper's rows on our continuous plant (RK4 at Ts/70,
input held, the shipped controller config), and that loop with the observer started on the
truth.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.experiments import common, envelope
from mavobs.experiments import readings as rdg
from mavobs.experiments.claims import Outcome
from mavobs.experiments.iecon2006_loop import (
    PLANTS,
    initial_estimate,
    noisy_seed,
    rms_after,
)
from mavobs.model.params import load_vehicle
from mavobs.model.state import POS, RATE, VEL, zero_state

NAME = "iecon2006"
MAX_SEEDS = 1000
QUICK_SEEDS = 3

__all__ = ["NAME", "PLANTS", "Scenario", "initial_estimate", "load", "plot", "readings", "run"]


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/iecon2006.toml (every field documented there)."""

    vehicle: str = "iecon2006"
    mission: str = "helix"
    ts_s: float = 1.0 / 14.0
    physics_substeps: int = 70
    duration_s: float = 10.0
    quick_duration_s: float = 6.0
    observer: str = "iecon2006"
    controller: str = "iecon2006"
    est_pos0_m: tuple[float, float, float] = (-0.1, -0.1, 0.1)
    est_vel0_m_s: tuple[float, float, float] = (0.08, 0.08, 0.08)
    est_att0_deg: tuple[float, float, float] = (10.0, 10.0, 8.0)
    est_rate0_rad_s: tuple[float, float, float] = (0.48, 0.48, 0.48)
    noise_rel: float = 0.05
    noise_amplitude_sigmas: float = 1.0
    ci_seeds: int = 30
    conv_frac: float = 0.1
    track_from_frac: float = 0.5
    track_tol_m: float = 0.02
    noisy_track_tol_m: float = 0.05
    matched_start_check: bool = True
    paper_attitude_prediction: str = "euler"
    plants: tuple[str, ...] = ("paper", "continuous")

    def __post_init__(self):
        if self.paper_attitude_prediction not in ("euler", "zoh"):
            raise ValueError("paper_attitude_prediction: 'euler' (the paper's form) or 'zoh', "
                             f"got {self.paper_attitude_prediction!r}")
        bad = [p for p in self.plants if p not in ("paper", "continuous")]
        if bad or not self.plants:
            raise ValueError(f"plants: choose from 'paper', 'continuous' (got {list(self.plants)})")
        if not 1e-3 <= self.ts_s <= common.SAMPLE_DT_MAX_S:
            raise ValueError(f"ts_s: the sample time must be in 0.001..{common.SAMPLE_DT_MAX_S:g} s, "
                             f"got {self.ts_s:g}")
        if not 1 <= self.physics_substeps <= 10_000:
            raise ValueError(f"physics_substeps: must be in 1..10000, got {self.physics_substeps}")
        common.check_timing(self, self.ts_s / self.physics_substeps, {},
                            {"duration_s": self.duration_s,
                             "quick_duration_s": self.quick_duration_s},
                            physics_key="ts_s / physics_substeps")
        common.check_names([("observer", self.observer)], [("controller", self.controller)])
        common.check_ranges(self, {
            "est_pos0_m": (-100.0, 100.0, "m"),
            "est_vel0_m_s": (-100.0, 100.0, "m/s"),
            "est_att0_deg": (-89.0, 89.0, "deg"),
            "est_rate0_rad_s": (-100.0, 100.0, "rad/s"),
            "noise_rel": (0.0, 1.0, "(fraction of each value)"),
            "conv_frac": (1e-6, 1.0, "(fraction)"),
            "track_from_frac": (0.0, 0.99, "(fraction of the run)"),
            "track_tol_m": (1e-9, 100.0, "m"),
            "noisy_track_tol_m": (1e-9, 100.0, "m"),
            "noise_amplitude_sigmas": (0.1, 10.0, "(standard deviations)"),
            "ci_seeds": (1, MAX_SEEDS, "(seeds)"),
        })


def load(path=None) -> Scenario:
    """The scenario of configs/experiments/iecon2006.toml (or ``path``), readings applied."""
    return rdg.load(Scenario, NAME, path)[0]


def readings(config=None) -> dict:
    """{name: Reading} declared in the scenario file ([readings.*])."""
    return rdg.load(Scenario, NAME, config)[1]


#: row key -> (claim, the paper's words, where, readings it depends on)
ROWS = {
    "estimation-before-tracking": (
        ("the estimation error converges faster than the tracking error (the observer reacts "
         "before the controller)"),
        ("the estimation error converges to zero rapidly with respect to the tracking error, "
         "this means that the observer reacts before the controller"),
        "Sec. IV.B, Fig. 3", ("duration_s", "conv_frac")),
    "helix-tracked": (
        "the helix is tracked (the position tracking error converges)",
        ("The following simulations have been achieved in order to show the performances of "
         "the trajectory tracking controller combined with the observer design"),
        "Sec. IV.B, Figs. 2-3; Theorem 1", ("duration_s", "track_tol_m")),
    "velocity-estimates": (
        "the linear and angular velocity estimates converge to the actual velocities",
        ("figure 4 shows the evolution of the actual linear and angular velocities of the "
         "rotorcraft compared to their estimates"),
        "Sec. IV.B, Fig. 4; Theorem 1", ("duration_s", "conv_frac")),
    "noise-tracking": (
        "the helix is still tracked with the measurement noise",
        ("We remark the good performance and robustness of the tracking controller-observer "
         "in the presence of noisy measurements"),
        "Sec. IV.B", ("duration_s", "noise_amplitude_sigmas", "noisy_track_tol_m")),
    "noise-convergence": (
        "the estimation and tracking errors still converge under the measurement noise",
        ("the output measurements are corrupted by an additive Gaussian noise with zero mean "
         "and amplitude equivalent to 5% on the corresponding measures. We remark the good "
         "performance and robustness of the tracking controller-observer"),
        "Sec. IV.B", ("duration_s", "noise_amplitude_sigmas", "conv_frac")),
}
ROWS["theorem1-exponential"] = (
    "the tracking and estimation errors converge exponentially to zero (Theorem 1)",
    ("The coupled controller-observer was shown using Lyapunov analysis to yield global "
     "stability and exponential convergence to zero of the tracking error and the estimation "
     "error of the closed loop dynamics"),
    "Sec. III, Theorem 1; Sec. V", ("duration_s",))
MATCHED_KEY = "continuous-observer-on-truth"
#: the helix radius (Xref = 0.2 cos(0.12 k)): a noisy run whose RMS tracking error exceeds it
#: has lost the helix
HELIX_RADIUS_M = 0.2
#: an error below this fraction of its start is zero to numerical precision
NUMERICAL_ZERO = 1e-9


def slowest_pole(obs, ctl) -> float:
    """|p| of the slowest designed pole of the coupled loop: the controller's chains
    (eigenvalues of A_j - B_j L_j, eq. 8, the companion matrix of each L_j) and the observer's
    placed poles (Sec. IV.B: 0.70..0.75); NaN when neither is the paper's (the row then fails)."""
    ocfg, ccfg = getattr(obs, "config", None), getattr(ctl, "config", None)
    mags = [max(getattr(ocfg, k)) for k in ("poles1", "poles2") if hasattr(ocfg, k)]
    for name in ("L1", "L2", "L3", "L4"):
        if not hasattr(ccfg, name):       # another scenario controller: its own poles unknown
            continue
        gains = np.asarray(getattr(ccfg, name), dtype=float)
        comp = np.eye(gains.size, k=1)
        comp[-1, :] = -gains
        mags.append(float(np.abs(np.linalg.eigvals(comp)).max()))
    return float(max(np.abs(mags))) if mags else math.nan


def controller_config(sc: Scenario, gains, plant: str):
    """The controller config a plant's loop runs: ``gains`` (a file, or None for the shipped
    config); on the paper's plant its attitude prediction set to ``paper_attitude_prediction``
    ("euler": the paper's form, eq. 5-7, exact on the Euler model; the shipped "zoh" is for
    held-input continuous plants, mavobs/controllers/iecon2006.py)."""
    try:
        from mavobs.controllers import load_controller_config
    except ImportError as exc:
        raise common.Missing(f"mavobs.controllers not importable ({exc})") from None
    cfg = load_controller_config(sc.controller, gains)
    if plant == "paper" and hasattr(cfg, "attitude_prediction"):
        cfg = dataclasses.replace(cfg, attitude_prediction=sc.paper_attitude_prediction)
    return cfg


def _decay(err: np.ndarray) -> tuple[float, float, float]:
    """(peak over the last quarter, peak over the quarter before, their ratio) of an (N,)
    error norm."""
    q = max(1, err.size // 4)
    last, before = float(err[-q:].max()), float(err[-2 * q:-q].max())
    return last, before, (last / before if before > 0 else 0.0)


class _Rows:
    """Adds the rows of one plant: the paper's plant as claims of the paper, the continuous
    plant beyond the paper (keys prefixed ``continuous-``)."""

    def __init__(self, out: Outcome, sc: Scenario, rd: dict, plant: str, cond: str,
                 tag: str | None = None, label: str | None = None,
                 deviation: str = "not the paper's plant (eq. 11)"):
        self.out, self.sc, self.rd, self.plant, self.cond = out, sc, rd, plant, cond
        self.tag = tag or plant        # names the rows' keys and stored numbers
        self.beyond = self.tag != "paper"
        self.label = label or PLANTS[plant][0]
        self.deviation = deviation     # what a beyond row changes from the paper's experiment

    def key(self, row: str) -> str:
        return row if not self.beyond else f"{self.tag}-{row}"

    def add(self, row: str, paper: str, measured: str, holds: bool, why: str = "",
            ci95=None, condition: str | None = None, why_beyond: str = ""):
        """``why``: the one line of a row that does not hold on the paper's plant;
        ``why_beyond``: the same on the continuous plant (default: ``why``, recast as ours)."""
        claim, quote, where, names = ROWS[row]
        if self.beyond:
            claim = f"{claim} [{self.label}]"
            if why_beyond:
                why = f"our deviation: {self.deviation}: {why_beyond}"
            elif not why.startswith("our deviation"):
                why = f"our deviation: {self.deviation}; " + why.split(": ", 1)[-1]
        names = [n for n in names if n in self.rd]
        fn = self.out.beyond if self.beyond else self.out.add
        fn(claim, paper, measured, holds, key=self.key(row), quote=quote, where=where,
           reading=rdg.values(self.rd, self.sc, names) if names else None, ci95=ci95,
           condition=condition or self.cond, why="" if holds else why)

    def blocked(self, why: str) -> None:
        taken = {c.key for c in self.out.claims}
        for row, (claim, quote, where, _) in ROWS.items():
            if self.key(row) in taken:
                continue
            if self.beyond:
                claim = f"{claim} [{self.label}]"
            self.out.blocked(claim, "not measured", why, key=self.key(row), quote=quote,
                             where=where, beyond=self.beyond)


def _cm(v: float) -> str:
    return f"{v * 100:.2f} cm" if abs(v) >= 1e-4 or v == 0 else f"{v * 100:.1e} cm"


def _theorem_row(r: _Rows, res, rho: float) -> None:
    """Theorem 1: both errors decay exponentially to zero. The designed poles predict a decay
    of rho^(N/4) from one quarter of the run to the next; the row asks for at least half that
    rate (in log), or an error at numerical zero."""
    n, p = r.out.numbers, r.plant
    q = max(1, res.t.size // 4)
    e_trk = np.hypot(np.linalg.norm(res.pos_error, axis=1), res.yaw_error)
    e_est = np.linalg.norm(res.est_error, axis=1)
    bound = rho ** (q / 2)
    n["slowest_pole"] = rho
    parts, ok = [], True
    for name, e, unit in (("tracking", e_trk, "m, rad"), ("estimation", e_est, "SI")):
        last, _, ratio = _decay(e)
        zero = last <= NUMERICAL_ZERO * e[0]
        ok = ok and (zero or ratio < bound)
        n[f"{p}_{name}_decay_ratio"] = ratio
        n[f"{p}_{name}_last_quarter"] = last
        n[f"{p}_{name}_start"] = float(e[0])
        parts.append(f"{name} {e[0]:.3g} -> {last:.2g} ({unit}) over the last quarter"
                     + (" (numerical zero)" if zero else f", {ratio:.3f} of the quarter before"))
    r.add("theorem1-exponential",
          f"no rate printed; the slowest designed pole |p| = {rho:.2f} (L1..L4, H) predicts a "
          f"decay of {rho ** q:.1e} from one quarter of the run to the next ({q} samples); we "
          f"ask for at least half that rate in log (ratio < {bound:.2g}) or numerical zero",
          "; ".join(parts), ok,
          f"our deviation: this scenario's loop (controller {r.sc.controller}, observer "
          f"{r.sc.observer}) is not eq. 5-11's, and its errors stop at "
          f"{n[f'{p}_tracking_last_quarter']:.2g} (tracking), "
          f"{n[f'{p}_estimation_last_quarter']:.2g} (estimation) over the last quarter",
          why_beyond="the controller's and observer's Euler models miss Ts^2/2 of the "
          "acceleration per sample on a held-input plant: the errors stop at a steady level")


def _clean_rows(r: _Rows, res, T: float, rho: float) -> None:
    """The noise-free rows from one run ``res`` (stored numbers ``<plant>_*``)."""
    sc, n, p = r.sc, r.out.numbers, r.plant
    t0 = sc.track_from_frac * T
    if res.diverged:
        for row in ("estimation-before-tracking", "helix-tracked", "velocity-estimates",
                    "theorem1-exponential"):
            r.add(row, "the loop must stay bounded", f"diverged: {res.reason}", False,
                  f"our deviation: the loop diverged ({res.reason})")
        return
    e_est = np.linalg.norm(res.est_error[:, POS], axis=1)
    e_trk = np.linalg.norm(res.pos_error, axis=1)
    band = sc.conv_frac
    t_est = metrics.convergence_time(res.t, e_est, band * e_est[0])
    t_trk = metrics.convergence_time(res.t, e_trk, band * e_trk[0])
    rms_late = rms_after(res, e_trk, t0)
    n.update({f"{p}_t_est_s": t_est, f"{p}_t_track_s": t_trk,
              f"{p}_rms_track_clean_m": rms_late, f"{p}_max_track_clean_m": float(e_trk.max())})

    def samples(t):
        return f"{t:.2f} s ({t / sc.ts_s:.0f} samples)" if math.isfinite(t) else "never"

    holds = math.isfinite(t_est) and math.isfinite(t_trk) and t_est < t_trk
    why = ""
    if not holds:
        why = (f"the paper's omission: no convergence band printed; with ours ({band:.0%} of the "
               f"initial norm) the tracking error ({_cm(rms_late)} RMS late, from "
               f"{_cm(e_trk[0])}) does not settle in {T:g} s" if not math.isfinite(t_trk) else
               "a contradiction in the paper: the tracking error settles first although Fig. 3 "
               "shows the estimation error first")
    r.add("estimation-before-tracking",
          f"no times printed; we compare the times after which the position estimation and "
          f"tracking error norms stay within {band:.0%} of their initial values",
          f"estimation {samples(t_est)}, tracking {samples(t_trk)}", holds, why)

    yaw_rms = rms_after(res, np.degrees(res.yaw_error), t0)
    n[f"{p}_rms_yaw_clean_deg"] = yaw_rms
    ok = rms_late < sc.track_tol_m
    r.add("helix-tracked",
          f"no error printed; we test the RMS position error over t >= {t0:g} s < "
          f"{sc.track_tol_m:g} m",
          f"RMS position error {_cm(rms_late)} (yaw {yaw_rms:.2g} deg; max over the run "
          f"{e_trk.max() * 100:.1f} cm from the {e_trk[0] * 100:.1f} cm start)", ok,
          f"the paper's omission: no tracking error printed; {_cm(rms_late)} RMS over the "
          f"second half is above our {sc.track_tol_m:g} m",
          why_beyond=f"the controller's and observer's Euler models miss Ts^2/2 of the "
          f"acceleration per sample on a held-input plant: a steady {_cm(rms_late)} error")

    e_v = np.linalg.norm(res.est_error[:, VEL], axis=1)
    e_w = np.linalg.norm(res.est_error[:, RATE], axis=1)
    t_v = metrics.convergence_time(res.t, e_v, band * e_v[0])
    t_w = metrics.convergence_time(res.t, e_w, band * e_w[0])
    n.update({f"{p}_t_vel_s": t_v, f"{p}_t_rate_s": t_w,
              f"{p}_vel_err_end_m_s": float(e_v[-1]), f"{p}_rate_err_end_rad_s": float(e_w[-1])})
    ok = math.isfinite(t_v) and math.isfinite(t_w)
    r.add("velocity-estimates",
          f"Fig. 4 draws the estimates over the actual velocities; we test that the linear and "
          f"the Euler-rate estimation error norms each stay within {band:.0%} of their initial "
          f"values after a finite time",
          f"linear {samples(t_v)} (from {e_v[0]:.3g} to {e_v[-1]:.2g} m/s at {T:g} s), angular "
          f"{samples(t_w)} (from {e_w[0]:.3g} to {e_w[-1]:.2g} rad/s)", ok,
          f"the paper's omission: Fig. 4 prints no band; a velocity estimation error stays above "
          f"{band:.0%} of its start until {T:g} s",
          why_beyond=f"the observer's Euler prediction (eq. 10) misses Ts^2/2 of the "
          f"acceleration per sample: a steady {e_v[-1]:.2g} m/s velocity error "
          f"({e_v[-1] / e_v[0]:.0%} of its start)")
    _theorem_row(r, res, rho)


def _noise_rows(r: _Rows, T: float, seed: int, n_seeds: int, gains, engine) -> object:
    """The two rows under noise, over ``n_seeds`` seeds from ``seed`` (the first run kept).
    A seed whose RMS tracking error exceeds the helix radius has lost the helix: counted."""
    sc, p = r.sc, r.tag
    nrel = sc.noise_rel / sc.noise_amplitude_sigmas
    t0 = sc.track_from_frac * T
    tasks = [(sc, r.plant, T, nrel, seed + i, gains, i == 0) for i in range(n_seeds)]
    results = envelope.pmap(noisy_seed, tasks, engine)
    nums = [a for a, _ in results]
    first = results[0][1]
    cond = (f"{r.cond}, noise std {nrel:.3g} x each measured value, seeds {seed}.."
            f"{seed + n_seeds - 1} ({n_seeds})")
    bad = [(seed + i, a["reason"]) for i, a in enumerate(nums) if a["diverged"]]
    if bad:
        for row in ("noise-tracking", "noise-convergence"):
            r.add(row, "the loop must stay bounded", f"diverged on {len(bad)} of {n_seeds} "
                  f"seeds (seed {bad[0][0]}: {bad[0][1]})", False,
                  f"our deviation: the loop diverged under the noise ({bad[0][1]})",
                  condition=cond)
        return first

    def stat(vals):
        vals = np.asarray(vals, float)
        ci = envelope.ci95(vals) if vals.size > 1 else None
        return float(vals.mean()), ci, (ci[1] if ci else float(vals.mean()))

    def iv(ci, scale=100.0, unit=" cm"):
        return f"; 95 % [{ci[0] * scale:.2f}, {ci[1] * scale:.2f}]{unit}" if ci else ""

    trk, ci_t, hi_t = stat([a["rms_track"] for a in nums])
    meas = float(np.median([a["rms_meas"] for a in nums]))
    lost = [a["rms_track"] > HELIX_RADIUS_M for a in nums]
    n_lost = int(sum(lost))
    median = float(np.median([a["rms_track"] for a in nums]))
    num = r.out.numbers
    num.update({f"{p}_rms_track_noisy_m": trk, f"{p}_rms_track_noisy_ci95": ci_t,
                f"{p}_rms_meas_noise_m": meas, f"{p}_noise_seeds": n_seeds,
                f"{p}_noise_lost_seeds": n_lost, f"{p}_rms_track_noisy_median_m": median})
    seeds_txt = f"over {n_seeds} seeds" if n_seeds > 1 else "one seed"
    lost_txt = (f"; the helix lost (RMS above its {HELIX_RADIUS_M:g} m radius) on {n_lost} of "
                f"{n_seeds} seeds, median {_cm(median)}" if n_lost else "")
    why_lost = (f"the paper's omission: what the noise's 'amplitude' is: at a standard deviation "
                f"of {nrel:.0%} of each measure the loop loses the helix on {n_lost} of "
                f"{n_seeds} seeds (the swing from the start under the noise)")
    r.add("noise-tracking",
          f"no number printed; we test the 95 % interval of the mean RMS position error over "
          f"t >= {t0:g} s ({seeds_txt}) below {sc.noisy_track_tol_m:g} m",
          f"RMS position error {_cm(trk)}{iv(ci_t)} (position noise RMS {_cm(meas)}){lost_txt}",
          hi_t < sc.noisy_track_tol_m,
          why_lost if n_lost else
          f"the paper's omission: no horizon nor number for 'good performance'; with the noise "
          f"{nrel:.0%} of each measure (RMS {_cm(meas)}, growing with the height) the error "
          f"reaches {_cm(hi_t)} over {T:g} s",
          ci95=ci_t, condition=cond)

    r_est = [a["rms_est"] / a["est0"] for a in nums]
    r_trk = [a["rms_track"] / a["track0"] for a in nums]
    worst, ci_w, hi_w = stat([max(a, b) for a, b in zip(r_est, r_trk)])
    est = float(np.median([a["rms_est"] for a in nums]))
    num.update({f"{p}_noise_conv_ratio": worst, f"{p}_noise_conv_ratio_ci95": ci_w,
                f"{p}_rms_est_noisy_m": est, f"{p}_noise_est_ratio": float(np.mean(r_est)),
                f"{p}_noise_track_ratio": float(np.mean(r_trk))})
    band = sc.conv_frac
    r.add("noise-convergence",
          f"no number printed; we test that the estimation and tracking errors settle within "
          f"{band:.0%} of their initial norms (RMS over t >= {t0:g} s): the 95 % interval of the "
          f"mean of the larger ratio ({seeds_txt}) below {band:g}",
          f"median estimation RMS {_cm(est)} = {np.median(r_est):.1%} of its start, tracking "
          f"{_cm(median)} = {np.median(r_trk):.1%}; larger ratio, mean {worst:.3f}"
          + (f" (95 % [{ci_w[0]:.3f}, {ci_w[1]:.3f}])" if ci_w else "") + lost_txt,
          hi_w < band,
          why_lost if n_lost else
          f"the paper's omission: no band for convergence under noise; the errors settle at "
          f"the noise's level (estimation {_cm(est)} RMS under {_cm(meas)} of position noise), "
          f"up to {hi_w:.1%} of their initial norms, above our {band:.0%}",
          ci95=ci_w, condition=cond)
    return first


def _matched_row(out: Outcome, sc, rd, veh, T, seed, gains) -> None:
    """Beyond the paper: the continuous loop with the observer started on the truth, which
    tells the paper's initial estimation error from the loop's steady behaviour."""
    m = PLANTS["continuous"][1](sc, veh, T, 0.0, seed, x_hat0=zero_state(), gains=gains)
    out.runs["continuous_matched"] = m
    e_m = np.linalg.norm(m.pos_error, axis=1)
    rms_m = rms_after(m, e_m, sc.track_from_frac * T)
    out.numbers["continuous_rms_track_matched_m"] = rms_m
    ok = (not m.diverged) and rms_m < sc.track_tol_m
    out.beyond("the helix is tracked with the observer started on the truth [continuous plant]",
               f"not an experiment of the paper; same pass mark {sc.track_tol_m:g} m",
               f"RMS position error {_cm(rms_m)}", ok, key=MATCHED_KEY,
               reading=rdg.values(rd, sc, ["duration_s", "track_tol_m"]),
               condition=f"continuous plant, {T:g} s, no noise, observer on the truth",
               why="" if ok else (f"our deviation: not the paper's plant; the controller's Euler "
                                  f"chain X(k+1) = X + Ts dX ignores Ts^2/2 ddX on a held-input "
                                  f"plant: a steady {_cm(rms_m)} error"))


def run(seed: int = 0, quick: bool = False, config=None, gains=None, overrides=None,
        seeds=None, engine=None) -> Outcome:
    """The claims on the paper's plant, then (beyond the paper) on the continuous plant.

    ``gains``: a controller config file replacing the shipped one; ``overrides``: {reading:
    value}; ``seeds``: seeds of the rows under noise (default the scenario's ``ci_seeds``,
    --quick 3); ``engine``: a :class:`mavobs.sweep.engine.Engine` the seeds run on."""
    sc, rd = rdg.load(Scenario, NAME, config)
    sc = rdg.apply(sc, rd, overrides)
    n_seeds = seeds if seeds is not None else (QUICK_SEEDS if quick else sc.ci_seeds)
    if not 1 <= n_seeds <= MAX_SEEDS:
        raise ValueError(f"seeds: choose 1..{MAX_SEEDS}, got {n_seeds}")
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    if quick:     # the rows then name the horizon run (a smoke test: the claims indicative)
        sc = dataclasses.replace(sc, duration_s=min(sc.duration_s, sc.quick_duration_s))
    T = sc.duration_s
    k_end = round(T / sc.ts_s)
    try:
        rho = slowest_pole(common.observer(sc.observer, veh),
                           common.controller(sc.controller, veh, gains))
    except common.Missing:
        rho = math.nan
    for plant in sc.plants:
        label, run_fn = PLANTS[plant]
        r = _Rows(out, sc, rd, plant, f"{label}, {T:g} s (k = 0..{k_end}), the paper's initial "
                  "conditions")
        try:
            cfg = controller_config(sc, gains, plant)
            clean = run_fn(sc, veh, T, 0.0, seed, gains=cfg)
            out.runs[f"{plant}_clean"] = clean
            _clean_rows(r, clean, T, rho)
            if plant == "continuous" and sc.matched_start_check and not quick:
                _matched_row(out, sc, rd, veh, T, seed, cfg)
            out.runs[f"{plant}_noisy"] = _noise_rows(r, T, seed, n_seeds, cfg, engine)
            if plant == "paper" and sc.paper_attitude_prediction == "euler" \
                    and getattr(cfg, "attitude_prediction", None) == "euler":
                # beyond the paper: the noise rows with the shipped held-torque attitude form
                z = _Rows(out, sc, rd, plant, r.cond + ", the controller's held-torque ('zoh') "
                          "attitude form", tag="paper-zoh",
                          label=f"{label}, our held-torque attitude form",
                          deviation="not the paper's attitude form (eq. 5-7)")
                _noise_rows(z, T, seed, n_seeds,
                            dataclasses.replace(cfg, attitude_prediction="zoh"), engine)
        except common.Missing as exc:
            r.blocked(str(exc))
    return out


def plot(out: Outcome, out_dir) -> list:
    """The paper's figures (Figs. 2-4) of each run: :mod:`mavobs.experiments.iecon2006_plots`."""
    from mavobs.experiments import iecon2006_plots

    return iecon2006_plots.plot(out, out_dir)
