"""Torque-controlled environments through the full dynamics: ikgym/*-Dynamics-v0."""

from __future__ import annotations

import numpy as np

from ..robots import PlanarArm
from .base import IKEnv, SimulationDiverged
from .tasks import HOLD_GAIN, HOLD_Q_REF, REACH, Reference, robot_key

BACKENDS = ("analytic", "pymunk")


class DynamicEnv(IKEnv):
    """Operational-space torque control with the null-space torque of paper eq. (5).

    ## Description
    The arm obeys M(q) q'' + C(q, q') q' + D(q) = Gamma (eq. (4)) under

    .. math::
        \\Gamma = J^T F + (I - J^T J^{\\#T})\\,\\Gamma_0, \\quad
        F = \\Lambda\\,(\\ddot y_{cmd} - \\dot J \\dot q + J M^{-1}(C\\dot q + D)),
        \\quad \\Lambda = (J M^{-1} J^T)^{-1},

    so F compensates gravity, Coriolis and centrifugal forces reflected at the end-effector and
    y'' = y''_cmd + J M^{-1}(I - J^T J^{\\#T}) Gamma_0: only a dynamically consistent J# keeps the
    null-space torque Gamma_0 from moving the end-effector (eq. (8)). Gamma_0 = 2 (q - q_ref),
    the paper's Section 5.3 choice (3R: q_ref = (pi/2, -pi/6, pi/2); PUMA: the same pattern,
    q_ref = (pi/2, -pi/6, pi/2, 0)). y''_cmd = y''_d - k_d (y' - y'_d) - k_p (y - y_d); in
    ``task="hold"`` (the paper's gravity-compensation experiment) y_d is the start point. The
    paper's F is the compensation alone (k_p = k_d = 0): then any leakage accelerates the
    end-effector without bound, and for the 3R the EJ and pinv runs leave the workspace within
    half a second (see the README); the default gains keep the displacement bounded, so that it
    measures the leakage. Pass ``kp=0, kd=0`` for the literal experiment.
    ``backend="analytic"`` integrates the model with RK4 (the controller inside every stage);
    ``backend="pymunk"`` (3R, any planar arm) lets pymunk integrate the motion, the torque held
    over each pymunk substep, while the controller uses the analytic model.

    ## Action Space
    ``Box(-1, 1, (d,), float32)``: for ``inverse="ej"`` the Ritz-coefficient residual (as in the
    kinematic envs), otherwise an extra null-space torque null_scale a added to Gamma_0. Zero is
    the plain controller.

    ## Observation Space
    ``Box(-high, high, (3n + 2m + 1,), float64)``: sin q, cos q (2n), q' [rad/s] (n, within
    +-100), e = k(q) - y_d (m) and y_d' (m) clipped to +-10, phase t / T.

    ## Rewards
    As the kinematic envs: -(w_error |e|^2 + w_leakage delta) dt (for hold, e is the
    end-effector displacement from its start).

    ## Starting State
    At rest at the paper's q(0) of Section 5.2 (hold and reach) or at corner A (cycle).

    ## Episode End
    Truncation at T (``duration``, 10 s for hold by default through registration's kwargs, or the
    cycles). Termination with reward -100 on a singular configuration, or if |q'| exceeds
    ``max_speed`` (the run has diverged); the state stays finite.

    ## Arguments
    Those of :class:`~ikgym.envs.kinematic.KinematicEnv`, plus ``backend``, ``substeps`` (RK4 or
    pymunk steps per env step; default 4 and 40), ``kp`` (25), ``kd`` (10), ``gamma0_gain``
    (2), ``max_speed`` (50 rad/s).

    ## Version History
    * v0: initial version.
    """

    tasks = ("reach", "cycle", "hold")

    def __init__(self, robot="planar3r", inverse: str = "ej", task: str = "hold", *,
                 backend: str = "analytic", substeps: int | None = None, kp: float = 25.0,
                 kd: float = 10.0, gamma0_gain: float = HOLD_GAIN, max_speed: float = 50.0,
                 dt: float = 0.02, duration: float = 10.0, **kwargs):
        if not (np.isfinite(max_speed) and 0 < max_speed <= self.MAX_SPEED_BOUND):
            raise ValueError(f"max_speed must be in (0, {self.MAX_SPEED_BOUND}], got {max_speed!r}")
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.backend = backend
        super().__init__(robot, inverse, task, dt=dt, duration=duration, **kwargs)
        if backend == "pymunk" and not isinstance(self.robot, PlanarArm):
            raise ValueError(f"backend='pymunk' supports planar arms only, not {self.robot!r}")
        substeps = (4 if backend == "analytic" else 40) if substeps is None else substeps
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.substeps = int(substeps)
        self.kp, self.kd, self.gamma0_gain, self.max_speed = kp, kd, gamma0_gain, max_speed
        self.q_ref = np.array(HOLD_Q_REF[robot_key(self.robot)])

    def obs_high(self, n: int, m: int) -> np.ndarray:
        return np.concatenate([np.ones(2 * n), np.full(n, self.MAX_SPEED_BOUND),
                               np.full(2 * m, self.TASK_BOUND), [1.0]])

    MAX_SPEED_BOUND = 100.0

    def scenario(self):
        if self.task == "hold":
            q0 = np.array(REACH[robot_key(self.robot)][0])
            return q0, Reference.constant(self.robot.forward(q0), self.duration)
        return super().scenario()

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        if self.backend == "pymunk":
            from .pymunk_arm import PymunkPlanarArm

            r = self.robot
            self.sim = PymunkPlanarArm(r.lengths, r.masses, r.g, self.q, self.qd,
                                       substeps=1)
        return self._observation(), info

    def _observation(self) -> np.ndarray:
        y_d, yd_dot = self.reference(self.t)
        e = self._y - y_d
        phase = min(self.t / self.reference.duration, 1.0)
        return self._clip(np.concatenate([np.sin(self.q), np.cos(self.q), self.qd, e, yd_dot,
                                          [phase]]))

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Gamma = J^T F + (I - J^T J#^T) Gamma_0 at (t, q, q')."""
        r = self.robot
        J, M = r._jacobian(q), r._inertia(q)
        bias = r._coriolis(q, qd) + r._gravity(q)
        Jdot_qd = np.einsum("ijr,j,r->i", r._jacobian_derivative(q), qd, qd)
        y_d, yd_dot = self.reference(t)
        ydd_cmd = -self.kd * (J @ qd - yd_dot) - self.kp * (r._forward(q) - y_d)
        MinvJt = np.linalg.solve(M, J.T)
        F = np.linalg.solve(J @ MinvJt, ydd_cmd - Jdot_qd + MinvJt.T @ bias)
        Jinv = self.inverse.matrix(q, J, M, a)
        gamma0 = self.gamma0_gain * (q - self.q_ref)
        return J.T @ F + self.inverse.null_torque(J, Jinv, gamma0, a)

    def _accel(self, t, q, qd, a):
        tau = self.torque(t, q, qd, a)
        r = self.robot
        return np.linalg.solve(r._inertia(q), tau - r._coriolis(q, qd) - r._gravity(q))

    def _advance(self, a: np.ndarray) -> None:
        h, t, q, qd = self.dt / self.substeps, self.t, self.q, self.qd
        for _ in range(self.substeps):
            if self.backend == "pymunk":
                self.sim.step(h, self.torque(t, q, qd, a))
                q, qd = self.sim.q, self.sim.qd
            else:  # classical RK4 on (q, q')
                k1q, k1v = qd, self._accel(t, q, qd, a)
                k2q, k2v = qd + h / 2 * k1v, self._accel(t + h / 2, q + h / 2 * k1q,
                                                         qd + h / 2 * k1v, a)
                k3q, k3v = qd + h / 2 * k2v, self._accel(t + h / 2, q + h / 2 * k2q,
                                                         qd + h / 2 * k2v, a)
                k4q, k4v = qd + h * k3v, self._accel(t + h, q + h * k3q, qd + h * k3v, a)
                q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
                qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            t += h
            if not (np.all(np.isfinite(qd)) and np.abs(qd).max() <= self.max_speed):
                raise SimulationDiverged(
                    f"the motion diverged at t = {t:.3f} s: |q'| = {np.abs(qd).max():.3g} rad/s "
                    f"exceeds max_speed = {self.max_speed}"
                )
        self.q, self.qd = q, qd
