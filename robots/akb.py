"""The PUMA 560 reference model of Armstrong, Khatib and Burdick (1986), as a link table.

An independent source for the hand-written :class:`~ikgym.robots.Puma560`: its chain reproduces
the printed k(q), its potential the printed gravity terms (tests/test_robots.py), and the PUMA
study (``ikgym.benchmarks.studies.puma_coefficients``) rebuilds the inertia from it. Its bodies'
terms, in the printed model's terms (:func:`model_coefficients`), give the PUMA's model-mismatch
perturbation (:func:`perturbed_coefficients`, :mod:`~ikgym.robots.mismatch`).
"""

from __future__ import annotations

import numpy as np

from .puma560 import INERTIA_TERMS, PRINTED_GRAVITY, PRINTED_INERTIA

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


def akb_link_inertia(q, i: int, F=None):
    """The term of AKB link ``i`` (0-5) in M(q) of joints 1-4, m_i Jv^T Jv + Jw^T I_c Jw at its
    centre of mass (wrist joints 5, 6 locked at 0), shape (..., 4, 4); ``F``: akb_frames(q).

    >>> M = akb_link_inertia(np.array([0.3, 0.4, 0.5, 0.6]), 0)  # link 1: Izz about joint 1
    >>> float(M[0, 0]), float(np.abs(M).sum() - M[0, 0])
    (0.35, 0.0)
    """
    F = akb_frames(q) if F is None else F
    z = F[..., :4, :3, 2]  # joint axes z_1..z_4, (..., 4, 3)
    o = F[..., :4, :3, 3]
    R = F[..., i, :3, :3]
    pc = np.einsum("...ij,j->...i", R, AKB_COM[i]) + F[..., i, :3, 3]
    k = min(i + 1, 4)  # joints moving link i
    Jw = z[..., :k, :]  # angular Jacobian, transposed: (..., k, 3)
    Jv = np.cross(z[..., :k, :], pc[..., None, :] - o[..., :k, :])  # linear, transposed
    Ic = R @ np.diag(AKB_INERTIA[i]) @ np.swapaxes(R, -1, -2)
    M = np.zeros(q.shape[:-1] + (4, 4))
    M[..., :k, :k] = AKB_MASS[i] * Jv @ np.swapaxes(Jv, -1, -2) + Jw @ Ic @ np.swapaxes(Jw, -1, -2)
    return M


def akb_inertia(q):
    """M(q) of joints 1-4 from the AKB link parameters (wrist joints 5, 6 locked at 0, motor
    inertias J_m G^2 on the diagonal), shape (..., 4, 4).

    >>> M = akb_inertia(np.array([0.3, 0.4, 0.5, 0.6]))
    >>> M.shape, bool(np.allclose(M, M.T)), bool(np.all(np.linalg.eigvalsh(M) > 0))
    ((4, 4), True, True)
    """
    F = akb_frames(q)
    M = np.broadcast_to(np.diag(AKB_MOTOR), q.shape[:-1] + (4, 4)).copy()
    for i in range(6):
        M += akb_link_inertia(q, i, F)
    return M


def wrist_point_inertia(q, mass: float = 1.0):
    """M(q) of a point mass at the wrist centre (the origin of frame 4, the task point), m Jv^T Jv:
    joint 4 turns about an axis through it, so its row and column are zero; (..., 4, 4)."""
    F = akb_frames(q)
    z, o = F[..., :4, :3, 2], F[..., :4, :3, 3]
    Jv = np.cross(z, F[..., 3, None, :3, 3] - o)  # (..., 4, 3), joint 4's row zero
    return mass * Jv @ np.swapaxes(Jv, -1, -2)


def akb_potential(q, g: float = 9.81):
    """Gravitational potential V(q) = g sum_i m_i z_com_i of the AKB links, shape (...).

    >>> akb_potential(np.zeros((5, 4))).shape
    (5,)
    """
    F = akb_frames(q)
    z = [np.einsum("...ij,j->...i", F[..., i, :3, :3], AKB_COM[i])[..., 2] + F[..., i, 2, 3]
         for i in range(6)]
    return g * sum(m * zi for m, zi in zip(AKB_MASS, z, strict=True))


def akb_link_potential(q, i: int, g: float = 9.81):
    """Gravitational potential g m_i z_com_i of AKB link ``i`` alone, shape (...)."""
    F = akb_frames(q)
    z = np.einsum("...ij,j->...i", F[..., i, :3, :3], AKB_COM[i])[..., 2] + F[..., i, 2, 3]
    return g * AKB_MASS[i] * z


def wrist_point_potential(q, mass: float = 1.0, g: float = 9.81):
    """Gravitational potential g m z of a point mass at the wrist centre, shape (...)."""
    return g * mass * akb_frames(q)[..., 3, 2, 3]


