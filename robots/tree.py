"""A compiled kinematic tree: the URDF arms' model as numba kernels (kind 2 of the env kernel).

:func:`tree_parameters` reads a Pinocchio model once (joint placements, axes, parents, the
links' inertias, armature, gravity and the task frame) into two float arrays; :func:`tree_model`
and :func:`tree_dynamics` then compute, for one configuration and with no Python in the loop,
the task's k(q), J(q), J'(q, q')q', the joint-space inertia M(q) (composite rigid bodies, CRBA)
and the bias C(q, q')q' + D(q) (recursive Newton-Euler, RNEA). Every vector is in world
coordinates; link i's pose is

.. math:: {}^0T_i = {}^0T_{\\lambda(i)}\\, T_{\\mathrm{placement},i}\\, T_{\\mathrm{joint}}(q_i),

with lambda(i) the parent joint, so joint i's world axis z_i = R_{lambda(i)} R_{pl,i} a_i moves
with the parent (z_i' = omega_{lambda(i)} x z_i). Pinocchio stays the loader and the reference the
tests hold these kernels to (1e-12 on the Panda, the xArm7 and the UR5).

The pose task's orientation rows are phi = log3(R_ref^T R), phi' = Jlog3(R_rel) omega_local and

.. math:: \\phi''|_{\\ddot q = 0} = \\tfrac{d}{dt}\\big(J_{\\log}(\\phi)\\big)\\,\\omega_l
          + J_{\\log}(\\phi)\\, R^T \\alpha,

with J_log(phi) = I + [phi]/2 + f(theta) [phi]^2, f = 1/theta^2 - (1 + cos theta)/(2 theta sin
theta), whose derivative along the motion uses f'(theta)/theta in closed form above
:data:`SERIES_ANGLE` and its Taylor series below (no 0/0 at small angles).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .inner import kernel

#: below this rotation angle [rad] f(theta) and f'(theta)/theta are taken from their series
SERIES_ANGLE = 1e-2

# columns of the per-joint parameter rows (P2)
PARENT, TYPE, AXIS, ROT, POS, MASS, COM, INERTIA, ARMATURE = 0, 1, 2, 5, 14, 17, 18, 21, 27
JOINT_COLUMNS = 28
# entries of the frame/task header (P1)
F_JOINT, F_ROT, F_POS, F_REF, F_POSE, F_NROWS, F_ROWS, F_GRAVITY = 0, 1, 10, 13, 22, 23, 24, 27
HEADER = 30
# columns of the per-joint work rows: R (9), p (3), z (3), omega, alpha, a (origin), composite
W_R, W_P, W_Z, W_OM, W_AL, W_AC, W_F, W_N, W_MASS, W_H, W_I = (0, 9, 12, 15, 18, 21, 24, 27, 30,
                                                                31, 34)
WORK_COLUMNS = 43
#: rows of 9 of the scratch array that holds the small vectors and matrices of one call
SCRATCH_ROWS = 16


def tree_parameters(model, frame_id: int, task: str, rows, R_ref) -> tuple[np.ndarray, np.ndarray]:
    """(P1, P2) of a Pinocchio ``model`` whose joints have one coordinate each (revolute or
    prismatic, any axis): P1 the task header (frame joint and placement, R_ref, task, rows,
    gravity), P2 one row per joint (parent, type, axis, placement, mass, centre of mass, inertia
    about it, armature)."""
    import pinocchio as pin

    n = model.nv
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    P2 = np.zeros((n, JOINT_COLUMNS))
    for i in range(1, model.njoints):
        r = P2[i - 1]
        S = np.asarray(data.joints[i].S).reshape(6)  # motion subspace (linear, angular), local
        revolute = np.linalg.norm(S[3:]) > 0
        r[PARENT], r[TYPE] = model.parents[i] - 1, 0.0 if revolute else 1.0
        r[AXIS:AXIS + 3] = S[3:] if revolute else S[:3]
        pl = model.jointPlacements[i]
        r[ROT:ROT + 9], r[POS:POS + 3] = pl.rotation.reshape(9), pl.translation
        inertia = model.inertias[i]
        r[MASS], r[COM:COM + 3] = inertia.mass, inertia.lever
        I3 = inertia.inertia
        r[INERTIA:INERTIA + 6] = I3[0, 0], I3[0, 1], I3[0, 2], I3[1, 1], I3[1, 2], I3[2, 2]
        r[ARMATURE] = model.armature[i - 1]
    frame = model.frames[frame_id]
    parent = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
    P1 = np.zeros(HEADER)
    P1[F_JOINT] = parent - 1
    P1[F_ROT:F_ROT + 9], P1[F_POS:F_POS + 3] = (frame.placement.rotation.reshape(9),
                                               frame.placement.translation)
    P1[F_REF:F_REF + 9] = np.asarray(R_ref, dtype=float).reshape(9)
    P1[F_POSE] = 1.0 if task == "pose" else 0.0
    rows = np.asarray(rows, dtype=int)
    P1[F_NROWS] = rows.size
    P1[F_ROWS:F_ROWS + 3] = -1.0
    P1[F_ROWS:F_ROWS + rows.size] = rows
    P1[F_GRAVITY:F_GRAVITY + 3] = model.gravity.linear
    return P1, P2


@njit(error_model="numpy", inline="always")
def _cross(a, b, out):
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    out[0], out[1], out[2] = x, y, z


@kernel
def _axis_angle(R, c, s, u):
    """R = I + s [u] + (1 - c) [u]^2 for the unit axis u (Rodrigues)."""
    x, y, z = u[0], u[1], u[2]
    t = 1.0 - c
    R[0, 0], R[0, 1], R[0, 2] = c + t * x * x, t * x * y - s * z, t * x * z + s * y
    R[1, 0], R[1, 1], R[1, 2] = t * x * y + s * z, c + t * y * y, t * y * z - s * x
    R[2, 0], R[2, 1], R[2, 2] = t * x * z - s * y, t * y * z + s * x, c + t * z * z


@kernel
def log3(R, phi):
    """phi = log3(R), the rotation vector of R, angle in [0, pi]; returns the angle. Uses
    atan2 (accurate at small angles) and, near pi, the symmetric part of R."""
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    s2 = 0.5 * np.sqrt(vx * vx + vy * vy + vz * vz)  # sin theta
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos theta
    th = np.arctan2(s2, c)
    if th < np.pi - 1e-2:
        k = 0.5 * (1.0 + th * th / 6.0 + 7.0 * th**4 / 360.0) if th < SERIES_ANGLE \
            else th / (2.0 * s2)
        phi[0], phi[1], phi[2] = k * vx, k * vy, k * vz
        return th
    # near pi: (R + R^T)/2 = c I + (1 - c) u u^T; the largest diagonal gives u best
    d = 0
    for i in range(1, 3):
        if R[i, i] > R[d, d]:
            d = i
    t = 1.0 - c
    u = phi  # the axis is built in phi, then scaled by the angle
    u[d] = np.sqrt(max((R[d, d] - c) / t, 0.0))
    for i in range(3):
        if i != d:
            u[i] = 0.5 * (R[d, i] + R[i, d]) / (t * u[d])
    # the sign from the skew part: sin theta u = vee(R - R^T) / 2
    if u[0] * vx + u[1] * vy + u[2] * vz < 0.0:
        u[0], u[1], u[2] = -u[0], -u[1], -u[2]
    nrm = np.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    for i in range(3):
        phi[i] = th * u[i] / nrm
    return th


@kernel
def _f_terms(th):
    """f(theta) of J_log and g = f'(theta)/theta."""
    if th < SERIES_ANGLE:
        t2 = th * th
        return (1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                1.0 / 360.0 + t2 / 7560.0 + t2 * t2 / 201600.0)
    s, c = np.sin(th), np.cos(th)
    cot = (1.0 + c) / s  # cot(theta / 2)
    f = 1.0 / th**2 - cot / (2.0 * th)
    csc2 = 2.0 / (1.0 - c)  # csc^2(theta / 2)
    fp = -2.0 / th**3 + csc2 / (4.0 * th) + cot / (2.0 * th * th)
    return f, fp / th


