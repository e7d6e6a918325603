"""Paper 4 (smfo2023): disturbance reconstruction by the sliding-mode classical observer (SMCO)
and its Riemann-Liouville fractional version (SMFO), Section 4 and Table 3.

The paper simulates its linearised hover model open loop, all 12 states measured, Ts = 25 ms,
with bounded additive input disturbances xi_1 sine, xi_2 square, xi_3 sawtooth, one per run,
from non-zero initial conditions. It prints neither amplitudes, periods nor the disturbed input
channel; configs/experiments/smfo2023.toml chooses them (thrust channel U1, so that the plant
stays level and the nonlinear plant coincides with the paper's linear model). Our plant is the
nonlinear model (RK4 at 1 kHz) at hover thrust plus xi(t); the observers step every 25 ms with
the commanded (undisturbed) input and never see xi.

The observers' disturbance estimate is the filtered equivalent injection (12,) in state
coordinates (paper 4 eq. 24: v -> D2 xi on the sliding surface); it is mapped to the input
channels by least squares through the observer's input matrix (``input_matrix`` of the observer
if it has one, else the continuous hover linearisation's df/du), ``xi_hat = pinv(D) d_hat``.

Disturbance estimate: the filtered equivalent injection of the error equation, v + F22s e
(configs/observers/smco.toml ``reconstruction``; mavobs/observers/smco.py explains why). Before
that fix the estimate was the filtered v alone (eq. 24 literally), which for observers stepped
by Euler at 25 ms is biased by -F22s mean(e): 86 % of the sine's amplitude, 81 % of the square's.

Measured (seed 0, 20 s; MSE SMCO/SMFO). Before the fix: sine 0.0522/0.1164, square
0.4504/0.5796, sawtooth 0.2009/0.2401; steady RMS error SMCO 11.1/13.8/8.0 %, SMFO
17.0/19.4/11.6 %; 0 of 6 claims. After: sine 0.0168/0.0570, square 0.4228/0.5007, sawtooth
0.1982/0.2185; steady RMS error SMCO 5.6/0.0/2.5 %, SMFO 11.7/5.8/5.2 %; the two square and
sawtooth convergence rows hold, BQR = SMCO for all three (the square's MSE is dominated by the
25 ms after each edge, which neither observer can follow).

Why BQR = SMCO (genuine, not a defect we found): the SMFO integrates its right-hand side g
with a Riemann-Liouville integral of order alpha, so sliding (x^_F tracking y) makes g follow
the fractional derivative D^alpha of the state, not its derivative; for a disturbance at
frequency w the reconstruction is off by w^(alpha - 1) in gain and (1 - alpha) 90 deg in phase
(alpha = 0.95: 4.5 deg, about 8 % RMS on the sine), and a step is followed by the power-law
memory's slow tail (the square's 2.3 s transient). The paper's Table 3 has SMCO and SMFO
within 0.04-1.4 % of each other, which suggests an alpha much closer to 1; the paper prints
none and alpha = 0.95 stays our (prior) choice. Our SMCO shows none of the paper's
oscillations in (5, 7) s and (5, 11) s.

Indices (:mod:`mavobs.metrics`) on the reconstruction error e = xi_hat - xi of the disturbed
channel, over the whole run: MSE = mean e^2, FPM = mean e, SPM = mean (e - FPM)^2; BQR names the
observer with both the smaller MSE and SPM. The paper's Table 3 is printed beside ours; the
absolute values are not comparable (unknown amplitudes, and the paper's SPM > MSE shows it
computes its moments differently, see mavobs.metrics).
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
    conv_limit_s: float = 6.0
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
            "conv_limit_s": (0.0, self.duration_s, "s (within duration_s)"),
        })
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


def settle_time(t, e, xi, sc: Scenario) -> tuple[float, float]:
    """(transient time s, steady relative error) of a reconstruction.

    Steady error: RMS of the guarded error (:func:`_guarded`) over the last disturbance period,
    relative to the amplitude. Transient time: from t[0] until the guarded error stays inside
    its last-period envelope (max over the last period, plus 10 %) for good -- the time the
    transient takes to die out, whatever the steady accuracy."""
    a = _guarded(t, e, xi, sc)
    last = t >= t[-1] - sc.period_s
    env = 1.1 * np.nanmax(a[last])
    rel = float(np.sqrt(np.nanmean(a[last] ** 2)) / np.max(np.abs(xi)))
    bad = np.flatnonzero(~(np.isnan(a) | (a <= env)))
    if bad.size == 0:
        return 0.0, rel
    return float(t[min(bad[-1] + 1, t.size - 1)] - t[0]), rel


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
            res = simulate(veh, obs, None, None, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                           observer_dt=sc.observer_dt_s, input_disturbances=[xi], seed=seed)
            if res.diverged or res.d_hat is None:
                idx[shape][name] = res.reason if res.diverged else f"{name} gives no disturbance estimate"
                continue
            xh = reconstruction(res, obs, veh)[:, ch]
            e = xh - res.xi[:, ch]
            ts, rel = settle_time(res.t, e, res.xi[:, ch], sc)
            if out is not None:
                out.runs[f"{shape}_{name}"] = (res, xh)
            idx[shape][name] = {
                "mse": float(metrics.mse(e)), "fpm": float(metrics.fpm(e)),
                "spm": float(metrics.spm(e)), "settle_s": ts, "steady_rel": rel,
                "mse_after_5s": float(metrics.mse(e[res.after(5.0)])) if T > 5.0 else float("nan"),
                # least-squares gain of xi_hat on xi after 1 s (1 = full amplitude recovered)
                "gain": float(np.polyfit(res.xi[res.after(1.0), ch], xh[res.after(1.0)], 1)[0]),
                "mse_zero_estimate": float(metrics.mse(res.xi[:, ch])),
                # the other reading of the paper's FPM/SPM: moments of xi_hat itself
                "fpm_signal": float(metrics.fpm(xh)), "spm_signal": float(metrics.spm(xh)),
            }
        r = idx[shape]
        if all(isinstance(r.get(n), dict) for n in ("smco", "smfo")):
            r["bqr"] = metrics.bqr({"SMCO": (r["smco"]["mse"], r["smco"]["spm"]),
                                    "SMFO": (r["smfo"]["mse"], r["smfo"]["spm"])})
    return idx


def run(seed: int = 0, quick: bool = False, config=None, gains=None) -> Outcome:
    """The experiment (open loop: no controller, so ``gains`` must be None)."""
    if gains is not None:
        raise UserError("smfo2023 runs open loop (no controller): --gains does not apply")
    sc = load(config)
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    T = sc.quick_duration_s if quick else sc.duration_s
    ch = sc.channel
    idx = _indices(sc, veh, T, seed, out)
    out.numbers["indices"] = idx
    for i, shape in enumerate(SHAPES, start=1):
        r = idx[shape]
        pm, _pf, ps, pb = PAPER_TABLE3[shape]
        claim = f"xi_{i} ({shape} on {CHANNEL_NAMES[ch]}): BQR = SMFO (smaller MSE and SPM)"
        paper = (f"MSE {pm[0]}/{pm[1]}, SPM {ps[0]}/{ps[1]} (SMCO/SMFO): BQR = {pb}")
        missing = [n for n in ("smco", "smfo") if not isinstance(r.get(n), dict)]
        if missing:
            why = "; ".join(f"{n}: {r.get(n, 'not configured')}" for n in missing)
            out.blocked(claim, paper, why)
            out.blocked(f"xi_{i}: reconstruction converges in about 5 s", "about 5 s", why)
            continue
        c, f = r["smco"], r["smfo"]
        best = r["bqr"]
        why = "" if best == "SMFO" else (f" (gain {c['gain']:.3f}/{f['gain']:.3f}; the SMFO's "
                                         "RL integral lags, see notes)")
        out.add(claim, paper, f"MSE {c['mse']:.4g}/{f['mse']:.4g}, SPM {c['spm']:.4g}/"
                f"{f['spm']:.4g}: BQR = {best}" + why, best == "SMFO")
        worst = max(c["settle_s"], f["settle_s"])
        acc = max(c["steady_rel"], f["steady_rel"])
        out.add(f"xi_{i}: reconstruction converges in about 5 s (both observers)",
                f"about 5 s (we test: transient over within {sc.conv_limit_s:g} s, then RMS "
                f"error <= {sc.conv_frac:.0%} of the amplitude, edges excluded)",
                f"transient SMCO {c['settle_s']:.2f} s, SMFO {f['settle_s']:.2f} s; steady "
                f"RMS error SMCO {c['steady_rel']:.1%}, SMFO {f['steady_rel']:.1%}",
                worst <= sc.conv_limit_s and acc <= sc.conv_frac)
    out.tables.append(table3(idx, sc, T))
    if sc.substep_check_s > 0 and not quick:
        # sensitivity, not a claim: the same runs with the observers integrated in sub-steps
        # of substep_check_s between the 25 ms samples (does the ranking depend on Euler at Ts?)
        fine = _indices(sc, veh, T, seed, None, substep=sc.substep_check_s)
        out.numbers["indices_substep"] = fine
        out.tables.append(table3(fine, sc, T, note=f"observers sub-stepped at "
                                 f"{sc.substep_check_s * 1e3:g} ms (sensitivity check, not a claim)"))
    return out


def table3(idx, sc: Scenario, T: float, note: str = "") -> str:
    """The paper's Table 3 beside ours (SMCO / SMFO per index)."""
    head = (f"Table 3, paper vs ours ({CHANNEL_NAMES[sc.channel]} disturbance, amplitude "
            f"{sc.amplitude:g}, period {sc.period_s:g} s, indices over 0..{T:g} s"
            + (f"; {note}" if note else "") + ")")
    lines = [head, f"{'':10s} {'':6s} {'MSE SMCO/SMFO':>22s} {'FPM SMCO/SMFO':>22s} "
             f"{'SPM SMCO/SMFO':>22s}  BQR"]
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
                         f"{c['spm_signal']:>10.4g}/{f['spm_signal']:<10.4g}  (moments of xi_hat)")
        else:
            why = "; ".join(f"{n}: {r[n]}" for n in ("smco", "smfo") if isinstance(r.get(n), str))
            lines.append(f"{'':14s}ours  (blocked{': ' + why if why else ''})")
    lines.append("ours: MSE, FPM, SPM of the error xi_hat - xi (mavobs.metrics); xi^: FPM, SPM of "
                 "the reconstruction itself (the paper's SPM > MSE suggests this reading)")
    return "\n".join(lines)


