"""Paper 3's closed loop (iecon2006: the discrete controller of Sec. II.A on the observer of
eq. 10, both at Ts) on its two plants, and the per-seed noisy run the claims' 95 % intervals
map over (:func:`noisy_seed`, picklable for the Dask engine).

- :func:`run_paper_plant`: the Euler-discretised model x(k+1) = x(k) + Ts f(x(k), u(k))
  (eq. 5 / 11), the system Theorem 1 is stated for and the model the controller and observer
  are designed on;
- :func:`run_continuous`: our continuous model, RK4 at Ts / physics_substeps with the input
  held over each sample (:func:`mavobs.simulate.simulate`), what a real vehicle is (beyond
  the paper).

Both take the scenario of :mod:`mavobs.experiments.iecon2006` (its fields ``ts_s``,
``physics_substeps``, ``observer``, ``controller``, ``mission``, ``est_*0``), start the
vehicle at rest at the origin and the observer at the paper's offset estimate, and measure
positions and Euler angles with zero-mean Gaussian noise of standard deviation
``noise_rel * |x_i(k)|`` on each measured value (seeded)."""

from __future__ import annotations

import numpy as np

from mavobs.experiments import common
from mavobs.model import mixing
from mavobs.model.dynamics import f, hover_input
from mavobs.model.params import load_vehicle
from mavobs.model.state import (
    MASK_POSE,
    N_STATE,
    PHI,
    POS,
    PSI,
    RATE,
    THETA,
    VEL,
    zero_state,
)
from mavobs.simulate import SimResult, reference_fn, simulate


def initial_estimate(sc) -> np.ndarray:
    """(12,) the observer's start: the paper's est_pos0_m, est_vel0_m_s, est_att0_deg
    (phi, theta, psi), est_rate0_rad_s."""
    x = zero_state()
    x[POS] = sc.est_pos0_m
    x[VEL] = sc.est_vel0_m_s
    x[PHI], x[THETA], x[PSI] = np.radians(sc.est_att0_deg)
    x[RATE] = sc.est_rate0_rad_s
    return x


def run_continuous(sc, veh, T, noise_rel, seed, x_hat0=None, gains=None) -> SimResult:
    """The loop on the continuous plant (RK4 at Ts / physics_substeps, input held)."""
    obs = common.observer(sc.observer, veh, mask=MASK_POSE)
    ctl = common.controller(sc.controller, veh, gains)
    traj = common.trajectory(sc.mission)
    x_hat0 = initial_estimate(sc) if x_hat0 is None else x_hat0
    return simulate(veh, obs, ctl, traj, zero_state(), x_hat0, T,
                    physics_dt=sc.ts_s / sc.physics_substeps, observer_dt=sc.ts_s,
                    control_dt=sc.ts_s, noise_rel=noise_rel, seed=seed)


