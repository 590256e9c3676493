"""The compiled models of every robot kind behind one call, for the inner loops that take the
robot as a run-time argument (``kind, parameters = robot.compiled_model()``): kind 0 the
planar arms (:func:`~.planar.planar_model`), 1 the PUMA 560 (:func:`~.puma560.puma_model`),
2 the URDF arms' kinematic tree (:func:`~.tree.tree_model`)."""

from __future__ import annotations

from .inner import kernel
from .planar import planar_dynamics, planar_model
from .puma560 import puma_dynamics, puma_model
from .tree import tree_dynamics, tree_model


@kernel
def model(kind, q, P1, P2, P3, y, J, M, need_M, T):
    """y = k(q), J(q) and, if ``need_M``, M(q) of the robot ``kind`` (T: its work rows)."""
    if kind == 0:
        planar_model(q, P1, P2, P3, y, J, M, need_M, T)
    elif kind == 1:
        puma_model(q, y, J, M, need_M)
    else:
        tree_model(q, P1, P2, y, J, M, need_M, T)


@kernel
def dynamics(kind, q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T):
    """:func:`model` with M, J'q' and the bias C(q, q')q' + D(q)."""
    if kind == 0:
        planar_dynamics(q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, T)
    elif kind == 1:
        puma_dynamics(q, qd, y, J, M, Jdq, bias, T)
    else:
        tree_dynamics(q, qd, P1, P2, y, J, M, Jdq, bias, T)
