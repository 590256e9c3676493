"""The ``Manipulator`` base class: kinematics k(q), J(q) and dynamics M(q), C(q, q')q', D(q).

Batched in numpy.linalg's convention: leading axes are the batch, so ``q`` has shape ``(..., n)``,
``J`` shape ``(..., m, n)`` and ``M`` shape ``(..., n, n)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from .validation import finite_array

#: the kind of ``compiled_model()`` of the URDF arms' kinematic tree (0 the planar arms, 1 the
#: PUMA): the env kernels compile the tree apart from the closed-form arms
TREE = 2


class Terms(NamedTuple):
    """Every model quantity of one configuration (batch), computed once: :meth:`Manipulator.terms`.

    ``Jdot_qd`` and ``bias`` are ``None`` when no joint velocity was given.

    >>> from ikgym.robots import planar3r
    >>> y, J, M, Jdot_qd, bias = planar3r().terms([0.3, 0.4, 0.5])
    >>> y.shape, J.shape, M.shape, Jdot_qd, bias
    ((2,), (2, 3), (3, 3), None, None)
    """

    y: np.ndarray  #: k(q), (..., m)
    J: np.ndarray  #: J(q), (..., m, n)
    M: np.ndarray  #: M(q), (..., n, n)
    Jdot_qd: np.ndarray | None = None  #: J'(q, q') q', (..., m)
    bias: np.ndarray | None = None  #: C(q, q') q' + D(q), (..., n)


class Manipulator(ABC):
    """A stationary redundant manipulator k: R^n -> R^m with joint-space dynamics (paper eq. (4))

    .. math:: M(q)\\ddot q + C(q, \\dot q)\\dot q + D(q) = \\Gamma .

    Subclasses implement the ``_forward``, ``_jacobian``, ``_jacobian_derivative``, ``_inertia``,
    ``_inertia_derivative`` and ``_gravity`` kernels on validated arrays; the Coriolis and
    centrifugal terms follow from the Christoffel symbols of M and need no extra code.

    >>> from ikgym.robots import planar3r
    >>> robot = planar3r()
    >>> robot.n, robot.m, robot.s
    (3, 2, 1)
    """

    n: int  #: degrees of freedom
    m: int  #: task-space dimension
    #: (lo, hi) joint-limit arrays, the default fitting region; None: the paper's (0, pi/2)^n
    joint_limits: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def s(self) -> int:
        """Degree of redundancy s = n - m."""
        return self.n - self.m

    # -- public, validated API ------------------------------------------------------------------
    def forward(self, q) -> np.ndarray:
        """Task coordinates y = k(q), shape ``(..., m)``.

        >>> from ikgym.robots import planar3r
        >>> planar3r().forward([0.0, 0.0, 0.0])  # stretched along x: three unit links
        array([3., 0.])
        >>> planar3r().forward(np.zeros((5, 3))).shape  # batched over leading axes
        (5, 2)
        """
        return self._forward(self._q(q))

    def jacobian(self, q) -> np.ndarray:
        """Analytic Jacobian J(q) = dk/dq, shape ``(..., m, n)``.

        >>> from ikgym.robots import planar3r
        >>> planar3r().jacobian([0.0, 0.0, 0.0])  # stretched: J has rank 1 (a singularity)
        array([[0., 0., 0.],
               [3., 2., 1.]])
        """
        return self._jacobian(self._q(q))

    def jacobian_derivative(self, q) -> np.ndarray:
        """dJ/dq, shape ``(..., m, n, n)`` with ``[..., i, j, r] = d J_ij / d q_r``.

        >>> from ikgym.robots import planar3r
        >>> planar3r().jacobian_derivative([0.3, 0.4, 0.5]).shape
        (2, 3, 3)
        """
        return self._jacobian_derivative(self._q(q))

    def jacobian_dot(self, q, qd) -> np.ndarray:
        """Time derivative J'(q, q') = sum_r dJ/dq_r q'_r, shape ``(..., m, n)``.

        >>> from ikgym.robots import planar3r
        >>> planar3r().jacobian_dot([0.3, 0.4, 0.5], [0.0, 0.0, 0.0])  # at rest: J' = 0
        array([[0., 0., 0.],
               [0., 0., 0.]])
        """
        q, qd = self._q(q), self._q(qd, "qd")
        return np.einsum("...ijr,...r->...ij", self._jacobian_derivative(q), qd)

    def inertia(self, q) -> np.ndarray:
        """Inertia matrix M(q) = M(q)^T > 0, shape ``(..., n, n)``.

        >>> from ikgym.robots import planar3r
        >>> M = planar3r().inertia([0.0, 0.0, 0.0])  # unit rods, stretched: M11 = 27/3 = 9
        >>> print(np.round(M, 4))
        [[9.     4.6667 1.3333]
         [4.6667 2.6667 0.8333]
         [1.3333 0.8333 0.3333]]
        """
        return self._inertia(self._q(q))

    def inertia_derivative(self, q) -> np.ndarray:
        """dM/dq, shape ``(..., n, n, n)`` with ``[..., k, l, r] = d M_kl / d q_r``.

        >>> from ikgym.robots import planar3r
        >>> dM = planar3r().inertia_derivative([0.3, 0.4, 0.5])
        >>> dM.shape, float(np.abs(dM[..., 0]).max())  # M does not depend on q1
        ((3, 3, 3), 0.0)
        """
        return self._inertia_derivative(self._q(q))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q') from the Christoffel symbols of the first kind,

        .. math:: C_{kl} = \\tfrac12 \\sum_r (\\partial_r M_{kl} + \\partial_l M_{kr}
                  - \\partial_k M_{lr})\\, \\dot q_r,

        so that M' - 2C is skew-symmetric (passivity).

        >>> from ikgym.robots import planar3r
        >>> robot, q, qd = planar3r(), np.array([0.3, 0.4, 0.5]), np.array([1.0, -1.0, 0.5])
        >>> C = robot.coriolis_matrix(q, qd)
        >>> Mdot = np.einsum("klr,r->kl", robot.inertia_derivative(q), qd)
        >>> bool(np.allclose(Mdot - 2 * C, -(Mdot - 2 * C).T))
        True
        """
        q, qd = self._q(q), self._q(qd, "qd")
        dM = self._inertia_derivative(q)  # [k, l, r] = d_r M_kl
        gamma = 0.5 * (dM + np.swapaxes(dM, -1, -2) - np.moveaxis(dM, -1, -3))
        return np.einsum("...klr,...r->...kl", gamma, qd)

    def coriolis(self, q, qd) -> np.ndarray:
        """The vector C(q, q') q' of centrifugal and Coriolis forces, shape ``(..., n)``.

        >>> from ikgym.robots import planar3r
        >>> robot, q, qd = planar3r(), np.array([0.3, 0.4, 0.5]), np.array([1.0, -1.0, 0.5])
        >>> bool(np.allclose(robot.coriolis(q, qd), robot.coriolis_matrix(q, qd) @ qd))
        True
        """
        return self._coriolis(self._q(q), self._q(qd, "qd"))

    def gravity(self, q) -> np.ndarray:
        """Gravity force vector D(q) = dV/dq, shape ``(..., n)``.

        >>> from ikgym.robots import planar3r
        >>> planar3r().gravity([0.0, 0.0, 0.0])  # horizontal: D1 = g (1/2 + 3/2 + 5/2)
        array([44.145, 19.62 ,  4.905])
        """
        return self._gravity(self._q(q))

    def acceleration(self, q, qd, tau) -> np.ndarray:
        """Forward dynamics q'' = M^-1 (Gamma - C q' - D), shape ``(..., n)``.

        >>> from ikgym.robots import planar3r
        >>> robot, q = planar3r(), np.array([0.3, 0.4, 0.5])
        >>> qdd = robot.acceleration(q, [0.0, 0.0, 0.0], robot.gravity(q))  # gravity held
        >>> bool(np.allclose(qdd, 0.0))
        True
        """
        q, qd = self._q(q), self._q(qd, "qd")
        tau = finite_array(tau, "tau", self.n)
        rhs = tau - self._coriolis(q, qd) - self._gravity(q)
        return np.linalg.solve(self._inertia(q), rhs[..., None])[..., 0]

    def terms(self, q, qd=None) -> Terms:
        """One model pass (the idea of Pinocchio's ``computeAllTerms``): y, J, M and, with qd,
        J'q' and the bias C(q, q')q' + D(q), each computed once. Inner loops call this.

        >>> from ikgym.robots import planar3r
        >>> robot, q, qd = planar3r(), np.array([0.3, 0.4, 0.5]), np.array([1.0, -1.0, 0.5])
        >>> t = robot.terms(q, qd)
        >>> t.J.shape, bool(np.allclose(t.bias, robot.coriolis(q, qd) + robot.gravity(q)))
        ((2, 3), True)
        """
        q = self._q(q)
        if qd is None:
            return self._terms(q, None)
        return self._terms(q, self._q(qd, "qd"))

    def reaches(self, y) -> bool:
        """Whether the task point y is in the workspace (models override this).

        >>> from ikgym.robots import planar3r
        >>> planar3r().reaches([1.0, 1.0]), planar3r().reaches([4.0, 0.0])
        (True, False)
        """
        raise NotImplementedError(f"{type(self).__name__} does not describe its workspace")

    # -- kernels: validated arrays in, no checks (ikgym's inner loops call them directly) --------
    def _coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q') q' = M' q' - 1/2 d/dq (q'^T M q'), from dM/dq."""
        dM = self._inertia_derivative(q)  # [k, l, r] = d_r M_kl
        return (np.einsum("...klr,...l,...r->...k", dM, qd, qd)
                - 0.5 * np.einsum("...lrk,...l,...r->...k", dM, qd, qd))

    def _terms(self, q: np.ndarray, qd: np.ndarray | None) -> Terms:
        """:meth:`terms` on validated arrays (models override it to share work)."""
        y, J = self._forward_jacobian(q)
        M = self._inertia(q)
        if qd is None:
            return Terms(y, J, M)
        Jdot_qd = np.einsum("...ijr,...j,...r->...i", self._jacobian_derivative(q), qd, qd)
        return Terms(y, J, M, Jdot_qd, self._coriolis(q, qd) + self._gravity(q))

    def _forward_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """k(q) and J(q) together (models may share work between them)."""
        return self._forward(q), self._jacobian(q)

    @abstractmethod
    def _forward(self, q: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _jacobian(self, q: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _jacobian_derivative(self, q: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _inertia(self, q: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _inertia_derivative(self, q: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _gravity(self, q: np.ndarray) -> np.ndarray: ...

    def _q(self, q, name: str = "q") -> np.ndarray:
        return finite_array(q, name, self.n)


#: relative step of the central differences that give dJ/dq and dM/dq (OneAtATime)
FD_STEP = 1e-6


class OneAtATime(Manipulator):
    """A model a library computes one configuration at a time (Pinocchio's and MuJoCo's
    algorithms), looped over the batch. Subclasses give ``_one_jacobian(q) -> (y, J)``,
    ``_inertia_one(q)`` and ``_one_terms(q, qd) -> (y, J, M, J'q', bias)`` (the last two None
    without qd); dJ/dq and dM/dq are central differences of J and M (relative error about
    1e-9)."""

    def _each(self, q, fn, shape):
        flat = q.reshape(-1, self.n)
        out = np.empty((len(flat),) + shape)
        for k, qk in enumerate(flat):
            out[k] = fn(qk)
        return out.reshape(q.shape[:-1] + shape)

    def _one_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _inertia_one(self, q) -> np.ndarray:
        raise NotImplementedError

    def _one_terms(self, q, qd) -> tuple:
        raise NotImplementedError

    def _jacobian(self, q):
        return self._each(q, lambda x: self._one_jacobian(x)[1], (self.m, self.n))

    def _forward_jacobian(self, q):
        both = self._each(q, lambda x: np.column_stack(self._one_jacobian(x)),
                          (self.m, self.n + 1))
        return both[..., 0], both[..., 1:]

    def _inertia(self, q):
        return self._each(q, self._inertia_one, (self.n, self.n))

    def _central(self, q, fn, shape):
        """d fn / dq_r by central differences, stacked on a last axis r."""
        def one(x):
            out = np.empty(shape + (self.n,))
            for r in range(self.n):
                h = FD_STEP * max(1.0, abs(x[r]))
                e = np.zeros(self.n)
                e[r] = h
                out[..., r] = (fn(x + e) - fn(x - e)) / (2 * h)
            return out
        return self._each(q, one, shape + (self.n,))

    def _jacobian_derivative(self, q):
        return self._central(q, lambda x: self._one_jacobian(x)[1], (self.m, self.n))

    def _inertia_derivative(self, q):
        return self._central(q, self._inertia_one, (self.n, self.n))

    def _terms(self, q, qd):
        flat_q = q.reshape(-1, self.n)
        flat_v = None if qd is None else np.broadcast_to(qd, q.shape).reshape(-1, self.n)
        N, n, m = len(flat_q), self.n, self.m
        y, J, M = np.empty((N, m)), np.empty((N, m, n)), np.empty((N, n, n))
        Jdot_qd, bias = (None, None) if qd is None else (np.empty((N, m)), np.empty((N, n)))
        for k in range(N):
            parts = self._one_terms(flat_q[k], None if flat_v is None else flat_v[k])
            y[k], J[k], M[k] = parts[:3]
            if Jdot_qd is not None and bias is not None:
                Jdot_qd[k], bias[k] = parts[3:]
        batch = q.shape[:-1]

        def shaped(a, tail):
            return None if a is None else a.reshape(batch + tail)

        return Terms(shaped(y, (m,)), shaped(J, (m, n)), shaped(M, (n, n)),
                     shaped(Jdot_qd, (m,)), shaped(bias, (n,)))
