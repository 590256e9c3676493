"""The batched simulation behind every env: N arms of one configuration stepped together.

A single env is the N = 1 case (:class:`~ikgym.envs.base.ArmEnv`), a vector env the N-row one
(:class:`~ikgym.envs.vector.ArmVectorEnv`): one source of the physics, the rewards and the
observations. Rows are independent: a row that turns singular or diverges ends alone.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..fitting.bases import compiled_basis
from ..inverses import InverseError, full_row_rank, transpose
from ..robots import PlanarArm, make_robot
from ..robots.base import TREE
from ..robots.validation import (
    choice,
    finite_number,
    finite_rows,
    non_negative,
    positive,
    positive_int,
    shown,
)
from . import jit
from .config import MAX_JOINT_STEP, MAX_NUM_ENVS, Integrator, Reward, Scenario, grouped
from .inverse_choice import (
    BUILT_IN,
    Blend,
    ExtendedJacobian,
    _repair,
    _safe,
    inverse_codes,
    make_inverse,
)
from .jit import PARALLEL_ROWS, first_call, run_rows
from .tasks import (
    CYCLE,
    DYNAMIC_TASKS,
    HOLD_GAIN,
    HOLD_Q_REF,
    KINEMATIC_TASKS,
    REACH,
    Reference,
    evaluate,
    robot_key,
)

if TYPE_CHECKING:
    from .mujoco_arm import MujocoArm
    from .pymunk_arm import PymunkPlanarArm

RESIDUAL_MODES = ("step", "episode")
BACKENDS = ("analytic", "pymunk", "mujoco")
RENDER_MODES = ("rgb_array", "human")
#: "numba": the compiled step where it exists (kinematic and analytic dynamic envs of the planar
#: arms, the PUMA and the URDF arms), else numpy, compiling on first use if need be; "auto" (the
#: gym.make default): the same where the kernel is compiled or cached, else numpy while it
#: compiles in the background, switching at a reset of every row once it is ready (an episode
#: never changes engine); "numpy": always the numpy/LAPACK path (the reference arithmetic)
KERNELS = ("numba", "auto", "numpy")
#: the compiled kernel's codes of the closed curves (``ref[0]``; 0 is waypoints)
CURVE_CODES = {"ellipse": 1.0, "eight": 2.0}
#: bound on the task-error and reference-rate entries of the observation (clipped to it)
TASK_BOUND = 10.0
#: bound on the joint-rate entries of the dynamic envs' observation
MAX_SPEED_BOUND = 100.0
#: distinct episode starts whose check and delta a core keeps
MAX_STARTS = 64


_entries: dict = {}


def entry_kernel(name: str):
    """The entry kernel ``name`` of :mod:`ikgym.envs.compiled`, which its first use imports
    (and numba with it: the numpy path never does)."""
    kernel = _entries.get(name)
    if kernel is None:
        from . import compiled

        kernel = _entries[name] = getattr(compiled, name)
    return kernel


def loaded(name: str) -> bool:
    """Whether the entry kernel ``name`` has run in this process (found out without importing
    numba)."""
    return "ikgym.envs.compiled" in sys.modules and bool(entry_kernel(name).signatures)


def rk4(f, t, x: tuple, h: float) -> tuple:
    """One classical Runge-Kutta step of x' = f(t, x) for a state tuple of arrays."""
    k1 = f(t, x)
    k2 = f(t + h / 2, tuple(xi + h / 2 * ki for xi, ki in zip(x, k1, strict=True)))
    k3 = f(t + h / 2, tuple(xi + h / 2 * ki for xi, ki in zip(x, k2, strict=True)))
    k4 = f(t + h, tuple(xi + h * ki for xi, ki in zip(x, k3, strict=True)))
    return tuple(xi + h / 6 * (a + 2 * b + 2 * c + d)
                 for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True))


def entry_of(family: str, kind) -> str:
    """The entry kernel of ``family`` (``kinematic_step``, ``dynamic_step``) for the compiled
    model ``kind``: the URDF arms' tree (robots.base.TREE) has kernels of its own."""
    return family + ("_tree" if kind == TREE else "")


