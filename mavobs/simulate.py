"""In-process closed-loop runner: plant + disturbances + seeded sensor noise + observer +
controller + trajectory, no MAVLink, no I/O, no clock (pure; reused by experiments, tuning, tests).

One run::

    res = simulate(vehicle, observer, controller, reference, x0, x_hat0, duration_s, ...)

- the plant is :mod:`mavobs.model` (numba RK4, :func:`mavobs.model.kernels.rk4_into`) stepped at
  the fixed ``physics_dt`` (1 kHz by default), inputs and wrench disturbance held over a step;
- every ``observer_dt`` the truth is measured, ``y = x + n`` with seeded Gaussian noise
  ``n ~ N(0, (noise_std + noise_rel * |x|)^2)`` per channel, and the observer is stepped with
  ``(y, u_cmd_previous, observer_dt)`` (it sees the commanded input, never the disturbance);
- every ``control_dt`` the controller computes a :class:`~mavobs.controllers.base.Command` from
  the estimate (or the truth, ``feedback="truth"``) and the reference at that time;
- the plant receives ``[U1, tau] + xi(t)`` (paper 4's input disturbances) and the external
  wrench ``dist = [force_n world NWU, torque_nm body]`` of the gusts; with ``actuator="rotors"``
  the wrench goes through the rotor speed limits and the first-order motor lag of the vehicle.

``observer_dt`` and ``control_dt`` must be integer multiples of ``physics_dt``. Everything is
logged at the observer rate (one row per measurement). Open loop (``controller=None``) applies
``u_open`` (hover by default). A run that diverges (non-finite state, |x| > 1e6, or an observer
that rejects its input) stops early with ``diverged=True`` and the rows so far.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numba
import numpy as np

from mavobs.controllers.base import Reference
from mavobs.model import kernels, mixing
from mavobs.model.disturbances import Gust, input_disturbance_vector
from mavobs.model.dynamics import hover_input
from mavobs.model.params import VehicleParams
from mavobs.model.state import ATT, N_INPUT, N_STATE, POS, U_OMEGA_R
from mavobs.errors import UserError

DIVERGED_ABS = 1e6


@numba.njit(cache=True)
def _unusable(v) -> bool:
    """True if any entry is NaN/inf or above DIVERGED_ABS in magnitude (one compiled pass)."""
    for i in range(v.shape[0]):
        a = abs(v[i])
        if not a <= 1e6:
            return True
    return False


@dataclass(frozen=True)
class SimResult:
    """A logged run, one row per observer step (time along axis 0).

    t        (N,) s            x, y, x_hat (N, 12) truth, measurement, estimate (mavobs order)
    ref_pos  (N, 3) m NWU      ref_vel (N, 3) m/s      ref_yaw (N,) rad
    u        (N, 5) commanded input [U1, tau_x, tau_y, tau_z, Om] (without disturbance)
    xi       (N, 4) input disturbance added to [U1, tau] (paper 4)
    dist     (N, 6) external wrench [force_n world, torque_nm body]
    d_hat    (N, k) the observer's disturbance estimate, or None if it has none
    att_target (N, 3) rad, the controller's attitude setpoint (zeros in open loop)
    diverged bool, reason str
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    x_hat: np.ndarray
    ref_pos: np.ndarray
    ref_vel: np.ndarray
    ref_yaw: np.ndarray
    u: np.ndarray
    xi: np.ndarray
    dist: np.ndarray
    d_hat: np.ndarray | None
    att_target: np.ndarray
    diverged: bool = False
    reason: str = ""

    @property
    def est_error(self) -> np.ndarray:
        """(N, 12) x_hat - x."""
        return self.x_hat - self.x

    @property
    def pos_error(self) -> np.ndarray:
        """(N, 3) tracking error ref_pos - x[POS], m."""
        return self.ref_pos - self.x[:, POS]

    @property
    def yaw_error(self) -> np.ndarray:
        return self.ref_yaw - self.x[:, ATT][:, 2]

    def after(self, t0: float) -> np.ndarray:
        """Boolean row mask t >= t0."""
        return self.t >= t0 - 1e-12


