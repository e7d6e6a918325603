"""The rows of paper 4's claims table (smfo2023): one per claim, in the paper's words, built
from the indices of :func:`mavobs.experiments.smfo2023._indices` (definitions in the module
docstring of :mod:`mavobs.experiments.smfo2023`)."""

from __future__ import annotations

from mavobs.experiments import readings as _readings
from mavobs.experiments.claims import Outcome
from mavobs.experiments.smfo2023 import (
    ALL_READINGS,
    CHANNEL_NAMES,
    OSC_WINDOWS,
    PAPER_CONV_S,
    PAPER_TABLE3,
    SHAPES,
    SMCO_READINGS,
    TIME_TOL_S,
    Scenario,
)

SEC41, SEC42 = "Sec. 4.1", "Sec. 4.2"
Q_MSE = ("In this table, it can be specified that the MSE is lower for all cases in the proposed "
         "SMFO approach.")
Q_SPM = ("From Table 3, it can be concluded that for all cases, the SPM is greater in the SMCO "
         "approach than in the proposed SMFO approach.")
Q_BQR = ("considering the BQR indicator, it is possible to conclude that the SMFO performs better "
         "disturbances' reconstruction for all cases since its MSE and SPM performance indices "
         "are smaller than the SMCO indices.")
Q_CONV = ("Concerning Figures 3-5, it can be appreciated that the disturbances' reconstruction has "
          "a convergence time of 5 s.")
Q_SAME = ("Figures 9-11 show superimposed results of the disturbances' reconstruction ... These "
          "figures illustrate that both reconstructions have the same convergence time.")
Q_OSC = ("focusing on the disturbances' reconstruction xi_1(t) and xi_2(t), oscillatory behaviors "
         "are perceived to arise in the time intervals (5 s, 7 s) and (5 s, 11 s), respectively.")
Q_FREE = ("Similarly, Figures 6-8 show the results of the disturbances' reconstructions obtained "
          "via the SMFO. When analyzing these results, it can be specified that, for all cases, "
          "signals without oscillations ... have been obtained.")
#: Table 3's values can be compared as far as they are scale-free: the SMFO's relative margin
#: over the SMCO, within this factor of the paper's (a decade: the amplitudes and the channel
#: that set the absolute values are not printed)
MARGIN_FACTOR = 10.0


def _margin(c: float, f: float) -> float:
    """(SMCO - SMFO) / SMCO: the SMFO's relative margin (> 0: the SMFO smaller)."""
    return (c - f) / c if c else float("nan")


def _fig(shape: str) -> int:
    return SHAPES.index(shape) + 1


