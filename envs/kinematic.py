"""Kinematic closed-loop IK environments: ikgym/Planar3R-v0 and ikgym/Puma560-v0."""

from __future__ import annotations

from .base import ArmEnv
from .core import KinematicCore


class KinematicEnv(ArmEnv):
    """Closed-loop inverse kinematics with the Jacobian inverse as a policy component.

    ## Description
    The paper's algorithm (Section 2): the joints follow

    .. math:: \\dot q = J^{\\#}(q)\\,(\\dot y_d - \\gamma\\,(k(q) - y_d(t))),

    integrated inside each step of ``dt`` seconds by ``substeps`` classical Runge-Kutta (RK4)
    steps. J# is the inverse chosen by ``inverse``: the Ritz-fitted extended Jacobian (``"ej"``,
    repeatable), the dynamically consistent (``"dc"``), the pseudo- (``"pinv"``) or damped
    least-squares (``"dls"``) inverse. Robots: the planar 3R and the 4-DOF PUMA 560.

    ## Action Space
    ``Box(-1, 1, (d,), float32)``. For ``inverse="ej"`` a residual on the Ritz coefficients,
    h(q) = (c* + residual_scale a)^T phi(q), d = p s (3 for the 3R, 4 for the PUMA with the
    linear basis). For the other inverses a null-space velocity
    (I - J# J) null_scale a, d = n. The zero action is the plain inverse (for "ej", the Ritz
    baseline). With ``residual_mode="episode"`` the first action of an episode is held for all of
    it (for "ej" the algorithm then stays a true, repeatable extended Jacobian).

    ## Observation Space
    ``Box(-high, high, (2n + 2m + 1,), float64)`` (the unwrapped q, in which drift shows, is
    ``info["q"]``):

    | Num              | Observation                                   | Min  | Max |
    |------------------|-----------------------------------------------|------|-----|
    | 0 .. n-1         | sin q_i                                       | -1   | 1   |
    | n .. 2n-1        | cos q_i                                       | -1   | 1   |
    | 2n .. 2n+m-1     | task error e = k(q) - y_d(t) (m; rad for phi) | -10  | 10  |
    | 2n+m .. 2n+2m-1  | reference rate y_d'(t)                        | -10  | 10  |
    | 2n+2m            | episode phase t / T                           | 0    | 1   |

    (e and y_d' are clipped to +-10.)

    ## Rewards
    Per step: -(w_error |e|^2 + w_leakage delta) dt, with delta the paper's leakage measure of the
    inverse in use; in ``task="cycle"``, at the end of every closed cycle also
    -w_closure |q_end - q_start|^2 (the joint-space closure error: repeatability).

    ## Starting State
    ``task="reach"``: the paper's q(0) and y_d (Section 5.2; 3R: q(0) = (pi/6, pi/2, pi/3),
    y_d = (0, 1.6); PUMA: q(0) = (pi/2, pi/2, pi/2, 0), y_d = (-0.13, 0.2, pi/3)), or a random
    reachable target y_d = k(q), q uniform in (0.05, pi/2 - 0.05)^n, with
    ``random_target=True``, or ``target`` (an unreachable one raises ``ValueError`` at reset)
    from ``q0``. ``task="cycle"``: q(0) the configuration of corner A of the closed
    path A -> B -> C -> A (Section 5.3), followed ``cycles`` times with rest-to-rest legs of
    ``segment_time`` seconds.

    ## Episode End
    Truncation at T (``duration`` for reach, 3 cycles x legs for cycle). Termination, with
    reward -100 and ``info["singular"]``, if J# cannot be formed (a singular or extended-singular
    configuration): the state keeps its last valid value, never NaN.

    ## Info
    ``task_error`` |e|, ``leakage`` delta(q), ``drift`` |q - q(start of the cycle)|, ``cycle``,
    ``ee_displacement`` |k(q) - k(q(0))|, ``q``, and ``closure_error`` on the step that ends a
    cycle.

    ## Arguments
    ``robot`` ("planar3r", "puma560" or a Manipulator), ``inverse``, ``task`` ("reach",
    "cycle"), ``ritz_map`` (an AugmentingMap or a JSON path; default: fitted at construction, a
    fraction of a second), ``basis``/``degree`` for that fit, ``residual_scale``, ``null_scale``,
    ``damping`` (DLS), ``residual_mode``, ``dt`` (0.05 s), ``substeps`` (1), ``gamma`` (0.5),
    ``duration`` (15 s), ``cycles`` (3), ``segment_time`` (2 s), ``rest`` (0 s: seconds held at
    A after the cycles, 0 to 2 legs), ``random_target``, ``target``, ``q0``,
    ``w_error``, ``w_leakage``, ``w_closure``, ``render_mode``, ``kernel`` ("numba", the
    compiled step where it exists, compiled on first use if need be; "auto", the ``gym.make``
    default, the same once it needs no compiling and numpy until then, switching at a reset;
    or "numpy", the reference path; ``reset``'s info says which runs the episode, ``engine``).
    The scenario, integrator and reward arguments may instead be given grouped:
    ``scenario=Scenario(...)``, ``integrator=Integrator(...)``, ``reward=Reward(...)``
    (:mod:`ikgym.envs.config`).
    ``reset(options={"q0": ..., "target": ...})`` overrides the start and the target for
    one episode. A q0 where the inverse is singular is a ``ValueError`` at reset; stepping
    after the episode ended raises ``gymnasium.error.ResetNeeded``.

    ## Vector version
    ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``:
    :class:`~ikgym.envs.vector.KinematicVectorEnv`, all rows in one batched call.

    ## Version History
    * v0: initial version.
    """

    Core = KinematicCore

    def __init__(self, robot="planar3r", inverse: str = "ej", task: str | None = None,
                 **kwargs):
        super().__init__(robot, inverse, task, **kwargs)