@kernel
def jlog3(phi, th, out):
    """J_log(phi) = I + [phi]/2 + f(theta) [phi]^2 into out (3, 3) (Pinocchio's Jlog3)."""
    f, _ = _f_terms(th)
    x, y, z = phi[0], phi[1], phi[2]
    # [phi]^2 = phi phi^T - theta^2 I
    for i in range(3):
        for j in range(3):
            out[i, j] = f * phi[i] * phi[j]
        out[i, i] += 1.0 - f * th * th
    out[0, 1] -= 0.5 * z
    out[0, 2] += 0.5 * y
    out[1, 0] += 0.5 * z
    out[1, 2] -= 0.5 * x
    out[2, 0] -= 0.5 * y
    out[2, 1] += 0.5 * x


@kernel
def _jlog3_dot(phi, dphi, th, w, out, tmp):
    """(d/dt J_log(phi)) w for phi' = dphi: [dphi] w / 2 + f ([dphi][phi] + [phi][dphi]) w
    + g (phi . dphi) [phi]^2 w, with g = f'(theta)/theta."""
    f, g = _f_terms(th)
    a, b = tmp[:3], tmp[3:6]
    _cross(dphi, w, out)
    for i in range(3):
        out[i] *= 0.5
    _cross(phi, w, a)  # [dphi][phi] w
    _cross(dphi, a, b)
    for i in range(3):
        out[i] += f * b[i]
    pd = phi[0] * dphi[0] + phi[1] * dphi[1] + phi[2] * dphi[2]
    _cross(dphi, w, a)  # [phi][dphi] w
    _cross(phi, a, b)
    for i in range(3):
        out[i] += f * b[i]
    _cross(phi, w, a)  # [phi]^2 w
    _cross(phi, a, b)
    for i in range(3):
        out[i] += g * pd * b[i]


