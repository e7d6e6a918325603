"""Paper 4 (smfo2023): disturbance reconstruction by the sliding-mode classical observer (SMCO)
and its Riemann-Liouville fractional version (SMFO), Section 4 and Table 3.

Setting. The paper simulates its linearised hover model open loop, all 12 states measured,
Ts = 25 ms, with bounded additive input disturbances xi_1 sine, xi_2 square, xi_3 sawtooth, one
per run, from non-zero initial conditions. Our plant is the nonlinear model (RK4 at 1 kHz) at
hover thrust plus xi(t); the observers step every 25 ms with the commanded (undisturbed) input
and never see xi. The observers' disturbance estimate is the filtered equivalent injection
(12,) in state coordinates (eq. 24; configs/observers/smco.toml ``reconstruction``), mapped
to the input channels by least squares through the observer's input matrix.

Readings (configs/experiments/smfo2023.toml ``[readings.*]``, each with its justification):
the paper prints neither the SMFO's order alpha, the amplitudes, the period, the disturbed
channel nor the initial conditions. ``--envelope`` sweeps each over its range.

The claims, one row each, in the paper's words (:func:`run`): Table 3 (the MSE and the SPM
lower for the SMFO in all cases, BQR = SMFO per disturbance, and the table's values as far as
they are scale-free: the SMFO's relative margins over the SMCO, within a decade of the
paper's); "a convergence time of 5 s" (Figs. 3-5), "the same convergence time" (Figs. 9-11),
the SMCO's oscillations in (5, 7) s and (5, 11) s (Figs. 3-4) and the SMFO "without
oscillations" (Figs. 6-8).

Definitions. e = xi_hat - xi on the disturbed channel, |e| ignored for ``jump_guard_s`` after
each jump of a square or sawtooth (no filter follows an edge). The steady band: the largest
guarded |e| over the last disturbance period plus 2 % of the amplitude (VISIBLE_FRAC). An
excursion: a maximal run of samples out of the band (two less than 0.5 s apart are one). The
convergence time t_c: the end of the initial excursion, one that starts within 0.5 s of t = 0
(0 if there is none), the moment the reconstruction first joins the disturbance, as read off a
figure; "5 s" holds for t_c within 0.5 s of 5 s (the paper's times are whole seconds), "the
same convergence time" for |t_c SMCO - t_c SMFO| <= 0.5 s. An oscillation in (a, b): an
excursion after t_c that starts inside (a, b), none starting after b; "without oscillations":
no excursion after t_c.

SPM (a stated condition, not a reading). The paper prints no formula, only "the SPM
represents a measure of the dispersion concerning its FPM" (Sec. 4.2). We read MSE, FPM and
SPM as moments of the reconstruction error (mavobs.metrics: MSE = mean e^2, FPM = mean e,
SPM = mean (e - FPM)^2), the indices of "the quality of convergence"; then SPM <= MSE always,
which Table 3 (SPM > MSE in every row) contradicts: the paper's absolute values are not
moments of one error, and only their scale-free part (the SMFO's margins) is compared. The
other reading (moments of xi_hat itself) is a row beyond the paper.

Why the order decides Table 3 (closed form): the SMFO integrates its right-hand side g with
a Riemann-Liouville integral of order alpha, so sliding (x^_F tracking y) makes g follow
D^alpha of the state, not its derivative; for a disturbance at frequency w the
reconstruction is off by w^(alpha - 1) in gain and (1 - alpha) 90 deg in phase. At alpha = 1
the SMFO is the SMCO (BQR = none).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.errors import UserError
from mavobs.experiments import common
from mavobs.experiments import readings as _readings
from mavobs.experiments.claims import Outcome
from mavobs.model.disturbances import InputDisturbance
from mavobs.model.dynamics import hover_input, jacobian_u
from mavobs.model.params import load_vehicle
from mavobs.model.state import MASK_FULL, hover_state
from mavobs.observers.smfo import ALPHA_MAX
from mavobs.simulate import simulate

NAME = "smfo2023"
SHAPES = ("sine", "square", "sawtooth")
#: the paper's Table 3: shape -> (MSE, FPM, SPM) for (SMCO, SMFO), and BQR
PAPER_TABLE3 = {
    "sine": ((2.669, 2.668), (-0.132, -0.130), (5.052, 4.918), "SMFO"),
    "square": ((3.286, 3.277), (-0.147, -0.144), (5.396, 5.246), "SMFO"),
    "sawtooth": ((2.995, 2.983), (0.345, 0.344), (3.216, 3.171), "SMFO"),
}
CHANNEL_NAMES = ("U1 thrust", "tau_x", "tau_y", "tau_z")
#: "the disturbances' reconstruction has a convergence time of 5 s" (Sec. 4.1)
PAPER_CONV_S = 5.0
#: half the whole second the paper's times are printed to
TIME_TOL_S = 0.5
#: the SMCO's oscillation windows (Sec. 4.1): xi_1 (5, 7) s, xi_2 (5, 11) s
OSC_WINDOWS = {"sine": (5.0, 7.0), "square": (5.0, 11.0)}
#: the steady band: the largest guarded |e| over the last period plus this fraction of the
#: amplitude, the smallest departure a figure shows (about a line's width on an axis spanning
#: the disturbance); a smaller one is not an oscillation anyone "perceives"
VISIBLE_FRAC = 0.02
ALL_READINGS = ("alpha", "amplitude", "period_s", "channel", "offset_scale")
SMCO_READINGS = ("amplitude", "period_s", "channel", "offset_scale")


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/smfo2023.toml (every field documented there)."""

    vehicle: str = "smfo2023"
    duration_s: float = 20.0
    quick_duration_s: float = 6.0
    physics_dt_s: float = 0.001
    observer_dt_s: float = 0.025
    observers: tuple[str, ...] = ("smco", "smfo")
    channel: int = 0
    amplitude: float = 2.0
    period_s: float = 4.0
    alpha: float = 0.99
    offset_scale: float = 1.0
    start_s: float = 0.0
    start_pos_m: tuple[float, float, float] = (0.0, 0.0, 1.0)
    estimate_offset: tuple[float, ...] = (0.1, -0.1, 0.1, 0.05, -0.05, 0.05,
                                          0.02, -0.02, 0.02, 0.01, -0.01, 0.01)
    conv_frac: float = 0.1
    jump_guard_s: float = 0.25
    substep_check_s: float = 0.001

    def __post_init__(self):
        common.check_timing(self, self.physics_dt_s, {"observer_dt_s": self.observer_dt_s},
                            {"duration_s": self.duration_s,
                             "quick_duration_s": self.quick_duration_s})
        if len(self.estimate_offset) != 12:
            raise ValueError(f"estimate_offset: needs 12 values, got {len(self.estimate_offset)}")
        if not self.observers:
            raise ValueError("observers: name at least one (smco, smfo)")
        common.check_names([("observers", o) for o in self.observers], [], allowed_observers=("smco", "smfo"))
        common.check_ranges(self, {
            "channel": (0, 3, "(0 U1, 1 tau_x, 2 tau_y, 3 tau_z)"),
            "amplitude": (-100.0, 100.0, "N or N m"),
            "period_s": (2 * self.observer_dt_s, 600.0, "s (two samples at least)"),
            "start_s": (0.0, self.duration_s, "s (within duration_s)"),
            "start_pos_m": (-100.0, 100.0, "m"),
            "estimate_offset": (-10.0, 10.0, "(m, m/s, rad, rad/s)"),
            "conv_frac": (1e-6, 1.0, "(fraction)"),
            "offset_scale": (0.0, 100.0, "(times estimate_offset)"),
            "jump_guard_s": (0.0, self.period_s, "s (within one period)"),
        })
        if not 0.0 <= self.alpha < ALPHA_MAX:
            raise ValueError(f"alpha: must be in 0..{ALPHA_MAX:g} ({ALPHA_MAX:g} excluded; "
                             f"mavobs/observers/smfo.py), got {self.alpha}")
        if self.substep_check_s != 0 and not 1e-4 <= self.substep_check_s <= self.observer_dt_s:
            raise ValueError(f"substep_check_s: 0 (off) or 0.0001..{self.observer_dt_s:g} s "
                             f"(observer_dt_s), got {self.substep_check_s:g}")


