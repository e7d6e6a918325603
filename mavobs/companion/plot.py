"""The demo's PNG: reference, truth (sim_vehicle --truth), estimate and setpoints over time."""

from __future__ import annotations

import numpy as np

from mavobs.errors import UserError
from mavobs.model import state as S


def plot_run(path: str, sc, log: dict, title: str, gust_window=None, phases=()) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = sc.t
    sp = np.isfinite(log["sp_thrust_norm"])     # rows on which a setpoint went out
    ts = t[sp]
    fig, axes = plt.subplots(3, 2, figsize=(13, 10), sharex=True)
    names = ("x", "y", "z")
    for k in range(3):
        ax = axes[k, 0]
        ax.plot(ts, sc.ref[sp, k], "k--", lw=1.2, label="reference")
        ax.plot(t, sc.truth[:, k], "C0", lw=1.5, label="truth")
        ax.plot(t, sc.est[:, k], "C1:", lw=1.5, label="estimate")
        ax.set_ylabel(f"{names[k]} (m)")
    axes[0, 0].legend(loc="best", fontsize=8)
    ax = axes[0, 1]
    for k, n in enumerate(("vx", "vy", "vz")):
        ax.plot(t, sc.truth[:, S.VX + k], f"C{k}", lw=1.2, label=f"{n} truth")
        ax.plot(t, sc.est[:, S.VX + k], f"C{k}:", lw=1.5, label=f"{n} estimate")
    ax.set_ylabel("velocity (m/s)")
    ax.legend(loc="best", fontsize=7, ncol=2)
    ax = axes[1, 1]
    for k, (n, col) in enumerate((("roll", "sp_roll_model"), ("pitch", "sp_pitch_model"))):
        ax.plot(t, np.degrees(sc.truth[:, S.PHI + k]), f"C{k}", lw=1.2, label=f"{n} truth")
        ax.plot(t, np.degrees(sc.est[:, S.PHI + k]), f"C{k}:", lw=1.5, label=f"{n} estimate")
        ax.plot(ts, np.degrees(log[col][sp]), f"C{k}--", lw=0.8, alpha=0.8, label=f"{n} setpoint")
    ax.set_ylabel("angle (deg, model frame)")
    ax.legend(loc="best", fontsize=7, ncol=3)
    ax = axes[2, 1]
    ax.plot(ts, log["sp_thrust_n"][sp], "C3", lw=1.0, label="thrust setpoint (N)")
    ax.plot(t, sc.truth_thrust_n, "C0", lw=0.8, alpha=0.7, label="true thrust (N)")
    ax2 = ax.twinx()
    ax2.plot(ts, log["sp_thrust_norm"][sp], "C4", lw=0.8, alpha=0.6, label="sent 0..1")
    ax2.plot(ts, log["hover_norm"][sp], "C5--", lw=1.0, label="hover throttle (refined)")
    ax.set_ylabel("thrust (N)")
    ax2.set_ylabel("normalised")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="best", fontsize=7)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        if gust_window is not None:
            g0, gd = gust_window
            ax.axvspan(g0, g0 + gd, color="C3", alpha=0.08)
        for name, t0 in phases:
            ax.axvline(t0, color="grey", lw=0.6, alpha=0.6)
    for ax in axes[2]:
        ax.set_xlabel("autopilot time (s)")
    if sc.controlled.any():
        i = np.flatnonzero(sc.controlled)
        pad = 1.0
        for ax in axes.ravel():
            ax.set_xlim(t[i[0]] - pad, t[i[-1]] + pad)
    fig.suptitle(title + ("   (shaded: gust)" if gust_window is not None else ""))
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=90)
    except OSError as exc:
        raise UserError(f"cannot write plot {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