class ArmCore:
    """State and step of N arms. Subclasses give the physics (``_advance``) and ``tasks``."""

    tasks: tuple[str, ...] = KINEMATIC_TASKS
    observe_velocity = False
    defaults: dict[str, dict] = {"scenario": {}, "integrator": {}}
    #: the name of this kind of arm's compiled entry kernel (in ikgym.envs.compiled), to which
    #: the URDF arms add "_tree" (:attr:`entry_name`)
    entry_family = ""

    def __init__(self, num: int, robot="planar3r", inverse: str = "ej", task: str | None = None, *,
                 scenario: Scenario | None = None, integrator: Integrator | None = None,
                 reward: Reward | None = None, ritz_map=None, basis: str = "linear",
                 degree: int = 2, residual_scale: float = 0.1, null_scale: float = 1.0,
                 damping: float = 0.05, blend: tuple = ("pinv", "dc"),
                 residual_mode: str = "step", gamma: float = 0.5,
                 render_mode: str | None = None, kernel: str = "numba", **flat):
        self.num = positive_int(num, "num_envs", maximum=MAX_NUM_ENVS)
        id_robot = flat.pop("id_robot", None)  # the registered id's robot (envs/__init__.py)
        if id_robot is not None and isinstance(robot, str) and robot != id_robot:
            raise ValueError(f"robot={shown(robot)} under an id of the {id_robot}; make that "
                             f"robot's own id (ikgym.envs.ENV_IDS) instead")
        self.robot = make_robot(robot)
        self.given = set(flat) | {k for k, v in (("scenario", scenario),
                                                 ("integrator", integrator)) if v is not None}
        if scenario is None and task is not None:
            flat["task"] = task
        elif task is not None and isinstance(scenario, Scenario) and scenario.task != task:
            raise ValueError(f"task={shown(task)} conflicts with scenario.task="
                             f"{shown(scenario.task)}; give the task in one of them")
        self.scenario = grouped(Scenario, scenario, flat, self.defaults["scenario"])
        self.integrator = grouped(Integrator, integrator, flat, self.defaults["integrator"])
        self.reward_weights = grouped(Reward, reward, flat)
        self._configure(flat)  # the subclass's own arguments
        if flat:
            raise ValueError(f"unknown argument(s) {shown(list(flat))} for "
                             f"{type(self).__name__.replace('Core', 'Env')}")
        choice(self.scenario.task, "task", self.tasks)
        self.residual_mode = choice(residual_mode, "residual_mode", RESIDUAL_MODES)
        self.kernel = choice(kernel, "kernel", KERNELS)
        #: whether the compiled kernel runs this episode (kernel "auto" decides at each reset)
        self._live = self.kernel == "numba"
        self._episodes = 0  #: resets of every row so far (kernel "auto" waits for the second)
        if render_mode is not None:
            choice(render_mode, "render_mode", RENDER_MODES)
        self.render_mode = render_mode
        self.gamma = positive(gamma, "gamma")
        n, m = self.robot.n, self.robot.m
        sc = self.scenario
        if sc.q0 is not None and len(sc.q0) != n:
            raise ValueError(f"q0 must be {n} finite joint angles, got {len(sc.q0)} values")
        if sc.target is not None and len(sc.target) != m:
            raise ValueError(f"target must be {m} finite numbers, got {len(sc.target)} values")
        self.inverse = make_inverse(inverse, self.robot, ritz_map, residual_scale, null_scale,
                                    damping, basis, degree, blend)
        self.dt, self.substeps = self.integrator.dt, self.integrator.substeps
        self.task, self.duration = sc.task, sc.duration
        self.cycles, self.segment_time = sc.cycles, sc.segment_time
        if self.task == "cycle" and self.segment_time < self.dt:
            raise ValueError(f"segment_time = {self.segment_time:g} s is shorter than one step "
                             f"(dt = {self.dt:g} s): a leg of the cycle lasts at least one "
                             f"step; raise segment_time or lower dt")
        d = self.inverse.action_dim
        self.obs_high = np.concatenate([np.ones(2 * n)] + (
            [np.full(n, MAX_SPEED_BOUND)] if self.observe_velocity else []) + [
            np.full(2 * m, TASK_BOUND), [1.0]])
        #: the observation's lower bounds: -obs_high, but 0 for the episode phase t / T
        self.obs_low = np.concatenate([-self.obs_high[:-1], [0.0]])
        N = self.num
        self.t = np.zeros(N)
        self.q, self.qd = np.zeros((N, n)), np.zeros((N, n))
        self.cycle_start_q, self.cycle = np.zeros((N, n)), np.zeros(N, dtype=int)
        self.y0, self.y = np.zeros((N, m)), np.zeros((N, m))
        self.frozen, self.has_frozen = np.zeros((N, d)), np.zeros(N, dtype=bool)
        self.waypoints = np.zeros((N, 1, m))
        #: a callable y_d(t) -> (y_d, y_d') given at reset (a list of them: one per row)
        self.custom_reference: Any = None
        #: the per-row references given at reset as a list, and the q0 given with them
        self._rows_ref: list | None = None
        self._rows_q0: np.ndarray | None = None
        #: the compiled form of the reference: [kind (0 waypoints, 1 ellipse), period, cycles]
        #: and, for an ellipse, its points (y0, U, V) as the kernel's waypoints
        self._ref = np.zeros(3)
        self._ref_points: np.ndarray | None = None
        self.reference_duration = self.duration
        #: the compiled kernel's fixed arguments (set by the subclasses), False where it is off
        self._kernel: tuple | Literal[False] = False
        #: (rows the kernel finished, their q, their q') while a step is redone in numpy
        self._kernel_rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._no_row = np.zeros(N, dtype=bool)
        #: delta(q0) of each row's start under the zero action, and the starts checked so far
        self.start_leakage = np.zeros(N)
        self._starts: dict[bytes, float] = {}
        #: n, m and where q[, q'] end in the kernel's output row after its 6 scalars
        self._layout = (n, m, 2 * n if self.observe_velocity else n)

    def _compiled_model(self):
        """(kind, parameters, codes, basis, E, C0) of the compiled kernels for this robot and
        inverse, or None where they do not apply (``kernel="numpy"``, a model without a
        compiled one): the inverse codes (``inverse_codes``), the Ritz basis code
        with its Fourier order and linear flag, the polynomial exponents E and the Ritz
        baseline c* of the extended Jacobian (the env's, or the blend's ej part's; zeros
        without one)."""
        inverse, model = self.inverse, getattr(self.robot, "compiled_model", None)
        if self.kernel == "numpy" or model is None or type(inverse) not in BUILT_IN:
            return None  # an outside inverse runs in numpy
        parts = (inverse.first, inverse.second) if isinstance(inverse, Blend) else (inverse,)
        maps = [p.map for p in parts if isinstance(p, ExtendedJacobian)]
        if any(mp.to_dict() != maps[0].to_dict() for mp in maps[1:]):
            return None  # two ej parts of different maps: the kernels take one
        basis, E = compiled_basis(maps[0].basis if maps else None)
        C0 = maps[0].coefficients if maps else np.zeros((self.robot.n, 1))
        kind, params = model()
        # C0 as a writable copy: a map's read-only coefficients would be a second
        # specialisation of the entry kernels beside the other inverses' zeros
        return (kind, params, inverse_codes(inverse), basis, E,
                np.array(C0, dtype=np.float64, order="C"))

    @property
    def engine(self) -> str:
        """"numba" where a step runs the compiled kernel, "numpy" where it runs the numpy path
        (``kernel="numpy"``, or a configuration the kernels lack)."""
        return "numba" if self._has_kernel() and self._compiled() else "numpy"

    def _compiled(self) -> bool:
        """Whether this episode runs the compiled kernel where the configuration has one."""
        return self._live and (self.custom_reference is None or self._ref_points is not None)

    @property
    def entry_name(self) -> str:
        """The name of the entry kernel of this arm's family of models."""
        setup = self._kernel or getattr(self, "_torque_kernel", None)
        return entry_of(self.entry_family, setup[0] if setup else None)

    @property
    def entry_kernel(self):
        """This kind of arm's compiled entry kernel (its first use imports numba)."""
        return entry_kernel(self.entry_name)

    def _choose_engine(self) -> None:
        """``kernel="auto"``, at a reset of every row: the compiled kernel once it needs no
        compiling, else numpy while a background process compiles it
        (:func:`~ikgym.envs.jit.compile_behind`). Fewer than PARALLEL_ROWS rows run their first
        episode on numpy unless the kernel already ran in this process: a short script then
        never imports numba (0.3 s) nor loads the kernel from the cache (0.45 s)."""
        self._episodes += 1
        if self.kernel != "auto" or self._live or not self._has_kernel():
            return
        if self._episodes == 1 and self.num < PARALLEL_ROWS and not loaded(self.entry_name):
            return
        self._live = jit.ready(self.entry_kernel)
        if not self._live:
            jit.compile_behind(self.entry_kernel)

    def _has_kernel(self) -> bool:
        """Whether this configuration has a compiled kernel (:meth:`_setup_kernel`)."""
        return bool(self._kernel)

    def _kernel_waypoints(self) -> np.ndarray:
        return self.waypoints if self._ref_points is None else self._ref_points

    #: the subclass's own arguments and their defaults (taken out of ``flat`` by _configure)
    options: dict[str, Any] = {}

    def _configure(self, flat: dict) -> None:
        """Take the subclass's own arguments out of ``flat``."""

    # -- scenario -------------------------------------------------------------------------------
    def _start(self, rng, q0=None, target=None) -> tuple[np.ndarray, np.ndarray, float]:
        """q(0), the reference's waypoints and its duration for one episode of this task."""
        sc, robot = self.scenario, self.robot
        q0 = sc.q0 if q0 is None else q0
        if self.task == "cycle":
            key = robot_key(robot)
            ref = Reference.cycle(robot.forward(np.array(CYCLE[key])), sc.cycles,
                                  sc.segment_time, sc.rest_legs)
            q0 = np.array(CYCLE[key][0]) if q0 is None else np.array(q0, dtype=float)
            return q0, ref.waypoints, ref.duration
        if self.task == "hold":
            q0 = np.array(REACH[robot_key(robot)][0] if q0 is None else q0, dtype=float)
            return q0, robot.forward(q0)[None], sc.duration
        q0 = np.array(REACH[robot_key(robot)][0] if q0 is None else q0, dtype=float)
        target = sc.target if target is None else target
        if sc.random_target and target is None:
            y_d = robot.forward(rng.uniform(0.05, np.pi / 2 - 0.05, robot.n))
        elif target is not None:
            y_d = np.array(target, dtype=float)
            if not robot.reaches(y_d):
                raise ValueError(f"target {y_d.tolist()} is outside the workspace of "
                                 f"{robot!r}; give a reachable target")
        else:
            y_d = np.array(REACH[robot_key(robot)][1])
        return q0, y_d[None], sc.duration

    def _check_start(self, q0: np.ndarray) -> float:
        """delta(q0) under the zero action; a start where the inverse (or, for the dynamics, J)
        is singular is refused. Computed once per start (the tasks restart from one q0) and
        kept for up to MAX_STARTS of them: the start of an episode costs no inverse."""
        key = q0.tobytes()
        known = self._starts.get(key)
        if known is not None:
            return known
        terms = self.robot.terms(q0[None])  # batched, as info() evaluates the row
        errors: dict = {}
        delta = self.inverse.leakage(q0[None], terms.J, terms.M,
                                     np.zeros((1, self.inverse.action_dim)), errors)
        if not errors and self.observe_velocity:
            try:
                full_row_rank(terms.J[0], "J")
            except InverseError as err:
                errors[0] = str(err)
        if errors:
            raise ValueError(f"q0 = {q0.tolist()} is a singular configuration for inverse "
                             f"{self.inverse.name!r}: {errors[0]}; choose another q0")
        if len(self._starts) >= MAX_STARTS:
            self._starts.clear()
        self._starts[key] = float(delta[0])
        return self._starts[key]

    def reset_rows(self, rows, rngs, options: dict | None = None) -> None:
        """Start a new episode in ``rows`` (indices), drawing from ``rngs[i]``; ``options`` as
        the env's reset takes them (the vector env's own ``reset_mask`` taken out)."""
        if len(rows) == self.num:  # no row is mid-episode: the engine may change
            self._choose_engine()
        options = reset_options(options)
        q0, target = options.pop("q0", None), options.pop("target", None)
        reference = options.pop("reference", None)
        if "reset_mask" in options:
            raise ValueError("options['reset_mask'] is for a vector env's reset (the rows to "
                             "reset); a single env resets its one arm: leave it out")
        if options:
            raise ValueError(f"unknown reset option(s) {shown(list(options))}; "
                             f"use q0, target and reference")
        per_row = isinstance(reference, (list, tuple))
        if reference is None and self._rows_ref is not None and len(rows) < self.num:
            # an autoreset under per-row references: the rows restart on their own ones
            reference, per_row, q0 = self._rows_ref, True, self._rows_q0 if q0 is None else q0
        if per_row:
            reference = self._row_references(reference, rows, q0)
        else:
            self._rows_ref = self._rows_q0 = None
            self.custom_reference = None if reference is None else self._custom(reference)
            self._ref, self._ref_points = np.zeros(3), None
            form = getattr(self.custom_reference, "compiled_form", None)
            if form is not None:  # a callable the kernel has compiled: run the kernel on it
                kind, points, period, cycles = form()
                self._ref = np.array([CURVE_CODES[kind], period, cycles])
                self._ref_points = np.ascontiguousarray(points, dtype=float)[None]
        n, m = self.robot.n, self.robot.m
        for i in rows:
            qi = None if q0 is None else _row_option(q0, "q0", n, i, self.num)
            yi = None if target is None else _row_option(target, "target", m, i, self.num)
            start, waypoints, duration = self._start(rngs[i], qi, yi)
            if reference is not None:  # the episode follows the given reference instead
                given = reference[i] if per_row else reference
                waypoints = np.asarray(given.waypoints, dtype=float)
                duration = float(given.duration)
            if start.shape != (n,) or not np.all(np.isfinite(start)):
                raise ValueError(f"q0 must be {n} finite joint angles, got {start.tolist()!r}")
            self.start_leakage[i] = self._check_start(start)
            if waypoints.shape[0] != self.waypoints.shape[1]:
                self.waypoints = np.zeros((self.num,) + waypoints.shape)
            self.waypoints[i], self.reference_duration = waypoints, duration
            self.t[i], self.q[i], self.qd[i] = 0.0, start, 0.0
            self.cycle_start_q[i], self.cycle[i] = start, 0
            self.has_frozen[i] = False
        rows = np.asarray(rows, dtype=int)
        self.y[rows] = self.robot.forward(self.q[rows])
        self.y0[rows] = self.y[rows]

    def _row_references(self, given, rows, q0) -> list:
        """Check a reset option ``reference`` given as a list, row i's reference at i (rows
        not reset keep theirs): :class:`~ikgym.envs.tasks.Reference` waypoints of one shape,
        or closed curves with a ``compiled_form`` of one kind, period and cycles; one
        duration. They stay in force for autoresets (with the q0 given beside them)."""
        if len(given) != self.num:
            raise ValueError(f"options['reference'] as a list needs one reference per row "
                             f"({self.num}), got {len(given)}")
        refs = list(given) if self._rows_ref is None else list(self._rows_ref)
        for i in rows:
            self._custom(given[i], row=True)
            refs[i] = given[i]
        forms = [r.compiled_form() if hasattr(r, "compiled_form") else None for r in refs]
        kinds = {None if f is None else (f[0], float(f[2]), int(f[3])) for f in forms}
        shapes = {np.shape(r.waypoints) for r in refs}
        if len(kinds) != 1 or (None in kinds and len(shapes) != 1):
            raise ValueError("per-row references must all be waypoints of one shape or all "
                             "closed curves of one kind, period and cycles; group the rows "
                             "by kind and make one env per group")
        if len({float(r.duration) for r in refs}) != 1:
            raise ValueError("per-row references must have one duration")
        self._rows_ref = refs
        if q0 is not None:
            kept = self._rows_q0 if self._rows_q0 is not None else np.zeros((self.num,
                                                                             self.robot.n))
            self._rows_q0 = kept.copy()
            for i in rows:
                self._rows_q0[i] = _row_option(q0, "q0", self.robot.n, i, self.num)
        (kind,) = kinds
        self.custom_reference, self._ref, self._ref_points = None, np.zeros(3), None
        if kind is not None:  # the kernel evaluates row i's curve from its points
            self.custom_reference = refs
            self._ref = np.array([CURVE_CODES[kind[0]], kind[1], kind[2]])
            self._ref_points = np.ascontiguousarray([f[1] for f in forms if f is not None],
                                                    dtype=float)
        return refs

    def _custom(self, reference, row: bool = False):
        """Check a reset option ``reference``: a :class:`~ikgym.envs.tasks.Reference` (any
        rows), or for a single env any y_d(t) -> (y_d, y_d') with ``waypoints`` (its start),
        ``segment_time`` (the env's: a cycle closes every three legs) and ``duration``."""
        m = self.robot.m
        for attr in ("waypoints", "segment_time", "duration"):
            if not hasattr(reference, attr):
                raise ValueError(f"options['reference'] needs a {attr!r} attribute (e.g. an "
                                 f"ikgym.envs.tasks.Reference), got {shown(reference)}")
        wp = finite_rows(reference.waypoints, "options['reference'].waypoints", m,
                         f"(W, {m}) finite numbers")
        if wp.ndim != 2:
            raise ValueError(f"options['reference'].waypoints must be (W, {m}) finite numbers")
        segment_time = finite_number(reference.segment_time, "options['reference'].segment_time")
        if not np.isclose(segment_time, self.segment_time):
            raise ValueError(f"options['reference'].segment_time = {segment_time} "
                             f"differs from the env's segment_time = {self.segment_time}; make "
                             f"the env with segment_time={segment_time}")
        positive(reference.duration, "options['reference'].duration")
        if isinstance(reference, Reference):
            return None  # its waypoints are the core's own representation
        if row and callable(reference) and hasattr(reference, "compiled_form"):
            return reference
        if row:  # a plain callable in the list would be followed by its waypoints alone
            raise ValueError("options['reference'] as a list takes References (waypoints) or "
                             "closed curves with a compiled_form; give a single env's callable "
                             "as options['reference'] itself")
        if self.num != 1 or not callable(reference):
            raise ValueError("a callable options['reference'] is for a single env; vector envs "
                             "take a Reference (waypoints), or a list of one reference per "
                             "row (closed curves with a compiled_form)")
        return reference

    def reference(self, t, rows=slice(None)):
        if isinstance(self.custom_reference, list):  # per row: row i's curve at t[i]
            index = np.arange(self.num)[rows]
            times = np.broadcast_to(np.asarray(t, dtype=float), (self.num,))[rows]
            pairs = [self.custom_reference[i](float(ti)) for i, ti in zip(index, times,
                                                                          strict=True)]
            return (np.array([p[0] for p in pairs], dtype=float).reshape(times.shape + (-1,)),
                    np.array([p[1] for p in pairs], dtype=float).reshape(times.shape + (-1,)))
        if self.custom_reference is not None:  # single env: y_d(t) of the given reference
            t = np.asarray(t, dtype=float)
            y, rate = self.custom_reference(float(t.reshape(-1)[0]))
            if not (np.all(np.isfinite(y)) and np.all(np.isfinite(rate))):
                raise ValueError(f"options['reference'] returned a non-finite y_d or y_d' at "
                                 f"t = {float(t.reshape(-1)[0]):.6g} s; it must return finite "
                                 f"numbers")
            shape = t.shape + (self.robot.m,)
            return np.broadcast_to(y, shape).copy(), np.broadcast_to(rate, shape).copy()
        return evaluate(self.waypoints[rows], self.segment_time, t)

    # -- step -----------------------------------------------------------------------------------
    def step(self, a: np.ndarray):
        """Advance every row by dt under the actions a (N, d) (finite, checked by the caller).

        Returns observations, rewards, terminated, truncated and the info arrays; ``singular``
        and ``diverged`` in the info map a row to its message."""
        if not (self._kernel and self._compiled()):
            return self._step(self._prepare(a))
        if self.residual_mode == "episode":
            a = self._prepare(a)  # else the kernel clips
        a = np.asarray(a, dtype=np.float64)
        return self._compiled_step(a, *self._kernel_call(a))

    def step_one(self, a: np.ndarray) -> tuple:
        """The step of the single env (N = 1) under a (1, d) float64 action: observation (D,),
        reward, terminated, truncated and the info of Python scalars (:func:`row_info`).

        Where the compiled kernel finishes the row, all of it is read off the kernel's output
        row as scalars: a numpy operation on one row costs as much as on many, so the N-row
        bookkeeping of :meth:`step` would cost more than the kernel."""
        if not (self._kernel and self._compiled()):
            return row_step(self.step(a))
        if self.residual_mode == "episode":
            a = self._prepare(a)
        kernel, args, _ = self._kernel_call(a)
        with first_call(kernel):
            kernel(*args)
        out = args[-1]
        o = out[0]
        ok, error, leakage, drift, ee, reward = o[:6].tolist()
        if not ok:
            return row_step(self._redo(a, out))
        n, m, x = self._layout
        self.q = out[:, 6:6 + n].copy()
        if self.observe_velocity:
            self.qd = out[:, 6 + n:6 + x].copy()
        self.y = out[:, 6 + x:6 + x + m]
        t = float(self.t[0]) + self.dt
        self.t[0] = t
        cycle = int(self.cycle[0])
        info = {"t": t, "task_error": error, "leakage": leakage, "drift": drift, "cycle": cycle,
                "ee_displacement": ee, "q": o[6:6 + n]}
        if self.task == "cycle" and legs_done(t, self.segment_time) >= 3 * (cycle + 1):
            closure = float(np.linalg.norm(self.q - self.cycle_start_q, axis=-1)[0])
            reward -= self.reward_weights.w_closure * (closure * closure)
            self.cycle[0] = cycle + 1
            self.cycle_start_q[0] = self.q[0]
            info["closure_error"] = closure
        return o[6 + x + m:], reward, False, t >= self.reference_duration - 1e-9, info

    def _kernel_call(self, a: np.ndarray) -> tuple:
        """(compiled kernel, its arguments ending with a fresh output array, the indices of the
        per-row ones) for one step under the actions a (set by the subclasses)."""
        raise NotImplementedError

    def _prepare(self, a: np.ndarray) -> np.ndarray:
        """The actions in force: clipped to the box, and held in ``residual_mode="episode"``."""
        a = np.clip(a, -1.0, 1.0)
        if self.residual_mode == "episode":
            new = ~self.has_frozen
            self.frozen[new], self.has_frozen[new] = a[new], True
            a = self.frozen.copy()
        return a

    def _step(self, a: np.ndarray):
        singular: dict = {}
        diverged: dict = {}
        q_before, qd_before = self.q.copy(), self.qd.copy()
        q, qd = self._advance(a, singular, diverged)
        if self._kernel_rows is not None:  # rows the compiled kernel finished keep its values
            ok_rows, q_compiled, qd_compiled = self._kernel_rows
            q = np.where(ok_rows[:, None], q_compiled, q)
            qd = np.where(ok_rows[:, None], qd_compiled, qd)
            for i in np.flatnonzero(ok_rows):
                singular.pop(int(i), None), diverged.pop(int(i), None)
        finite = np.all(np.isfinite(q), axis=-1) & np.all(np.isfinite(qd), axis=-1)
        for i in np.flatnonzero(~finite):
            if int(i) not in singular:
                diverged.setdefault(int(i), f"the state became non-finite at t = "
                                            f"{self.t[i]:.3f} s")
        failed = np.zeros(self.num, dtype=bool)
        failed[list(singular) + list(diverged)] = True
        ok = ~failed
        self.q = np.where(failed[:, None], q_before, q)
        self.qd = np.where(failed[:, None], qd_before, qd)
        self.t[ok] += self.dt
        info = self.info(a)
        reward = -(self.reward_weights.w_error * info["task_error"] ** 2
                   + self.reward_weights.w_leakage * info["leakage"]) * self.dt
        return self._finish(self.observation(), reward, failed, info, singular, diverged)

    def _finish(self, obs, reward, failed, info, singular, diverged):
        """Cycle closures, the reward of ended rows, truncation."""
        ok = True if failed is self._no_row else ~failed
        closure = None
        if self.task == "cycle":
            closure = np.full(self.num, np.nan)
            legs = np.round(self.t / self.segment_time, 9).astype(int)
            ends = legs >= 3 * (self.cycle + 1)
            if failed is not self._no_row:
                ends &= ok
            if np.logical_or.reduce(ends):
                closure[ends] = np.linalg.norm(self.q[ends] - self.cycle_start_q[ends], axis=-1)
                reward[ends] -= self.reward_weights.w_closure * closure[ends] ** 2
                self.cycle[ends] += 1
                self.cycle_start_q[ends] = self.q[ends]
        if closure is not None:
            info["closure_error"] = closure
        if singular or diverged:
            reward[failed] = self.reward_weights.singular
        truncated = self.t >= self.reference_duration - 1e-9
        if failed is not self._no_row:
            truncated &= ok
        info["singular"], info["diverged"] = singular, diverged
        return obs, reward, failed, truncated, info

    def info(self, a, leakage: np.ndarray | None = None) -> dict:
        """The per-row info of the current state (arrays over the rows); ``leakage``: delta of
        the rows where it is known (``start_leakage`` right after a reset)."""
        terms = self.robot.terms(self.q)
        self.y = terms.y
        y_d, _ = self.reference(self.t)
        if leakage is None:
            errors: dict = {}
            delta = self.inverse.leakage(self.q, terms.J, terms.M, a, errors)
            delta[list(errors)] = np.inf
        else:
            delta = leakage.copy()
        return {
            "t": self.t.copy(),
            "task_error": np.linalg.norm(terms.y - y_d, axis=-1),
            "leakage": delta,
            "drift": np.linalg.norm(self.q - self.cycle_start_q, axis=-1),
            "cycle": self.cycle.copy(),
            "ee_displacement": np.linalg.norm(terms.y - self.y0, axis=-1),
            "q": self.q.copy(),
        }

    def observation(self) -> np.ndarray:
        """(sin q, cos q[, q'], e, y_d', t / T), clipped to the observation bounds."""
        y_d, yd_dot = self.reference(self.t)
        phase = np.minimum(self.t / self.reference_duration, 1.0)[:, None]
        parts = [np.sin(self.q), np.cos(self.q)] + ([self.qd] if self.observe_velocity else [])
        obs = np.concatenate(parts + [self.y - y_d, yd_dot, phase], axis=-1)
        return np.clip(obs, -self.obs_high, self.obs_high)

    def _advance(self, a, singular: dict, diverged: dict):
        raise NotImplementedError

    def _compiled_step(self, a, kernel, args: tuple, rows: tuple):
        """One step through the compiled ``kernel`` (``args`` end with its output ``out``,
        ``rows`` index the per-row ones): out per row is ok, |e|, delta, drift, ee
        displacement, reward, q[, q'], k(q), observation. Rows it could not finish are
        stepped again in numpy (which gives the value or the reason), keeping the others."""
        with first_call(kernel):
            if self.num < PARALLEL_ROWS:
                kernel(*args)
            else:
                run_rows(kernel, args, rows)
        out = args[-1]
        n, m, x = self._layout
        if not np.minimum.reduce(out[:, 0]):
            return self._redo(a, out)
        self.q = out[:, 6:6 + n].copy()
        if self.observe_velocity:
            self.qd = out[:, 6 + n:6 + x].copy()
        self.y = out[:, 6 + x:6 + x + m]
        self.t += self.dt
        info = {"t": self.t.copy(), "task_error": out[:, 1], "leakage": out[:, 2],
                "drift": out[:, 3], "cycle": self.cycle.copy(), "ee_displacement": out[:, 4],
                "q": self.q.copy()}
        return self._finish(out[:, 6 + x + m:], out[:, 5], self._no_row, info, {}, {})

    def _redo(self, a, out: np.ndarray):
        """The step in numpy for the rows the kernel could not finish (which gives the value or
        the reason), keeping the rows it finished."""
        n, _, x = self._layout
        qd = out[:, 6 + n:6 + x].copy() if self.observe_velocity else self.qd
        self._kernel_rows = (out[:, 0] > 0, out[:, 6:6 + n].copy(), qd)
        try:
            return self._step(self._prepare(a))
        finally:
            self._kernel_rows = None


