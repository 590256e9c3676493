"""Planar n-link arm of uniform rods in a vertical plane (the paper's 3R for n = 3), optionally
with a point-mass payload at the hand."""

from __future__ import annotations

import numpy as np

from .base import Manipulator
from .validation import finite_array, positive_vector, shown


class PlanarArm(Manipulator):
    """n revolute joints, link i a uniform rod of length l_i and mass m_i, gravity along -y.

    Joint angles are relative, so link i points along the absolute angle
    theta_i = q_1 + ... + q_i; the task is the end-effector position (m = 2),

    .. math:: k(q) = \\sum_i l_i (\\cos\\theta_i, \\sin\\theta_i).

    Link i's centre of mass sits at sum_{j<i} l_j u(theta_j) + l_i/2 u(theta_i) and its moment
    of inertia about it is m_i l_i^2 / 12. For n = 3 the inertia matrix is the paper's (Section
    5.1), including the entry M23 that the paper leaves out. ``payload`` (default 0) is a point
    mass [kg] at the hand, the end of link n (the task point): it adds to M and D as a body at
    k(q) with no rotational inertia, and leaves the kinematics alone.

    >>> arm = PlanarArm(lengths=(1.0, 0.5), masses=(2.0, 1.0))
    >>> arm, arm.n, arm.s
    (PlanarArm(lengths=[1.0, 0.5], masses=[2.0, 1.0], gravity=9.81), 2, 0)
    >>> print(np.round(arm.forward([np.pi / 2, 0.0]), 12) + 0.0)  # straight up
    [0.  1.5]
    """

    def __init__(self, lengths=(1.0, 1.0, 1.0), masses=(1.0, 1.0, 1.0), gravity: float = 9.81,
                 payload: float = 0.0):
        lengths = positive_vector(lengths, "lengths")
        if lengths.size < 2:
            raise ValueError(f"lengths must give at least 2 links, got {lengths.tolist()!r}")
        self.lengths = lengths
        self.masses = positive_vector(masses, "masses", lengths.size)
        g = finite_array(gravity, "gravity")
        if g.ndim != 0:
            raise ValueError(f"gravity must be a scalar, got {gravity!r}")
        self.g = float(g)
        p = finite_array(payload, "payload")
        if p.ndim != 0 or p < 0:
            raise ValueError(f"payload must be a mass >= 0 (kg), got {shown(payload)}")
        self.payload = float(p)
        self.n, self.m = lengths.size, 2
        n = self.n
        # S[j, r] = d theta_j / d q_r = [r <= j]
        self._S = np.tril(np.ones((n, n)))
        # A[i, j, k]: d(com_i)/dq_k = sum_j A[i, j, k] l_j u_perp(theta_j), A = a_ij [k <= j <= i]
        a = np.tril(np.ones((n, n))) - 0.5 * np.eye(n)  # a_ij = 1 (j < i), 1/2 (j = i)
        A = a[:, :, None] * self._S[None, :, :]
        # M_kl = sum_{j j'} B[j, j', k, l] l_j l_j' cos(theta_j - theta_j') + sum_i I_i S_ik S_il
        self._B = np.einsum("i,ijk,iJl->jJkl", self.masses, A, A)
        rot = self.masses * lengths**2 / 12.0
        self._I = np.einsum("i,ik,il->kl", rot, self._S, self._S)
        # D_k = g sum_j G[j, k] l_j cos(theta_j)
        self._G = np.einsum("i,ijk->jk", self.masses, A)
        if self.payload:  # a point mass at the tip: d(tip)/dq_k = sum_j S_jk l_j u_perp(theta_j)
            self._B = self._B + self.payload * np.einsum("jk,Jl->jJkl", self._S, self._S)
            self._G = self._G + self.payload * self._S

    def __repr__(self) -> str:
        payload = f", payload={self.payload}" if self.payload else ""
        return (
            f"PlanarArm(lengths={self.lengths.tolist()}, masses={self.masses.tolist()}, "
            f"gravity={self.g}{payload})"
        )

    def compiled_model(self) -> tuple[int, tuple]:
        """(kind, parameters) of this model for the compiled inner loops
        (:func:`~.compiled.planar_model`, :func:`~.compiled.planar_dynamics`, kind 0): the
        lengths, the flattened inertia tensor B, the rotational part I and g G (the gravity
        torque D_k = g sum_j G_jk l_j cos theta_j); a payload is in B and G.

        >>> kind, (lengths, B, I, gG) = PlanarArm().compiled_model()
        >>> kind, lengths.tolist(), B.shape, I.shape, gG.shape
        (0, [1.0, 1.0, 1.0], (9, 9), (3, 3), (3, 3))
        """
        n = self.n
        return 0, (self.lengths, np.ascontiguousarray(self._B.reshape(n * n, n * n)),
                   np.ascontiguousarray(self._I), self.g * self._G)

    def reaches(self, y) -> bool:
        """Whether the position y lies in the workspace (an annulus about the base).

        >>> arm = PlanarArm(lengths=(1.0, 0.5), masses=(1.0, 1.0))  # reaches 0.5 <= |y| <= 1.5
        >>> arm.reaches([0.4, 0.0]), arm.reaches([1.0, 1.0]), arm.reaches([1.6, 0.0])
        (False, True, False)
        """
        y = finite_array(y, "y", 2)
        total, longest = self.lengths.sum(), self.lengths.max()
        inner = max(0.0, 2 * longest - total)
        return bool(inner <= np.linalg.norm(y) <= total)

    def joint_positions(self, q) -> np.ndarray:
        """Base, joints and end-effector in the plane, shape ``(..., n + 1, 2)``.

        >>> PlanarArm().joint_positions([0.0, 0.0, 0.0])
        array([[0., 0.],
               [1., 0.],
               [2., 0.],
               [3., 0.]])
        """
        th = self._theta(self._q(q))
        steps = self.lengths[..., None] * np.stack([np.cos(th), np.sin(th)], axis=-1)
        zero = np.zeros(steps.shape[:-2] + (1, 2))
        return np.concatenate([zero, np.cumsum(steps, axis=-2)], axis=-2)

    def _theta(self, q):
        return np.cumsum(q, axis=-1)

    def _forward_jacobian(self, q):
        th = np.cumsum(q, axis=-1)
        # column k of J = sum_{j >= k} l_j u_perp(theta_j); column 0 also gives k(q)
        J = np.empty(q.shape[:-1] + (2, self.n))
        np.matmul(self.lengths * np.sin(th), self._S, out=J[..., 0, :])
        np.negative(J[..., 0, :], out=J[..., 0, :])
        np.matmul(self.lengths * np.cos(th), self._S, out=J[..., 1, :])
        y = np.empty(q.shape[:-1] + (2,))
        y[..., 0], y[..., 1] = J[..., 1, 0], -J[..., 0, 0]
        return y, J

    def _forward(self, q):
        th = self._theta(q)
        return np.stack(
            [(self.lengths * np.cos(th)).sum(-1),
             (self.lengths * np.sin(th)).sum(-1)], axis=-1
        )

    def _jacobian(self, q):
        th = self._theta(q)
        # column k: sum_{j >= k} l_j (-sin theta_j, cos theta_j)
        lc, ls = self.lengths * np.cos(th), self.lengths * np.sin(th)
        return np.stack([-ls @ self._S, lc @ self._S], axis=-2)

    def _jacobian_derivative(self, q):
        th = self._theta(q)
        lc, ls = self.lengths * np.cos(th), self.lengths * np.sin(th)
        # dJ_{:,k}/dq_r = sum_{j >= max(k, r)} l_j (-cos theta_j, -sin theta_j)
        both = np.einsum("jk,jr->jkr", self._S, self._S)
        return -np.stack(
            [np.einsum("...j,jkr->...kr", lc, both), np.einsum("...j,jkr->...kr", ls, both)],
            axis=-3,
        )

    def _link_products(self, q, trig=np.cos):
        """l_j l_J trig(theta_j - theta_J), shape (..., n, n)."""
        th = self._theta(q)
        return np.outer(self.lengths, self.lengths) * trig(th[..., :, None] - th[..., None, :])

    def _inertia(self, q):
        cos_ = self._link_products(q)
        n = self.n  # M_kl = sum_{jJ} B[j, J, k, l] cos_jJ, as one matrix product over the batch
        flat = cos_.reshape(cos_.shape[:-2] + (n * n,)) @ self._B.reshape(n * n, n * n)
        return flat.reshape(cos_.shape[:-2] + (n, n)) + self._I

    def _inertia_derivative(self, q):
        sin_ = self._link_products(q, np.sin)
        # d cos(theta_j - theta_J)/dq_r = -sin(theta_j - theta_J) (S_jr - S_Jr)
        dS = self._S[:, None, :] - self._S[None, :, :]
        return -np.einsum("jJkl,...jJ,jJr->...klr", self._B, sin_, dS)

    def _gravity(self, q):
        th = self._theta(q)
        return self.g * (self.lengths * np.cos(th)) @ self._G
