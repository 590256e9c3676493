"""The PUMA 560 reference model of Armstrong, Khatib and Burdick (1986), as a link table.

An independent source for the hand-written :class:`~ikgym.robots.Puma560`: its chain reproduces
the printed k(q), its potential the printed gravity terms (tests/test_robots.py), and the PUMA
study (``ikgym.benchmarks.studies.puma_coefficients``) rebuilds the inertia from it.
"""

from __future__ import annotations

import numpy as np

# AKB link table in modified DH (alpha_{i-1}, a_{i-1}, d_i), masses, centres of mass in link
# frames, principal inertias about the centre of mass, motor inertias and gear ratios, as
# tabulated in Corke's Robotics Toolbox (puma560akb) after Armstrong, Khatib & Burdick (1986).
AKB_ALPHA = (0.0, -np.pi / 2, 0.0, np.pi / 2, -np.pi / 2, np.pi / 2)
AKB_A = (0.0, 0.0, 0.4318, -0.0203, 0.0, 0.0)
AKB_D = (0.0, 0.2435, -0.0934, 0.4331, 0.0, 0.0)
AKB_MASS = (0.0, 17.4, 4.8, 0.82, 0.34, 0.09)
AKB_COM = ((0, 0, 0), (0.068, 0.006, -0.016), (0, -0.070, 0.014), (0, 0, -0.019), (0, 0, 0),
           (0, 0, 0.032))
AKB_INERTIA = ((0, 0, 0.35), (0.13, 0.524, 0.539), (0.066, 0.0125, 0.066), (1.8e-3, 1.8e-3, 1.3e-3),
               (0.3e-3, 0.3e-3, 0.4e-3), (0.15e-3, 0.15e-3, 0.04e-3))
AKB_MOTOR = np.array([291e-6, 409e-6, 299e-6, 35e-6]) * np.array(
    [62.6111, 107.815, 53.7063, 76.0364]) ** 2


def akb_frames(q):
    """Link frames 1..6 of the AKB modified-DH chain at (q1..q4, q5 = q6 = 0): (..., 6, 4, 4).

    The wrist centre's x, y are the printed k(q) of :class:`~ikgym.robots.Puma560`:

    >>> from ikgym.robots import Puma560
    >>> q = np.array([0.3, 0.4, 0.5, 0.6])
    >>> bool(np.allclose(akb_frames(q)[3, :2, 3], Puma560().forward(q)[:2], atol=1e-15))
    True
    """
    theta = np.concatenate([q[..., :4], np.zeros(q.shape[:-1] + (2,))], axis=-1)
    T, out = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4)), []
    for i in range(6):
        ca, sa, a, d = np.cos(AKB_ALPHA[i]), np.sin(AKB_ALPHA[i]), AKB_A[i], AKB_D[i]
        ct, st = np.cos(theta[..., i]), np.sin(theta[..., i])
        z, one = np.zeros_like(ct), np.ones_like(ct)
        A = np.stack([np.stack([ct, -st, z, a * one], -1),
                      np.stack([st * ca, ct * ca, -sa * one, -sa * d * one], -1),
                      np.stack([st * sa, ct * sa, ca * one, ca * d * one], -1),
                      np.stack([z, z, z, one], -1)], -2)
        T = T @ A
        out.append(T)
    return np.stack(out, axis=-3)


def akb_inertia(q):
    """M(q) of joints 1-4 from the AKB link parameters (wrist joints 5, 6 locked at 0, motor
    inertias J_m G^2 on the diagonal), shape (..., 4, 4).

    >>> M = akb_inertia(np.array([0.3, 0.4, 0.5, 0.6]))
    >>> M.shape, bool(np.allclose(M, M.T)), bool(np.all(np.linalg.eigvalsh(M) > 0))
    ((4, 4), True, True)
    """
    F = akb_frames(q)
    M = np.broadcast_to(np.diag(AKB_MOTOR), q.shape[:-1] + (4, 4)).copy()
    z = F[..., :4, :3, 2]  # joint axes z_1..z_4, (..., 4, 3)
    o = F[..., :4, :3, 3]
    for i in range(6):
        R = F[..., i, :3, :3]
        pc = np.einsum("...ij,j->...i", R, AKB_COM[i]) + F[..., i, :3, 3]
        k = min(i + 1, 4)  # joints moving link i
        Jw = z[..., :k, :]  # angular Jacobian, transposed: (..., k, 3)
        Jv = np.cross(z[..., :k, :], pc[..., None, :] - o[..., :k, :])  # linear, transposed
        Ic = R @ np.diag(AKB_INERTIA[i]) @ np.swapaxes(R, -1, -2)
        M[..., :k, :k] += AKB_MASS[i] * Jv @ np.swapaxes(Jv, -1, -2) + Jw @ Ic @ np.swapaxes(
            Jw, -1, -2)
    return M


def akb_potential(q, g: float = 9.81):
    """Gravitational potential V(q) = g sum_i m_i z_com_i of the AKB links, shape (...).

    >>> akb_potential(np.zeros((5, 4))).shape
    (5,)
    """
    F = akb_frames(q)
    z = [np.einsum("...ij,j->...i", F[..., i, :3, :3], AKB_COM[i])[..., 2] + F[..., i, 2, 3]
         for i in range(6)]
    return g * sum(m * zi for m, zi in zip(AKB_MASS, z, strict=True))
