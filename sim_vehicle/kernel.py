"""The compiled heart of the emulator: inner control loop + motors + plant, advanced in fixed steps.

One call of :func:`advance` runs ``n`` physics steps (default 1 kHz) between two telemetry or
autopilot events; the inner attitude/rate loop (ArduCopter's 400 Hz loop) runs inside it on its
own schedule in integer microseconds. Everything here is in the model frame of
:mod:`mavobs.model.state` (world NWU, body FLU, Z-Y-X Euler angles, Euler-angle rates); the
MAVLink NED/FRD conversion happens outside, in :mod:`sim_vehicle.wire`.

The inner loop runs at the first physics step at or after each loop tick (2500 us at 400 Hz
with 1000 us physics steps: alternately 2 and 3 ms apart, 400 Hz on average; choose
``--physics-hz 2000`` for an exact 2.5 ms period); it integrates with the nominal period.

Arrays (all float64, preallocated by :class:`sim_vehicle.physics.Plant`):

- ``x`` (12,) true state; ``w`` (4,) true rotor speeds, rad/s, the model's rotors 1..4 (the
  papers' "+": front, right, rear, left; other layouts: :mod:`mavobs.model.mixing`);
- ``pv`` (18,) :meth:`VehicleParams.vector`; ``lim`` (3,) = [w_min, w_max, motor_tau_s];
- ``mx`` (mixing.NMIX,) the rotor layout, :func:`mavobs.model.mixing.kernel_mixer` (the one
  source of the matrices): code 0 the papers' "+" (the written-out expressions below, kept
  bit for bit), else the forward matrix, its inverse and the rotor spin signs it carries;
- ``cfg`` (NCFG,) controller gains (C_* below), written from the parameter table;
- ``tgt`` (NTGT,) the current target (T_* below), written by the autopilot;
- ``cst`` (NCST,) controller state and outputs (S_* below);
- ``env`` (NENV,) wind velocity (world NWU, m/s) and the reported values;
- ``gusts`` (G, 8): [fx, fy, fz (N, world NWU), tx, ty, tz (N m, body), start_s, duration_s];
- ``idist`` (K, 5): [channel 0..3 of (U1, tau_x, tau_y, tau_z), shape (0 sine, 1 square,
  2 sawtooth), amplitude, period_s, start_s] (paper 4's input-channel disturbances).

Thrust model (ArduPilot motors with MOT_THST_EXPO = 1, i.e. fully linearised): a normalised
thrust command ``thr`` in 0..1 is a fraction of the maximum collective thrust
``4 b w_max^2``; each rotor's normalised thrust ``t_i = b w_i^2 / (b w_max^2)`` gives the
actuator output ``a_i = sqrt(t_i) = w_i / w_max``, and PWM = MOT_PWM_MIN + a_i (MOT_PWM_MAX -
MOT_PWM_MIN). MOT_THST_HOVER is the controller's belief of the hover thrust (default the true
``m g / (4 b w_max^2)``); a wrong value is absorbed by the climb-rate integrator.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mavobs.model.kernels import rk4_into

# --- cfg indices ------------------------------------------------------------------------------
C_HOVER = 0          # MOT_THST_HOVER
C_BOOST = 1          # ATC_ANGLE_BOOST (0/1)
C_ANG_P = 2          # 3: roll, pitch, yaw angle P (1/s)
C_RAT_P = 5          # 3: rate P (1/s)
C_RAT_I = 8          # 3: rate I (1/s^2)
C_ANGLE_MAX = 11     # rad, position controller lean limit
C_SPEED_XY = 12      # m/s
C_SPEED_UP = 13      # m/s
C_SPEED_DN = 14      # m/s (positive)
C_POSXY_P = 15
C_VELXY_P = 16
C_VELXY_I = 17
C_POSZ_P = 18
C_VELZ_P = 19
C_VELZ_I = 20
C_SPIN_ARM = 21      # actuator fraction when armed idle
C_RATE_MAX_RP = 22   # rad/s
C_RATE_MAX_Y = 23    # rad/s
C_FAIL_ROTOR = 24    # 0: every rotor turns; k + 1: rotor k (model index) has failed (--crash):
                     # it stops, and the vehicle rests on the ground as it lands (not levelled)
NCFG = 25

# --- tgt indices ------------------------------------------------------------------------------
T_MODE = 0           # M_* below
T_ATT = 1            # 3: phi, theta, psi target (model frame)
T_ATT_VALID = 4      # 1: attitude target used; 0: body rates only
T_RATE = 5           # 3: body-rate target / feed-forward, FLU, rad/s
T_DIRECT = 8         # 1: thrust is normalised thrust; 0: climb rate
T_THRUST = 9         # normalised thrust 0..1
T_CLIMB = 10         # climb rate target, m/s up
T_POS = 11           # 3: position target, world NWU, m
T_POS_XY = 14        # 1: horizontal position target valid
T_POS_Z = 15         # 1: vertical position target valid
T_VEL = 16           # 3: velocity target / feed-forward, world NWU, m/s
T_YAW_RATE = 19      # yaw-rate target for posvel, rad/s (model psi rate)
T_USE_YAW_RATE = 20  # 1: integrate T_YAW_RATE into the yaw target
NTGT = 21

M_OFF = 0            # disarmed: motors stopped
M_IDLE = 1           # armed on the ground: spin at MOT_SPIN_ARM
M_ANGLE = 2          # attitude (or body-rate) target + climb rate or thrust
M_POSVEL = 3         # position/velocity target

# --- cst indices ------------------------------------------------------------------------------
S_T_NEXT = 0         # next inner-loop time, us
S_I_RATE = 1         # 3: rate integrators
S_I_VXY = 4          # 2: horizontal velocity integrators
S_I_VZ = 6           # vertical velocity integrator (throttle units)
S_OUT_ATT = 7        # 3: attitude target in use (model)
S_OUT_RATE = 10      # 3: body-rate target in use (FLU)
S_OUT_THR = 13       # normalised thrust output (after boost)
S_WCMD = 14          # 4: rotor speed commands (papers' rotors 1..4), rad/s
S_GROUND = 18        # 1: resting on the ground
S_ACC = 19           # 3: world acceleration NWU of the last step, m/s^2
S_U = 22             # 5: last input u applied to the plant
S_DIST = 27          # 6: last wrench disturbance (force world NWU, torque body)
S_XI = 33            # 4: last input-channel disturbance
S_LOOPS = 37         # inner-loop runs (counter)
NCST = 38

E_WIND = 0           # 3: wind velocity world NWU, m/s
NENV = 3


@numba.njit(cache=True)
def _clamp(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@numba.njit(cache=True)
def _wrap_pi(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def euler_rates_from_body_rates(phi, theta, p, q, r, out):
    """Paper 1 eq. 7 inverted (the model's kinematics; same formula as
    ``mavobs.mavlink.frames.euler_rates_from_body_rates``, tested equal)."""
    sp = math.sin(phi)
    cp = math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < 1e-6:
        ct = 1e-6 if ct >= 0 else -1e-6
    tt = math.sin(theta) / ct
    out[0] = p + sp * tt * q + cp * tt * r
    out[1] = cp * q - sp * r
    out[2] = (sp * q + cp * r) / ct


@numba.njit(cache=True)
def mix(thrust_n, tx, ty, tz, pv, wmin, wmax, wcmd, mx=None):
    """Rotor speed commands (the layout's mixing inverted, mavobs.model.mixing) with
    ArduCopter's priorities: roll/pitch first, then yaw scaled down to fit, then collective
    shifted. ``mx`` None or ``mx[0]`` 0: the papers' "+" written out; else the inverse matrix
    in ``mx``."""
    lo = wmin * wmin
    hi = wmax * wmax
    plus = True
    if mx is not None:
        plus = mx[0] == 0.0
    if plus:
        b = pv[6]
        d = pv[7]
        l = pv[1]
        s = thrust_n / b
        a = tx / (l * b)
        bb = ty / (l * b)
        c = tz / d
        # roll/pitch part (no yaw): rotors 1,3 (front/rear) and 2,4 (right/left)
        r1 = (s / 2.0 - bb) / 2.0
        r3 = (s / 2.0 + bb) / 2.0
        r2 = (s / 2.0 - a) / 2.0
        r4 = (s / 2.0 + a) / 2.0
        # yaw part: -c/4 on 1,3 and +c/4 on 2,4
        y = c / 4.0
        y1 = -y
        y2 = y
        y3 = -y
        y4 = y
    else:
        # rows of the inverse (mx[17:33], row-major): w_i^2 = sum_j Minv[i, j] [U1, tx, ty, tz]_j
        r1 = mx[17] * thrust_n + mx[18] * tx + mx[19] * ty
        r2 = mx[21] * thrust_n + mx[22] * tx + mx[23] * ty
        r3 = mx[25] * thrust_n + mx[26] * tx + mx[27] * ty
        r4 = mx[29] * thrust_n + mx[30] * tx + mx[31] * ty
        y1 = mx[20] * tz
        y2 = mx[24] * tz
        y3 = mx[28] * tz
        y4 = mx[32] * tz
    # the largest k in [0, 1] keeping every rotor in range with k times the yaw part
    k = 1.0
    rs = (r1, r2, r3, r4)
    ys = (y1, y2, y3, y4)
    for i in range(4):
        rv = rs[i]
        dv = ys[i]
        if dv > 0 and rv + dv > hi:
            k = min(k, max(0.0, (hi - rv) / dv))
        elif dv < 0 and rv + dv < lo:
            k = min(k, max(0.0, (lo - rv) / dv))
    w1 = r1 + k * y1
    w2 = r2 + k * y2
    w3 = r3 + k * y3
    w4 = r4 + k * y4
    top = max(max(w1, w2), max(w3, w4))
    bot = min(min(w1, w2), min(w3, w4))
    if top > hi and bot - (top - hi) >= lo:
        sh = top - hi
        w1 -= sh
        w2 -= sh
        w3 -= sh
        w4 -= sh
    elif bot < lo and top + (lo - bot) <= hi:
        sh = lo - bot
        w1 += sh
        w2 += sh
        w3 += sh
        w4 += sh
    wcmd[0] = math.sqrt(_clamp(w1, lo, hi))
    wcmd[1] = math.sqrt(_clamp(w2, lo, hi))
    wcmd[2] = math.sqrt(_clamp(w3, lo, hi))
    wcmd[3] = math.sqrt(_clamp(w4, lo, hi))


@numba.njit(cache=True)
def controller(x, pv, lim, cfg, tgt, cst, dt, mx):
    """ArduCopter-like inner loop, run at the loop rate: outer (position/velocity or climb
    rate) -> attitude + normalised thrust -> angle P -> rate PI -> torques -> mixer.
    Writes the rotor commands into cst[S_WCMD:S_WCMD+4]."""
    wmin = lim[0]
    wmax = lim[1]
    mode = int(tgt[T_MODE])
    cst[S_LOOPS] += 1.0
    phi = x[6]
    th = x[7]
    psi = x[8]
    on_ground = cst[S_GROUND] > 0.5
    g = pv[8]
    if mode == M_POSVEL or mode == M_ANGLE:
        # landed and no upward demand: ArduCopter keeps the motors at ground idle
        if on_ground:
            if mode == M_ANGLE:
                up = tgt[T_THRUST] > 0.0 if tgt[T_DIRECT] > 0.5 else tgt[T_CLIMB] > 0.0
            else:
                vz_d = tgt[T_VEL + 2]
                if tgt[T_POS_Z] > 0.5:
                    vz_d += cfg[C_POSZ_P] * (tgt[T_POS + 2] - x[2])
                up = vz_d > 0.0
            if not up:
                mode = M_IDLE
    if mode == M_OFF or mode == M_IDLE:
        idle = 0.0 if mode == M_OFF else cfg[C_SPIN_ARM] * wmax
        idle = _clamp(idle, wmin, wmax)
        for i in range(4):
            cst[S_WCMD + i] = idle
        for i in range(3):
            cst[S_I_RATE + i] = 0.0
            cst[S_OUT_RATE + i] = 0.0
        cst[S_I_VXY] = 0.0
        cst[S_I_VXY + 1] = 0.0
        cst[S_I_VZ] = 0.0
        cst[S_OUT_ATT] = phi
        cst[S_OUT_ATT + 1] = th
        cst[S_OUT_ATT + 2] = psi
        cst[S_OUT_THR] = 0.0
        return

    hover = cfg[C_HOVER]
    direct = False
    thr_direct = 0.0
    vz_des = 0.0
    att_valid = True
    phi_d = 0.0
    th_d = 0.0
    psi_d = psi
    rff0 = 0.0
    rff1 = 0.0
    rff2 = 0.0
    if mode == M_POSVEL:
        # horizontal: position P -> velocity (limited) -> velocity PI -> acceleration
        vxd = tgt[T_VEL]
        vyd = tgt[T_VEL + 1]
        if tgt[T_POS_XY] > 0.5:
            vxd += cfg[C_POSXY_P] * (tgt[T_POS] - x[0])
            vyd += cfg[C_POSXY_P] * (tgt[T_POS + 1] - x[1])
        sp = math.sqrt(vxd * vxd + vyd * vyd)
        if sp > cfg[C_SPEED_XY]:
            vxd *= cfg[C_SPEED_XY] / sp
            vyd *= cfg[C_SPEED_XY] / sp
        ex = vxd - x[3]
        ey = vyd - x[4]
        amax = g * math.tan(cfg[C_ANGLE_MAX])
        cst[S_I_VXY] = _clamp(cst[S_I_VXY] + cfg[C_VELXY_I] * ex * dt, -0.5 * amax, 0.5 * amax)
        cst[S_I_VXY + 1] = _clamp(cst[S_I_VXY + 1] + cfg[C_VELXY_I] * ey * dt, -0.5 * amax, 0.5 * amax)
        ax = cfg[C_VELXY_P] * ex + cst[S_I_VXY]
        ay = cfg[C_VELXY_P] * ey + cst[S_I_VXY + 1]
        # lean angles realising (ax, ay) at heading psi (model frame, NWU):
        # ax = g (theta cps + phi sps), ay = g (theta sps - phi cps) to first order
        cps = math.cos(psi)
        sps = math.sin(psi)
        th_d = math.atan((ax * cps + ay * sps) / g)
        phi_d = math.atan((ax * sps - ay * cps) * math.cos(th_d) / g)
        tilt = math.sqrt(phi_d * phi_d + th_d * th_d)
        if tilt > cfg[C_ANGLE_MAX]:
            phi_d *= cfg[C_ANGLE_MAX] / tilt
            th_d *= cfg[C_ANGLE_MAX] / tilt
        vz_des = tgt[T_VEL + 2]
        if tgt[T_POS_Z] > 0.5:
            vz_des += cfg[C_POSZ_P] * (tgt[T_POS + 2] - x[2])
        if tgt[T_USE_YAW_RATE] > 0.5:
            tgt[T_ATT + 2] = _wrap_pi(tgt[T_ATT + 2] + tgt[T_YAW_RATE] * dt)
            rff2 = tgt[T_YAW_RATE]
        psi_d = tgt[T_ATT + 2]
    else:  # M_ANGLE
        att_valid = tgt[T_ATT_VALID] > 0.5
        rff0 = tgt[T_RATE]
        rff1 = tgt[T_RATE + 1]
        rff2 = tgt[T_RATE + 2]
        if att_valid:
            phi_d = tgt[T_ATT]
            th_d = tgt[T_ATT + 1]
            psi_d = tgt[T_ATT + 2]
            if rff0 != 0.0 or rff1 != 0.0 or rff2 != 0.0:
                # AC_AttitudeControl::input_quaternion: every loop the stored setpoint
                # quaternion is advanced by its body rate (attitude_desired_quat *=
                # from_axis_angle(ang_vel * dt)), so a held setpoint keeps turning until the
                # next one or GUID_TIMEOUT; here in Euler angles at the target attitude
                ed = np.empty(3)
                euler_rates_from_body_rates(phi_d, th_d, rff0, rff1, rff2, ed)
                phi_d += ed[0] * dt
                th_d += ed[1] * dt
                psi_d = _wrap_pi(psi_d + ed[2] * dt)
                tgt[T_ATT] = phi_d
                tgt[T_ATT + 1] = th_d
                tgt[T_ATT + 2] = psi_d
        if tgt[T_DIRECT] > 0.5:
            direct = True
            thr_direct = tgt[T_THRUST]
        else:
            vz_des = tgt[T_CLIMB]
    vz_des = _clamp(vz_des, -cfg[C_SPEED_DN], cfg[C_SPEED_UP])

    # --- throttle (normalised thrust) -----------------------------------------------------
    if direct:
        thr = thr_direct
        cst[S_I_VZ] = 0.0
    else:
        ez = vz_des - x[5]
        cst[S_I_VZ] = _clamp(cst[S_I_VZ] + cfg[C_VELZ_I] * ez * dt, -0.5, 0.5)
        az = cfg[C_VELZ_P] * ez
        thr = hover * (1.0 + az / g) + cst[S_I_VZ]
    if cfg[C_BOOST] > 0.5:
        # AC_AttitudeControl_Multi::get_throttle_boosted: 1/cos(target tilt), faded out when
        # the vehicle itself is beyond 84 deg of tilt
        cos_tilt = math.cos(phi) * math.cos(th)
        inverted = _clamp(10.0 * cos_tilt, 0.0, 1.0)
        if att_valid:
            cos_tt = math.cos(phi_d) * math.cos(th_d)
        else:
            cos_tt = cos_tilt
        thr = thr * inverted / _clamp(cos_tt, 0.1, 1.0)
    thr = _clamp(thr, 0.0, 1.0)

    # --- attitude -> desired Euler-angle rates ----------------------------------------------
    er = np.empty(3)
    euler_rates_from_body_rates(phi, th, rff0, rff1, rff2, er)
    if att_valid:
        e0 = phi_d - phi
        e1 = th_d - th
        e2 = _wrap_pi(psi_d - psi)
        rm = cfg[C_RATE_MAX_RP]
        ry = cfg[C_RATE_MAX_Y]
        d0 = _clamp(cfg[C_ANG_P] * e0, -rm, rm) + er[0]
        d1 = _clamp(cfg[C_ANG_P + 1] * e1, -rm, rm) + er[1]
        d2 = _clamp(cfg[C_ANG_P + 2] * e2, -ry, ry) + er[2]
    else:
        d0 = er[0]
        d1 = er[1]
        d2 = er[2]
        phi_d = phi
        th_d = th
        psi_d = psi
    # --- rate PI -> torques (Euler-rate dynamics of mavobs.model.dynamics) -----------------
    ix = pv[2]
    iy = pv[3]
    iz = pv[4]
    eps0 = d0 - x[9]
    eps1 = d1 - x[10]
    eps2 = d2 - x[11]
    cst[S_I_RATE] = _clamp(cst[S_I_RATE] + cfg[C_RAT_I] * eps0 * dt, -5.0, 5.0)
    cst[S_I_RATE + 1] = _clamp(cst[S_I_RATE + 1] + cfg[C_RAT_I + 1] * eps1 * dt, -5.0, 5.0)
    cst[S_I_RATE + 2] = _clamp(cst[S_I_RATE + 2] + cfg[C_RAT_I + 2] * eps2 * dt, -5.0, 5.0)
    tx = ix * (cfg[C_RAT_P] * eps0 + cst[S_I_RATE])
    ty = iy * (cfg[C_RAT_P + 1] * eps1 + cst[S_I_RATE + 1])
    tz = iz * (cfg[C_RAT_P + 2] * eps2 + cst[S_I_RATE + 2])
    tmax = 4.0 * pv[6] * wmax * wmax
    wc = np.empty(4)
    mix(thr * tmax, tx, ty, tz, pv, wmin, wmax, wc, mx)
    for i in range(4):
        cst[S_WCMD + i] = wc[i]
    cst[S_OUT_ATT] = phi_d
    cst[S_OUT_ATT + 1] = th_d
    cst[S_OUT_ATT + 2] = psi_d
    cst[S_OUT_RATE] = rff0
    cst[S_OUT_RATE + 1] = rff1
    cst[S_OUT_RATE + 2] = rff2
    cst[S_OUT_THR] = thr


@numba.njit(cache=True)
def advance(t_us, n, dt_us, loop_us, x, w, pv, lim, mx, cfg, tgt, cst, env, gusts, idist):
    """Run ``n`` physics steps of ``dt_us`` from ``t_us``; returns the new time (us).

    Per step: inner loop when due -> first-order motor lag (exact discretisation, as
    mavobs.model.mixing.motor_lag_step) with rotor-speed limits -> rotor forces and torques
    (mixing.inputs_from_rotor_speeds) plus input-channel disturbances -> gusts and wind
    (disturbances.wind_force_n) -> one RK4 step (mavobs.model.kernels.rk4_into) -> ground
    contact (the plant has no ground: at z <= 0 moving down the vehicle rests, level; after a
    rotor failure, C_FAIL_ROTOR, it rests with the roll and pitch it hit the ground with)."""
    dt = dt_us * 1e-6
    wmin = lim[0]
    wmax = lim[1]
    tau = lim[2]
    a = math.exp(-dt / tau) if tau > 0 else 0.0
    u = np.zeros(5)
    dist = np.zeros(6)
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    tmp = np.empty(12)
    b = pv[6]
    d = pv[7]
    l = pv[1]
    ng = gusts.shape[0]
    nd = idist.shape[0]
    for _ in range(n):
        if t_us >= cst[S_T_NEXT]:
            controller(x, pv, lim, cfg, tgt, cst, loop_us * 1e-6, mx)
            cst[S_T_NEXT] += loop_us
            if cst[S_T_NEXT] <= t_us:
                cst[S_T_NEXT] = t_us + loop_us
        failed = int(cfg[C_FAIL_ROTOR]) - 1
        for i in range(4):
            wi = a * w[i] + (1.0 - a) * cst[S_WCMD + i]
            w[i] = _clamp(wi, wmin, wmax)
            if i == failed:
                w[i] = 0.0
        w1s = w[0] * w[0]
        w2s = w[1] * w[1]
        w3s = w[2] * w[2]
        w4s = w[3] * w[3]
        if mx[0] == 0.0:
            u[0] = b * (w1s + w2s + w3s + w4s)
            u[1] = l * b * (w4s - w2s)
            u[2] = l * b * (w3s - w1s)
            u[3] = d * (w2s + w4s - w1s - w3s)
            u[4] = w[1] + w[3] - w[0] - w[2]
        else:
            for j in range(4):
                u[j] = (mx[1 + 4 * j] * w1s + mx[2 + 4 * j] * w2s + mx[3 + 4 * j] * w3s
                        + mx[4 + 4 * j] * w4s)
            u[4] = mx[33] * w[0] + mx[34] * w[1] + mx[35] * w[2] + mx[36] * w[3]
        t = t_us * 1e-6
        for j in range(4):
            cst[S_XI + j] = 0.0
        for k in range(nd):
            if t >= idist[k, 4]:
                ph = (t - idist[k, 4]) / idist[k, 3]
                shape = int(idist[k, 1])
                if shape == 0:
                    v = idist[k, 2] * math.sin(2.0 * math.pi * ph)
                elif shape == 1:
                    v = idist[k, 2] * (1.0 if (ph % 1.0) < 0.5 else -1.0)
                else:
                    v = idist[k, 2] * (2.0 * (ph % 1.0) - 1.0)
                cst[S_XI + int(idist[k, 0])] += v
        for j in range(4):
            u[j] += cst[S_XI + j]
        for j in range(6):
            dist[j] = 0.0
        for k in range(ng):
            if gusts[k, 6] <= t < gusts[k, 6] + gusts[k, 7]:
                for j in range(6):
                    dist[j] += gusts[k, j]
        # wind: drag acts on the air-relative velocity (disturbances.wind_force_n)
        for j in range(3):
            v = x[3 + j]
            rel = v - env[E_WIND + j]
            dist[j] += (pv[9 + j] * v + pv[15 + j] * v * abs(v)) - (pv[9 + j] * rel + pv[15 + j] * rel * abs(rel))
        phi0 = x[6]
        theta0 = x[7]
        rk4_into(x, u, pv, dist, dt, k1, k2, k3, k4, tmp, x)
        for j in range(3):
            cst[S_ACC + j] = k1[3 + j]
        for j in range(5):
            cst[S_U + j] = u[j]
        for j in range(6):
            cst[S_DIST + j] = dist[j]
        if x[2] <= 0.0 and (x[5] <= 0.0 or cst[S_GROUND] > 0.5):
            x[2] = 0.0
            if x[5] < 0.0 or cst[S_GROUND] > 0.5:
                x[3] = 0.0
                x[4] = 0.0
                x[5] = 0.0
                if failed < 0:
                    x[6] = 0.0
                    x[7] = 0.0
                elif cst[S_GROUND] > 0.5:   # a crashed vehicle lies as it fell (tilted, inverted)
                    x[6] = phi0
                    x[7] = theta0
                else:                       # first contact: it stays with this roll and pitch
                    x[6] = _wrap_pi(x[6])
                    x[7] = _wrap_pi(x[7])
                x[9] = 0.0
                x[10] = 0.0
                x[11] = 0.0
                cst[S_ACC] = 0.0
                cst[S_ACC + 1] = 0.0
                cst[S_ACC + 2] = 0.0
            cst[S_GROUND] = 1.0
        else:
            cst[S_GROUND] = 0.0
        t_us += dt_us
    return t_us
