"""The compiled models of every robot kind behind one call, for the inner loops that take the
robot as a run-time argument (``kind, parameters = robot.compiled_model()``): kind 0 the
planar arms (:func:`planar_model`), 1 the PUMA 560 (:func:`puma_model`), 2 the URDF arms'
kinematic tree (:func:`~.tree.tree_model`). The planar and PUMA kernels are the formulas of
:class:`~.planar.PlanarArm` and :class:`~.puma560.Puma560`, here apart from the classes so that
a model (and the env's numpy path) loads without numba. Their dynamics are data (the planar
arms' inertia tensors, the PUMA's 21 inertia and 4 gravity coefficients): arms of one kind with
other masses, payloads or coefficients run the same compiled code. The env kernels call
:func:`family_model` and :func:`family_dynamics`, which fix at compile time whether the kernel
runs the tree or the closed-form arms."""

from __future__ import annotations

import numpy as np

from .base import TREE
from .inner import compile_time_choice, constant, inlined, kernel
from .puma560 import A2, A3, D4, D_OFFSET
from .tree import tree_dynamics, tree_model


@kernel
def planar_model(q, lengths, B2, rot, y, J, M, need_M, T):
    """Compiled k(q), J(q) and (with ``need_M``) M(q) of one configuration, into y, J, M: the
    formulas of :class:`~.planar.PlanarArm` (column k of J = sum_{j >= k} l_j u_perp(theta_j);
    M_kl = sum_{j j'} B[j j', k l] l_j l_j' cos(theta_j - theta_j') + I_kl). T: work array
    (n + 1, n)."""
    n = q.shape[0]
    th = 0.0
    for j in range(n):
        th += q[j]
        T[0, j] = th
    sx, sy = 0.0, 0.0
    for k in range(n - 1, -1, -1):
        sx += lengths[k] * np.cos(T[0, k])
        sy += lengths[k] * np.sin(T[0, k])
        J[0, k], J[1, k] = -sy, sx
    y[0], y[1] = sx, sy
    if need_M:
        for j in range(n):
            for jj in range(n):
                T[1 + j, jj] = lengths[j] * lengths[jj] * np.cos(T[0, j] - T[0, jj])
        for k in range(n):
            for l_ in range(n):
                s = 0.0
                for j in range(n):
                    for jj in range(n):
                        s += T[1 + j, jj] * B2[j * n + jj, k * n + l_]
                M[k, l_] = s + rot[k, l_]


@kernel
def planar_dynamics(q, qd, lengths, B2, rot, gG, y, J, M, Jdq, bias, T):
    """Compiled :func:`planar_model` plus J'q' and the bias C(q, q')q' + D(q), from the angles
    theta_j and rates w_j = theta_j' of the links (s_jj' = l_j l_j' sin(theta_j - theta_j')):

    J'q' = -sum_j l_j u(theta_j) w_j^2,
    (C q')_k = -sum_{jj'} s_jj' (w_j - w_j') sum_l B[jj', kl] q'_l
               + 1/2 sum_{jj'} s_jj' (q'^T B[jj'] q') ([k <= j] - [k <= j']),
    D_k = sum_j gG_jk l_j cos theta_j.  T: work array (2n + 2, n)."""
    n = q.shape[0]
    planar_model(q, lengths, B2, rot, y, J, M, np.True_, T)  # T[0]: theta
    w = 0.0
    for j in range(n):
        w += qd[j]
        T[n + 1, j] = w
    Jdq[0], Jdq[1] = 0.0, 0.0
    for j in range(n):
        c, s_ = lengths[j] * np.cos(T[0, j]), lengths[j] * np.sin(T[0, j])
        Jdq[0] -= c * T[n + 1, j] ** 2
        Jdq[1] -= s_ * T[n + 1, j] ** 2
    for k in range(n):
        acc = 0.0
        for j in range(n):
            acc += gG[j, k] * lengths[j] * np.cos(T[0, j])
        bias[k] = acc
    for j in range(n):
        for jj in range(n):
            if j == jj:
                continue
            sjj = lengths[j] * lengths[jj] * np.sin(T[0, j] - T[0, jj])
            dw = T[n + 1, j] - T[n + 1, jj]
            row = j * n + jj
            quad = 0.0
            for l_ in range(n):
                for r in range(n):
                    quad += B2[row, l_ * n + r] * qd[l_] * qd[r]
            for k in range(n):
                acc = 0.0
                for l_ in range(n):
                    acc += B2[row, k * n + l_] * qd[l_]
                bias[k] -= sjj * dw * acc
                bias[k] += 0.5 * sjj * quad * ((1.0 if k <= j else 0.0)
                                               - (1.0 if k <= jj else 0.0))


