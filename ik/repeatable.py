"""Repeatable IK outside Gymnasium: the closed-loop extended-Jacobian controller of Section 2.

.. math:: \\dot q = J^{E\\#}(q)\\,(\\dot y_d - \\gamma\\,(k(q) - y_d)),
          \\qquad \\begin{bmatrix} J(q) \\\\ Dh(q) \\end{bmatrix} \\dot q
          = \\begin{bmatrix} \\dot y_d - \\gamma (k(q) - y_d) \\\\ 0 \\end{bmatrix},

with h the Ritz-fitted augmenting map (paper eq. (20)): h(q) stays at h(q(0)) along the motion,
so a closed task path brings the joints back to where they started (no drift).
"""

from __future__ import annotations

import os

import numpy as np
from scipy.integrate import solve_ivp

from ..fitting import AugmentingMap, Box, fit
from ..inverses import extended_jacobian, extended_jacobian_inverse, full_row_rank
from ..robots import Manipulator, make_robot
from ..robots.validation import finite_rows, non_negative, positive, positive_int, shown

#: most time samples one ``track`` call may ask for
MAX_SAMPLES = 10_000_000
#: most RK45 steps one ``track`` call takes by default (its ``max_steps``): a long span of a
#: moving reference would otherwise integrate without end (6 evaluations of q' a step)
MAX_STEPS = 100_000


def extended_velocity(J, Dh, v) -> np.ndarray:
    """q' with [J; Dh] q' = [v; 0], batched over leading axes: one LAPACK solve for the batch.

    Exactly singular rows (and rows whose q' blows up) are re-derived by
    :func:`ikgym.inverses.extended_jacobian_inverse`, which raises
    :class:`~ikgym.inverses.SingularConfigurationError` naming the smallest singular value.
    """
    J, v = np.asarray(J, dtype=float), np.asarray(v, dtype=float)
    Jbar = extended_jacobian(J, Dh)
    m, n = J.shape[-2], Jbar.shape[-1]
    rhs = np.concatenate([v, np.zeros(v.shape[:-1] + (n - m,))], axis=-1)[..., None]
    try:
        qd = np.linalg.solve(Jbar, rhs)[..., 0]
    except np.linalg.LinAlgError:
        qd = np.full(rhs.shape[:-1], np.nan)
    flat, rows, vs = qd.reshape(-1, n), Jbar.reshape(-1, n, n), v.reshape(-1, m)
    with np.errstate(invalid="ignore", over="ignore"):
        bad = ~(np.sum(flat * flat, axis=-1) < 1e12)
    for i in np.flatnonzero(bad):  # say why, or give the validated value
        full_row_rank(rows[i], "extended Jacobian [J; Dh]")
        flat[i] = extended_jacobian_inverse(rows[i, :m], rows[i, m:]) @ vs[i]
    qd = flat.reshape(qd.shape)
    return qd