def legs_done(t: float, segment_time: float) -> int:
    """The legs of the reference completed by time t, as ``_finish`` counts them for every row
    (``np.round(t / segment_time, 9).astype(int)``: numpy rounds by scaling, rint, unscaling).
    Beyond the floats (a subnormal segment_time) no leg is counted, as numpy's cast makes it."""
    scaled = t / segment_time * 1e9
    return int(round(scaled) / 1e9) if math.isfinite(scaled) else 0


def row_info(info: dict, i: int = 0) -> dict:
    """Row i of the batched info as the single env's dict of scalars."""
    out = {"t": float(info["t"][i]), "task_error": float(info["task_error"][i]),
           "leakage": float(info["leakage"][i]), "drift": float(info["drift"][i]),
           "cycle": int(info["cycle"][i]), "ee_displacement": float(info["ee_displacement"][i]),
           "q": info["q"][i]}
    closure = info.get("closure_error")
    if closure is not None and closure[i] == closure[i]:  # not NaN
        out["closure_error"] = float(closure[i])
    for key in ("singular", "diverged"):
        if i in info.get(key, ()):
            out[key] = info[key][i]
    return out


def row_step(result: tuple, i: int = 0) -> tuple:
    """Row i of a batched step's (obs, reward, terminated, truncated, info) as a single env's."""
    obs, reward, terminated, truncated, info = result
    return obs[i], float(reward[i]), bool(terminated[i]), bool(truncated[i]), row_info(info, i)