def plot(out: Outcome, out_dir) -> list:
    from mavobs.experiments import plots

    paths = []
    if not out.runs:
        return paths
    fig, ax = plots.grid(3, 1, f"{NAME}: disturbance reconstruction, SMCO vs SMFO "
                         "(cf. Figs. 9-11)", height=2.6)
    for i, shape in enumerate(SHAPES):
        for name, style in (("smco", "-"), ("smfo", "--")):
            key = f"{shape}_{name}"
            if key in out.runs:
                res, xh = out.runs[key]
                if name == "smco":
                    ax[i, 0].plot(res.t, res.xi[:, out_channel(res)], "k", lw=1.5, label="xi")
                ax[i, 0].plot(res.t, xh, style, label=name.upper())
        ax[i, 0].set_ylabel(f"xi_{i + 1} ({shape})")
        ax[i, 0].legend(fontsize=7)
    ax[2, 0].set_xlabel("t [s]")
    paths.append(plots.save(fig, out_dir, f"{NAME}_reconstruction"))
    fig, ax = plots.grid(3, 1, f"{NAME}: running MSE of the reconstruction (cf. Figs. 12-14)",
                         height=2.6)
    for i, shape in enumerate(SHAPES):
        for name in ("smco", "smfo"):
            key = f"{shape}_{name}"
            if key in out.runs:
                res, xh = out.runs[key]
                e = xh - res.xi[:, out_channel(res)]
                ax[i, 0].plot(res.t, np.cumsum(e * e) / np.arange(1, e.size + 1), label=name.upper())
        ax[i, 0].set_ylabel(f"MSE xi_{i + 1}")
        ax[i, 0].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{NAME}_mse"))
    return paths


def out_channel(res) -> int:
    """The disturbed channel of a run (the one with a non-zero disturbance)."""
    return int(np.argmax(np.max(np.abs(res.xi), axis=0)))