def reference_fn(traj) -> Callable[[float], Reference]:
    """A callable t -> Reference from a trajectory object or a callable (trajectories expose
    ``sample(t)`` or ``reference(t)``, or are themselves callable)."""
    for name in ("sample", "reference", "at", "__call__"):
        fn = getattr(traj, name, None)
        if callable(fn):
            return fn
    raise TypeError(f"{traj!r} is not a trajectory (no sample/reference/__call__)")


def hold_reference(pos_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> Callable[[float], Reference]:
    """A constant reference (used by open-loop runs and tests)."""
    z = np.zeros(3)
    r = Reference(np.asarray(pos_m, dtype=float), z, z, z, z, float(yaw_rad), 0.0, 0.0)
    return lambda t: r


def _ratio(a: float, b: float, what: str) -> int:
    k = int(round(a / b))
    if k < 1 or abs(k * b - a) > 1e-9 * max(1.0, a):
        raise ValueError(f"{what} ({a}) must be an integer multiple of physics_dt ({b})")
    return k


def simulate(
    vehicle: VehicleParams,
    observer,
    controller,
    reference,
    x0,
    x_hat0,
    duration_s: float,
    *,
    physics_dt: float = 1e-3,
    observer_dt: float = 1e-3,
    control_dt: float | None = None,
    gusts: Sequence[Gust] = (),
    input_disturbances: Sequence[Any] = (),
    noise_std=0.0,
    noise_rel: float = 0.0,
    seed: int = 0,
    feedback: str = "estimate",
    actuator: str = "ideal",
    u_open=None,
    observer_input: str = "commanded",
) -> SimResult:
    """Run one closed loop (see module docstring). ``observer`` must already be built (it is
    reset here with ``x_hat0``), or None to feed the measurement y straight to the controller
    (state feedback, e.g. for gain tuning); ``controller`` is reset too. ``noise_std`` scalar or (12,) in
    state units. ``observer_input="applied"`` hands the observer the disturbed input instead of
    the commanded one (a perfect-knowledge baseline). Returns a :class:`SimResult`."""
    if feedback not in ("estimate", "truth"):
        raise ValueError("feedback must be 'estimate' or 'truth'")
    if actuator not in ("ideal", "rotors"):
        raise ValueError("actuator must be 'ideal' or 'rotors'")
    control_dt = observer_dt if control_dt is None else control_dt
    k_obs = _ratio(observer_dt, physics_dt, "observer_dt")
    k_ctl = _ratio(control_dt, physics_dt, "control_dt")
    n_phys = int(round(duration_s / physics_dt))
    n_rows = n_phys // k_obs + 1

    pv = vehicle.vector()
    ref_of = reference_fn(reference) if reference is not None else hold_reference()
    rng = np.random.default_rng(seed)
    noise_std = np.broadcast_to(np.asarray(noise_std, dtype=float), (N_STATE,)).copy()
    noisy = bool(np.any(noise_std != 0.0) or noise_rel != 0.0)

    x = np.array(x0, dtype=float).copy()
    x_hat = np.array(x_hat0, dtype=float).copy()
    if observer is not None:
        observer.reset(x_hat.copy())
    if controller is not None:
        controller.reset()
    u_cmd = np.array(hover_input(vehicle) if u_open is None else u_open, dtype=float)
    if u_cmd.shape == (4,):
        u_cmd = np.append(u_cmd, 0.0)
    att_t = np.zeros(3)
    w_rot = np.full(4, vehicle.hover_rotor_speed_rad_s)
    w_cmd = w_rot.copy()

    T = np.empty(n_rows)
    X = np.empty((n_rows, N_STATE))
    Y = np.empty((n_rows, N_STATE))
    XH = np.empty((n_rows, N_STATE))
    RP = np.empty((n_rows, 3))
    RV = np.empty((n_rows, 3))
    RY = np.empty(n_rows)
    U = np.empty((n_rows, N_INPUT))
    XI = np.empty((n_rows, 4))
    D = np.empty((n_rows, 6))
    AT = np.empty((n_rows, 3))
    DH: list = []

    k1, k2, k3, k4, tmp = (np.empty(N_STATE) for _ in range(5))
    m_inv = np.linalg.inv(mixing.mixer_matrix(vehicle))
    w2_min, w2_max = vehicle.rotor_speed_min_rad_s**2, vehicle.rotor_speed_max_rad_s**2
    xi0 = np.zeros(4)
    dist = np.zeros(6)
    u_plant = np.empty(N_INPUT)
    u_obs = u_cmd.copy()
    diverged, reason = False, ""
    row = 0
    for i in range(n_phys + 1):
        t = i * physics_dt
        if i % k_obs == 0:
            if noisy:
                y = x + rng.standard_normal(N_STATE) * (noise_std + noise_rel * np.abs(x))
            else:
                y = x.copy()
            if observer is None:        # no observer: feed the measurement through
                x_hat, dh = y.copy(), None
            elif i > 0:
                try:
                    est = observer.step(y, u_obs, observer_dt)
                except UserError as exc:  # ObserverInputError: NaN/inf reached the observer
                    diverged, reason = True, f"observer rejected input at t={t:.3f}s: {exc}"
                    break
                x_hat = np.asarray(est.x, dtype=float)
                dh = est.disturbance
            else:
                dh = None
            if _unusable(x_hat):
                diverged, reason = True, f"estimate diverged at t={t:.3f}s"
                break
        if i % k_ctl == 0:
            ref = ref_of(t)
            if controller is not None:
                try:
                    cmd = controller.update(t, x_hat if feedback == "estimate" else x.copy(),
                                            ref, control_dt)
                except UserError as exc:  # ControllerInputError on a non-finite estimate
                    diverged, reason = True, f"controller rejected input at t={t:.3f}s: {exc}"
                    break
                wrench = np.asarray(cmd.wrench, dtype=float)
                att_t = np.asarray(cmd.att_target_rad, dtype=float)
                if not np.all(np.isfinite(wrench)):
                    diverged, reason = True, f"controller output non-finite at t={t:.3f}s"
                    break
                # rotor speeds of the wrench (clipped to the rotor limits): the gyroscopic Om
                w_cmd = np.sqrt(np.clip(m_inv @ wrench[:4], w2_min, w2_max))
                u_cmd = np.empty(N_INPUT)
                u_cmd[:4] = wrench
                u_cmd[U_OMEGA_R] = mixing.rotor_residual(w_cmd)
        xi = input_disturbance_vector(input_disturbances, t) if input_disturbances else xi0
        if i % k_obs == 0:
            T[row] = t
            X[row] = x
            Y[row] = y
            XH[row] = x_hat
            RP[row] = ref.pos_m
            RV[row] = ref.vel_m_s
            RY[row] = ref.yaw_rad
            U[row] = u_cmd
            XI[row] = xi
            AT[row] = att_t
            DH.append(None if dh is None else np.asarray(dh, dtype=float).copy())
            D[row, :3] = sum(g.force(t) for g in gusts) if gusts else 0.0
            D[row, 3:] = 0.0
            row += 1
            # the observer's next step sees the input held over the coming interval
            u_obs = u_cmd.copy()
            if observer_input == "applied":
                u_obs[:4] += xi
        if i == n_phys:
            break
        if gusts:
            dist[:3] = sum(g.force(t) for g in gusts)
        if actuator == "rotors":
            w_rot = mixing.motor_lag_step(w_rot, w_cmd, physics_dt, vehicle.motor_tau_s)
            u_plant[:] = mixing.inputs_from_rotor_speeds(w_rot, vehicle)
        else:
            u_plant[:] = u_cmd
        u_plant[:4] += xi
        kernels.rk4_into(x, u_plant, pv, dist, physics_dt, k1, k2, k3, k4, tmp, x)
        if _unusable(x):
            diverged, reason = True, f"plant diverged at t={t:.3f}s"
            break

    n = row
    d_hat = None
    if n > 1 and all(d is not None for d in DH[1:n]):
        DH[0] = np.zeros_like(DH[1])   # no estimate before the first step
        d_hat = np.array(DH[:n])
    return SimResult(T[:n], X[:n], Y[:n], XH[:n], RP[:n], RV[:n], RY[:n], U[:n], XI[:n], D[:n],
                     d_hat, AT[:n], diverged, reason)