def reset_options(options) -> dict:
    """Gymnasium's reset ``options``, a dict or None, as a fresh dict."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict (or None), got {type(options).__name__}")
    return dict(options or {})


def _row_option(value, name: str, size: int, i: int, num: int) -> np.ndarray:
    """Row i of a reset option given for every row (size,) or row by row (num, size)."""
    arr = finite_rows(value, f"options[{name!r}]", size, f"{size} finite numbers")
    if arr.shape == (num, size):
        arr = arr[i]
    if arr.shape != (size,):
        raise ValueError(f"options[{name!r}] must be {size} finite numbers (or {num} rows of "
                         f"them), got shape {arr.shape}")
    return arr


def _stage_guard(deriv: np.ndarray, failed: dict) -> np.ndarray:
    """Rows of a stage derivative that are not finite are recorded and zeroed."""
    bad = ~np.all(np.isfinite(deriv), axis=-1)
    if bad.any():
        for i in np.flatnonzero(bad):
            failed.setdefault(int(i), "the joint rates became non-finite")
        deriv = np.where(bad[:, None], 0.0, deriv)
    return deriv


class KinematicCore(ArmCore):
    """q' = J#(q)(y_d' - gamma (k(q) - y_d)) integrated by RK4."""

    tasks = KINEMATIC_TASKS
    entry_family = "kinematic_step"
    defaults = {"scenario": {}, "integrator": {"dt": 0.05, "substeps": 1}}

    def qdot(self, t, q, a, singular: dict) -> np.ndarray:
        y_d, yd_dot = self.reference(t)
        controller = getattr(self.inverse, "task_velocity", None)
        if controller is not None:  # a method that closes its own loop: q' = f(q, y_d, y_d')
            return controller(q, y_d, yd_dot, singular)
        terms = self.robot.terms(q)
        v = yd_dot - self.gamma * (terms.y - y_d)
        return self.inverse.velocity(q, terms.J, v, a, terms.M, singular)

    def _advance(self, a, singular, diverged):
        h, t, q = self.dt / self.substeps, self.t.copy(), self.q

        def f(t, x):
            return (_stage_guard(self.qdot(t, x[0], a, singular), diverged),)

        for _ in range(self.substeps):
            (q,) = rk4(f, t, (q,), h)
            t += h
        with np.errstate(invalid="ignore"):
            jump = np.abs(q - self.q).max(axis=-1)
        for i in np.flatnonzero(~(jump <= MAX_JOINT_STEP)):
            if int(i) not in singular and np.isfinite(jump[i]):
                diverged.setdefault(int(i), (
                    f"the motion diverged at t = {self.t[i]:.3f} s: a joint moved "
                    f"{jump[i]:.3g} rad in one step (more than {MAX_JOINT_STEP:.3g} rad)"))
        return q, self.qd

    # -- the compiled path ----------------------------------------------------------------------
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._kernel = self._setup_kernel() or False

    def _setup_kernel(self) -> tuple | None:
        """The compiled kernel's fixed arguments, or None where it does not apply."""
        compiled = self._compiled_model()
        if compiled is None:
            return None
        kind, params, codes, basis, E, C0 = compiled
        inverse, n, m = self.inverse, self.robot.n, self.robot.m
        fpar = np.array([inverse.null_scale, getattr(inverse, "damping", 0.0), self.gamma,
                         self.dt, getattr(inverse, "residual_scale", 0.0), self.segment_time,
                         0.0, self.reward_weights.w_error, self.reward_weights.w_leakage])
        shape = (self.num, 6 + n + m + self.obs_high.size)
        return kind, params, codes, basis, E, np.ascontiguousarray(C0), fpar, shape

    def _kernel_call(self, a):
        assert self._kernel  # called only where the kernel runs
        kind, (P1, P2, P3, _), code, basis, E, C0, fpar, shape = self._kernel
        fpar[6] = self.reference_duration
        out = np.empty(shape)  # fresh each step: the info and state are views of it
        return self.entry_kernel, (
            kind, P1, P2, P3, code, basis, E, C0, fpar, self.substeps, self.t, self.q, a,
            self._kernel_waypoints(), self._ref, self.y0, self.cycle_start_q, self.obs_high,
            out), (10, 11, 12, 13, 15, 16, 18)


