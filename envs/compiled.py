"""The env steps compiled with numba: RK4, inverse, reward terms and observation of every row
in one call (the equations of :class:`~ikgym.envs.core.KinematicCore` and
:class:`~ikgym.envs.core.DynamicCore`, analytic backend; for the pymunk and MuJoCo backends,
which integrate the motion themselves, the controller's torque alone).

Rows the kernel cannot finish cleanly (a vanishing pivot, a blown-up J#, a configuration below
the conditioning floor or a joint step beyond MAX_JOINT_STEP) come back flagged; the core then
steps them through the numpy path, which gives the value or the reason. Robots with a
``compiled_model()`` (the planar arms, the PUMA, the URDF arms' kinematic tree; a kind of
kernel and its parameters as data, so the model-mismatch robots run the same code) and the
inverses pinv, dc, dls, ej with every Ritz basis (linear, polynomial, Fourier) and the blend of
any two of them (its parts' codes are run-time arguments, ``inverse_codes``) run here;
``core.engine`` says which engine a configuration runs.
"""

from __future__ import annotations

import numpy as np

from ..fitting.compiled import augmenting_jacobian
from ..inverses import CONDITION_FLOOR
from ..inverses import compiled as inv
from ..robots.compiled import family_dynamics as _dynamics
from ..robots.compiled import family_model as _model
from ..robots.inner import inlined, kernel
from ..robots.tree import work_rows
from .config import MAX_JOINT_STEP
from .inverse_choice import BLEND, CODES
from .jit import entry, rows

