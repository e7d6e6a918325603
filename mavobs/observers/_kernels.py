"""numba-compiled inner loops of the observers (``cache=True``: compiled once, then loaded
from the on-disk cache so start-up stays short). Scalar code on flat, preallocated arrays;
no allocation inside the loops of the injection observers. Lazy (:mod:`mavobs._jit`): numba
is imported when a kernel is first needed compiled; the kernels marked ``lists=`` are written
so that, interpreted, they also run on nested lists (``len()``, rows, no ``.shape``).

State order and units are those of :mod:`mavobs.model.state`; ``pv`` is
:meth:`VehicleParams.vector`.
"""

from __future__ import annotations

import math

import numpy as np

from mavobs import _jit
from mavobs.model.angles import wrap_pi_kernel
from mavobs.model.kernels import deriv_into, jac_x_into

_wrap = wrap_pi_kernel


@_jit.njit(cache=True, lists=("out",))
def innovation_into(y, x, mask, is_angle, out):
    """out (12,) = y - x on measured channels (angles wrapped), 0 elsewhere."""
    for i in range(len(out)):
        if mask[i]:
            e = y[i] - x[i]
            if is_angle[i]:
                e = _wrap(e)
            out[i] = e
        else:
            out[i] = 0.0


@_jit.njit(cache=True)
def _phi(e, mode, bl):
    # mode 0: linear (HGO); 1: sign (SMO, paper 1 eq. 31/33); 2: saturation sat(e / bl)
    if mode == 0:
        return e
    if mode == 1:
        if e > 0.0:
            return 1.0
        if e < 0.0:
            return -1.0
        return 0.0
    s = e / bl
    if s > 1.0:
        return 1.0
    if s < -1.0:
        return -1.0
    return s


@_jit.njit(cache=True)
def _inj_deriv(x, ya, yb, frac, u, pv, dist0, mask, is_angle, src1, g1, src2, g2, mode, bl,
               e, out):
    # e = y(frac) - x with y interpolated linearly between the previous sample ya and the
    # current yb (first-order hold over the step; angle increments wrapped)
    deriv_into(x, u, pv, dist0, out)
    for i in range(12):
        if mask[i]:
            dy = yb[i] - ya[i]
            if is_angle[i]:
                dy = _wrap(dy)
            ei = ya[i] + frac * dy - x[i]
            if is_angle[i]:
                ei = _wrap(ei)
            e[i] = ei
        else:
            e[i] = 0.0
    for i in range(12):
        j = src1[i]
        if j >= 0:
            out[i] += g1[i] * _phi(e[j], mode, bl[j])
        j = src2[i]
        if j >= 0:
            out[i] += g2[i] * _phi(e[j], mode, bl[j])


@_jit.njit(cache=True, lists=("x", "innov"))
def injection_observer_step(x, ya, yb, u, pv, mask, is_angle, src1, g1, src2, g2, mode, bl,
                            dt, nsub, work, innov):
    """Advance an output-injection observer ``dx^ = f(x^, u) + sum_k g_k phi(e_src_k)`` over
    ``dt`` seconds in ``nsub`` RK4 sub-steps, ``u`` held (zero-order hold) and the
    measurement interpolated linearly from the previous sample ``ya`` to the current ``yb``
    (first-order hold: without it a held sample lags the output by dt/2 on average and the
    injection turns that lag into a bias). Pass ya = yb for a held measurement.
    ``x`` (12,) is updated in place; ``innov`` (12,) receives the prior innovation yb - x^
    (measured channels, angles wrapped, 0 elsewhere). ``work`` is a (7, 12) scratch array."""
    innovation_into(yb, x, mask, is_angle, innov)
    h = dt / nsub
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    tmp = work[4]
    e = work[5]
    dist0 = work[6]            # its first 6 entries: the external wrench, 0
    for i in range(6):
        dist0[i] = 0.0
    for sub in range(nsub):
        f0 = sub / nsub
        fm = (sub + 0.5) / nsub
        f1 = (sub + 1.0) / nsub
        _inj_deriv(x, ya, yb, f0, u, pv, dist0, mask, is_angle, src1, g1, src2, g2, mode, bl,
                   e, k1)
        for i in range(12):
            tmp[i] = x[i] + 0.5 * h * k1[i]
        _inj_deriv(tmp, ya, yb, fm, u, pv, dist0, mask, is_angle, src1, g1, src2, g2, mode,
                   bl, e, k2)
        for i in range(12):
            tmp[i] = x[i] + 0.5 * h * k2[i]
        _inj_deriv(tmp, ya, yb, fm, u, pv, dist0, mask, is_angle, src1, g1, src2, g2, mode,
                   bl, e, k3)
        for i in range(12):
            tmp[i] = x[i] + h * k3[i]
        _inj_deriv(tmp, ya, yb, f1, u, pv, dist0, mask, is_angle, src1, g1, src2, g2, mode,
                   bl, e, k4)
        for i in range(12):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