#: the moving bodies of the 4-DOF model as AKB links: link 1, link 2, link 3 and the wrist (links
#: 4-6, one body while joints 5 and 6 are locked at 0)
AKB_BODIES = ((0,), (1,), (2,), (3, 4, 5))


def _design(q):
    """The values of the terms of Puma560's model at q: INERTIA_TERMS entry by entry, and the
    potential's terms (1, s2, c2, s23, c23)."""
    s2, c2, s3, c3 = np.sin(q[..., 1]), np.cos(q[..., 1]), np.sin(q[..., 2]), np.cos(q[..., 2])
    s23, c23 = np.sin(q[..., 1] + q[..., 2]), np.cos(q[..., 1] + q[..., 2])
    value = {"1": np.ones_like(s2), "c2^2": c2 * c2, "s23^2": s23 * s23, "c2 s23": c2 * s23,
             "s2 c2": s2 * c2, "s23 c23": s23 * c23, "c2 c23": c2 * c23, "s2": s2, "c2": c2,
             "s23": s23, "c23": c23, "s3": s3, "c3": c3}
    entries = [(ij, np.stack([value[t] for t in terms], -1)) for ij, terms in INERTIA_TERMS]
    return entries, np.stack([value[t] for t in ("1", "s2", "c2", "s23", "c23")], -1)


def model_coefficients(inertia_fn, potential_fn, points: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """The coefficients of :class:`~ikgym.robots.Puma560`'s model (21 of M in the order of
    INERTIA_TERMS, and g1..g4) closest to the inertia ``inertia_fn(q)`` and potential
    ``potential_fn(q)`` (functions of (N, 4) configurations): least squares on a grid of
    ``points``^3 configurations of (q2, q3, q4) over the torus (M and V do not depend on q1).
    Exact where the model's terms span the functions (links 1-3 and a point mass at the wrist
    centre; not the wrist body, whose link 5 adds a q4-dependent term); the entries M14, M24,
    M34, zero in the model, are not fitted.

    >>> inertia, gravity = model_coefficients(lambda q: akb_link_inertia(q, 0),
    ...                                       lambda q: akb_link_potential(q, 0))
    >>> float(inertia[0].round(12)), float(np.abs(inertia[1:]).max().round(12))
    (0.35, 0.0)
    >>> float(np.abs(gravity).max())
    0.0
    """
    grid = np.linspace(-np.pi, np.pi, points, endpoint=False)
    q = np.zeros((points**3, 4))
    q[:, 1], q[:, 2], q[:, 3] = (g.ravel() for g in np.meshgrid(grid, grid, grid, indexing="ij"))
    entries, potential_terms = _design(q)
    M = inertia_fn(q)
    inertia = np.concatenate([np.linalg.lstsq(A, M[:, i, j], rcond=None)[0]
                              for (i, j), A in entries])
    v = np.linalg.lstsq(potential_terms, potential_fn(q), rcond=None)[0]
    # V = v0 + v1 s2 + v2 c2 + v3 s23 + v4 c23: D2 = v1 c2 - v4 s23 - v2 s2 + v3 c23
    return inertia, np.array([v[1], -v[4], -v[2], v[3]])


def perturbed_coefficients(scale, payload: float) -> tuple[np.ndarray, np.ndarray]:
    """Puma560's printed coefficients perturbed as if the AKB bodies' masses and inertias
    (:data:`AKB_BODIES`, motor inertias excluded) were scaled by ``scale`` (one factor a body)
    and a point mass ``payload`` [kg] sat at the wrist centre: printed + sum_b (s_b - 1) c_b +
    payload c_point, with c_b the model coefficients of body b's terms
    (:func:`model_coefficients`); (21 inertia, 4 gravity coefficients).

    >>> inertia, gravity = perturbed_coefficients((1.0, 1.0, 1.0, 1.0), 0.0)
    >>> bool(np.allclose(inertia, PRINTED_INERTIA, rtol=0, atol=1e-14))
    True
    """
    inertia, gravity = np.array(PRINTED_INERTIA), np.array(PRINTED_GRAVITY)
    for s_b, links in zip(scale, AKB_BODIES, strict=True):
        c_M, c_D = model_coefficients(lambda q, L=links: sum(akb_link_inertia(q, i) for i in L),
                                      lambda q, L=links: sum(akb_link_potential(q, i) for i in L))
        inertia, gravity = inertia + (s_b - 1.0) * c_M, gravity + (s_b - 1.0) * c_D
    c_M, c_D = model_coefficients(wrist_point_inertia, wrist_point_potential)
    return inertia + payload * c_M, gravity + payload * c_D