class DynamicCore(ArmCore):
    """M q'' + C q' + D = Gamma, Gamma = J^T F + (I - J^T J#^T) Gamma_0 (see DynamicEnv)."""

    tasks = DYNAMIC_TASKS
    entry_family = "dynamic_step"
    observe_velocity = True
    defaults = {"scenario": {"task": "hold", "duration": 10.0},
                "integrator": {"dt": 0.02, "substeps": 4}}

    options = {"backend": "analytic", "kp": 25.0, "kd": 10.0, "gamma0_gain": HOLD_GAIN,
               "max_speed": 50.0}

    def _configure(self, flat):
        given = {k: flat.pop(k) for k in self.options if k in flat}
        flat.update({k: given.get(k, v) for k, v in self.options.items()})
        backend = choice(flat.pop("backend"), "backend", BACKENDS)
        self.backend = backend
        if backend == "pymunk":
            if not isinstance(self.robot, PlanarArm):
                raise ValueError(f"backend='pymunk' supports planar arms only, not "
                                 f"{self.robot!r}")
            if self.num != 1:
                raise ValueError("backend='pymunk' steps one arm; the vector envs use the "
                                 "analytic backend")
            if not {"substeps", "integrator"} & self.given:  # pymunk's default
                self.integrator = Integrator(self.integrator.dt, 40)
        if backend == "mujoco":
            from .mujoco_arm import physics_arm

            if self.num != 1:
                raise ValueError("backend='mujoco' steps one arm; the vector envs use the "
                                 "analytic backend")
            self.physics = physics_arm(self.robot)  # the URDF arm MuJoCo integrates
        self.kp = non_negative(flat.pop("kp"), "kp")
        self.kd = non_negative(flat.pop("kd"), "kd")
        self.gamma0_gain = finite_number(flat.pop("gamma0_gain"), "gamma0_gain")
        self.max_speed = positive(flat.pop("max_speed"), "max_speed", MAX_SPEED_BOUND)
        self.q_ref = np.array(HOLD_Q_REF[robot_key(self.robot)])
        self.sim: PymunkPlanarArm | MujocoArm | None = None  #: the pymunk or MuJoCo arm

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        kernel = self._setup_kernel()
        # the analytic backend steps in the kernel; pymunk and MuJoCo integrate the torque
        # the kernel computes (its torque_only mode)
        self._kernel = kernel if self.backend == "analytic" and kernel else False
        self._torque_kernel = kernel if self.backend != "analytic" else None

    def _has_kernel(self) -> bool:
        """The controller runs compiled (and, on the analytic backend, the whole step)."""
        return bool(self._kernel or self._torque_kernel)

    def _setup_kernel(self) -> tuple | None:
        """The compiled kernel's fixed arguments, or None."""
        compiled = self._compiled_model()
        if compiled is None:
            return None
        kind, params, codes, basis, E, C0 = compiled
        inverse, n, m = self.inverse, self.robot.n, self.robot.m
        fpar = np.array([inverse.null_scale, getattr(inverse, "damping", 0.0), self.kp,
                         self.kd, self.dt, getattr(inverse, "residual_scale", 0.0),
                         self.segment_time, 0.0, self.reward_weights.w_error,
                         self.reward_weights.w_leakage, self.gamma0_gain, self.max_speed,
                         float(self.backend != "analytic")])
        shape = (self.num, 6 + 2 * n + m + self.obs_high.size)
        return kind, params, codes, basis, E, np.ascontiguousarray(C0), fpar, shape

    def _compiled_torque(self, t, q, qd, a) -> np.ndarray | None:
        """The controller's torque from the kernel (torque_only), or None where it could not
        finish a row (the numpy path then gives the torque or the reason)."""
        if not (self._torque_kernel and self._compiled()):
            return None
        kind, (P1, P2, P3, P4), code, basis, E, C0, fpar, shape = self._torque_kernel
        fpar[7] = self.reference_duration
        out = np.empty(shape)

        def arg(x):
            return np.ascontiguousarray(x, dtype=np.float64)

        kernel = self.entry_kernel
        with first_call(kernel):
            kernel(kind, P1, P2, P3, P4, code, basis, E, C0, fpar, self.substeps,
                         arg(t), arg(q), arg(qd), arg(a), self._kernel_waypoints(), self._ref,
                         self.y0, self.cycle_start_q, self.q_ref, self.obs_high, out)
        if not np.minimum.reduce(out[:, 0]):
            return None
        return out[:, 6:6 + self.robot.n]

    def _kernel_call(self, a):
        assert self._kernel  # called only where the kernel runs
        kind, (P1, P2, P3, P4), code, basis, E, C0, fpar, shape = self._kernel
        fpar[7] = self.reference_duration
        out = np.empty(shape)  # fresh each step: the info and state are views of it
        return self.entry_kernel, (
            kind, P1, P2, P3, P4, code, basis, E, C0, fpar, self.substeps, self.t, self.q,
            self.qd, a, self._kernel_waypoints(), self._ref, self.y0, self.cycle_start_q,
            self.q_ref, self.obs_high, out), (11, 12, 13, 14, 15, 17, 18, 21)

    def reset_rows(self, rows, rngs, options=None):
        super().reset_rows(rows, rngs, options)
        if self.backend == "pymunk":
            from .pymunk_arm import PymunkPlanarArm

            r = self.robot
            assert isinstance(r, PlanarArm)  # _configure admits planar arms only
            self.sim = PymunkPlanarArm(r.lengths, r.masses, r.g, self.q[0], self.qd[0],
                                       substeps=1, payload=r.payload)
        elif self.backend == "mujoco":
            from .mujoco_arm import MujocoArm

            self.sim = MujocoArm(self.physics, self.q[0], self.qd[0])

    def torque(self, t, q, qd, a, singular: dict, terms=None) -> np.ndarray:
        """Gamma = J^T F + (I - J^T J#^T) Gamma_0 at (t, q, q') for every row."""
        if terms is None:
            tau = self._compiled_torque(t, q, qd, a)
            if tau is not None:
                return tau
        terms = self.robot.terms(q, qd) if terms is None else terms
        J, M, bias = terms.J, terms.M, terms.bias
        y_d, yd_dot = self.reference(t)
        controller = getattr(self.inverse, "task_torque", None)
        if controller is not None:  # a method's own torque law (the hold's y_d'' is 0)
            return controller(q, qd, y_d, yd_dot, np.zeros_like(y_d), singular)
        # k(q) as robot.forward sums it (not terms.y, equal to rounding): the hold runs that
        # diverge amplify rounding, and this keeps them bit-identical to the published ones
        ydd_cmd = (-self.kd * ((J @ qd[..., None])[..., 0] - yd_dot)
                   - self.kp * (self.robot.forward(q) - y_d))
        MinvJt = np.linalg.solve(M, transpose(J))
        rhs = ydd_cmd - terms.Jdot_qd + (transpose(MinvJt) @ bias[..., None])[..., 0]
        F = _safe(np.linalg.solve, J @ MinvJt, rhs[..., None])[..., 0]
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(F).max(axis=-1) < 1e12)
        if bad.any():
            def checked(i):
                full_row_rank(J[i], "J")
                return F[i]
            F = _repair(F, bad, checked, singular)
        Jinv = self.inverse.matrix(q, J, M, a, singular)
        gamma0 = self.gamma0_gain * (q - self.q_ref)
        return (transpose(J) @ F[..., None])[..., 0] + self.inverse.null_torque(J, Jinv,
                                                                                gamma0, a)

    def accel(self, t, q, qd, a, singular: dict) -> np.ndarray:
        terms = self.robot.terms(q, qd)
        tau = self.torque(t, q, qd, a, singular, terms)
        # Gamma - C q' - D in this order (not Gamma - bias): bit-identical published hold runs
        rhs = tau - self.robot.coriolis(q, qd) - self.robot.gravity(q)
        return np.linalg.solve(terms.M, rhs[..., None])[..., 0]

    def _advance(self, a, singular, diverged):
        h, t, q, qd = self.dt / self.substeps, self.t.copy(), self.q, self.qd

        def f(t, x):
            return x[1], _stage_guard(self.accel(t, x[0], x[1], a, singular), diverged)

        live = np.ones(self.num, dtype=bool)
        for _ in range(self.substeps):
            if self.backend != "analytic":  # pymunk or MuJoCo integrates, torque held over h
                assert self.sim is not None  # reset_rows made it
                self.sim.step(h, self.torque(t, q, qd, a, singular)[0])
                q, qd = self.sim.q[None], self.sim.qd[None]
            else:
                q, qd = rk4(f, t, (q, qd), h)
            t += h
            speed = np.abs(qd).max(axis=-1)
            with np.errstate(invalid="ignore"):
                over = live & ~(speed <= self.max_speed)
            for i in np.flatnonzero(over):
                if int(i) not in singular:
                    diverged.setdefault(int(i), (
                        f"the motion diverged at t = {t[i]:.3f} s: |q'| = {speed[i]:.3g} "
                        f"rad/s exceeds max_speed = {self.max_speed}"))
            failed = list(singular) + list(diverged)
            if failed:  # rows that ended keep a finite state for the remaining substeps
                live[failed] = False
                q, qd = q.copy(), qd.copy()
                q[failed], qd[failed] = self.q[failed], self.qd[failed]
        return q, qd