# --- Extended Kalman-Bucy filter (paper 2 eq. 20) ---------------------------------------
@_jit.njit(cache=True)
def _chol_solve_inplace(a, b, m, ncol):
    """Solve a[:m,:m] X = b[:m,:ncol] for SPD ``a`` (overwritten by its Cholesky factor);
    result in ``b``. Returns False if ``a`` is not positive definite."""
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if s <= 0.0:
            return False
        d = math.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, m):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for c in range(ncol):
        for i in range(m):
            s = b[i, c]
            for k in range(i):
                s -= a[i, k] * b[k, c]
            b[i, c] = s / a[i, i]
        for i in range(m - 1, -1, -1):
            s = b[i, c]
            for k in range(i + 1, m):
                s -= a[k, i] * b[k, c]
            b[i, c] = s / a[i, i]
    return True


@_jit.njit(cache=True)
def ekbf_step(x, P, ya, y, u, pv, meas, is_angle, Q, R, p_floor, dt, nsub, innov, work, mwork):
    """Integrate the EKBF of paper 2 eq. 20 over ``dt`` in ``nsub`` sub-steps of h = dt/nsub:

        dx^/dt = f(x^, u) + K (y - H x^),   dP/dt = F P + P F' - K H P + Q,   K = P H' R^-1

    by Lie splitting per sub-step (first order in h, unconditionally stable even while
    K = P H' R^-1 is huge right after P0 = diag(x0^2 + 1)):

      1. prediction flow  dx = f, dP = F P + P F' + Q:  P by P <- Phi P Phi' + Q h with
         Phi = I + F h (F the true Jacobian at x^, products over its ~30 nonzeros; keeps P
         positive semi-definite), then x by RK4 of the model;
      2. measurement flow dx = P H'R^-1 (y - Hx), dP = -P H'R^-1 H P with y held: solved
         EXACTLY. In information form d(P^-1)/dt = H'R^-1H and d(P^-1 x)/dt = H'R^-1 y, so
         over h it is a Kalman update with covariance R/h:  S = H P H' + R/h,
         K_h = P H' S^-1, x += K_h (y - H x), P -= K_h H P.

    Then P is symmetrised and its diagonal floored at ``p_floor`` (paper 2: "P must not go to
    zero"; raising diagonal entries keeps P positive semi-definite).

    The measurement is interpolated linearly from the previous sample ``ya`` to the current
    ``y`` across the sub-steps (first-order hold; pass ya = y to hold it).

    ``meas`` (m,) measured state indices (H selects them); Q (12,12); R (m,m) in the same
    order as ``meas``. ``x`` (12,), ``P`` (12,12) updated in place; ``innov`` (12,) receives
    y - H x^ before the step (the prior innovation). Returns False if S lost
    positive definiteness (then x, P are not trustworthy and the caller rolls back).
    """
    h = dt / nsub
    m = meas.shape[0]
    x0 = x.copy()
    F = work[0]
    Phi = work[1]
    T = work[2]
    k1 = work[3, 0]
    k2 = work[3, 1]
    k3 = work[3, 2]
    k4 = work[3, 3]
    tmp = work[3, 4]
    dist0 = work[3, 5]
    for i in range(6):
        dist0[i] = 0.0
    nzi = np.empty(144, dtype=np.int64)
    nzj = np.empty(144, dtype=np.int64)
    S = mwork[0]          # (12, 12), top-left m x m used
    PHt = mwork[1]        # (12, 12): rows = state, cols = measured (first m)
    Kt = mwork[2]         # K transposed: (m, 12)
    for sub in range(nsub):
        # ---- 1. prediction ------------------------------------------------------------
        jac_x_into(x, u, pv, F)
        # sparse F (about 30 of 144 entries): T = F P over the nonzeros only
        nnz = 0
        for i in range(12):
            for j in range(12):
                if F[i, j] != 0.0:
                    nzi[nnz] = i
                    nzj[nnz] = j
                    nnz += 1
        for i in range(12):
            for j in range(12):
                T[i, j] = 0.0
        for k in range(nnz):
            i = nzi[k]
            j = nzj[k]
            fij = F[i, j]
            for c in range(12):
                T[i, c] += fij * P[j, c]
        # Phi2 = T F' = F P F'
        for i in range(12):
            for j in range(12):
                Phi[i, j] = 0.0
        for k in range(nnz):
            i = nzi[k]
            j = nzj[k]
            fij = F[i, j]
            for r in range(12):
                Phi[r, i] += T[r, j] * fij
        # P <- (I + hF) P (I + hF)' + Q h = P + h (F P + P F') + h^2 F P F' + Q h
        for i in range(12):
            for j in range(i, 12):
                v = P[i, j] + h * (T[i, j] + T[j, i]) + h * h * Phi[i, j] + Q[i, j] * h
                P[i, j] = v
                P[j, i] = v
        deriv_into(x, u, pv, dist0[:6], k1)
        for i in range(12):
            tmp[i] = x[i] + 0.5 * h * k1[i]
        deriv_into(tmp, u, pv, dist0[:6], k2)
        for i in range(12):
            tmp[i] = x[i] + 0.5 * h * k2[i]
        deriv_into(tmp, u, pv, dist0[:6], k3)
        for i in range(12):
            tmp[i] = x[i] + h * k3[i]
        deriv_into(tmp, u, pv, dist0[:6], k4)
        for i in range(12):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        # ---- 2. measurement flow, exact over h ----------------------------------------
        frac = (sub + 1.0) / nsub
        for a in range(m):
            ia = meas[a]
            if sub == 0:
                e0 = y[ia] - x0[ia]
                if is_angle[ia]:
                    e0 = _wrap(e0)
                innov[ia] = e0
            dy = y[ia] - ya[ia]
            if is_angle[ia]:
                dy = _wrap(dy)
            e = ya[ia] + frac * dy - x[ia]
            if is_angle[ia]:
                e = _wrap(e)
            tmp[a] = e
            for b in range(m):
                S[a, b] = P[ia, meas[b]] + R[a, b] / h
            for j in range(12):
                Kt[a, j] = P[ia, j]          # (H P) rows; solved in place into K'
        if not _chol_solve_inplace(S, Kt, m, 12):
            return False
        # x += K e ; K = (S^-1 H P)'
        for j in range(12):
            s = 0.0
            for a in range(m):
                s += Kt[a, j] * tmp[a]
            x[j] += s
        # P -= K H P = Kt' (H P)
        for a in range(m):
            ia = meas[a]
            for j in range(12):
                PHt[a, j] = P[ia, j]
        for i in range(12):
            for j in range(i, 12):
                s = 0.0
                for a in range(m):
                    s += Kt[a, i] * PHt[a, j]
                v = 0.5 * ((P[i, j] - s) + (P[j, i] - s))
                P[i, j] = v
                P[j, i] = v
        for i in range(12):
            if P[i, i] < p_floor:
                P[i, i] = p_floor
    return True