@kernel
def _kinematics(q, P2, Wk, rate, S):
    """Link poses and world axes and, with ``rate`` (q'; length 0: none), omega, alpha and the
    origin's acceleration at q'' = 0 into the work rows Wk (n, WORK_COLUMNS). A root joint's
    base acceleration is read from its own W_AC slot (the caller puts -g there). S: scratch
    rows (>= 5, 9)."""
    n = q.shape[0]
    Rj, Rl = S[0].reshape((3, 3)), S[1].reshape((3, 3))
    ax, zl, loc = S[2, :3], S[2, 3:6], S[2, 6:9]
    om, al, ac = S[3, :3], S[3, 3:6], S[3, 6:9]
    d, t1, t2 = S[4, :3], S[4, 3:6], S[4, 6:9]
    for i in range(n):
        r, w = P2[i], Wk[i]
        p = int(r[PARENT])
        revolute = r[TYPE] == 0.0
        for a in range(3):
            ax[a] = r[AXIS + a]
        if revolute:
            _axis_angle(Rj, np.cos(q[i]), np.sin(q[i]), ax)
        else:
            for a in range(3):
                for b in range(3):
                    Rj[a, b] = 1.0 if a == b else 0.0
        # R_i = R_p Rpl Rj ; p_i = p_p + R_p (tpl + [prismatic] Rpl a q) ; z_i = R_p Rpl a
        for a in range(3):
            s = 0.0
            for c in range(3):
                s += r[ROT + 3 * a + c] * ax[c]
                Rl[a, c] = (r[ROT + 3 * a] * Rj[0, c] + r[ROT + 3 * a + 1] * Rj[1, c]
                            + r[ROT + 3 * a + 2] * Rj[2, c])
            zl[a] = s
            loc[a] = r[POS + a] + (0.0 if revolute else s * q[i])
        if p < 0:
            for a in range(3):
                w[W_P + a], w[W_Z + a] = loc[a], zl[a]
                for b in range(3):
                    w[W_R + 3 * a + b] = Rl[a, b]
        else:
            wp = Wk[p]
            for a in range(3):
                s, z = wp[W_P + a], 0.0
                for c in range(3):
                    s += wp[W_R + 3 * a + c] * loc[c]
                    z += wp[W_R + 3 * a + c] * zl[c]
                w[W_P + a], w[W_Z + a] = s, z
                for b in range(3):
                    w[W_R + 3 * a + b] = (wp[W_R + 3 * a] * Rl[0, b]
                                          + wp[W_R + 3 * a + 1] * Rl[1, b]
                                          + wp[W_R + 3 * a + 2] * Rl[2, b])
        if rate.shape[0] == 0:
            continue
        qd = rate[i]
        # omega_i = omega_p + z qd ; alpha_i = alpha_p + omega_p x z qd (revolute) ;
        # a_i = a_p + alpha_p x d + omega_p x (omega_p x d) + 2 omega_p x z qd (prismatic)
        if p >= 0:
            wp = Wk[p]
            for a in range(3):
                om[a], al[a], ac[a] = wp[W_OM + a], wp[W_AL + a], wp[W_AC + a]
                d[a] = w[W_P + a] - wp[W_P + a]
        else:
            for a in range(3):
                om[a], al[a], ac[a], d[a] = 0.0, 0.0, w[W_AC + a], 0.0
        _cross(al, d, t1)
        _cross(om, d, t2)
        _cross(om, t2, d)
        for a in range(3):
            ac[a] += t1[a] + d[a]
        zi = w[W_Z:W_Z + 3]
        _cross(om, zi, t1)
        if revolute:
            for a in range(3):
                al[a] += t1[a] * qd
                om[a] += zi[a] * qd
        else:
            for a in range(3):
                ac[a] += 2.0 * t1[a] * qd
        for a in range(3):
            w[W_OM + a], w[W_AL + a], w[W_AC + a] = om[a], al[a], ac[a]


