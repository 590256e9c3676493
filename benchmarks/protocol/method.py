"""The method protocol: what an outside redundancy resolution gives the benchmark to be scored.

A velocity-level method is any object with a ``name`` and

.. math:: \\dot q = f(q, y_d, \\dot y_d)

as ``velocity(q, y_d, yd_dot)`` (one state: arrays of shape (n,), (m,), (m,); it returns (n,)).
The runner (:mod:`.runner`) integrates it as the envs integrate their own inverses (classical
RK4 at the scenario's dt). A discrete-time solver, which aims at y_d(t + dt) from q(t) (mink's
and pink's convention), takes ``dt=`` as a keyword: the runner then steps
q <- q + f(q, y_d(t + dt), y_d'(t + dt), dt) dt. Optional:

``reset(robot, q0)``
    called at the start of every run with the :class:`~ikgym.robots.Manipulator` and q(0)
    (also ``dt=`` where it takes it);
``right_inverse(q) -> (n, m)``
    the method's J#(q), for the leakage ``delta = |J M^-1 (I - J^T J#^T)|_F^2``; where absent,
    probed column by column from ``velocity`` (:meth:`MethodInverse.probe`);
``torque(q, qd, y_d, yd_dot, ydd) -> (n,)``
    the joint torque of the dynamic scenarios (the hold); where absent, the hold runs the env's
    own law Gamma = J^T F + (I - J^T J#^T) Gamma_0 with the method's ``right_inverse``, and a
    method with neither is "not applicable" there;
``scenarios``
    the names of the scenarios it runs (default: every one it can).

:class:`MethodInverse` puts such a method into an ikgym env as its inverse, so that the env's
own integrator, reference, termination and figures score it: the one runner for every method.
"""

from __future__ import annotations

import inspect
import time
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ...envs.inverse_choice import Inverse
from ...robots import Manipulator
from ...robots.validation import printable

#: task-coordinate step of the right-inverse probe of a discrete-time method
PROBE_STEP = 1e-6


@runtime_checkable
class IKMethod(Protocol):
    """A velocity-level redundancy resolution (see the module docstring for the optional
    ``reset``, ``right_inverse``, ``torque`` and ``scenarios``)."""

    name: str

    def velocity(self, q: np.ndarray, y_d: np.ndarray, yd_dot: np.ndarray) -> np.ndarray:
        """q' at the state q for the target y_d and its rate y_d'."""
        ...


class MethodFailure(RuntimeError):
    """The method raised, returned something that is no joint velocity (non-finite, the wrong
    shape) or ran past its time limit: the run stops and its row says why."""


def takes_dt(fn) -> bool:
    """Whether ``fn`` takes a ``dt`` keyword (a discrete-time solver)."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return "dt" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def one_line(err: BaseException) -> str:
    """The exception's type and the first line of its message, printable."""
    text = str(err).strip().splitlines()
    return printable(f"{type(err).__name__}: {text[0]}" if text else type(err).__name__, 300)


def method_name(method) -> str:
    """The method's ``name``: a non-empty printable string of at most 80 characters."""
    name = getattr(method, "name", None)
    if not isinstance(name, str) or not name.strip() or len(name) > 80 \
            or not name.isprintable() or name != name.strip():
        raise ValueError(f"a method needs a name: a printable string of 1 to 80 characters, "
                         f"got {printable(name, 80)}")
    return name


def check_method(method) -> None:
    """A ValueError saying what is missing where ``method`` does not follow the protocol."""
    method_name(method)
    if not callable(getattr(method, "velocity", None)):
        raise ValueError(f"method {method.name!r} has no velocity(q, y_d, yd_dot) -> q_dot; "
                         f"see ikgym.benchmarks.IKMethod")


