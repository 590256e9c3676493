"""The paper's 4-DOF sub-manipulator of the PUMA 560 (Section 5.1)."""

from __future__ import annotations

import numpy as np

from .base import Manipulator

# Printed kinematics: shoulder offset and the reach r(q2, q3) in the arm plane [m].
D_OFFSET = 0.1501
A2, A3, D4 = 0.4318, 0.0203, 0.4331

# Armstrong, Khatib and Burdick (1986) gravity constants [N m]: g1 C2 + g2 S23 + g3 S2 + g4 C23.
G1, G2, G3, G4 = -37.2, -8.44, 1.02, 0.249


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

    >>> puma = Puma560()
    >>> puma.n, puma.m, puma.s
    (4, 3, 1)
    >>> puma.forward([0.0, 0.0, 0.0, 0.0])  # r = a2 - a3 at q = 0; phi = q4
    array([0.4115, 0.1501, 0.    ])
    >>> float(puma.inertia([0.0, 0.0, 0.0, 0.0])[3, 3])  # joint 4 decoupled
    0.2
    """

    n, m = 4, 3

    def __repr__(self) -> str:
        return "Puma560()"

    def compiled_model(self) -> tuple[int, tuple]:
        """(kind, parameters) for the compiled inner loops (:func:`~.compiled.puma_model`,
        :func:`~.compiled.puma_dynamics`, kind 1): the printed model is fixed, so the
        parameters are placeholders.

        >>> Puma560().compiled_model()[0]
        1
        """
        return 1, (np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))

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
        M = np.zeros(q.shape[:-1] + (4, 4))
        M[..., 0, 0] = 2.57 + 1.38 * c2**2 + 0.3 * s23**2 + 0.744 * c2 * s23
        M[..., 0, 1] = M[..., 1, 0] = 0.69 * s2 - 0.134 * c23 + 0.0238 * c2
        M[..., 0, 2] = M[..., 2, 0] = -0.134 * c23 - 0.00397 * s23
        M[..., 1, 1] = 6.79 + 0.744 * s3
        M[..., 1, 2] = M[..., 2, 1] = 0.333 + 0.372 * s3 - 0.011 * c3
        M[..., 2, 2] = 1.16
        M[..., 3, 3] = 0.2
        return M

    def _inertia_derivative(self, q):
        _, _, s2, c2, s3, c3, s23, c23 = self._trig(q)
        dM = np.zeros(q.shape[:-1] + (4, 4, 4))
        # d/dq2 and d/dq3 of M11
        dM[..., 0, 0, 1] = (-2.76 * s2 * c2 + 0.6 * s23 * c23
                            + 0.744 * (-s2 * s23 + c2 * c23))
        dM[..., 0, 0, 2] = 0.6 * s23 * c23 + 0.744 * c2 * c23
        # M12
        d12_2 = 0.69 * c2 + 0.134 * s23 - 0.0238 * s2
        d12_3 = 0.134 * s23
        # M13
        d13 = 0.134 * s23 - 0.00397 * c23
        for i, j, r, val in ((0, 1, 1, d12_2), (0, 1, 2, d12_3), (0, 2, 1, d13), (0, 2, 2, d13)):
            dM[..., i, j, r] = dM[..., j, i, r] = val
        dM[..., 1, 1, 2] = 0.744 * c3
        dM[..., 1, 2, 2] = dM[..., 2, 1, 2] = 0.372 * c3 + 0.011 * s3
        return dM

    def _gravity(self, q):
        _, _, s2, c2, _, _, s23, c23 = self._trig(q)
        z = np.zeros_like(s2)
        d3 = G2 * s23 + G4 * c23
        return np.stack([z, G1 * c2 + G3 * s2 + d3, d3, z], axis=-1)
