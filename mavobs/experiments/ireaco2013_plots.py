"""Figures of paper 1 (ireaco2013), one set per observer like the paper's Section V (HGO: Figs.
3-12, SMO: Figs. 13-22), from the runs of :func:`mavobs.experiments.ireaco2013.run`:

* ``_control``: the backstepping control signals U1 (N), U2, U3, U4 (N m)    (Figs. 3, 13)
* ``_tracking``: x, y, z desired / real / estimated, and the zoom on z after the gust
  (Figs. 4-5, 14)
* ``_angles``: Euler angles and angular velocities, real and estimated    (Figs. 6, 8, 16, 18)
* ``_velocity``: linear velocities, real and estimated                    (Figs. 7, 17)
* ``_tracking_errors``: x, y, z tracking errors                           (Figs. 9, 19)
* ``_obs_errors``: observation errors of position and linear velocity     (Figs. 10-11, 20-21)
* ``_3d``: the 3D trajectory desired / real / estimated                   (Figs. 12, 22)

and ``ireaco2013_est_error``: both observers' translational estimation error norm (log scale).
State units as mavobs.model.state (SI, z up), time in s."""

from __future__ import annotations

from mavobs.experiments import ireaco2013_analysis as an
from mavobs.experiments import plots
from mavobs.model.state import ATT, POS, RATE, VEL, X, Y, Z

NAME = "ireaco2013"
_XYZ = ("x", "y", "z")


def _real_est(ax, res, k):
    ax.plot(res.t, res.x[:, k], label="real")
    ax.plot(res.t, res.x_hat[:, k], ":", label="estimated")
    plots.label(ax, k)


def _gust(ax, tg):
    ax.axvline(tg, color="k", lw=0.6, alpha=0.5)


def plot(out, out_dir) -> list:
    paths = []
    tg = out.numbers.get("gust_start_s", 10.0)
    for name, res in out.runs.items():
        O = name.upper()
        tail = f"{O} + backstepping, z gust at t = {tg:g} s"

        fig, ax = plots.grid(4, 1, f"{NAME}: {tail}: control signals (cf. Figs. 3, 13)")
        for i, lab in enumerate(("U1 [N]", "U2 (roll torque) [N m]", "U3 (pitch torque) [N m]",
                                 "U4 (yaw torque) [N m]")):
            ax[i, 0].plot(res.t, res.u[:, i])
            ax[i, 0].set_ylabel(lab)
            _gust(ax[i, 0], tg)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_control"))

        fig, ax = plots.grid(4, 1, f"{NAME}: {tail}: tracking, desired / real / estimated, and "
                             "the zoom on z (cf. Figs. 4-5, 14)")
        for i, k in enumerate((X, Y, Z)):
            ax[i, 0].plot(res.t, res.ref_pos[:, i], "k--", label="desired")
            _real_est(ax[i, 0], res, k)
        z = res.t >= tg - 1.0
        ax[3, 0].plot(res.t[z], res.ref_pos[z, 2], "k--", label="desired")
        ax[3, 0].plot(res.t[z], res.x[z, Z], label="real")
        ax[3, 0].plot(res.t[z], res.x_hat[z, Z], ":", label="estimated")
        ax[3, 0].set_ylabel("z, zoom [m]")
        ax[0, 0].legend(fontsize=7)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_tracking"))

        fig, ax = plots.grid(3, 2, f"{NAME}: {tail}: Euler angles and angular velocities, real "
                             "and estimated (cf. Figs. 6, 8, 16, 18)")
        for i in range(3):
            _real_est(ax[i, 0], res, ATT.start + i)
            _real_est(ax[i, 1], res, RATE.start + i)
        ax[0, 0].legend(fontsize=7)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_angles"))

        fig, ax = plots.grid(3, 1, f"{NAME}: {tail}: linear velocities, real and estimated "
                             "(cf. Figs. 7, 17)")
        for i in range(3):
            _real_est(ax[i, 0], res, VEL.start + i)
            _gust(ax[i, 0], tg)
        ax[0, 0].legend(fontsize=7)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_velocity"))

        fig, ax = plots.grid(3, 1, f"{NAME}: {tail}: tracking errors (cf. Figs. 9, 19)")
        for i in range(3):
            ax[i, 0].plot(res.t, res.pos_error[:, i])
            ax[i, 0].set_ylabel(f"e_{_XYZ[i]} (desired - real) [m]")
            _gust(ax[i, 0], tg)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_tracking_errors"))

        fig, ax = plots.grid(3, 2, f"{NAME}: {tail}: observation errors, position and linear "
                             "velocity (cf. Figs. 10-11, 20-21)")
        e = res.est_error
        for i in range(3):
            ax[i, 0].plot(res.t, e[:, POS.start + i])
            ax[i, 0].set_ylabel(f"{_XYZ[i]}^ - {_XYZ[i]} [m]")
            ax[i, 1].plot(res.t, e[:, VEL.start + i])
            ax[i, 1].set_ylabel(f"v{_XYZ[i]}^ - v{_XYZ[i]} [m/s]")
            _gust(ax[i, 0], tg)
            _gust(ax[i, 1], tg)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_obs_errors"))

        fig = plots.plt.figure(figsize=(6.0, 5.0))
        ax3 = fig.add_subplot(projection="3d")
        ax3.plot(*res.ref_pos.T, "k--", label="desired")
        ax3.plot(*res.x[:, POS].T, label="real")
        ax3.plot(*res.x_hat[:, POS].T, ":", label="estimated")
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m] (up)")
        ax3.legend(fontsize=7)
        plots.suptitle(fig, f"{NAME}: {tail}: 3D trajectory (cf. Figs. 12, 22)", 6.0)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}_3d"))
    if out.runs:
        fig, ax = plots.grid(1, 1, f"{NAME}: translational estimation error norm", height=3.5)
        for name, res in out.runs.items():
            ax[0, 0].semilogy(res.t[1:], an.trans_err(res)[1:] + 1e-12, label=name.upper())
        ax[0, 0].axvline(tg, color="k", lw=0.8, label="gust starts")
        ax[0, 0].set_ylabel("|(e_pos [m], e_vel [m/s])|")
        ax[0, 0].legend()
        paths.append(plots.save(fig, out_dir, f"{NAME}_est_error"))
    return paths
