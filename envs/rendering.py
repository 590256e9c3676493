"""Matplotlib drawings of the arms for ``render_mode="rgb_array"`` and ``"human"``."""

from __future__ import annotations

from typing import Protocol, cast

import numpy as np

from ..robots import Manipulator, PlanarArm, Puma560


class _Jointed(Protocol):
    """The arms drawn as a chain of joints (PlanarArm, UrdfArm)."""

    def joint_positions(self, q) -> np.ndarray: ...


class ArmRenderer:
    """Draws the arm, the target and the end-effector path; returns an RGB array (H, W, 3)."""

    def __init__(self, robot: Manipulator, mode: str, size=(480, 480)):
        import matplotlib

        if mode == "rgb_array":
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        self.robot, self.mode, self.plt = robot, mode, plt
        # a spatial arm from two views: the PUMA's top and arm plane, a URDF/MJCF arm's top and side
        views = 1 if isinstance(robot, PlanarArm) or robot.m < 3 else 2
        dpi = 80
        self.fig, axes = plt.subplots(1, views, figsize=(size[0] * views / dpi, size[1] / dpi),
                                      dpi=dpi, squeeze=False)
        self.axes = list(axes[0])
        reach = (float(np.sum(robot.lengths)) if isinstance(robot, PlanarArm) else 1.0) * 1.1
        self.reach = reach

    def draw(self, q, target, path) -> np.ndarray:
        for ax in self.axes:
            ax.clear()
            ax.set_aspect("equal")
            ax.set_xlim(-self.reach, self.reach)
            ax.set_ylim(-self.reach, self.reach)
            ax.grid(alpha=0.3)
        path, target = np.asarray(path), np.asarray(target)
        if isinstance(self.robot, Puma560):
            pts = self.robot.skeleton(q)
            top, side = self.axes
            top.set_title("top view (x, y)")
            side.set_title("side view (radial, z)")
            top.plot(pts[:, 0], pts[:, 1], "o-", lw=4, color="tab:blue")
            radial = np.hypot(pts[:, 0], pts[:, 1]) * np.sign(pts[:, 0] * np.cos(q[0])
                                                               + pts[:, 1] * np.sin(q[0]) + 1e-12)
            side.plot(radial, pts[:, 2], "o-", lw=4, color="tab:blue")
            if len(path):
                top.plot(path[:, 0], path[:, 1], "-", color="tab:orange", lw=1)
            top.plot(*target[:2], "x", ms=12, mew=3, color="tab:red")
        else:
            pts = cast(_Jointed, self.robot).joint_positions(q)
            planes = ((0, 1),) if len(self.axes) == 1 else ((0, 1), (0, 2))
            if len(self.axes) == 2:
                self.axes[0].set_title("top view (x, y)")
                self.axes[1].set_title("side view (x, z)")
            for ax, (a, b) in zip(self.axes, planes, strict=True):
                ax.plot(pts[:, a], pts[:, b], "o-", lw=4, color="tab:blue")
                if len(path):
                    ax.plot(path[:, a], path[:, b], "-", color="tab:orange", lw=1)
                ax.plot(target[a], target[b], "x", ms=12, mew=3, color="tab:red")
        self.fig.canvas.draw()
        # every backend drawn here is Agg-based; matplotlib types fig.canvas as the base canvas
        rgb = np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
        if self.mode == "human":
            self.plt.pause(1e-3)
        return rgb

    def close(self):
        self.plt.close(self.fig)