@kernel
def _tree(q, qd, P1, P2, y, J, M, Jdq, bias, need_M, need_rates, T):
    n = q.shape[0]
    flat = T.reshape(T.size)  # the caller's work array (work_rows(n), n): no allocation here
    a0, a1 = n * WORK_COLUMNS, n * WORK_COLUMNS + SCRATCH_ROWS * 9
    Wk = flat[:a0].reshape((n, WORK_COLUMNS))
    S = flat[a0:a1].reshape((SCRATCH_ROWS, 9))  # every small vector and 3 x 3 matrix is a view
    Jvw = flat[a1:a1 + 6 * n].reshape((6, n))
    Wk[:, :] = 0.0
    Jvw[:, :] = 0.0
    if need_rates:
        for i in range(n):  # the base's acceleration -g (gravity in the bias, as RNEA does)
            if P2[i, PARENT] < 0:
                for a in range(3):
                    Wk[i, W_AC + a] = -P1[F_GRAVITY + a]
        _kinematics(q, P2, Wk, qd, S)
    else:
        _kinematics(q, P2, Wk, qd[:0], S)
    fj = int(P1[F_JOINT])
    wf = Wk[fj]
    # the frame: R_f = R_j Rfp, p_f = p_j + R_j tfp
    Rf, pf = S[5].reshape((3, 3)), S[6, :3]
    for a in range(3):
        s = wf[W_P + a]
        for c in range(3):
            s += wf[W_R + 3 * a + c] * P1[F_POS + c]
        pf[a] = s
        for b in range(3):
            s = 0.0
            for c in range(3):
                s += wf[W_R + 3 * a + c] * P1[F_ROT + 3 * c + b]
            Rf[a, b] = s
    # world Jacobian of the frame: revolute ancestors z x (p_f - p_j), z; prismatic z, 0
    Jv, Jw = Jvw[:3], Jvw[3:]
    j = fj
    t, d = S[6, 3:6], S[6, 6:9]
    while j >= 0:
        wj = Wk[j]
        if P2[j, TYPE] == 0.0:
            for a in range(3):
                d[a] = pf[a] - wj[W_P + a]
            _cross(wj[W_Z:W_Z + 3], d, t)
            for a in range(3):
                Jv[a, j], Jw[a, j] = t[a], wj[W_Z + a]
        else:
            for a in range(3):
                Jv[a, j] = wj[W_Z + a]
        j = int(P2[j, PARENT])
    pose = P1[F_POSE] != 0.0
    # classical acceleration of the frame's origin at q'' = 0 (gravity removed: -g base)
    af = S[7, :3]
    if need_rates:
        for a in range(3):
            d[a] = pf[a] - wf[W_P + a]
        _cross(wf[W_AL:W_AL + 3], d, af)
        _cross(wf[W_OM:W_OM + 3], d, t)
        _cross(wf[W_OM:W_OM + 3], t, d)
        for a in range(3):
            af[a] += d[a] + wf[W_AC + a] + P1[F_GRAVITY + a]
    if not pose:
        nr = int(P1[F_NROWS])
        for k in range(nr):
            row = int(P1[F_ROWS + k])
            y[k] = pf[row]
            for c in range(n):
                J[k, c] = Jv[row, c]
            if need_rates:
                Jdq[k] = af[row]
    else:
        Rr = S[8].reshape((3, 3))  # R_rel = R_ref^T R_f
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += P1[F_REF + 3 * c + a] * Rf[c, b]
                Rr[a, b] = s
        phi = S[7, 3:6]
        th = log3(Rr, phi)
        Jl = S[9].reshape((3, 3))
        jlog3(phi, th, Jl)
        for a in range(3):
            y[a], y[3 + a] = pf[a], phi[a]
            for c in range(n):
                J[a, c] = Jv[a, c]
        for c in range(n):  # Jlog3 R_f^T Jw
            for a in range(3):
                t[a] = Rf[0, a] * Jw[0, c] + Rf[1, a] * Jw[1, c] + Rf[2, a] * Jw[2, c]
            for a in range(3):
                J[3 + a, c] = Jl[a, 0] * t[0] + Jl[a, 1] * t[1] + Jl[a, 2] * t[2]
        if need_rates:
            wl, al, dphi, bend = S[10, :3], S[10, 3:6], S[10, 6:9], S[11, :3]
            for a in range(3):
                wl[a] = (Rf[0, a] * wf[W_OM] + Rf[1, a] * wf[W_OM + 1]
                         + Rf[2, a] * wf[W_OM + 2])
                al[a] = (Rf[0, a] * wf[W_AL] + Rf[1, a] * wf[W_AL + 1]
                         + Rf[2, a] * wf[W_AL + 2])
            for a in range(3):
                dphi[a] = Jl[a, 0] * wl[0] + Jl[a, 1] * wl[1] + Jl[a, 2] * wl[2]
            _jlog3_dot(phi, dphi, th, wl, bend, S[15])
            for a in range(3):
                Jdq[a] = af[a]
                Jdq[3 + a] = bend[a] + Jl[a, 0] * al[0] + Jl[a, 1] * al[1] + Jl[a, 2] * al[2]
    if not (need_M or need_rates):
        return
    # per link: world centre of mass c, world inertia I_w = R I R^T; composite (m, h, I^O)
    Iw = S[12].reshape((3, 3))
    for i in range(n):
        r, w = P2[i], Wk[i]
        m = r[MASS]
        for a in range(3):
            s = w[W_P + a]
            for c in range(3):
                s += w[W_R + 3 * a + c] * r[COM + c]
            d[a] = s
        I0, I1, I2, I3, I4, I5 = (r[INERTIA], r[INERTIA + 1], r[INERTIA + 2], r[INERTIA + 3],
                                  r[INERTIA + 4], r[INERTIA + 5])
        for a in range(3):
            R0, R1, R2 = w[W_R + 3 * a], w[W_R + 3 * a + 1], w[W_R + 3 * a + 2]
            t[0] = R0 * I0 + R1 * I1 + R2 * I2
            t[1] = R0 * I1 + R1 * I3 + R2 * I4
            t[2] = R0 * I2 + R1 * I4 + R2 * I5
            for b in range(3):
                Iw[a, b] = (t[0] * w[W_R + 3 * b] + t[1] * w[W_R + 3 * b + 1]
                            + t[2] * w[W_R + 3 * b + 2])
        if need_rates:  # Newton-Euler: f = m a_c, n_c = I_w alpha + omega x I_w omega
            om, al = w[W_OM:W_OM + 3], w[W_AL:W_AL + 3]
            rc, t2, ac = S[11, 3:6], S[11, 6:9], S[13, :3]
            for a in range(3):
                rc[a] = d[a] - w[W_P + a]
            _cross(al, rc, ac)
            _cross(om, rc, t)
            _cross(om, t, t2)
            for a in range(3):
                ac[a] += t2[a] + w[W_AC + a]
                w[W_F + a] = m * ac[a]
            for a in range(3):
                t[a] = Iw[a, 0] * om[0] + Iw[a, 1] * om[1] + Iw[a, 2] * om[2]
            _cross(om, t, t2)
            for a in range(3):
                t2[a] += Iw[a, 0] * al[0] + Iw[a, 1] * al[1] + Iw[a, 2] * al[2]
            _cross(rc, w[W_F:W_F + 3], t)  # moment about the joint origin p_i
            for a in range(3):
                w[W_N + a] = t2[a] + t[a]
        if need_M:  # I^O = I_w + m (|c|^2 I - c c^T), h = m c
            w[W_MASS] = m
            c2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            for a in range(3):
                w[W_H + a] = m * d[a]
                for b in range(3):
                    w[W_I + 3 * a + b] = Iw[a, b] + m * ((c2 if a == b else 0.0) - d[a] * d[b])
    for i in range(n - 1, -1, -1):  # the subtrees, leaves first (parents precede children)
        w = Wk[i]
        p = int(P2[i, PARENT])
        if need_rates:
            zi = w[W_Z:W_Z + 3]
            bias[i] = (zi[0] * w[W_N] + zi[1] * w[W_N + 1] + zi[2] * w[W_N + 2]
                       if P2[i, TYPE] == 0.0 else
                       zi[0] * w[W_F] + zi[1] * w[W_F + 1] + zi[2] * w[W_F + 2])
        if p < 0:
            continue
        wp = Wk[p]
        if need_rates:  # N_p += N_i + (p_i - p_p) x F_i ; F_p += F_i
            for a in range(3):
                d[a] = w[W_P + a] - wp[W_P + a]
            _cross(d, w[W_F:W_F + 3], t)
            for a in range(3):
                wp[W_N + a] += w[W_N + a] + t[a]
                wp[W_F + a] += w[W_F + a]
        if need_M:
            wp[W_MASS] += w[W_MASS]
            for a in range(3):
                wp[W_H + a] += w[W_H + a]
            for a in range(9):
                wp[W_I + a] += w[W_I + a]
    if not need_M:
        return
    # M_ij = S_i^T I^c_i S_j for j an ancestor of i (or i itself): S = (z, p x z) revolute,
    # (0, z) prismatic; I^c (omega, v_O) = (I^O omega + h x v_O, m v_O + omega x h)
    for i in range(n):
        for k in range(n):
            M[i, k] = 0.0
    H, L, v = S[13, 3:6], S[13, 6:9], S[14, :3]
    for i in range(n):
        w = Wk[i]
        j = i
        while j >= 0:
            wj = Wk[j]
            zj = wj[W_Z:W_Z + 3]
            if P2[j, TYPE] == 0.0:
                _cross(wj[W_P:W_P + 3], zj, v)
                for a in range(3):
                    t[a] = zj[a]
            else:
                for a in range(3):
                    v[a], t[a] = zj[a], 0.0
            _cross(w[W_H:W_H + 3], v, H)  # H = I^O omega + h x v
            _cross(t, w[W_H:W_H + 3], L)  # L = m v + omega x h
            for a in range(3):
                H[a] += (w[W_I + 3 * a] * t[0] + w[W_I + 3 * a + 1] * t[1]
                         + w[W_I + 3 * a + 2] * t[2])
                L[a] += w[W_MASS] * v[a]
            zi = w[W_Z:W_Z + 3]
            if P2[i, TYPE] == 0.0:
                _cross(w[W_P:W_P + 3], zi, d)
                val = (zi[0] * H[0] + zi[1] * H[1] + zi[2] * H[2]
                       + d[0] * L[0] + d[1] * L[1] + d[2] * L[2])
            else:
                val = zi[0] * L[0] + zi[1] * L[1] + zi[2] * L[2]
            M[i, j] = val
            M[j, i] = val
            j = int(P2[j, PARENT])
        M[i, i] += P2[i, ARMATURE]