def load(path=None) -> Scenario:
    return _readings.load(Scenario, NAME, path)[0]


def readings(config=None) -> dict:
    """{name: Reading} declared in configs/experiments/smfo2023.toml (or ``config``)."""
    return _readings.load(Scenario, NAME, config)[1]


def channel_amplitude(sc: Scenario, veh) -> float:
    """The disturbance's amplitude in its channel's unit: ``amplitude`` N on U1; on a torque
    channel the torque with the same ||D xi|| (amplitude I_axis / m N m), so that the reading's
    bound rho > ||D xi|| holds on every channel."""
    if sc.channel == 0:
        return float(sc.amplitude)
    return float(sc.amplitude) * float(veh.inertia_kg_m2[sc.channel - 1]) / float(veh.mass_kg)


def input_map(obs, veh) -> np.ndarray:
    """(4, 12) least-squares map from a (12,) state-space disturbance estimate to the four
    input channels [U1, tau_x, tau_y, tau_z]."""
    D = getattr(obs, "input_matrix", None)
    if D is None:
        D = jacobian_u(0.0, hover_state(), hover_input(veh), veh)[:, :4]
    D = np.asarray(D, dtype=float)
    if D.shape[1] > 4:
        D = D[:, :4]
    return np.linalg.pinv(D)