# --- fractional memory sum (SMFO) -------------------------------------------------------
@_jit.njit(cache=True)
def ring_weighted_sum(buf, head, count, weights, out):
    """out[:] = sum_{k=0}^{count-1} weights[k] * buf[(head - k) mod L, :]: the newest sample
    (at ``head``) gets weights[0]. ``buf`` (L, n) is a ring buffer, never copied."""
    L = buf.shape[0]
    n = buf.shape[1]
    for j in range(n):
        out[j] = 0.0
    idx = head
    for k in range(count):
        w = weights[k]
        for j in range(n):
            out[j] += w * buf[idx, j]
        idx -= 1
        if idx < 0:
            idx = L - 1


# --- SMCO / SMFO (paper 4 eq. 19-24, 38-40) -------------------------------------------------
@_jit.njit(cache=True)
def sliding_observer_step(x, xi, ya, yb, du, A, B, Gl, Q2, is_angle, rho, d2n, a_f, h, nsub,
                          buf, weights, ring, alpha, work):
    """``nsub`` sub-steps of h of the sliding-mode observer of paper 4 (eq. 19/38):

        g = A x^ + B du - Gl e + d2n v,   e = x^ - y_s,   v = -rho d2n Q2 e / ||Q2 e||
        x^ += h^alpha sum_k weights[k] g_{n-k}     (ring buffer ``buf`` of past g)
        xi += a_f (v - xi)                         (eq. 24, exact per sub-step)

    y_s interpolated linearly from ``ya`` to ``yb`` (angle increments wrapped) at the start
    of each sub-step, so e pairs x^ and y at the same instant. SMCO is the case L = 1,
    weights = [1], alpha = 1 (forward Euler). ``ring`` int64[2] = [head, count] updated in
    place; ``x``, ``xi`` (12,) updated in place. ``work`` (5, 12) scratch."""
    n = 12
    L = buf.shape[0]
    ys = work[0]
    e = work[1]
    qe = work[2]
    v = work[3]
    acc = work[4]
    m_in = du.shape[0]
    for sub in range(nsub):
        frac = sub / nsub
        for i in range(n):
            dy = yb[i] - ya[i]
            if is_angle[i]:
                dy = _wrap(dy)
            ys[i] = ya[i] + frac * dy
            ei = x[i] - ys[i]
            if is_angle[i]:
                ei = _wrap(ei)
            e[i] = ei
        nq2 = 0.0
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Q2[i, j] * e[j]
            qe[i] = s
            nq2 += s * s
        nq = math.sqrt(nq2)
        for i in range(n):
            v[i] = (-rho * d2n / nq) * qe[i] if nq > 0.0 else 0.0
        head = (ring[0] + 1) % L
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += A[i, j] * x[j] - Gl[i, j] * e[j]
            for j in range(m_in):
                s += B[i, j] * du[j]
            buf[head, i] = s + d2n * v[i]
        ring[0] = head
        if ring[1] < L:
            ring[1] += 1
        ring_weighted_sum(buf, head, ring[1], weights, acc)
        if alpha == 1.0:
            for i in range(n):
                x[i] += h * acc[i]
        else:
            ha = h**alpha
            for i in range(n):
                x[i] += ha * acc[i]
        for i in range(n):
            xi[i] += a_f * (v[i] - xi[i])


