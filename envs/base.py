"""What the kinematic and dynamic environments share: robot, inverse, task, reward, render."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..inverses import InverseError
from ..robots import make_robot
from .inverse_choice import InverseChoice
from .tasks import CYCLE, REACH, Reference, robot_key

RESIDUAL_MODES = ("step", "episode")


class SimulationDiverged(ArithmeticError):
    """The simulated motion left the bounds of the environment (|q'| > max_speed)."""


class IKEnv(gym.Env):
    """Base class; see :class:`~ikgym.envs.kinematic.KinematicEnv` for the documentation."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}
    tasks: tuple[str, ...] = ("reach", "cycle")

    def __init__(self, robot="planar3r", inverse: str = "ej", task: str = "reach", *,
                 ritz_map=None, basis: str = "linear", degree: int = 2,
                 residual_scale: float = 0.1, null_scale: float = 1.0, damping: float = 0.05,
                 residual_mode: str = "step", dt: float = 0.05, gamma: float = 0.5,
                 duration: float = 15.0, cycles: int = 3, segment_time: float = 2.0,
                 random_target: bool = False, target=None, q0=None,
                 w_error: float = 1.0, w_leakage: float = 0.1,
                 w_closure: float = 10.0, render_mode: str | None = None):
        self.robot = make_robot(robot)
        if task not in self.tasks:
            raise ValueError(f"unknown task {task!r} for {type(self).__name__}; choose one of "
                             f"{', '.join(self.tasks)}")
        if residual_mode not in RESIDUAL_MODES:
            raise ValueError(f"unknown residual_mode {residual_mode!r}; choose one of "
                             f"{', '.join(RESIDUAL_MODES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; choose one of "
                             f"{', '.join(self.metadata['render_modes'])} or None")
        for label, value in (("dt", dt), ("gamma", gamma), ("duration", duration),
                             ("segment_time", segment_time)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{label} must be a positive number, got {value!r}")
        if int(cycles) != cycles or cycles < 1:
            raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
        self.inverse = InverseChoice(inverse, self.robot, ritz_map, residual_scale, null_scale,
                                     damping, basis, degree)
        self.task, self.residual_mode, self.render_mode = task, residual_mode, render_mode
        self.dt, self.gamma, self.duration = float(dt), float(gamma), float(duration)
        self.cycles, self.segment_time = int(cycles), float(segment_time)
        self.random_target = bool(random_target)
        self.target = None if target is None else np.asarray(target, dtype=float)
        self.q0 = None if q0 is None else np.asarray(q0, dtype=float)
        if self.q0 is not None and (self.q0.shape != (self.robot.n,)
                                    or not np.all(np.isfinite(self.q0))):
            raise ValueError(f"q0 must be {self.robot.n} finite joint angles, got {q0!r}")
        if self.target is not None and (self.target.shape != (self.robot.m,)
                                        or not np.all(np.isfinite(self.target))):
            raise ValueError(f"target must be {self.robot.m} finite numbers, got {target!r}")
        self.w_error, self.w_leakage, self.w_closure = w_error, w_leakage, w_closure
        n, m = self.robot.n, self.robot.m
        self.action_space = spaces.Box(-1.0, 1.0, (self.inverse.action_dim,), np.float32)
        high = self.obs_high(n, m)
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self._renderer = None

    #: bound on the task-error and reference-rate entries of the observation (clipped to it)
    TASK_BOUND = 10.0

    def _clip(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    # -- scenario -------------------------------------------------------------------------------
    def scenario(self) -> tuple[np.ndarray, Reference]:
        """Initial configuration and task-space reference for this task (paper data)."""
        key = robot_key(self.robot)
        if self.task == "cycle":
            corners = self.robot.forward(np.array(CYCLE[key]))
            return np.array(CYCLE[key][0]), Reference.cycle(corners, self.cycles,
                                                            self.segment_time)
        q0, y_d = REACH[key]
        q0 = np.array(q0) if self.q0 is None else self.q0
        if self.random_target:
            y_d = self.robot.forward(self.np_random.uniform(0.05, np.pi / 2 - 0.05, self.robot.n))
        elif self.target is not None:
            y_d = self.target
            if not self.robot.reaches(y_d):
                raise ValueError(f"target {y_d.tolist()} is outside the workspace of "
                                 f"{self.robot!r}; give a reachable target")
        return q0, Reference.constant(y_d, self.duration)

    # -- gym API --------------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        q0, self.reference = self.scenario()
        self.t, self.q = 0.0, q0.astype(float)
        self.qd = np.zeros(self.robot.n)
        self.cycle_start_q, self.cycle = self.q.copy(), 0
        self.y0 = self.robot.forward(self.q)
        self._frozen_action = None
        self.path = [self.y0]
        info = self._info(np.zeros(self.action_space.shape))
        return self._observation(), info

    def step(self, action):
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        if self.residual_mode == "episode":
            if self._frozen_action is None:
                self._frozen_action = a
            a = self._frozen_action
        try:
            q_before, qd_before = self.q, self.qd
            self._advance(a)
            if not (np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.qd))):
                self.q, self.qd = q_before, qd_before
                raise SimulationDiverged(f"the state became non-finite at t = {self.t:.3f} s")
        except (InverseError, SimulationDiverged) as err:  # state keeps its last valid value
            info = self._info(a)
            info["singular" if isinstance(err, InverseError) else "diverged"] = str(err)
            return self._observation(), -100.0, True, False, info
        self.t += self.dt
        info = self._info(a)
        self.path.append(self._y)
        reward = -(self.w_error * info["task_error"] ** 2
                   + self.w_leakage * info["leakage"]) * self.dt
        legs_done = int(round(self.t / self.segment_time, 9)) if self.task == "cycle" else 0
        if self.task == "cycle" and legs_done >= 3 * (self.cycle + 1):
            closure = float(np.linalg.norm(self.q - self.cycle_start_q))
            info["closure_error"] = closure
            reward -= self.w_closure * closure**2
            self.cycle += 1
            self.cycle_start_q = self.q.copy()
        truncated = self.t >= self.reference.duration - 1e-9
        return self._observation(), float(reward), False, truncated, info

    def _info(self, a) -> dict:
        y_d, _ = self.reference(self.t)
        y, J = self.robot._forward_jacobian(self.q)
        self._y = y  # k(q) of the current state, shared with the observation
        M = self.robot._inertia(self.q)
        try:
            delta = float(self.inverse.leakage(self.q, J, M, a))
        except InverseError:
            delta = float("inf")
        return {
            "t": self.t,
            "task_error": float(np.linalg.norm(y - y_d)),
            "leakage": delta,
            "drift": float(np.linalg.norm(self.q - self.cycle_start_q)),
            "cycle": self.cycle,
            "ee_displacement": float(np.linalg.norm(y - self.y0)),
            "q": self.q.copy(),
        }

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self._renderer is None:
            from .rendering import ArmRenderer

            self._renderer = ArmRenderer(self.robot, self.render_mode)
        frame = self._renderer.draw(self.q, self.reference(self.t)[0], np.array(self.path))
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
