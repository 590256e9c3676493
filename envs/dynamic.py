"""Torque-controlled environments through the full dynamics: ikgym/*-Dynamics-v0."""

from __future__ import annotations

from .base import ArmEnv
from .core import BACKENDS, DynamicCore

__all__ = ["BACKENDS", "DynamicEnv"]



class DynamicEnv(ArmEnv):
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
    ``Box(-high, high, (3n + 2m + 1,), float64)``:

    | Num              | Observation                        | Min   | Max  |
    |------------------|------------------------------------|-------|------|
    | 0 .. n-1         | sin q_i                            | -1    | 1    |
    | n .. 2n-1        | cos q_i                            | -1    | 1    |
    | 2n .. 3n-1       | joint rate q'_i [rad/s]            | -100  | 100  |
    | 3n .. 3n+m-1     | task error e = k(q) - y_d          | -10   | 10   |
    | 3n+m .. 3n+2m-1  | reference rate y_d'                | -10   | 10   |
    | 3n+2m            | episode phase t / T                | 0     | 1    |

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
    (2), ``max_speed`` (50 rad/s). The vector version (analytic backend):
    :class:`~ikgym.envs.vector.DynamicVectorEnv`.

    ## Version History
    * v0: initial version.
    """

    Core = DynamicCore

    def __init__(self, robot="planar3r", inverse: str = "ej", task: str | None = None,
                 **kwargs):
        super().__init__(robot, inverse, task, **kwargs)
