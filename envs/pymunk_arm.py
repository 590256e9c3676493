"""The planar n-link arm of uniform rods rebuilt in pymunk 7, as an independent physics backend.

The analytic model :class:`ikgym.robots.PlanarArm` and this class describe the same mechanism:
link i is a rigid body of mass m_i and moment m_i l_i^2 / 12 about its centre, joint 1 pins
link 1 to the ground at the origin, joint i pins the tip of link i-1 to the root of link i, and
gravity acts along -y. A payload (a point mass at the tip of link n) is part of the last body:
its mass, centre of gravity and moment are those of the rod and the point together. pymunk
solves the joints as constraints between free bodies (maximal coordinates), so agreement with
the Lagrangian model in relative joint angles is a real check.

Joint coordinates are relative, as in the model: with theta_i the absolute angle of link i,

.. math:: q_1 = \\theta_1, \\quad q_i = \\theta_i - \\theta_{i-1}\\ (i > 1),

and a joint torque tau_i acts on link i and, as the reaction, -tau_i on link i-1 (on the
ground for i = 1).
"""

from __future__ import annotations

import numpy as np
import pymunk

from ikgym.robots.validation import finite_array, positive_vector


class PymunkPlanarArm:
    """n uniform rods joined by pivot joints in a pymunk ``Space`` (no shapes, no collisions).

    Parameters
    ----------
    lengths, masses : sequence of float, length n >= 2
        Link lengths l_i and masses m_i, all positive.
    gravity : float
        g, gravity acts along -y.
    payload : float
        A point mass >= 0 at the tip of link n (default 0), as PlanarArm's ``payload``.
    q0, qd0 : sequence of float, length n, optional
        Initial relative joint angles and rates (default zero).
    substeps : int
        Number of ``space.step`` calls per :meth:`step`; the integrator step is
        ``dt / substeps`` (pymunk integrates with semi-implicit Euler, first order in it).
    iterations : int
        pymunk's constraint-solver iterations per substep (pymunk's default is 10).

    Attributes
    ----------
    space : pymunk.Space
    bodies : list of pymunk.Body, one per link, position at the link's centre
    joints : list of pymunk.PivotJoint, one per joint
    time : float, simulated time since construction
    """

    def __init__(self, lengths, masses, gravity: float = 9.81, q0=None, qd0=None,
                 substeps: int = 10, iterations: int = 30, payload: float = 0.0):
        self.lengths = positive_vector(lengths, "lengths")
        if self.lengths.size < 2:
            raise ValueError(f"lengths must give at least 2 links, got {self.lengths.tolist()!r}")
        self.n = n = self.lengths.size
        self.masses = positive_vector(masses, "masses", n)
        g = finite_array(gravity, "gravity")
        if g.ndim != 0:
            raise ValueError(f"gravity must be a scalar, got {gravity!r}")
        self.g = float(g)
        p = finite_array(payload, "payload")
        if p.ndim != 0 or p < 0:
            raise ValueError(f"payload must be a mass >= 0 (kg), got {payload!r}")
        self.payload = float(p)
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.substeps = int(substeps)
        q0 = np.zeros(n) if q0 is None else finite_array(q0, "q0", n)
        qd0 = np.zeros(n) if qd0 is None else finite_array(qd0, "qd0", n)
        if q0.shape != (n,) or qd0.shape != (n,):
            raise ValueError(f"q0 and qd0 must have shape ({n},)")

        self.space = pymunk.Space()
        self.space.gravity = (0.0, -self.g)
        self.space.iterations = int(iterations)
        self.time = 0.0

        theta, omega = np.cumsum(q0), np.cumsum(qd0)
        u = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # link directions
        u_perp = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
        joint = np.zeros(2)  # position of the current link's root
        joint_vel = np.zeros(2)
        self.bodies: list[pymunk.Body] = []
        self.joints: list[pymunk.PivotJoint] = []
        parent = self.space.static_body
        parent_anchor = (0.0, 0.0)
        for i, (li, mi, th, ui, ni, wi) in enumerate(zip(self.lengths, self.masses, theta, u,
                                                         u_perp, omega, strict=True)):
            # the body's origin at the rod's centre; with the payload (last link) its centre of
            # gravity moves out by x_c = m_p (l / 2) / (m + m_p) and the moment is taken there
            mp = self.payload if i == n - 1 else 0.0
            x_c = mp * 0.5 * li / (mi + mp)
            moment = mi * li**2 / 12.0 + mi * x_c**2 + mp * (0.5 * li - x_c) ** 2
            body = pymunk.Body(float(mi + mp), float(moment))
            if mp:
                body.center_of_gravity = (float(x_c), 0.0)
            body.angle = float(th)  # continuous, never wrapped: q is read back from it
            body.position = tuple(joint + 0.5 * li * ui)  # after the angle: pymunk turns a
            # body about its centre of gravity, which the payload moves off the origin
            body.velocity = tuple(joint_vel + (0.5 * li + x_c) * wi * ni)  # of the centre of
            # gravity, as pymunk keeps it
            body.angular_velocity = float(wi)
            pivot = pymunk.PivotJoint(parent, body, parent_anchor, (-0.5 * li, 0.0))
            pivot.collide_bodies = False
            self.space.add(body, pivot)
            self.bodies.append(body)
            self.joints.append(pivot)
            joint, joint_vel = joint + li * ui, joint_vel + li * wi * ni
            parent, parent_anchor = body, (0.5 * li, 0.0)

    def __repr__(self) -> str:
        payload = f", payload={self.payload}" if self.payload else ""
        return (
            f"PymunkPlanarArm(lengths={self.lengths.tolist()}, masses={self.masses.tolist()}, "
            f"gravity={self.g}, substeps={self.substeps}{payload})"
        )

    @property
    def theta(self) -> np.ndarray:
        """Absolute link angles theta_i, shape ``(n,)``."""
        return np.array([b.angle for b in self.bodies])

    @property
    def q(self) -> np.ndarray:
        """Relative joint angles q_i = theta_i - theta_{i-1}, shape ``(n,)``."""
        return _relative([b.angle for b in self.bodies])

    @property
    def qd(self) -> np.ndarray:
        """Relative joint rates q'_i = omega_i - omega_{i-1}, shape ``(n,)``."""
        return _relative([b.angular_velocity for b in self.bodies])

    def body_torques(self, torques) -> np.ndarray:
        """Torques on the bodies from joint torques: link i gets tau_i - tau_{i+1}."""
        tau = finite_array(torques, "torques", self.n)
        if tau.shape != (self.n,):
            raise ValueError(f"torques must have shape ({self.n},), got shape {tau.shape}")
        t = tau.tolist()
        return np.array([a - b for a, b in zip(t, [*t[1:], 0.0], strict=True)])

    def step(self, dt: float, torques=None) -> None:
        """Advance by ``dt`` in ``substeps`` equal ``space.step`` calls, holding the joint
        torques constant (pymunk clears body torques after every step, so they are re-applied
        on each substep)."""
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be positive, got {dt!r}")
        body_tau = np.zeros(self.n) if torques is None else self.body_torques(torques)
        h = float(dt) / self.substeps
        for _ in range(self.substeps):
            for body, t in zip(self.bodies, body_tau, strict=True):
                body.torque = float(t)
            self.space.step(h)
        self.time += float(dt)


def _relative(x: list[float]) -> np.ndarray:
    """x_i - x_{i-1} (x_{-1} = 0), as ``np.diff(x, prepend=0.0)`` gives it, without its cost
    (about 10 us a call, 40 calls an env step)."""
    return np.array([b - a for a, b in zip([0.0, *x[:-1]], x, strict=True)])