@kernel
def work_rows(n):
    """Rows of n floats of the work array T that :func:`tree_model` and :func:`tree_dynamics`
    take (the per-joint rows, the scratch vectors and the frame Jacobian)."""
    return WORK_COLUMNS + 6 + -(-SCRATCH_ROWS * 9 // n)


@kernel
def tree_model(q, P1, P2, y, J, M, need_M, T):
    """Compiled k(q), J(q) and (with ``need_M``) M(q) of one configuration into y, J, M; T a
    work array of at least :func:`work_rows` (n) rows of n."""
    _tree(q, q, P1, P2, y, J, M, y, y, need_M, np.False_, T)


@kernel
def tree_dynamics(q, qd, P1, P2, y, J, M, Jdq, bias, T):
    """Compiled :func:`tree_model` plus J'(q, q')q' and the bias C(q, q')q' + D(q)."""
    _tree(q, qd, P1, P2, y, J, M, Jdq, bias, np.True_, np.True_, T)


@njit(error_model="numpy")  # it allocates its work array: reference counted
def tree_terms(q, qd, P1, P2, y, J, M, Jdq, bias):
    """:func:`tree_dynamics` over a batch: q, qd (N, n) into y (N, m), J (N, m, n), M (N, n, n),
    Jdq (N, m), bias (N, n)."""
    n = q.shape[1]
    T = np.empty((work_rows(n), n))
    for k in range(q.shape[0]):
        _tree(q[k], qd[k], P1, P2, y[k], J[k], M[k], Jdq[k], bias[k], np.True_, np.True_, T)