def reconstruction(res, obs, veh) -> np.ndarray:
    """(N, 4) input-channel disturbance estimate of a run."""
    d = res.d_hat
    if d.shape[1] == 4:
        return d
    return d @ input_map(obs, veh).T


def _guarded(t, e, xi, sc: Scenario) -> np.ndarray:
    """|e| with the samples within ``jump_guard_s`` after a jump of the disturbance (a square
    or sawtooth edge, which no filter follows instantly) set to NaN."""
    a = np.abs(np.asarray(e, dtype=float)).copy()
    for j in np.flatnonzero(np.abs(np.diff(xi)) > 0.5 * np.max(np.abs(xi))) + 1:
        a[(t >= t[j]) & (t < t[j] + sc.jump_guard_s)] = np.nan
    return a


def excursions(t, a, band: float, merge_s: float = TIME_TOL_S) -> list[tuple[float, float]]:
    """[(start s, end s)] of the maximal runs of samples with ``a`` > ``band`` (NaN counts as
    inside); end is the time of the first sample back inside (t[-1] if none). Runs less than
    ``merge_s`` apart are one (the paper's times resolve whole seconds: a shorter return
    into the band is not a convergence it could see)."""
    out_ = np.nan_to_num(a, nan=0.0) > band
    runs, i, n = [], 0, out_.size
    while i < n:
        if out_[i]:
            j = i
            while j < n and out_[j]:
                j += 1
            start, end = float(t[i]), float(t[min(j, n - 1)])
            if runs and start - runs[-1][1] < merge_s:
                runs[-1] = (runs[-1][0], end)
            else:
                runs.append((start, end))
            i = j
        else:
            i += 1
    return runs


def convergence(t, e, xi, sc: Scenario) -> dict:
    """The convergence of a reconstruction (module docstring, Definitions): ``t_c`` s from
    t[0], ``band`` (the steady band), ``later`` (excursions after t_c, absolute times),
    ``settle_s`` (end of the last excursion: transient over for good) and ``steady_rel`` (RMS
    guarded error over the last period relative to the amplitude)."""
    a = _guarded(t, e, xi, sc)
    last = t >= t[-1] - sc.period_s
    band = float(np.nanmax(a[last])) + VISIBLE_FRAC * float(np.max(np.abs(xi)))
    runs = excursions(t, a, band)
    t_c = 0.0
    if runs and runs[0][0] - t[0] < TIME_TOL_S:    # the initial transient (reaching phase)
        t_c = runs[0][1] - float(t[0])
        runs = runs[1:]
    settle = (runs[-1][1] - float(t[0])) if runs else t_c
    rel = float(np.sqrt(np.nanmean(a[last] ** 2)) / np.max(np.abs(xi)))
    return {"t_c": t_c, "band": band, "later": runs, "settle_s": settle, "steady_rel": rel}


def oscillation_in(conv: dict, window: tuple[float, float]) -> tuple[bool, str]:
    """(an excursion after t_c starts inside ``window`` and none after it, words)."""
    a, b = window
    inside = [r for r in conv["later"] if a < r[0] < b]
    after = [r for r in conv["later"] if r[0] >= b]
    words = (f"{len(inside)} excursion(s) out of its steady band in ({a:g}, {b:g}) s, "
             f"{len(after)} after; converged at {conv['t_c']:.2f} s")
    return bool(inside) and not after, words


#: runs of this process: (observer, shape, duration, seed, observer config, scenario) ->
#: (result, xi_hat, indices) or the reason it did not run. The envelope's grids repeat runs
#: (each reading's grid holds the declared values, and the SMCO does not depend on alpha:
#: 48 of its 168 runs), and the runs are deterministic (noise-free)
_CACHE: dict = {}
CACHE_MAX = 64