def add_rows(out: Outcome, sc: Scenario, rd: dict, idx: dict, T: float) -> None:
    """The claims of the paper (and the rows beyond it) into ``out``."""
    ch = CHANNEL_NAMES[sc.channel]
    cond = (f"{T:g} s open loop, {ch} disturbance, noise-free as the paper (one run, no seed "
            "interval); indices over the whole run of e = xi_hat - xi; SPM read as the error's "
            "second central moment (stated condition: Table 3's SPM > MSE cannot be moments of "
            "one error)")
    all_r = _readings.values(rd, sc, [n for n in ALL_READINGS if n in rd])
    smco_r = _readings.values(rd, sc, [n for n in SMCO_READINGS if n in rd])
    ok = {s: all(isinstance(idx[s].get(n), dict) for n in ("smco", "smfo")) for s in SHAPES}

    def reason(shape):
        r = idx[shape]
        return "; ".join(f"{n}: {r.get(n, 'not configured')}" for n in ("smco", "smfo")
                         if not isinstance(r.get(n), dict))

    def alpha_why(what: str) -> str:
        return (f"the paper's omission: alpha (and the disturbances) are not printed; at "
                f"alpha = {sc.alpha:g} {what} (see the envelope)")

    # Table 3: MSE and SPM lower for the SMFO in all cases
    for key, index, quote in (("table3-mse-lower", "mse", Q_MSE),
                              ("table3-spm-lower", "spm", Q_SPM)):
        label = index.upper()
        claim = f"Table 3: the SMFO's {label} is lower than the SMCO's for all three disturbances"
        paper = "; ".join(f"xi_{_fig(s)} {PAPER_TABLE3[s][0 if index == 'mse' else 2][0]}/"
                          f"{PAPER_TABLE3[s][0 if index == 'mse' else 2][1]}" for s in SHAPES) \
            + " (SMCO/SMFO)"
        blocked = [s for s in SHAPES if not ok[s]]
        if blocked:
            out.blocked(claim, paper, reason(blocked[0]), key=key, quote=quote,
                        where="Table 3, " + SEC42,
                        reading=all_r, condition=cond)
            continue
        lower = {s: idx[s]["smfo"][index] < idx[s]["smco"][index] for s in SHAPES}
        meas = "; ".join(f"xi_{_fig(s)} {idx[s]['smco'][index]:.4g}/{idx[s]['smfo'][index]:.4g}"
                         for s in SHAPES)
        holds = all(lower.values())
        worse = [f"xi_{_fig(s)}" for s in SHAPES if not lower[s]]
        out.add(claim, paper, meas, holds, key=key, quote=quote, where="Table 3, " + SEC42,
                reading=all_r, condition=cond,
                why="" if holds else alpha_why(f"the SMFO's {label} is not lower for "
                                              f"{', '.join(worse)}"))

    for shape in SHAPES:
        i = _fig(shape)
        pm, pf, ps, pb = PAPER_TABLE3[shape]
        tag = f"xi_{i} ({shape})"
        # Table 3: BQR
        claim = f"Table 3, {tag}: BQR = SMFO (its MSE and its SPM both the smaller)"
        paper = f"MSE {pm[0]}/{pm[1]}, SPM {ps[0]}/{ps[1]} (SMCO/SMFO): BQR = {pb}"
        kw = {"quote": Q_BQR, "where": "Table 3, " + SEC42, "reading": all_r, "condition": cond}
        if not ok[shape]:
            out.blocked(claim, paper, reason(shape), key=f"xi{i}-bqr", **kw)
        else:
            c, f, best = idx[shape]["smco"], idx[shape]["smfo"], idx[shape]["bqr"]
            out.add(claim, paper, f"MSE {c['mse']:.4g}/{f['mse']:.4g}, SPM {c['spm']:.4g}/"
                    f"{f['spm']:.4g}: BQR = {best} (gain of xi_hat {c['gain']:.3f}/"
                    f"{f['gain']:.3f})",
                    best == "SMFO", key=f"xi{i}-bqr",
                    why="" if best == "SMFO" else alpha_why(f"BQR = {best}"), **kw)
        # Table 3's values, as far as they are scale-free
        pmm, psm = _margin(*pm), _margin(*ps)
        claim = (f"Table 3, {tag}: the values: the SMFO's MSE and SPM below the SMCO's by the "
                 "paper's relative margins")
        paper = (f"margins MSE {pmm:.2%}, SPM {psm:.2%} (FPM {pf[0]}/{pf[1]}); we test: ours "
                 f"of the same sign and within a factor {MARGIN_FACTOR:g} (absolute values not "
                 "comparable: amplitudes not printed, SPM > MSE)")
        kw = {"quote": f"Table 3 ({tag}): MSE {pm[0]} / {pm[1]}, FPM {pf[0]} / {pf[1]}, "
                  f"SPM {ps[0]} / {ps[1]} (SMCO / SMFO)", "where": "Table 3", "reading": all_r,
                  "condition": cond}
        if not ok[shape]:
            out.blocked(claim, paper, reason(shape), key=f"xi{i}-table3-values", **kw)
        else:
            c, f = idx[shape]["smco"], idx[shape]["smfo"]
            om, os_ = _margin(c["mse"], f["mse"]), _margin(c["spm"], f["spm"])

            def near(o, p):
                return o > 0 and p / MARGIN_FACTOR <= o <= p * MARGIN_FACTOR
            holds = near(om, pmm) and near(os_, psm)
            out.add(claim, paper, f"margins MSE {om:.2%}, SPM {os_:.2%} (MSE {c['mse']:.4g}/"
                    f"{f['mse']:.4g}, FPM {c['fpm']:.3g}/{f['fpm']:.3g}, SPM {c['spm']:.4g}/"
                    f"{f['spm']:.4g})", holds, key=f"xi{i}-table3-values",
                    why="" if holds else alpha_why("the SMFO's margins are "
                                                   f"{om:.2%} (MSE) and {os_:.2%} (SPM)"), **kw)
        # "a convergence time of 5 s" (the SMCO, Figs. 3-5)
        claim = f"{tag}: the SMCO's reconstruction converges in 5 s"
        paper = (f"5 s (we test: the initial transient ends within {TIME_TOL_S:g} s of 5 s; the "
                 "paper's times are whole seconds)")
        kw = {"quote": Q_CONV, "where": f"Fig. {2 + i}, {SEC41}",
              "reading": smco_r, "condition": cond}
        r = idx[shape].get("smco")
        if not isinstance(r, dict):
            out.blocked(claim, paper, str(r), key=f"xi{i}-convergence-5s", **kw)
        else:
            holds = abs(r["t_c"] - PAPER_CONV_S) <= TIME_TOL_S
            out.add(claim, paper, f"SMCO converges at {r['t_c']:.2f} s (steady RMS error "
                    f"{r['steady_rel']:.1%} of the amplitude)", holds, key=f"xi{i}-convergence-5s",
                    why="" if holds else ("the paper's omission: the initial conditions, which "
                                          "set the reaching time, are not printed; from ours "
                                          f"(offset_scale = {sc.offset_scale:g}) the SMCO "
                                          f"converges in {r['t_c']:.2f} s"), **kw)
        # "the same convergence time" (Figs. 9-11)
        claim = f"{tag}: the SMCO and the SMFO have the same convergence time"
        paper = f"the same (we test: within {TIME_TOL_S:g} s)"
        kw = {"quote": Q_SAME, "where": f"Fig. {8 + i}, {SEC42}",
              "reading": all_r, "condition": cond}
        if not ok[shape]:
            out.blocked(claim, paper, reason(shape), key=f"xi{i}-same-convergence", **kw)
        else:
            c, f = idx[shape]["smco"], idx[shape]["smfo"]
            d = f["t_c"] - c["t_c"]
            holds = abs(d) <= TIME_TOL_S
            out.add(claim, paper, f"SMCO {c['t_c']:.2f} s, SMFO {f['t_c']:.2f} s", holds,
                    key=f"xi{i}-same-convergence",
                    why="" if holds else alpha_why(f"the SMFO converges {d:+.2f} s after the SMCO"),
                    **kw)
        # the SMCO's oscillations (Figs. 3-4)
        if shape in OSC_WINDOWS:
            a, b = OSC_WINDOWS[shape]
            claim = f"{tag}: the SMCO's reconstruction oscillates in ({a:g} s, {b:g} s)"
            paper = (f"oscillations in ({a:g}, {b:g}) s (we test: an excursion out of its steady "
                     f"band after convergence starts in ({a:g}, {b:g}) s, none after {b:g} s)")
            kw = {"quote": Q_OSC, "where": f"Fig. {2 + i}, {SEC41}",
                  "reading": smco_r, "condition": cond}
            r = idx[shape].get("smco")
            if not isinstance(r, dict):
                out.blocked(claim, paper, str(r), key=f"xi{i}-smco-oscillation", **kw)
            elif T <= b:
                out.add(claim, paper, f"not measured: the run ({T:g} s) ends before {b:g} s",
                        False, key=f"xi{i}-smco-oscillation",
                        why=f"our deviation: a run of {T:g} s, shorter than the window", **kw)
            else:
                from mavobs.experiments.smfo2023 import oscillation_in

                holds, words = oscillation_in(r, (a, b))
                out.add(claim, paper, f"SMCO: {words}", holds, key=f"xi{i}-smco-oscillation",
                        why="" if holds else (
                            "the paper's omission: what makes its SMCO oscillate (amplitudes, "
                            "period, initial conditions, its discrete simulation) is not printed; "
                            f"ours is in its periodic steady state from {r['t_c']:.2f} s on (also "
                            "with eq. 24's filtered v as the estimate)"), **kw)
        # the SMFO without oscillations (Figs. 6-8)
        claim = f"{tag}: the SMFO's reconstruction has no oscillation"
        paper = ("without oscillations (we test: no excursion out of its steady band after "
                 "convergence)")
        kw = {"quote": Q_FREE, "where": f"Fig. {5 + i}, {SEC41}",
              "reading": all_r, "condition": cond}
        r = idx[shape].get("smfo")
        if not isinstance(r, dict):
            out.blocked(claim, paper, str(r), key=f"xi{i}-smfo-no-oscillation", **kw)
        else:
            n = len(r["later"])
            first = f", the first at {r['later'][0][0]:.2f} s" if n else ""
            out.add(claim, paper, f"SMFO converges at {r['t_c']:.2f} s; {n} excursion(s) after"
                    + first, n == 0, key=f"xi{i}-smfo-no-oscillation",
                    why="" if n == 0 else alpha_why(f"the SMFO leaves its steady band {n} "
                                                    "time(s) after converging"), **kw)

    _beyond(out, sc, all_r, idx, ok, cond)