class MethodInverse(Inverse):
    """An outside method as an env's inverse: the env integrates ``method.velocity`` (its
    :meth:`task_velocity`), its leakage uses the method's ``right_inverse`` (or the probe),
    and a dynamic env applies ``method.torque`` where the method has one. No action
    (``action_dim`` 0). Whatever the method returns is checked; anything but a finite array of
    the right shape, an exception of the method's or the time past ``deadline``
    (``time.monotonic()``) raises :class:`MethodFailure`."""

    action_meaning = "none: the method decides q' itself"

    def __init__(self, method, robot: Manipulator, dt: float | None = None,
                 deadline: float | None = None):
        super().__init__(robot)
        check_method(method)
        self.method, self.name, self.action_dim = method, method.name, 0
        self.dt = dt if takes_dt(method.velocity) else None  #: a discrete method's step
        self.deadline = deadline
        self._right = getattr(method, "right_inverse", None)
        self.task_torque = self._torque if callable(getattr(method, "torque", None)) else None

    def __repr__(self) -> str:
        return f"MethodInverse({self.name!r}, {self.robot!r})"

    def call(self, what: str, fn, *args, shape: tuple, **kwargs) -> np.ndarray:
        """``fn(*args)`` checked: a finite float array of ``shape``, in time."""
        try:
            out = fn(*args, **kwargs)
        except MethodFailure:
            raise
        except Exception as err:  # whatever the method raises ends its run, with the reason
            raise MethodFailure(f"{what} raised {one_line(err)}") from None
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise MethodFailure("the run passed its time limit")
        try:
            arr = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise MethodFailure(f"{what} returned {printable(out, 60)}, not numbers") from None
        if arr.shape != shape:
            raise MethodFailure(f"{what} returned shape {arr.shape}, not {shape}")
        if not np.all(np.isfinite(arr)):
            raise MethodFailure(f"{what} returned a non-finite value ({printable(arr, 60)})")
        return arr

    def velocity_of(self, q, y_d, yd_dot) -> np.ndarray:
        """The method's q' at one state (``dt=`` passed to a discrete-time method)."""
        extra: dict[str, Any] = {} if self.dt is None else {"dt": self.dt}
        return self.call("velocity", self.method.velocity, q.copy(), y_d.copy(),
                         yd_dot.copy(), shape=(self.robot.n,), **extra)

    def task_velocity(self, q, y_d, yd_dot, errors=None) -> np.ndarray:
        """q' of every row (the env's :meth:`~ikgym.envs.core.KinematicCore.qdot`)."""
        return np.stack([self.velocity_of(*row) for row in zip(q, y_d, yd_dot, strict=True)])

    def probe(self, q) -> np.ndarray:
        """J#_eff(q), (n, m): column j the response to the task velocity e_j at y_d = k(q)
        minus the response to none (continuous time: velocity(q, k(q), e_j) - velocity(q,
        k(q), 0); discrete time: the target moved by PROBE_STEP e_j, times dt / PROBE_STEP).
        Exact for a method linear in y_d' (or, discrete, in the target near k(q))."""
        y, m = self.robot.forward(q), self.robot.m
        zero = np.zeros(m)
        base = self.velocity_of(q, y, zero)
        if self.dt is None:
            cols = [self.velocity_of(q, y, e) - base for e in np.eye(m)]
        else:
            cols = [(self.velocity_of(q, y + PROBE_STEP * e, zero) - base) * self.dt
                    / PROBE_STEP for e in np.eye(m)]
        return np.stack(cols, axis=-1)

    def right_inverse(self, q) -> np.ndarray:
        """The method's J#(q), or the probe where it has no ``right_inverse``."""
        if self._right is None:
            return self.probe(q)
        return self.call("right_inverse", self._right, q.copy(),
                         shape=(self.robot.n, self.robot.m))

    def matrix(self, q, J, M, a, errors: dict | None = None) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return self.right_inverse(q)
        return np.stack([self.right_inverse(row) for row in q])

    def null_torque(self, J, Jinv, gamma0, a) -> np.ndarray:
        """(I - J^T J#^T) Gamma_0: there is no action."""
        return self._project(J, Jinv, np.asarray(gamma0, dtype=float))

    def _torque(self, q, qd, y_d, yd_dot, ydd, errors=None) -> np.ndarray:
        return np.stack([self.call("torque", self.method.torque, *(x.copy() for x in row),
                                   shape=(self.robot.n,))
                         for row in zip(q, qd, y_d, yd_dot, ydd, strict=True)])