#: the RK4 stage times as fractions of the step
STAGE = np.array([0.0, 0.5, 0.5, 1.0])
@kernel
def reference(wp, seg, ref, t, y_d, yd_dot):
    """y_d(t), y_d'(t): through the waypoints wp (W, m), rest to rest (as tasks.evaluate), or,
    where ref[0] == 1 (2), on the ellipse (figure-eight) wp = (y0, U, V) of period ref[1] over
    ref[2] cycles (as benchmarks.paths.closed.curve): y0 + U (cos theta - 1) + V sin theta
    (y0 + U sin theta + V sin theta cos theta), theta = 2 pi s(tau)."""
    if ref[0] != 0.0:
        period = ref[1]
        k = min(int(t // period), max(int(ref[2]) - 1, 0))
        tau = min(max(t / period - k, 0.0), 1.0)
        s, ds = tau * tau * (3 - 2 * tau), 6 * tau * (1 - tau)
        theta, rate = 2 * np.pi * s, 2 * np.pi * ds / period
        c, sn = np.cos(theta), np.sin(theta)
        for j in range(wp.shape[1]):
            if ref[0] == 1.0:
                y_d[j] = wp[0, j] + wp[1, j] * (c - 1) + wp[2, j] * sn
                yd_dot[j] = (-wp[1, j] * sn + wp[2, j] * c) * rate
            else:
                y_d[j] = wp[0, j] + wp[1, j] * sn + wp[2, j] * sn * c
                yd_dot[j] = (wp[1, j] * c + wp[2, j] * (c * c - sn * sn)) * rate
        return
    legs = wp.shape[0] - 1
    if legs == 0:
        for k in range(wp.shape[1]):
            y_d[k], yd_dot[k] = wp[0, k], 0.0
        return
    i = min(int(t // seg), legs - 1)
    tau = min(max(t / seg - i, 0.0), 1.0)
    s, ds = tau * tau * (3 - 2 * tau), 6 * tau * (1 - tau)
    for k in range(wp.shape[1]):
        d = wp[i + 1, k] - wp[i, k]
        y_d[k] = wp[i, k] + d * s
        yd_dot[k] = d * ds / seg


#: ej's code, at run time (robots.inner: a literal 0 would compile _regular twice)
EJ = np.int64(CODES["ej"])
#: a factored [J; Dh] whose Hadamard ratio clears the floor by this factor is regular without
#: the Gram test (the two forms differ by rounding only, far below this factor)
CLEAR_FACTOR = 1e3


@inlined
def _regular(code, J, Dh, W):
    """Whether the row clears the conditioning floor of its inverse (Inverse.matrix)."""
    return code == 3 or inv.conditioning(J, Dh, code == 0, W) >= CONDITION_FLOOR


@inlined
def _factored_regular(J, Dh, W):
    """:func:`_regular` for ej right after a solve with [J; Dh] (W[0] the matrix, W[2] its
    elimination): the pivots clear most rows; near the floor the Gram test decides, as in
    numpy."""
    n = J.shape[1]
    if inv.factored_conditioning(W[0, :n, :n], W[2, :n, :n]) >= CLEAR_FACTOR * CONDITION_FLOOR:
        return True
    return _regular(EJ, J, Dh, W)


@inlined
def uses(codes, code):
    """Whether the inverse ``codes`` (``inverse_codes``) is, or blends, inverse ``code``."""
    return codes[0] == code or (codes[0] == BLEND and (codes[1] == code or codes[2] == code))


@kernel
def _part(code, J, M, Dh, damping, Jinv, W, MJ, LL, factored):
    """J# of the one inverse ``code`` (ej, pinv, dc, dls) into Jinv, with its singular test;
    ``factored``: dc from MJ = M^-1 J^T and LL = chol(J M^-1 J^T) at hand
    (inv.operational_factors)."""
    if code == 0:  # solve first: its elimination clears the conditioning test
        return inv.extended_jacobian_inverse(J, Dh, Jinv, W) and _factored_regular(J, Dh, W)
    if not _regular(code, J, Dh, W):
        return False
    if code == 1:
        return inv.pseudo_inverse(J, Jinv, W)
    if code == 2:
        if factored:
            return inv.dynamically_consistent_factored(MJ, LL, Jinv)
        return inv.dynamically_consistent_inverse(J, M, Jinv, W)
    return inv.damped_least_squares(J, damping, Jinv, W)


@inlined
def inverse_matrix(codes, J, M, Dh, w, damping, Jinv, W, P):
    """J# into Jinv; for a blend (1 - w) J1# + w J2# of its parts codes[1], codes[2] (as
    Blend.matrix: each part with zero action and its own singular test), P the first part."""
    return factored_matrix(codes, J, M, Dh, w, damping, Jinv, W, P, P, W[5], np.False_)


@kernel
def factored_matrix(codes, J, M, Dh, w, damping, Jinv, W, P, MJ, LL, factored):
    """:func:`inverse_matrix`, the dc parts from the factors MJ, LL where ``factored``
    (:func:`_part`)."""
    if codes[0] != BLEND:
        return _part(codes[0], J, M, Dh, damping, Jinv, W, MJ, LL, factored)
    if not (_part(codes[1], J, M, Dh, damping, P, W, MJ, LL, factored)
            and _part(codes[2], J, M, Dh, damping, Jinv, W, MJ, LL, factored)):
        return False
    for i in range(Jinv.shape[0]):
        for j in range(Jinv.shape[1]):
            Jinv[i, j] = (1 - w) * P[i, j] + w * Jinv[i, j]
    return True


@kernel
def _qdot(tree, kind, P1, P2, P3, codes, basis, E, C, Dh, a, null_scale, damping, gamma, wp,
          seg, ref, t, q, y, J, M, Jinv, y_d, yd_dot, out, W, P, T, v):
    """q' = J#(q)(y_d' - gamma (k(q) - y_d)) [+ null_scale (I - J# J) a] into out (no
    null-space term for ej and the blend: their action acts through J#)."""
    m, n = J.shape
    code = codes[0]
    _model(tree, kind, q, P1, P2, P3, y, J, M, uses(codes, 2), T)
    if uses(codes, 0):
        augmenting_jacobian(basis, E, C, q, Dh)
    reference(wp, seg, ref, t, y_d, yd_dot)
    for k in range(m):
        v[k] = yd_dot[k] - gamma * (y[k] - y_d[k])
    if code == 0:
        return inv.extended_velocity(J, Dh, v, out, W) and _factored_regular(J, Dh, W)
    if not inverse_matrix(codes, J, M, Dh, (1.0 + a[0]) / 2, damping, Jinv, W, P):
        return False
    null = code != BLEND
    for k in range(m):  # v <- v - null_scale J a (the null-space term folded in)
        if null:
            s = 0.0
            for j in range(n):
                s += J[k, j] * a[j]
            v[k] -= null_scale * s
    for i in range(n):
        s = null_scale * a[i] if null else 0.0
        for k in range(m):
            s += Jinv[i, k] * v[k]
        if not np.isfinite(s):
            return False
        out[i] = s
    return True


@inlined
def _coefficients(codes, C0, rs, a, C):
    """The row's Ritz coefficients: c* + residual_scale a for ej, c* for a blend's ej part."""
    s_ = C.shape[1]
    for j in range(C0.shape[0]):
        for k in range(s_):
            C[j, k] = C0[j, k] + rs * a[j * s_ + k] if codes[0] == 0 else C0[j, k]


#: indices of the scalar parameters in ``kinematic_step``'s ``fpar``
FPAR = ("null_scale", "damping", "gamma", "dt", "residual_scale", "segment_time", "duration",
        "w_error", "w_leakage")


@rows
def kinematic_rows(tree, kind, P1, P2, P3, codes, basis, E, C0, fpar, substeps, t, q, a_raw,
                   waypoints, ref, y0, start_q, high, out):
    """One env step of every row, of the URDF arms' tree or (``tree`` False) of the
    closed-form arms (a constant: :func:`~ikgym.robots.compiled.family_model`). ``out``
    (N, 6 + n + m + D) receives per row: ok, |e|, delta, drift, ee displacement, reward,
    q(t + dt), k(q), observation. ok 0: redo in numpy.
    ``codes`` is the inverse (``inverse_codes``). For "ej", C0 (p, s) is the Ritz baseline,
    C = C0 + residual_scale a and Dh = C^T D phi(q) for the Ritz basis ``basis`` (exponents E
    for the polynomial one); a blend's ej part runs C = C0."""
    N, n = q.shape
    m = waypoints.shape[2]
    null_scale, damping, gamma, dt, rs = fpar[0], fpar[1], fpar[2], fpar[3], fpar[4]
    seg, duration, w_error, w_leakage = fpar[5], fpar[6], fpar[7], fpar[8]
    y, y_d, yd_dot, v = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    J, M, Jinv, P = np.empty((m, n)), np.empty((n, n)), np.empty((n, m)), np.empty((n, m))
    K, x = np.empty((4, n)), np.empty(n)  # the RK4 stage derivatives, the stage state
    W, T = np.empty((inv.WORK, n, n)), np.empty((max(n + 1, work_rows(n)), n))
    s_ = n - m
    Q = np.empty(n)
    Di, Ci = np.zeros((s_, n)), np.zeros(C0.shape)
    ai = np.empty(a_raw.shape[1])
    h = dt / substeps
    D = high.shape[0]
    for i in range(N):
        for k in range(ai.shape[0]):
            ai[k] = min(max(a_raw[i, k], -1.0), 1.0)
        if uses(codes, 0):
            _coefficients(codes, C0, rs, ai, Ci)
        wp = waypoints[i]
        qi, ti, good = Q, t[i], True
        for k in range(n):
            qi[k] = q[i, k]
        for _ in range(substeps):
            for st in range(4):  # RK4 stages, one call site: a smaller kernel to compile
                c = STAGE[st]
                for k in range(n):
                    x[k] = qi[k] + c * h * K[st - 1, k] if st else qi[k]
                good = _qdot(tree, kind, P1, P2, P3, codes, basis, E, Ci, Di, ai, null_scale,
                             damping, gamma, wp, seg, ref, ti + c * h, x, y, J, M, Jinv, y_d,
                             yd_dot, K[st], W, P, T, v)
                if not good:
                    break
            if not good:
                break
            for k in range(n):
                qi[k] += h / 6 * (K[0, k] + 2 * K[1, k] + 2 * K[2, k] + K[3, k])
            ti += h
        for k in range(n):  # a jump beyond the bound: the numpy path says it diverged
            if not abs(qi[k] - q[i, k]) <= MAX_JOINT_STEP:
                good = False
        o = out[i]
        o[0] = 0.0
        if not good:
            continue
        t_new = t[i] + dt
        _model(tree, kind, qi, P1, P2, P3, y, J, M, np.True_, T)
        if uses(codes, 0):
            augmenting_jacobian(basis, E, Ci, qi, Di)
        reference(wp, seg, ref, t_new, y_d, yd_dot)
        if not inverse_matrix(codes, J, M, Di, (1.0 + ai[0]) / 2, damping, Jinv, W, P):
            continue
        b = 6 + n + m
        ob = o[b:b + D]
        e2, d2, ee2 = 0.0, 0.0, 0.0
        for k in range(m):
            e = y[k] - y_d[k]
            e2 += e * e
            ee2 += (y[k] - y0[i, k]) ** 2
            ob[2 * n + k], ob[2 * n + m + k] = e, yd_dot[k]
            o[6 + n + k] = y[k]
        for k in range(n):
            d2 += (qi[k] - start_q[i, k]) ** 2
            ob[k], ob[n + k] = np.sin(qi[k]), np.cos(qi[k])
            o[6 + k] = qi[k]
        o[1], o[3], o[4] = np.sqrt(e2), np.sqrt(d2), np.sqrt(ee2)
        o[2] = inv.leakage(J, M, Jinv, W)
        o[5] = -(w_error * o[1] ** 2 + w_leakage * o[2]) * dt
        ob[D - 1] = min(t_new / duration, 1.0)
        for k in range(D):
            ob[k] = min(max(ob[k], -high[k]), high[k])
        o[0] = 1.0


#: indices of the scalar parameters in ``dynamic_step``'s ``fpar`` (``torque_only`` > 0: the
#: controller's torque at (t, q, q') alone, for a backend that integrates it itself)
DYN_FPAR = ("null_scale", "damping", "kp", "kd", "dt", "residual_scale", "segment_time",
            "duration", "w_error", "w_leakage", "gamma0_gain", "max_speed", "torque_only")
#: |F| at or above which the torque is left to the numpy path, which tells a singular J
MAX_FORCE = 1e12


@kernel
def _accel(tree, kind, P1, P2, P3, P4, codes, basis, E, C, Dh, a, null_scale, damping, kp, kd,
           gain, q_ref, wp, seg, ref, t, q, qd, qdd, y, J, M, Jinv, y_d, yd_dot, Jdq, bias, W, P,
           T, B1, B2_, B3):
    """q'' under Gamma = J^T F + (I - J^T J#^T)(Gamma_0 [+ null_scale a]) (DynamicCore)."""
    m, n = J.shape
    _dynamics(tree, kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T)
    if uses(codes, 0):
        augmenting_jacobian(basis, E, C, q, Dh)
    reference(wp, seg, ref, t, y_d, yd_dot)
    # one Cholesky factorisation of M and one of Lambda = J M^-1 J^T serve every solve of the
    # stage: MJ = M^-1 [J^T | Gamma_0 - bias], F = Lambda^-1 rhs, the dc inverse MJ Lambda^-1;
    # q'' = M^-1 (Gamma_0 - bias + J^T (F - J#^T Gamma_0)) = Y + M^-1 J^T (F - J#^T Gamma_0)
    Jt, MJ, g = B1[:n, :m + 1], B2_[:n, :m + 1], B3[3, :n, 0]
    Lam, rhs, F, LM, LL = B3[0, :m, :m], B3[1, :m, :1], B3[2, :m, :1], B3[4], B3[5, :m, :m]
    for i in range(n):
        g[i] = gain * (q[i] - q_ref[i]) + (null_scale * a[i] if 1 <= codes[0] <= 3 else 0.0)
        for k in range(m):
            Jt[i, k] = J[k, i]
        Jt[i, m] = g[i] - bias[i]
    if not inv.operational_factors(J, M, Jt, MJ, LM, Lam, LL, np.True_):
        return False
    for k in range(m):
        jq = 0.0
        for j in range(n):
            jq += J[k, j] * qd[j]
        r = -kd * (jq - yd_dot[k]) - kp * (y[k] - y_d[k]) - Jdq[k]
        for j in range(n):
            r += MJ[j, k] * bias[j]
        rhs[k, 0] = r
    inv.cholesky_solve(LL, rhs, F)
    if not factored_matrix(codes, J, M, Dh, (1.0 + a[0]) / 2, damping, Jinv, W, P, MJ[:, :m],
                           LL, np.True_):
        return False
    for k in range(m):  # F - J#^T Gamma_0
        s_ = F[k, 0]
        for i in range(n):
            s_ -= Jinv[i, k] * g[i]
        rhs[k, 0] = s_
    for i in range(n):
        s_ = MJ[i, m]
        for k in range(m):
            s_ += MJ[i, k] * rhs[k, 0]
        if not np.isfinite(s_):
            return False
        qdd[i] = s_
    return True


@rows
def dynamic_rows(tree, kind, P1, P2, P3, P4, codes, basis, E, C0, fpar, substeps, t, q, qd,
                 a_raw, waypoints, ref, y0, start_q, q_ref, high, out):
    """One env step of every row (analytic backend), ``tree`` as in :func:`kinematic_rows`.
    ``out`` (N, 6 + 2n + m + D) per row: ok, |e|, delta, drift, ee displacement, reward, q,
    q', k(q), observation.
    With ``torque_only`` set, no step: per row ok and, from index 6, the controller's torque
    Gamma = Gamma_0 + J^T (F - J#^T Gamma_0) at (t, q, q') (the pymunk and MuJoCo backends)."""
    N, n = q.shape
    m = waypoints.shape[2]
    null_scale, damping, kp, kd, dt, rs = fpar[0], fpar[1], fpar[2], fpar[3], fpar[4], fpar[5]
    seg, duration, w_error, w_leakage = fpar[6], fpar[7], fpar[8], fpar[9]
    gain, max_speed = fpar[10], fpar[11]
    y, y_d, yd_dot, Jdq = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    J, M, Jinv, P = np.empty((m, n)), np.empty((n, n)), np.empty((n, m)), np.empty((n, m))
    bias = np.empty(n)
    W = np.empty((inv.WORK, n, n))
    T = np.empty((max(2 * n + 2, work_rows(n), -(-64 // n)), n))  # the models' work rows
    B1, B2_, B3 = np.empty((n, n + 1)), np.empty((n, n + 1)), np.empty((6, n, n))
    KQ, KA = np.empty((4, n)), np.empty((4, n))
    Q, V, xq, xv = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    s_ = n - m
    Di, Ci = np.zeros((s_, n)), np.zeros(C0.shape)
    ai = np.empty(a_raw.shape[1])
    h = dt / substeps
    D = high.shape[0]
    for i in range(N):
        for k in range(ai.shape[0]):
            ai[k] = min(max(a_raw[i, k], -1.0), 1.0)
        if uses(codes, 0):
            _coefficients(codes, C0, rs, ai, Ci)
        wp = waypoints[i]
        if fpar[12] > 0.0:  # the torque alone: _accel leaves Gamma_0 in g, F - J#^T Gamma_0 in r
            out[i, 0] = 0.0
            if _accel(tree, kind, P1, P2, P3, P4, codes, basis, E, Ci, Di, ai, null_scale,
                      damping, kp, kd, gain, q_ref, wp, seg, ref, t[i], q[i], qd[i], KA[0], y, J,
                      M, Jinv, y_d, yd_dot, Jdq, bias, W, P, T, B1, B2_, B3):
                g, r, F = B3[3, :n, 0], B3[1, :m, 0], B3[2, :m, 0]
                for j in range(n):
                    tau = g[j]
                    for k in range(m):
                        tau += J[k, j] * r[k]
                    out[i, 6 + j] = tau
                out[i, 0] = 1.0 if np.abs(F).max() < MAX_FORCE else 0.0
            continue
        ti, good = t[i], True
        for k in range(n):
            Q[k], V[k] = q[i, k], qd[i, k]
        for _ in range(substeps):
            for st in range(4):  # RK4 stages: KQ[st] = q' and KA[st] = q'' at stage st
                c = STAGE[st]
                for k in range(n):
                    if st:
                        xq[k], xv[k] = Q[k] + c * h * KQ[st - 1, k], V[k] + c * h * KA[st - 1, k]
                    else:
                        xq[k], xv[k] = Q[k], V[k]
                    KQ[st, k] = xv[k]
                good = _accel(tree, kind, P1, P2, P3, P4, codes, basis, E, Ci, Di, ai, null_scale,
                              damping, kp, kd, gain, q_ref, wp, seg, ref, ti + c * h, xq, xv,
                              KA[st], y, J, M, Jinv, y_d, yd_dot, Jdq, bias, W, P, T, B1, B2_, B3)
                if not good:
                    break
            if not good:
                break
            top = 0.0
            for k in range(n):
                Q[k] += h / 6 * (KQ[0, k] + 2 * KQ[1, k] + 2 * KQ[2, k] + KQ[3, k])
                V[k] += h / 6 * (KA[0, k] + 2 * KA[1, k] + 2 * KA[2, k] + KA[3, k])
                top = max(top, abs(V[k]))
            ti += h
            if not top <= max_speed:
                good = False
                break
        o = out[i]
        o[0] = 0.0
        if not good:
            continue
        t_new = t[i] + dt
        _model(tree, kind, Q, P1, P2, P3, y, J, M, np.True_, T)
        if uses(codes, 0):
            augmenting_jacobian(basis, E, Ci, Q, Di)
        reference(wp, seg, ref, t_new, y_d, yd_dot)
        Jt, MJ = B1[:n, :m], B2_[:n, :m]  # the factors for the dc inverse and the leakage
        for k in range(n):
            for j in range(m):
                Jt[k, j] = J[j, k]
        dc = uses(codes, 2)
        if not (inv.operational_factors(J, M, Jt, MJ, B3[4], B3[0, :m, :m], B3[5, :m, :m], dc)
                and factored_matrix(codes, J, M, Di, (1.0 + ai[0]) / 2, damping, Jinv, W, P,
                                    MJ, B3[5, :m, :m], dc)):
            continue
        b = 6 + 2 * n + m
        ob = o[b:b + D]
        e2, d2, ee2 = 0.0, 0.0, 0.0
        for k in range(m):
            e = y[k] - y_d[k]
            e2 += e * e
            ee2 += (y[k] - y0[i, k]) ** 2
            ob[3 * n + k], ob[3 * n + m + k] = e, yd_dot[k]
            o[6 + 2 * n + k] = y[k]
        for k in range(n):
            d2 += (Q[k] - start_q[i, k]) ** 2
            ob[k], ob[n + k], ob[2 * n + k] = np.sin(Q[k]), np.cos(Q[k]), V[k]
            o[6 + k], o[6 + n + k] = Q[k], V[k]
        o[1], o[3], o[4] = np.sqrt(e2), np.sqrt(d2), np.sqrt(ee2)
        o[2] = inv.factored_leakage(J, MJ, Jinv, B3[0, :m, :m])
        o[5] = -(w_error * o[1] ** 2 + w_leakage * o[2]) * dt
        ob[D - 1] = min(t_new / duration, 1.0)
        for k in range(D):
            ob[k] = min(max(ob[k], -high[k]), high[k])
        o[0] = 1.0


# The entry kernels, one per family of robot model: a kernel of the planar arms and the PUMA
# does not compile the URDF tree, nor the tree's kernel the closed-form arms.


@entry
def kinematic_step(kind, P1, P2, P3, codes, basis, E, C0, fpar, substeps, t, q, a_raw,
                   waypoints, ref, y0, start_q, high, out):
    """:func:`kinematic_rows` of the planar arms and the PUMA."""
    kinematic_rows(False, kind, P1, P2, P3, codes, basis, E, C0, fpar, substeps, t, q, a_raw,
                   waypoints, ref, y0, start_q, high, out)


@entry
def kinematic_step_tree(kind, P1, P2, P3, codes, basis, E, C0, fpar, substeps, t, q, a_raw,
                        waypoints, ref, y0, start_q, high, out):
    """:func:`kinematic_rows` of the URDF arms."""
    kinematic_rows(True, kind, P1, P2, P3, codes, basis, E, C0, fpar, substeps, t, q, a_raw,
                   waypoints, ref, y0, start_q, high, out)


@entry
def dynamic_step(kind, P1, P2, P3, P4, codes, basis, E, C0, fpar, substeps, t, q, qd, a_raw,
                 waypoints, ref, y0, start_q, q_ref, high, out):
    """:func:`dynamic_rows` of the planar arms and the PUMA."""
    dynamic_rows(False, kind, P1, P2, P3, P4, codes, basis, E, C0, fpar, substeps, t, q, qd,
                 a_raw, waypoints, ref, y0, start_q, q_ref, high, out)


@entry
def dynamic_step_tree(kind, P1, P2, P3, P4, codes, basis, E, C0, fpar, substeps, t, q, qd,
                      a_raw, waypoints, ref, y0, start_q, q_ref, high, out):
    """:func:`dynamic_rows` of the URDF arms."""
    dynamic_rows(True, kind, P1, P2, P3, P4, codes, basis, E, C0, fpar, substeps, t, q, qd,
                 a_raw, waypoints, ref, y0, start_q, q_ref, high, out)