def _one_run(sc: Scenario, veh, obs, xi, x0, x_hat0, T: float, seed: int):
    """(result, xi_hat (N,), indices) of one observer on one disturbance, or why not."""
    ch = sc.channel
    name = obs.name
    res = simulate(veh, obs, None, None, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                   observer_dt=sc.observer_dt_s, input_disturbances=[xi], seed=seed)
    if res.diverged or res.d_hat is None:
        return res.reason if res.diverged else f"{name} gives no disturbance estimate"
    xh = reconstruction(res, obs, veh)[:, ch]
    e = xh - res.xi[:, ch]
    if not np.all(np.isfinite(e)):
        return f"{name}: the reconstruction is not finite"
    conv = convergence(res.t, e, res.xi[:, ch], sc)
    return res, xh, {
        "mse": float(metrics.mse(e)), "fpm": float(metrics.fpm(e)),
        "spm": float(metrics.spm(e)), **conv,
        # least-squares gain of xi_hat on xi after 1 s (1 = full amplitude recovered)
        "gain": float(np.polyfit(res.xi[res.after(1.0), ch], xh[res.after(1.0)], 1)[0]),
        "mse_zero_estimate": float(metrics.mse(res.xi[:, ch])),
        # the other reading of the paper's FPM/SPM: moments of xi_hat itself
        "fpm_signal": float(metrics.fpm(xh)), "spm_signal": float(metrics.spm(xh)),
    }


def _indices(sc: Scenario, veh, T: float, seed: int, out: Outcome | None, substep=None) -> dict:
    """Run every (disturbance, observer) pair; indices per shape and observer name (or the
    reason it could not run). ``substep``: the observers' max_substep_s replaced."""
    x0 = hover_state(sc.start_pos_m)
    x_hat0 = x0 + sc.offset_scale * np.asarray(sc.estimate_offset, dtype=float)
    ch = sc.channel
    idx: dict = {}
    for shape in SHAPES:
        xi = InputDisturbance(channel=ch, shape=shape, amplitude=channel_amplitude(sc, veh),
                              period_s=sc.period_s, start_s=sc.start_s)
        idx[shape] = {}
        for name in sc.observers:
            try:
                obs = common.observer(name, veh, mask=MASK_FULL)
                cfg = obs.config
                if name == "smfo":                  # the reading alpha
                    cfg = dataclasses.replace(cfg, alpha=sc.alpha)
                if substep is not None:
                    cfg = dataclasses.replace(cfg, max_substep_s=substep)
                if cfg is not obs.config:
                    obs = common.observer(name, veh, mask=MASK_FULL, cfg=cfg)
            except (common.Missing, AttributeError, TypeError, UserError) as exc:
                # UserError: the sub-step check's finer step is beyond what this observer's
                # config allows (smfo: memory / sub-step above its work bound): that row says so
                idx[shape][name] = str(exc)
                continue
            key = (name, shape, T, seed, obs.config,
                   sc if name == "smfo" else dataclasses.replace(sc, alpha=0.0))
            got = _CACHE.get(key)
            if got is None:
                got = _one_run(sc, veh, obs, xi, x0, x_hat0, T, seed)
                if len(_CACHE) >= CACHE_MAX:
                    _CACHE.pop(next(iter(_CACHE)))
                _CACHE[key] = got
            if isinstance(got, str):
                idx[shape][name] = got
                continue
            res, xh, entry = got
            if out is not None:
                out.runs[f"{shape}_{name}"] = (res, xh)
            idx[shape][name] = dict(entry)
        r = idx[shape]
        if all(isinstance(r.get(n), dict) for n in ("smco", "smfo")):
            r["bqr"] = metrics.bqr({"SMCO": (r["smco"]["mse"], r["smco"]["spm"]),
                                    "SMFO": (r["smfo"]["mse"], r["smfo"]["spm"])})
            r["bqr_signal"] = metrics.bqr({"SMCO": (r["smco"]["mse"], r["smco"]["spm_signal"]),
                                           "SMFO": (r["smfo"]["mse"], r["smfo"]["spm_signal"])})
    return idx


