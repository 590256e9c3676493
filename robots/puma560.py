"""The paper's 4-DOF sub-manipulator of the PUMA 560 (Section 5.1)."""

from __future__ import annotations

import numpy as np

from .base import Manipulator
from .validation import finite_array, shown

# Printed kinematics: shoulder offset and the reach r(q2, q3) in the arm plane [m].
D_OFFSET = 0.1501
A2, A3, D4 = 0.4318, 0.0203, 0.4331

# Armstrong, Khatib and Burdick (1986) gravity constants [N m]: g1 C2 + g2 S23 + g3 S2 + g4 C23.
G1, G2, G3, G4 = -37.2, -8.44, 1.02, 0.249

#: the terms of the inertia matrix, entry by entry: M_ij(q) = sum_k a_k t_k(q) over the
#: coefficients a_k of the entry, in this order (s23 = sin(q2 + q3), c23 = cos(q2 + q3));
#: the other entries are zero (joint 4 dynamically decoupled) or follow by symmetry
INERTIA_TERMS = (
    ((0, 0), ("1", "c2^2", "s23^2", "c2 s23", "s2 c2", "s23 c23", "c2 c23")),
    ((0, 1), ("s2", "c23", "c2", "s23")),
    ((0, 2), ("c23", "s23")),
    ((1, 1), ("1", "s3", "c3")),
    ((1, 2), ("1", "s3", "c3")),
    ((2, 2), ("1",)),
    ((3, 3), ("1",)),
)
#: how many inertia coefficients the model takes (21)
INERTIA_SIZE = sum(len(terms) for _, terms in INERTIA_TERMS)
#: the printed inertia matrix (Armstrong, Khatib and Burdick 1986, as the paper prints it) in
#: the order of INERTIA_TERMS [kg m^2]; the terms the paper drops have coefficient 0
PRINTED_INERTIA = (2.57, 1.38, 0.3, 0.744, 0.0, 0.0, 0.0,
                   0.69, -0.134, 0.0238, 0.0,
                   -0.134, -0.00397,
                   6.79, 0.744, 0.0,
                   0.333, 0.372, -0.011,
                   1.16,
                   0.2)
#: the printed gravity constants (g1, g2, g3, g4) [N m]
PRINTED_GRAVITY = (G1, G2, G3, G4)