# --- paper 3's discrete observer (iecon2006 eq. 10) -----------------------------------------
@_jit.njit(cache=True, lists=("x",))
def iecon_observer_step(x, y_prev, has_prev, u, pv, p1, p2, ts, qidx, dqidx, mask, is_angle,
                        dt, work):
    """x^(k) = x^(k-1) + dt f(x^(k-1), u) + Delta^-1 H(dt) (y(k-1) - C x^(k-1)), in place.

    Per channel c (paper order, state indices qidx[c], dqidx[c]) with r = dt / ts and poles
    p1^r, p2^r: gain 2 - p1^r - p2^r on q and (1 - p1^r)(1 - p2^r)/dt on dq (see
    iecon2006.py); a measured rate adds (1 - p1^r) e_dq. ``work`` (2, 12) scratch."""
    xdot = work[0]
    e = work[1]
    for i in range(6):
        e[i] = 0.0
    deriv_into(x, u, pv, e[:6], xdot)
    if has_prev:
        for i in range(12):
            if mask[i]:
                d = y_prev[i] - x[i]
                if is_angle[i]:
                    d = _wrap(d)
                e[i] = d
            else:
                e[i] = 0.0
    for i in range(12):
        x[i] += dt * xdot[i]
    if has_prev:
        r = dt / ts
        for c in range(len(qidx)):
            q = qidx[c]
            dq = dqidx[c]
            a = p1[c] ** r
            b = p2[c] ** r
            if mask[q]:
                x[q] += (2.0 - a - b) * e[q]
                x[dq] += (1.0 - a) * (1.0 - b) / dt * e[q]
            if mask[dq]:
                x[dq] += (1.0 - a) * e[dq]
