"""Figures corresponding to the paper's Figs. 3-17, from the scenario traces."""

from __future__ import annotations

import io

import numpy as np

from ..fitting.files import write_atomic

FIGURE_METHODS = ("ej-ritz", "dc", "pinv")  # the paper's three algorithms


def figures(out_dir, robot: str, traces: dict) -> list[str]:
    """traces[(scenario, method)] -> Trace; writes PNGs, returns their file names."""
    pngs = render(robot, traces)
    for name, data in pngs.items():
        write_atomic(out_dir / name, data)
    return list(pngs)


def render(robot: str, traces: dict) -> dict[str, bytes]:
    """traces[(scenario, method)] -> Trace; the PNGs by file name (nothing written)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {}
    shown = [m for m in FIGURE_METHODS if ("ik", m) in traces]

    def panel(scenario, fname, title, draw):
        methods = [m for m in shown if (scenario, m) in traces]
        if not methods:
            return
        fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 3.4),
                                 squeeze=False, sharey=True,
                                 layout="constrained")  # the suptitle clears the panel titles
        for ax, m in zip(axes[0], methods, strict=True):
            draw(ax, traces[(scenario, m)])
            ax.set_title(m)
            ax.grid(alpha=0.3)
        fig.suptitle(f"{robot}: {title}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
        plt.close(fig)
        names[fname] = buf.getvalue()

    def joints(ax, tr):
        for j in range(min(tr.q.shape[1], 3)):
            ax.plot(tr.t, tr.q[:, j], label=f"q{j + 1}")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=8)

    def delta(ax, tr):
        ax.semilogy(tr.t, np.maximum(tr.leakage, 1e-32))
        ax.set_xlabel("t [s]")
        ax.set_ylabel("delta")

    def loops(ax, tr):
        ax.plot(tr.q[:, 0], tr.q[:, 1], lw=0.8)
        ax.plot(*tr.q[0, :2], "go", label="start")
        ax.plot(*tr.q[-1, :2], "rx", label="end")
        ax.set_xlabel("q1 [rad]")
        ax.set_ylabel("q2 [rad]")
        ax.legend(fontsize=8)

    def hold(ax, tr):
        ax.semilogy(tr.t, np.maximum(tr.ee_displacement, 1e-16))
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|y - y(0)| [m]")

    panel("ik", f"{robot}_ik_joints.png", "IK run, joint trajectories (Figs. 3-5, 8-10)", joints)
    panel("ik", f"{robot}_ik_leakage.png", "IK run, leakage delta(t) (Figs. 6-7, 11-12)", delta)
    panel("cycle", f"{robot}_cycle_joints.png",
          "repeated closed path, joint space (Figs. 13-14)", loops)
    panel("hold", f"{robot}_hold.png", "hold, end-effector displacement (Figs. 15-17)", hold)
    return names
