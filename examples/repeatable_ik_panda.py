"""A Panda follows a closed path of hand poses with mink's viewer-free IK loop, ten times round:
once with mink's usual posture task, once with the Ritz map as an AugmentingMapTask held as an
equality constraint. It prints how far each ends from where it started (the null-space drift).

Needs the peers extra: pip install -e '.[peers]'. Run: python examples/repeatable_ik_panda.py
"""

from __future__ import annotations

import sys

import numpy as np

from ikgym.envs.scenarios_panda import CYCLE_Q, FIT_REGION
from ikgym.fitting import Box, fit
from ikgym.robots import MissingExtra, panda
from ikgym.robots.urdf import without_geometry

try:
    from ikgym.ik.mink import AugmentingMapTask  # imports mink, mujoco and daqp
except MissingExtra as err:  # one line naming the extra
    sys.exit(str(err))
import mink  # noqa: E402
import mujoco  # noqa: E402

DT, LEG_TIME, CYCLES = 0.05, 2.0, 10


def hand_poses(configuration, frame):
    """The hand's pose (mink.SE3) at each corner configuration of the closed path."""
    poses = []
    for q in CYCLE_Q:
        configuration.update(np.array(q))
        poses.append(configuration.get_transform_frame_to_world(frame, "body"))
    return poses


def follow(model, frame, extra_task=None, constraint=None) -> tuple[np.ndarray, float]:
    """Ten cycles A -> B -> C -> A, rest to rest; (q at the end, largest position error [m])."""
    configuration = mink.Configuration(model)
    corners = hand_poses(configuration, frame)
    q0 = np.array(CYCLE_Q[0])
    configuration.update(q0)
    hand = mink.FrameTask(frame, "body", position_cost=1.0, orientation_cost=1.0,
                          lm_damping=1.0)
    tasks = [hand] + ([extra_task] if extra_task is not None else [])
    worst, steps = 0.0, int(round(LEG_TIME / DT))
    for _ in range(CYCLES):
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            for k in range(1, steps + 1):
                tau = k / steps
                s = tau * tau * (3 - 2 * tau)  # rest-to-rest time scaling
                target = a.interpolate(b, s)
                hand.set_target(target)
                v = mink.solve_ik(configuration, tasks, DT, "daqp", damping=1e-3,
                                  constraints=[constraint] if constraint is not None else None)
                configuration.integrate_inplace(v, DT)
                here = configuration.get_transform_frame_to_world(frame, "body")
                worst = max(worst, float(np.linalg.norm(here.translation()
                                                        - target.translation())))
    return configuration.q.copy(), worst


def main() -> None:
    arm = panda()
    model = mujoco.MjModel.from_xml_string(without_geometry(arm.urdf, arm.locked_joints))
    q0 = np.array(CYCLE_Q[0])
    posture = mink.PostureTask(model, cost=1e-2)
    posture.set_target(q0)
    q_posture, err_posture = follow(model, arm.ee_frame, extra_task=posture)
    ritz = fit(arm, "linear", Box(*FIT_REGION)).map  # the bench's ej-ritz fit
    q_ritz, err_ritz = follow(model, arm.ee_frame, constraint=AugmentingMapTask(ritz, q0))
    print(f"after {CYCLES} cycles (|q - q0| [rad], largest hand position error [m]):")
    print(f"  mink + posture task:        drift {np.linalg.norm(q_posture - q0):.3e}, "
          f"tracking {err_posture:.2e}")
    print(f"  mink + AugmentingMapTask:   drift {np.linalg.norm(q_ritz - q0):.3e}, "
          f"tracking {err_ritz:.2e}")


if __name__ == "__main__":
    main()
