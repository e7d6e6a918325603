"""Paper 3's figures (iecon2006, Sec. IV.B) from an experiment's runs, with the paper's signals,
axes and layout:

- Fig. 2 "Desired trajectory in 3D space and XY-plane": the helix in 3-D and its XY view,
  desired (dashed) with the actual path of the noise-free run beside it (one per plant);
- Fig. 3 "Actual position and orientation of the quadrotor aircraft (solid line) and their
  estimates (dotted line) and desired trajectory (dashed line)": X, Y, Z and psi, theta, phi
  against time (one per run: noise-free and noisy, each plant);
- Fig. 4 "Actual linear velocity and angular velocity of the quadrotor aircraft (solid line)
  and their estimates (dotted line)": dX, dY, dZ and dpsi, dtheta, dphi against time.

Angles are drawn in the paper's order (psi, theta, phi), radians as in the model."""

from __future__ import annotations

from mavobs.experiments import plots
from mavobs.experiments.iecon2006_loop import PLANTS
from mavobs.model.state import DPHI, DPSI, DTHETA, PHI, POS, PSI, THETA, VX, VY, VZ

NAME = "iecon2006"
ANGLES = (PSI, THETA, PHI)
RATES = (DPSI, DTHETA, DPHI)


def _fig3(res, key: str, out_dir):
    fig, ax = plots.grid(3, 2, f"{NAME} ({key}): actual position and orientation (solid), their "
                         "estimates (dotted) and desired trajectory (dashed) (cf. Fig. 3)")
    for i in range(3):
        ax[i, 0].plot(res.t, res.x[:, i], "-", label="actual")
        ax[i, 0].plot(res.t, res.x_hat[:, i], ":", label="estimate")
        ax[i, 0].plot(res.t, res.ref_pos[:, i], "k--", lw=0.9, label="desired")
        plots.label(ax[i, 0], i)
    for i, k in enumerate(ANGLES):
        ax[i, 1].plot(res.t, res.x[:, k], "-", label="actual")
        ax[i, 1].plot(res.t, res.x_hat[:, k], ":", label="estimate")
        if k == PSI:
            ax[i, 1].plot(res.t, res.ref_yaw, "k--", lw=0.9, label="desired")
        plots.label(ax[i, 1], k)
    ax[0, 0].legend(fontsize=7)
    return plots.save(fig, out_dir, f"{NAME}_{key}")


def _fig4(res, key: str, out_dir):
    fig, ax = plots.grid(3, 2, f"{NAME} ({key}): actual linear and angular velocities (solid) and "
                         "their estimates (dotted) (cf. Fig. 4)")
    for i, (kv, kw) in enumerate(zip((VX, VY, VZ), RATES)):
        for a, k in ((ax[i, 0], kv), (ax[i, 1], kw)):
            a.plot(res.t, res.x[:, k], "-", label="actual")
            a.plot(res.t, res.x_hat[:, k], ":", label="estimate")
            plots.label(a, k)
    ax[0, 0].legend(fontsize=7)
    return plots.save(fig, out_dir, f"{NAME}_{key}_velocities")


def _fig2(res, plant: str, out_dir):
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 4.6))
    a3 = fig.add_subplot(1, 2, 1, projection="3d")
    a3.plot(*res.x[:, POS].T, lw=1.0, label="actual")
    a3.plot(*res.ref_pos.T, "k--", lw=0.9, label="desired")   # on top: visible where they agree
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    a3.legend(fontsize=7)
    a3.set_title("3D space", fontsize=9)
    axy = fig.add_subplot(1, 2, 2)
    axy.plot(res.x[:, 0], res.x[:, 1], lw=1.0, label="actual")
    axy.plot(res.ref_pos[:, 0], res.ref_pos[:, 1], "k--", lw=0.9, label="desired")
    axy.set_xlabel("x [m]")
    axy.set_ylabel("y [m]")
    axy.set_aspect("equal", adjustable="datalim")
    axy.set_title("XY-plane", fontsize=9)
    axy.legend(fontsize=7)
    plots.suptitle(fig, f"{NAME}: desired trajectory in 3D space and XY-plane, with the actual "
                   f"path, {PLANTS[plant][0]} (cf. Fig. 2)", 10.0)
    return plots.save(fig, out_dir, f"{NAME}_{plant}_helix", xlabel="")


def plot(out, out_dir) -> list:
    """PNG paths: Figs. 3 and 4 for every run of ``out.runs``, Fig. 2 for each plant's
    noise-free run."""
    paths = []
    for key, res in out.runs.items():
        if res is None:
            continue
        paths.append(_fig3(res, key, out_dir))
        paths.append(_fig4(res, key, out_dir))
    for plant in PLANTS:
        res = out.runs.get(f"{plant}_clean")
        if res is not None:
            paths.append(_fig2(res, plant, out_dir))
    return paths