class Puma560(Manipulator):
    """Joints 1-4 of the PUMA 560 with the task (x, y, phi): the XY position of the end-effector
    and the rotation q4 about the z4 axis (n = 4, m = 3, s = 1), exactly as printed in the paper:

    .. math::
        r &= s_2 (0.4331 c_3 + 0.0203 s_3) + c_2 (0.4318 - 0.0203 c_3 + 0.4331 s_3) \\\\
        k(q) &= (-0.1501 s_1 + c_1 r,\\; 0.1501 c_1 + s_1 r,\\; q_4).

    Inertia matrix: the paper's (taken from Armstrong, Khatib and Burdick, "The explicit dynamic
    model and inertial parameters of the PUMA 560 arm", ICRA 1986), in kg m^2, motor inertias
    included. Joint 4 is dynamically decoupled (M_i4 = 0, M44 = 0.2).

    Gravity, from the same source, as the torque D(q) = dV/dq that appears on the left of
    M q'' + C q' + D = Gamma (so Gamma = D holds the arm still):

    .. math::
        D_2 = g_1 c_2 + g_2 s_{23} + g_3 s_2 + g_4 c_{23}, \\quad
        D_3 = g_2 s_{23} + g_4 c_{23}, \\quad D_1 = D_4 = 0,

    with g1 = -37.2, g2 = -8.44, g3 = 1.02, g4 = 0.249 N m. The source's wrist term
    (g5 = -0.028 N m, through joints 5 and 6) is outside the sub-manipulator and is dropped.

    The dynamics are data: ``inertia`` gives the 21 coefficients of the terms of M(q) listed in
    :data:`INERTIA_TERMS` (the printed matrix's and the terms of the same form it drops, such as
    s2 c2 in M11 or c3 in M22), ``gravity`` the constants (g1, g2, g3, g4); the defaults are
    the printed model (:data:`PRINTED_INERTIA`, :data:`PRINTED_GRAVITY`). The kinematics are
    the same for every set of coefficients. ``make_robot("puma560-mismatch")`` is such a model
    (:mod:`ikgym.robots.mismatch`).

    >>> puma = Puma560()
    >>> puma.n, puma.m, puma.s
    (4, 3, 1)
    >>> puma.forward([0.0, 0.0, 0.0, 0.0])  # r = a2 - a3 at q = 0; phi = q4
    array([0.4115, 0.1501, 0.    ])
    >>> float(puma.inertia([0.0, 0.0, 0.0, 0.0])[3, 3])  # joint 4 decoupled
    0.2
    """

    n, m = 4, 3
    #: the coefficients of M(q), in the order of INERTIA_TERMS (class defaults: the printed)
    inertia_coefficients: tuple[float, ...] = PRINTED_INERTIA
    #: the gravity constants (g1, g2, g3, g4) [N m]
    gravity_coefficients: tuple[float, ...] = PRINTED_GRAVITY

    def __init__(self, inertia=None, gravity=None):
        if inertia is not None:
            self.inertia_coefficients = _coefficients(inertia, "inertia", INERTIA_SIZE)
        if gravity is not None:
            self.gravity_coefficients = _coefficients(gravity, "gravity", 4)
        if self.inertia_coefficients != PRINTED_INERTIA:
            _check_positive_definite(self)

    @property
    def printed(self) -> bool:
        """Whether this is the printed model (its inertia and gravity coefficients).

        >>> Puma560().printed, Puma560(gravity=(-37.2, -8.44, 1.02, 0.0)).printed
        (True, False)
        """
        return (self.inertia_coefficients == PRINTED_INERTIA
                and self.gravity_coefficients == PRINTED_GRAVITY)

    def __repr__(self) -> str:
        parts = [] if self.inertia_coefficients == PRINTED_INERTIA else [
            f"inertia={list(self.inertia_coefficients)}"]
        if self.gravity_coefficients != PRINTED_GRAVITY:
            parts.append(f"gravity={list(self.gravity_coefficients)}")
        return f"Puma560({', '.join(parts)})"

    def compiled_model(self) -> tuple[int, tuple]:
        """(kind, parameters) for the compiled inner loops (:func:`~.compiled.puma_model`,
        :func:`~.compiled.puma_dynamics`, kind 1): the inertia coefficients followed by the
        gravity constants as the first parameter (25 numbers), placeholders for the others.

        >>> kind, (P, *_) = Puma560().compiled_model()
        >>> kind, P.shape
        (1, (25,))
        """
        P = np.array(self.inertia_coefficients + self.gravity_coefficients, dtype=np.float64)
        return 1, (P, np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))

    @staticmethod
    def _trig(q):
        q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
        return (np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), np.sin(q3), np.cos(q3),
                np.sin(q2 + q3), np.cos(q2 + q3))

    def _reach(self, q):
        """r and its partial derivatives up to second order in (q2, q3)."""
        q2, q3 = q[..., 1], q[..., 2]
        s2, c2, s23, c23 = np.sin(q2), np.cos(q2), np.sin(q2 + q3), np.cos(q2 + q3)
        # r = A2 c2 + D4 s23 - A3 c23 (the printed expression, regrouped)
        r = A2 * c2 + D4 * s23 - A3 * c23
        r2 = -A2 * s2 + D4 * c23 + A3 * s23
        r3 = D4 * c23 + A3 * s23
        r22 = -A2 * c2 - D4 * s23 + A3 * c23
        r23 = -D4 * s23 + A3 * c23
        return r, r2, r3, r22, r23, r23  # r33 = r23

    def reaches(self, y) -> bool:
        """Whether (x, y, phi) is reachable: ``D <= |(x, y)| <= sqrt(D^2 + r_max^2)``,
        r_max = a2 + sqrt(d4^2 + a3^2); phi = q4 is free.

        >>> Puma560().reaches([0.4, 0.2, 1.0]), Puma560().reaches([0.0, 0.1, 0.0])
        (True, False)
        """
        y = np.asarray(y, dtype=float)
        if y.shape != (3,) or not np.all(np.isfinite(y)):
            raise ValueError(f"y must be 3 finite numbers (x, y, phi), got {y!r}")
        r_max = A2 + np.hypot(D4, A3)
        return bool(D_OFFSET <= np.hypot(y[0], y[1]) <= np.hypot(D_OFFSET, r_max))

    def skeleton(self, q) -> np.ndarray:
        """Base, shoulder offset, elbow and wrist centre in 3-D, shape ``(..., 4, 3)``.

        x and y are the printed kinematics; the height z = -a2 s2 + d4 c23 + a3 s23 is the
        matching in-plane coordinate (for drawing: the paper's task has no z).

        >>> Puma560().skeleton([0.0, 0.0, 0.0, 0.0]).shape
        (4, 3)
        """
        q = self._q(q)
        s1, c1, s2, c2, _, _, s23, c23 = self._trig(q)
        r = self._reach(q)[0]
        z0 = np.zeros_like(s1)
        offset = np.stack([-D_OFFSET * s1, D_OFFSET * c1, z0], axis=-1)
        radial = np.stack([c1, s1, z0], axis=-1)
        up = np.array([0.0, 0.0, 1.0])
        elbow = offset + radial * (A2 * c2)[..., None] + up * (-A2 * s2)[..., None]
        z_w = -A2 * s2 + D4 * c23 + A3 * s23
        wrist = offset + radial * r[..., None] + up * z_w[..., None]
        return np.stack([np.zeros_like(offset), offset, elbow, wrist], axis=-2)

    def _forward(self, q):
        s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
        r = self._reach(q)[0]
        return np.stack([-D_OFFSET * s1 + c1 * r, D_OFFSET * c1 + s1 * r, q[..., 3]], axis=-1)

    def _jacobian(self, q):
        s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
        r, r2, r3, *_ = self._reach(q)
        z = np.zeros_like(s1)
        return np.stack([
            np.stack([-D_OFFSET * c1 - s1 * r, c1 * r2, c1 * r3, z], axis=-1),
            np.stack([-D_OFFSET * s1 + c1 * r, s1 * r2, s1 * r3, z], axis=-1),
            np.stack([z, z, z, z + 1.0], axis=-1),
        ], axis=-2)

    def _jacobian_derivative(self, q):
        s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
        r, r2, r3, r22, r23, r33 = self._reach(q)
        dJ = np.zeros(q.shape[:-1] + (3, 4, 4))
        # x = -d s1 + c1 r ; y = d c1 + s1 r ; partials of J columns 1..3 w.r.t. q1..q3
        dJ[..., 0, 0, 0] = D_OFFSET * s1 - c1 * r
        dJ[..., 1, 0, 0] = -D_OFFSET * c1 - s1 * r
        for k, rk in ((1, r2), (2, r3)):
            dJ[..., 0, 0, k] = dJ[..., 0, k, 0] = -s1 * rk
            dJ[..., 1, 0, k] = dJ[..., 1, k, 0] = c1 * rk
        for (k, j), rkj in {(1, 1): r22, (1, 2): r23, (2, 1): r23, (2, 2): r33}.items():
            dJ[..., 0, k, j] = c1 * rkj
            dJ[..., 1, k, j] = s1 * rkj
        return dJ

    def _inertia(self, q):
        _, _, s2, c2, s3, c3, s23, c23 = self._trig(q)
        a = self.inertia_coefficients  # in the order of INERTIA_TERMS
        M = np.zeros(q.shape[:-1] + (4, 4))
        M[..., 0, 0] = (a[0] + a[1] * c2**2 + a[2] * s23**2 + a[3] * c2 * s23
                        + a[4] * s2 * c2 + a[5] * s23 * c23 + a[6] * c2 * c23)
        M[..., 0, 1] = M[..., 1, 0] = a[7] * s2 + a[8] * c23 + a[9] * c2 + a[10] * s23
        M[..., 0, 2] = M[..., 2, 0] = a[11] * c23 + a[12] * s23
        M[..., 1, 1] = a[13] + a[14] * s3 + a[15] * c3
        M[..., 1, 2] = M[..., 2, 1] = a[16] + a[17] * s3 + a[18] * c3
        M[..., 2, 2] = a[19]
        M[..., 3, 3] = a[20]
        return M

    def _inertia_derivative(self, q):
        _, _, s2, c2, s3, c3, s23, c23 = self._trig(q)
        a = self.inertia_coefficients
        dM = np.zeros(q.shape[:-1] + (4, 4, 4))
        # d/dq2 and d/dq3 of M11
        dM[..., 0, 0, 1] = (-2.0 * a[1] * s2 * c2 + 2.0 * a[2] * s23 * c23
                            + a[3] * (-s2 * s23 + c2 * c23) + a[4] * (c2 * c2 - s2 * s2)
                            + a[5] * (c23 * c23 - s23 * s23) + a[6] * (-s2 * c23 - c2 * s23))
        dM[..., 0, 0, 2] = (2.0 * a[2] * s23 * c23 + a[3] * c2 * c23
                            + a[5] * (c23 * c23 - s23 * s23) - a[6] * c2 * s23)
        # M12
        d12_2 = a[7] * c2 - a[8] * s23 - a[9] * s2 + a[10] * c23
        d12_3 = -a[8] * s23 + a[10] * c23
        # M13
        d13 = -a[11] * s23 + a[12] * c23
        for i, j, r, val in ((0, 1, 1, d12_2), (0, 1, 2, d12_3), (0, 2, 1, d13), (0, 2, 2, d13)):
            dM[..., i, j, r] = dM[..., j, i, r] = val
        dM[..., 1, 1, 2] = a[14] * c3 - a[15] * s3
        dM[..., 1, 2, 2] = dM[..., 2, 1, 2] = a[17] * c3 - a[18] * s3
        return dM

    def _gravity(self, q):
        _, _, s2, c2, _, _, s23, c23 = self._trig(q)
        g1, g2, g3, g4 = self.gravity_coefficients
        z = np.zeros_like(s2)
        d3 = g2 * s23 + g4 * c23
        return np.stack([z, g1 * c2 + g3 * s2 + d3, d3, z], axis=-1)


def _coefficients(values, name: str, size: int) -> tuple[float, ...]:
    """``values`` as a tuple of ``size`` finite floats (a ValueError that names it otherwise)."""
    arr = finite_array(values, name)
    if arr.shape != (size,):
        raise ValueError(f"{name} must be {size} coefficients, got {shown(values)}")
    return tuple(float(x) for x in arr)


def _check_positive_definite(robot: Puma560, points: int = 24) -> None:
    """ValueError unless M(q) is positive definite on a grid of (q2, q3) (M depends on them
    alone, 2 pi-periodically); symmetric it is by construction."""
    grid = np.linspace(-np.pi, np.pi, points, endpoint=False)
    q = np.zeros((points, points, 4))
    q[..., 1], q[..., 2] = np.meshgrid(grid, grid, indexing="ij")
    smallest = np.linalg.eigvalsh(robot.inertia(q))[..., 0]
    if not np.all(smallest > 0):
        i = np.unravel_index(np.argmin(smallest), smallest.shape)
        raise ValueError(f"inertia coefficients give an M(q) that is not positive definite "
                         f"(smallest eigenvalue {smallest[i]:.3g} at q = {q[i].tolist()})")