def run(seed: int = 0, quick: bool = False, config=None, gains=None, overrides=None,
        seeds=None, engine=None) -> Outcome:
    """The experiment (open loop: no controller, so ``gains`` must be None). Noise-free as the
    paper, so ``seeds`` and ``engine`` change nothing (one run; no seed interval).
    ``overrides``: {reading: value} (the envelope's grid points); the sub-step sensitivity
    table is run only on the declared readings' values."""
    if gains is not None:
        raise UserError("smfo2023 runs open loop (no controller): --gains does not apply")
    sc0, rd = _readings.load(Scenario, NAME, config)
    sc = _readings.apply(sc0, rd, overrides)
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    T = sc.quick_duration_s if quick else sc.duration_s
    idx = _indices(sc, veh, T, seed, out)
    out.numbers["indices"] = idx
    out.numbers["scenario"] = sc
    from mavobs.experiments import smfo2023_rows

    smfo2023_rows.add_rows(out, sc, rd, idx, T)
    out.tables.append(table3(idx, sc, T))
    if sc.substep_check_s > 0 and not quick and not overrides:
        # sensitivity, not a claim: the same runs with the observers integrated in sub-steps
        # of substep_check_s between the 25 ms samples (does the ranking depend on Euler at Ts?)
        fine = _indices(sc, veh, T, seed, None, substep=sc.substep_check_s)
        out.numbers["indices_substep"] = fine
        smfo2023_rows.add_substep_row(out, sc, rd, fine, T)
        out.tables.append(table3(fine, sc, T, note=f"observers sub-stepped at "
                                 f"{sc.substep_check_s * 1e3:g} ms (sensitivity check, not a claim)"))
    return out


def table3(idx, sc: Scenario, T: float, note: str = "") -> str:
    """The paper's Table 3 beside ours (SMCO / SMFO per index)."""
    head = (f"Table 3, paper vs ours ({CHANNEL_NAMES[sc.channel]} disturbance, amplitude "
            f"{sc.amplitude:g}, period {sc.period_s:g} s, alpha {sc.alpha:g}, indices over "
            f"0..{T:g} s" + (f"; {note}" if note else "") + ")")
    lines = [head, (f"{'':10s} {'':6s} {'MSE SMCO/SMFO':>22s} {'FPM SMCO/SMFO':>22s} "
                    f"{'SPM SMCO/SMFO':>22s}  BQR")]
    for i, shape in enumerate(SHAPES, start=1):
        pm, pf, ps, pb = PAPER_TABLE3[shape]
        lines.append(f"xi_{i} {shape:8s} paper {pm[0]:>10.3f}/{pm[1]:<10.3f} {pf[0]:>10.3f}/"
                     f"{pf[1]:<10.3f} {ps[0]:>10.3f}/{ps[1]:<10.3f}  {pb}")
        r = idx.get(shape, {})
        if all(isinstance(r.get(n), dict) for n in ("smco", "smfo")):
            c, f = r["smco"], r["smfo"]
            lines.append(f"{'':14s}ours  {c['mse']:>10.4g}/{f['mse']:<10.4g} {c['fpm']:>10.4g}/"
                         f"{f['fpm']:<10.4g} {c['spm']:>10.4g}/{f['spm']:<10.4g}  "
                         f"{r.get('bqr', '?')}")
            lines.append(f"{'':14s}xi^   {'':21s} {c['fpm_signal']:>10.4g}/{f['fpm_signal']:<10.4g} "
                         f"{c['spm_signal']:>10.4g}/{f['spm_signal']:<10.4g}  "
                         f"{r.get('bqr_signal', '?')} (moments of xi_hat)")
        else:
            why = "; ".join(f"{n}: {r[n]}" for n in ("smco", "smfo") if isinstance(r.get(n), str))
            lines.append(f"{'':14s}ours  (blocked{': ' + why if why else ''})")
    lines.append("ours: MSE, FPM, SPM of the error xi_hat - xi (mavobs.metrics; the reading the "
                 "claims use); xi^: FPM, SPM of the reconstruction itself (the other reading, "
                 "which allows the paper's SPM > MSE)")
    return "\n".join(lines)


def plot(out: Outcome, out_dir) -> list:
    """The paper's Figs. 9-11 (reconstructions), 12-14 (MSE) and 15-17 (FPM, SPM)."""
    from mavobs.experiments import smfo2023_plots

    return smfo2023_plots.plot(out, out_dir)


def out_channel(res) -> int:
    """The disturbed channel of a run (the one with a non-zero disturbance)."""
    return int(np.argmax(np.max(np.abs(res.xi), axis=0)))