def _beyond(out: Outcome, sc: Scenario, all_r: dict, idx: dict, ok: dict, cond: str) -> None:
    """Rows beyond the paper (diagnostics, not counted)."""
    if all(ok.values()):
        b = {s: idx[s]["bqr_signal"] for s in SHAPES}
        out.beyond("BQR with the other reading of SPM (moments of xi_hat itself, which allows "
                   "Table 3's SPM > MSE): SMFO for all three", "SMFO for all three",
                   "; ".join(f"xi_{_fig(s)} {b[s]} (SPM of xi_hat "
                             f"{idx[s]['smco']['spm_signal']:.4g}/"
                             f"{idx[s]['smfo']['spm_signal']:.4g})" for s in SHAPES),
                   all(v == "SMFO" for v in b.values()), key="beyond-bqr-spm-of-reconstruction",
                   reading=all_r, condition=cond.split("; SPM")[0],
                   why="" if all(v == "SMFO" for v in b.values()) else
                   "our deviation: not the reading the claims use (a smaller SPM of xi_hat is a "
                   "smaller reconstructed amplitude, not a better reconstruction)")
        worst = max(max(idx[s]["smco"]["steady_rel"], idx[s]["smfo"]["steady_rel"]) for s in SHAPES)
        out.beyond(f"both observers reconstruct all three disturbances (steady RMS error <= "
                   f"{sc.conv_frac:.0%} of the amplitude, edges excluded)",
                   f"<= {sc.conv_frac:.0%} (our accuracy mark; the paper prints none)",
                   "; ".join(f"xi_{_fig(s)} SMCO {idx[s]['smco']['steady_rel']:.1%}, SMFO "
                             f"{idx[s]['smfo']['steady_rel']:.1%}" for s in SHAPES),
                   worst <= sc.conv_frac, key="beyond-steady-accuracy", reading=all_r,
                   condition=cond, why="" if worst <= sc.conv_frac else
                   "our deviation: our accuracy mark, not the paper's")