class RepeatableIK:
    """Closed-loop IK with the extended Jacobian of a Ritz map: repeatable on closed paths.

    ``robot``: a Manipulator or a robot name (``"planar3r"``, ``"puma560"``, ``"panda"``, ...).
    ``ritz_map``: an :class:`~ikgym.fitting.AugmentingMap` (or the path of one saved as JSON);
    ``None`` fits one with :func:`ikgym.fitting.fit` (``basis``, ``degree``, over ``region``, a
    :class:`~ikgym.fitting.Box` or None for the fit's default, to ``tol``). ``gain`` is the
    feedback gain gamma [1/s] on the task error.

    >>> from ikgym.fitting import Linear
    >>> ik = RepeatableIK("planar3r", AugmentingMap(Linear(3), [0.485, -0.064, 0.107]))
    >>> q = np.array([np.pi / 6, np.pi / 2, np.pi / 3])
    >>> qd = ik.velocity(q, ik.robot.forward(q) + [0.0, 0.1], [0.0, 0.0])
    >>> bool(np.allclose(ik.robot.jacobian(q) @ qd, [0.0, 0.05]))  # gamma (y_d - k(q))
    True
    >>> bool(np.isclose(ik.map.Dh(q) @ qd, 0.0).all())  # h(q) does not move
    True
    """

    def __init__(self, robot, ritz_map: AugmentingMap | str | None = None, gain: float = 0.5,
                 *, basis: str = "linear", degree: int = 1, region: Box | None = None,
                 tol: float = 1e-4):
        self.robot: Manipulator = make_robot(robot)
        self.gain = non_negative(gain, "gain")
        if isinstance(ritz_map, (str, os.PathLike)):
            ritz_map = AugmentingMap.load(ritz_map)
        if ritz_map is None:
            ritz_map = fit(self.robot, basis, region, degree=degree, tol=positive(tol, "tol")).map
        if not isinstance(ritz_map, AugmentingMap):
            raise ValueError(f"ritz_map must be an AugmentingMap, the path of one saved as JSON "
                             f"or None (fit one), got {shown(ritz_map)}")
        if ritz_map.n != self.robot.n or ritz_map.s != self.robot.s:
            raise ValueError(f"ritz_map is for n = {ritz_map.n}, s = {ritz_map.s}; "
                             f"{self.robot!r} has n = {self.robot.n}, s = {self.robot.s}")
        self.map = ritz_map

    def __repr__(self) -> str:
        return f"RepeatableIK({self.robot!r}, gain={self.gain})"

    def velocity(self, q, y_d, yd_dot) -> np.ndarray:
        """q' = J^E#(q) (y_d' - gain (k(q) - y_d)), batched over the leading axes of q, y_d,
        y_d' (they broadcast); shape (..., n)."""
        robot = self.robot
        q = finite_rows(q, "q", robot.n, f"{robot.n} joint angles")
        task = f"the m = {robot.m} task coordinates"
        y_d, yd_dot = (finite_rows(a, name, robot.m, task)
                       for a, name in ((y_d, "y_d"), (yd_dot, "yd_dot")))
        try:
            batch = np.broadcast_shapes(q.shape[:-1], y_d.shape[:-1], yd_dot.shape[:-1])
        except ValueError:
            raise ValueError(f"the leading (batch) axes of q {q.shape}, y_d {y_d.shape} and "
                             f"yd_dot {yd_dot.shape} must broadcast") from None
        q = np.broadcast_to(q, batch + (robot.n,))
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below
            v = yd_dot - self.gain * (robot.forward(q) - y_d)
            qd = extended_velocity(robot.jacobian(q), self.map.Dh(q),
                                   np.broadcast_to(v, batch + (robot.m,)))
        if not np.isfinite(qd).all():  # finite inputs whose q' overflows the floats
            raise ValueError("q' overflows the floats: y_d' - gain (k(q) - y_d) is too large; "
                             "give smaller y_d, yd_dot or gain")
        return qd

    def track(self, q0, reference, times, rtol: float = 1e-8, atol: float = 1e-10,
              max_steps: int | None = None) -> np.ndarray:
        """The joint trajectory q(times) from q(times[0]) = ``q0`` following ``reference``, a
        callable t -> (y_d(t), y_d'(t)) (e.g. :class:`ikgym.envs.tasks.Reference`), integrated by
        :func:`scipy.integrate.solve_ivp` (RK45 to ``rtol`` > 0 and ``atol`` >= 0, in at most
        ``max_steps`` steps, default :data:`MAX_STEPS`); shape (len(times), n). A singular
        configuration on the way raises the SingularConfigurationError that says where."""
        n = self.robot.n
        q0 = finite_rows(q0, "q0", n, f"{n} finite joint angles", batched=False)
        times = finite_rows(times, "times", None, "1-D, finite instants", batched=False)
        increasing = bool(np.all(np.diff(times) > 0))
        if not (1 <= times.size <= MAX_SAMPLES and increasing):
            raise ValueError(f"times must be 1 to {MAX_SAMPLES} finite, increasing instants, got "
                             f"{times.size}{'' if increasing else ', not increasing'}")
        rtol, atol = positive(rtol, "rtol"), non_negative(atol, "atol")
        max_steps = MAX_STEPS if max_steps is None else positive_int(max_steps, "max_steps")
        if times.size == 1:
            return q0[None].copy()
        evaluations, limit = 0, 6 * max_steps + 2  # RK45: 6 a step, 2 to choose the first step

        def rate(t, q):
            nonlocal evaluations
            evaluations += 1
            if evaluations > limit:
                raise ValueError(
                    f"tracking times {times[0]:.6g} to {times[-1]:.6g} s takes more than "
                    f"max_steps = {max_steps} RK45 steps (stopped at t = {t:.6g} s); track a "
                    f"shorter span of times, loosen rtol or raise max_steps")
            y_d, yd_dot = reference(t)
            return self.velocity(q, y_d, yd_dot)

        sol = solve_ivp(rate, (times[0], times[-1]), q0, t_eval=times, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"tracking stopped at t = {sol.t[-1]:.4g} s: {sol.message}")
        return sol.y.T
