"""The figures of paper 2's Sec. 5 from an ekbf_smc run (:func:`plot`), one PNG per figure of
the paper, same signals: Fig. 2 the angles (phi, theta, psi) real, EKBF estimate and desired;
Fig. 3 the position (x, y, z) likewise; Figs. 4-5 the estimation errors of the angles and of
the position; Fig. 6 the rotor speeds (the text's "rotor speed response ... during hovering")
and the control inputs U1..U4 (its caption's "control inputs"); Fig. 7 the 3D trajectory,
with and without the aerodynamic drag, to the target."""

from __future__ import annotations

import numpy as np

from mavobs.model.params import load_vehicle
from mavobs.model.state import PHI, PSI, THETA


def plot(out, out_dir) -> list:
    from mavobs.experiments import ekbf_smc, plots

    res = out.runs.get("ekbf_smc")
    if res is None:
        return []
    sc = out.runs.get("scenario") or ekbf_smc.load()
    veh = load_vehicle(sc.vehicle)
    name = ekbf_smc.NAME
    paths = []
    angles = ((PHI, "phi"), (THETA, "theta"), (PSI, "psi"))

    fig, ax = plots.grid(3, 1, f"{name}: Fig. 2, orientation: real, EKBF estimate, desired")
    for i, (k, _) in enumerate(angles):
        ax[i, 0].plot(res.t, res.x[:, k], label="real")
        ax[i, 0].plot(res.t, res.x_hat[:, k], ":", label="EKBF")
        ax[i, 0].axhline(0.0, color="k", ls="--", lw=0.8, label="desired")
        plots.label(ax[i, 0], k)
    ax[0, 0].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{name}_fig2_orientation"))

    fig, ax = plots.grid(3, 1, f"{name}: Fig. 3, position: real, EKBF estimate, desired")
    for i in range(3):
        ax[i, 0].plot(res.t, res.x[:, i], label="real")
        ax[i, 0].plot(res.t, res.x_hat[:, i], ":", label="EKBF")
        ax[i, 0].plot(res.t, res.ref_pos[:, i], "k--", lw=0.8, label="desired")
        plots.label(ax[i, 0], i)
    ax[0, 0].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{name}_fig3_position"))

    # symmetric log: the initial 0.8 rad (and 0 -> estimate) errors hide the steady ones
    fig, ax = plots.grid(3, 1, f"{name}: Fig. 4, estimation errors of (phi, theta, psi)")
    for i, (k, nm) in enumerate(angles):
        ax[i, 0].plot(res.t, res.est_error[:, k])
        ax[i, 0].set_yscale("symlog", linthresh=1e-3)
        ax[i, 0].set_ylabel(f"{nm} est. error [rad]")
    paths.append(plots.save(fig, out_dir, f"{name}_fig4_att_est_error"))

    fig, ax = plots.grid(3, 1, f"{name}: Fig. 5, estimation errors of (x, y, z)")
    for i in range(3):
        ax[i, 0].plot(res.t, res.est_error[:, i])
        ax[i, 0].set_yscale("symlog", linthresh=1e-3)
        ax[i, 0].set_ylabel(f"{'xyz'[i]} est. error [m]")
    paths.append(plots.save(fig, out_dir, f"{name}_fig5_pos_est_error"))

    w = ekbf_smc.rotor_speeds(res, veh)
    wh = veh.hover_rotor_speed_rad_s
    fig, ax = plots.grid(4, 2, f"{name}: Fig. 6, rotor speeds (hover sqrt(m g / 4 b) = "
                         f"{wh:.1f} rad/s) and control inputs U1..U4")
    for i in range(4):
        ax[i, 0].plot(res.t, w[:, i])
        ax[i, 0].axhline(wh, color="k", ls="--", lw=0.8)
        ax[i, 0].set_ylabel(f"Omega_{i + 1} [rad/s]")
    units = ("U1 [N]", "U2 = tau_x [N m]", "U3 = tau_y [N m]", "U4 = tau_z [N m]")
    for i in range(4):
        ax[i, 1].plot(res.t, res.u[:, i])
        ax[i, 1].set_ylabel(units[i])
    paths.append(plots.save(fig, out_dir, f"{name}_fig6_rotors_inputs"))

    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.0, 5.5))
    plots.suptitle(fig, f"{name}: Fig. 7, global trajectory of the quadrotor", 6.0)
    a3 = fig.add_subplot(1, 1, 1, projection="3d")
    a3.plot(res.x[:, 0], res.x[:, 1], res.x[:, 2], label="with aerodynamic drag")
    r0 = out.runs.get("ekbf_smc_noaero")
    if r0 is not None:
        a3.plot(r0.x[:, 0], r0.x[:, 1], r0.x[:, 2], ":", label="without")
    tgt = np.asarray(sc.target_m)
    a3.scatter([0.0], [0.0], [0.0], color="k", marker="o", label="start")
    a3.scatter([tgt[0]], [tgt[1]], [tgt[2]], color="r", marker="x", label="desired")
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    a3.legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{name}_fig7_trajectory_3d", xlabel=""))
    return paths