def run_paper_plant(sc, veh, T, noise_rel, seed, x_hat0=None, gains=None) -> SimResult:
    """The loop on the paper's plant, the Euler model x(k+1) = x(k) + Ts f(x(k), u(k))
    (eq. 11), k = 0 .. round(T / Ts). Same sequencing as :func:`mavobs.simulate.simulate`
    (measure y(k), observer step with u(k-1) -- the first step corrects with y(0) --,
    controller on x^(k), input held over the sample). A controller with ``update_previewed``
    (paper 3's) is given the reference's samples at k..k+4, as eq. 7 writes y_ref(k + i)."""
    obs = common.observer(sc.observer, veh, mask=MASK_POSE)
    ctl = common.controller(sc.controller, veh, gains)
    ref_of = reference_fn(common.trajectory(sc.mission))
    Ts = sc.ts_s
    n = round(T / Ts) + 1
    rng = np.random.default_rng(seed)
    m_inv = np.linalg.inv(mixing.mixer_matrix(veh))
    w2 = (veh.rotor_speed_min_rad_s**2, veh.rotor_speed_max_rad_s**2)
    x = zero_state()
    x_hat = (initial_estimate(sc) if x_hat0 is None else np.asarray(x_hat0, float)).copy()
    obs.reset(x_hat.copy())
    ctl.reset()
    previewed = getattr(ctl, "update_previewed", None)
    u = np.append(hover_input(veh), 0.0)
    rows = {k: [] for k in ("t", "x", "y", "xh", "rp", "rv", "ry", "u", "at")}
    diverged, reason = False, ""
    for k in range(n):
        t = k * Ts
        y = x + rng.standard_normal(N_STATE) * noise_rel * np.abs(x) if noise_rel else x.copy()
        if k > 0:
            x_hat = np.asarray(obs.step(y, u, Ts).x, dtype=float)
        ref = ref_of(t)
        if previewed is not None:           # eq. 7: y_ref(k + i) from the samples themselves
            cmd = previewed(t, x_hat, [ref] + [ref_of(t + i * Ts) for i in range(1, 5)], Ts)
        else:
            cmd = ctl.update(t, x_hat, ref, Ts)
        u = np.empty(5)
        u[:4] = cmd.wrench
        u[4] = mixing.rotor_residual(np.sqrt(np.clip(m_inv @ u[:4], *w2)))
        for key, v in zip(rows, (t, x.copy(), y, x_hat.copy(), ref.pos_m, ref.vel_m_s,
                                 ref.yaw_rad, u.copy(), np.asarray(cmd.att_target_rad))):
            rows[key].append(v)
        x = x + Ts * f(t, x, u, veh)
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e6:
            diverged, reason = True, f"plant diverged at t={t:.3f}s"
            break
    a = {k: np.array(v, dtype=float) for k, v in rows.items()}
    N = a["t"].size
    return SimResult(a["t"], a["x"], a["y"], a["xh"], a["rp"], a["rv"], a["ry"], a["u"],
                     np.zeros((N, 4)), np.zeros((N, 6)), None, a["at"], diverged, reason)


#: plant name -> (label, runner)
PLANTS = {
    "paper": ("paper's plant (Euler model, eq. 11)", run_paper_plant),
    "continuous": ("continuous plant (RK4, Ts/70)", run_continuous),
}


def rms_after(res: SimResult, err: np.ndarray, t0: float) -> float:
    """RMS of the (N,) error ``err`` over t >= t0."""
    return float(np.sqrt(np.mean(err[res.after(t0)] ** 2)))


def noise_numbers(res: SimResult, t0: float) -> dict:
    """The numbers of one noisy run the claims under noise use (m, over t >= t0):
    ``rms_track`` position tracking error, ``rms_est`` position estimation error,
    ``rms_meas`` position measurement noise, ``track0`` / ``est0`` the initial error norms."""
    e_trk = np.linalg.norm(res.pos_error, axis=1)
    e_est = np.linalg.norm(res.est_error[:, POS], axis=1)
    e_meas = np.linalg.norm(res.y[:, POS] - res.x[:, POS], axis=1)
    return {"rms_track": rms_after(res, e_trk, t0), "rms_est": rms_after(res, e_est, t0),
            "rms_meas": rms_after(res, e_meas, t0), "track0": float(e_trk[0]),
            "est0": float(e_est[0]), "diverged": bool(res.diverged), "reason": res.reason}


def noisy_seed(task: tuple) -> tuple[dict, SimResult | None]:
    """One noisy run: ``task`` = (scenario, plant, T s, noise std fraction, seed, gains,
    keep); returns (:func:`noise_numbers`, the run when ``keep`` else None). Module-level
    and picklable: :func:`mavobs.experiments.envelope.pmap` maps it over the seeds."""
    sc, plant, T, noise_rel, seed, gains, keep = task
    veh = load_vehicle(sc.vehicle)
    res = PLANTS[plant][1](sc, veh, T, noise_rel, seed, gains=gains)
    return noise_numbers(res, sc.track_from_frac * T), (res if keep else None)