def add_substep_row(out: Outcome, sc: Scenario, rd: dict, fine: dict, T: float) -> None:
    """Beyond the paper: the BQR with the observers sub-stepped at substep_check_s."""
    ok = all(isinstance(fine[s].get(n), dict) for s in SHAPES for n in ("smco", "smfo"))
    if not ok:
        why = "; ".join(f"{n}: {fine[s][n]}" for s in SHAPES for n in ("smco", "smfo")
                        if isinstance(fine[s].get(n), str))
        out.beyond("BQR unchanged with the observers sub-stepped", "the same BQR",
                   f"blocked: {why}", False, key="beyond-substep-bqr",
                   why=f"our deviation: {why}")
        return
    b = {s: fine[s]["bqr"] for s in SHAPES}
    base = {s: out.numbers["indices"][s].get("bqr") for s in SHAPES}
    same = b == base
    out.beyond(f"BQR unchanged with the observers sub-stepped at {sc.substep_check_s * 1e3:g} ms "
               "(not one Euler step per 25 ms sample)", "; ".join(f"xi_{_fig(s)} {base[s]}"
                                                                  for s in SHAPES),
               "; ".join(f"xi_{_fig(s)} {b[s]}" for s in SHAPES), same, key="beyond-substep-bqr",
               reading=_readings.values(rd, sc, [n for n in ALL_READINGS if n in rd]),
               condition=f"{T:g} s, observers sub-stepped",
               why="" if same else "our deviation: the ranking depends on the observers' "
               "integration step")