@kernel
def _puma_terms(q):
    """The sines and cosines of one configuration and the arm's reach r with its partials
    r2 = dr/dq2, r3 = dr/dq3, which puma_model and puma_dynamics both start from."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s2, c2 = np.sin(q[1]), np.cos(q[1])
    s3, c3 = np.sin(q[2]), np.cos(q[2])
    s23, c23 = np.sin(q[1] + q[2]), np.cos(q[1] + q[2])
    r = A2 * c2 + D4 * s23 - A3 * c23
    r2 = -A2 * s2 + D4 * c23 + A3 * s23
    r3 = D4 * c23 + A3 * s23
    return s1, c1, s2, c2, s3, c3, s23, c23, r, r2, r3


@kernel
def _puma_inertia(P, s2, c2, s3, c3, s23, c23, M):
    """M(q) from the coefficients P (in the order of :data:`~.puma560.INERTIA_TERMS`)."""
    M[:, :] = 0.0
    M[0, 0] = (P[0] + P[1] * c2**2 + P[2] * s23**2 + P[3] * c2 * s23
               + P[4] * s2 * c2 + P[5] * s23 * c23 + P[6] * c2 * c23)
    M[0, 1] = M[1, 0] = P[7] * s2 + P[8] * c23 + P[9] * c2 + P[10] * s23
    M[0, 2] = M[2, 0] = P[11] * c23 + P[12] * s23
    M[1, 1] = P[13] + P[14] * s3 + P[15] * c3
    M[1, 2] = M[2, 1] = P[16] + P[17] * s3 + P[18] * c3
    M[2, 2] = P[19]
    M[3, 3] = P[20]


@kernel
def puma_model(q, P, y, J, M, need_M):
    """Compiled k(q), J(q) and (with ``need_M``) M(q) of one configuration: the formulas of
    :class:`~.puma560.Puma560`, P its ``compiled_model()`` coefficients (21 of M, then g1..g4)."""
    s1, c1, s2, c2, s3, c3, s23, c23, r, r2, r3 = _puma_terms(q)
    y[0], y[1], y[2] = -D_OFFSET * s1 + c1 * r, D_OFFSET * c1 + s1 * r, q[3]
    J[:, :] = 0.0
    J[0, 0], J[0, 1], J[0, 2] = -D_OFFSET * c1 - s1 * r, c1 * r2, c1 * r3
    J[1, 0], J[1, 1], J[1, 2] = -D_OFFSET * s1 + c1 * r, s1 * r2, s1 * r3
    J[2, 3] = 1.0
    if need_M:
        _puma_inertia(P, s2, c2, s3, c3, s23, c23, M)


@kernel
def puma_dynamics(q, qd, P, y, J, M, Jdq, bias, T):
    """Compiled :func:`puma_model` plus J'q' = sum_jr dJ_ij/dq_r q'_j q'_r and the bias
    C(q, q')q' + D(q), (C q')_k = sum_lr (d_r M_kl - 1/2 d_k M_lr) q'_l q'_r: the formulas of
    :class:`~.puma560.Puma560` (its ``_jacobian_derivative``, ``_inertia_derivative`` and
    ``_gravity``) with the coefficients P. T: a work array of at least 64 floats
    (C-contiguous)."""
    puma_model(q, P, y, J, M, np.True_)
    s1, c1, s2, c2, s3, c3, s23, c23, r, r2, r3 = _puma_terms(q)
    r22 = -A2 * c2 - D4 * s23 + A3 * c23
    r23 = -D4 * s23 + A3 * c23
    w1, w2, w3 = qd[0], qd[1], qd[2]
    # x = -d s1 + c1 r, y = d c1 + s1 r: second derivatives along q' (r33 = r23)
    rr = r22 * w2 * w2 + 2.0 * r23 * w2 * w3 + r23 * w3 * w3  # sum r_kj w_k w_j
    rd = r2 * w2 + r3 * w3
    Jdq[0] = (D_OFFSET * s1 - c1 * r) * w1 * w1 - 2.0 * s1 * rd * w1 + c1 * rr
    Jdq[1] = (-D_OFFSET * c1 - s1 * r) * w1 * w1 + 2.0 * c1 * rd * w1 + s1 * rr
    Jdq[2] = 0.0
    dM = T.reshape(T.size)[:64].reshape((4, 4, 4))
    dM[:, :, :] = 0.0
    dM[0, 0, 1] = (-2.0 * P[1] * s2 * c2 + 2.0 * P[2] * s23 * c23
                   + P[3] * (-s2 * s23 + c2 * c23) + P[4] * (c2 * c2 - s2 * s2)
                   + P[5] * (c23 * c23 - s23 * s23) + P[6] * (-s2 * c23 - c2 * s23))
    dM[0, 0, 2] = (2.0 * P[2] * s23 * c23 + P[3] * c2 * c23
                   + P[5] * (c23 * c23 - s23 * s23) - P[6] * c2 * s23)
    d13 = -P[11] * s23 + P[12] * c23
    dM[0, 1, 1] = dM[1, 0, 1] = P[7] * c2 - P[8] * s23 - P[9] * s2 + P[10] * c23
    dM[0, 1, 2] = dM[1, 0, 2] = -P[8] * s23 + P[10] * c23
    dM[0, 2, 1] = dM[2, 0, 1] = d13
    dM[0, 2, 2] = dM[2, 0, 2] = d13
    dM[1, 1, 2] = P[14] * c3 - P[15] * s3
    dM[1, 2, 2] = dM[2, 1, 2] = P[17] * c3 - P[18] * s3
    g1, g2, g3, g4 = P[21], P[22], P[23], P[24]
    d3 = g2 * s23 + g4 * c23
    bias[0], bias[1], bias[2], bias[3] = 0.0, g1 * c2 + g3 * s2 + d3, d3, 0.0
    for k in range(4):
        acc = 0.0
        for l_ in range(4):
            for r_ in range(4):
                acc += (dM[k, l_, r_] - 0.5 * dM[l_, r_, k]) * qd[l_] * qd[r_]
        bias[k] += acc


@inlined
def closed_form_model(kind, q, P1, P2, P3, y, J, M, need_M, T):
    """y = k(q), J(q) and, if ``need_M``, M(q) of the planar arms (kind 0) or the PUMA (1)."""
    if kind == 0:
        planar_model(q, P1, P2, P3, y, J, M, need_M, T)
    else:
        puma_model(q, P1, y, J, M, need_M)


@inlined
def closed_form_dynamics(kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T):
    """:func:`closed_form_model` with M, J'q' and the bias C(q, q')q' + D(q)."""
    if kind == 0:
        planar_dynamics(q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T)
    else:
        puma_dynamics(q, qd, P1, y, J, M, Jdq, bias, T)


@kernel
def model(kind, q, P1, P2, P3, y, J, M, need_M, T):
    """y = k(q), J(q) and, if ``need_M``, M(q) of the robot ``kind`` (T: its work rows)."""
    if kind == TREE:
        tree_model(q, P1, P2, y, J, M, need_M, T)
    else:
        closed_form_model(kind, q, P1, P2, P3, y, J, M, need_M, T)


def family_model(tree, kind, q, P1, P2, P3, y, J, M, need_M, T):
    """:func:`model` of one family, fixed when the kernel compiles: ``tree`` (a constant) picks
    :func:`~.tree.tree_model` or :func:`closed_form_model`, so an env kernel compiles the one
    family it runs (the tree is a quarter of the compile)."""
    raise TypeError("family_model runs in compiled kernels only; call model")


def family_dynamics(tree, kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T):
    """:func:`family_model` of :func:`closed_form_dynamics` and :func:`~.tree.tree_dynamics`."""
    raise TypeError("family_dynamics runs in compiled kernels only")


@compile_time_choice(family_model)
def _family_model(tree, kind, q, P1, P2, P3, y, J, M, need_M, T):
    if constant(tree, "tree"):
        return lambda tree, kind, q, P1, P2, P3, y, J, M, need_M, T: tree_model(
            q, P1, P2, y, J, M, need_M, T)
    return lambda tree, kind, q, P1, P2, P3, y, J, M, need_M, T: closed_form_model(
        kind, q, P1, P2, P3, y, J, M, need_M, T)


@compile_time_choice(family_dynamics)
def _family_dynamics(tree, kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T):
    if constant(tree, "tree"):
        return lambda tree, kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T: tree_dynamics(
            q, qd, P1, P2, y, J, M, Jdq, bias, T)
    return lambda tree, kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T: (
        closed_form_dynamics(kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T))
