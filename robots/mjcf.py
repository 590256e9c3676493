"""Any serial arm of a MuJoCo model (MJCF file or ``mujoco.MjModel``), through MuJoCo's own
algorithms (the ``robots`` extra: PyPI ``mujoco``).

k(q) and J from ``mj_kinematics``/``mj_comPos`` and ``mj_jacSite``/``mj_jacBody``, M from
``mj_fullM``, the bias C(q, q')q' + D(q) from ``mj_rne``, J'q' from ``mj_jacDot``: one
configuration at a time, the other joints of the model (fingers, a second arm) held at their
positions in ``qpos0``. Passive forces (joint damping, springs) and actuator dynamics are not
part of the model, as in the paper's M q'' + C q' + D = Gamma; the armature is (it is in M).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .base import OneAtATime
from .extras import require_extra
from .urdf import SERIES_ANGLE, jlog3, jlog3_rate, task_rows
from .validation import finite_array, read_bounded

TASKS = ("position", "pose")
#: the largest MJCF file read (bytes)
MAX_MJCF_BYTES = 1 << 24
_HINGE_SLIDE = (2, 3)  # mujoco.mjtJoint.mjJNT_SLIDE, mjJNT_HINGE


def _mujoco():
    return require_extra("robots", "mujoco")


def log3(R) -> np.ndarray:
    """The rotation vector phi of the rotation matrix R (R = exp([phi]x), |phi| <= pi)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def jlog3_closed(phi) -> np.ndarray:
    """Jlog3(phi) = I + [phi]x / 2 + c(theta) [phi]x^2, c = 1/theta^2 - (1 + cos theta) /
    (2 theta sin theta): the map from the body angular velocity to phi'; the series
    :func:`~ikgym.robots.urdf.jlog3` below SERIES_ANGLE."""
    phi = np.asarray(phi, dtype=float)
    theta = float(np.linalg.norm(phi))
    if theta < SERIES_ANGLE:
        return jlog3(phi)
    P = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    c = 1.0 / theta**2 - (1.0 + np.cos(theta)) / (2.0 * theta * np.sin(theta))
    return np.eye(3) + P / 2.0 + c * (P @ P)


def jlog3_rate_closed(phi, phid) -> np.ndarray:
    """d/dt Jlog3(phi) along phi' (the closed form of :func:`~ikgym.robots.urdf.jlog3_rate`):
    [phi']x / 2 + c ([phi']x [phi]x + [phi]x [phi']x) + c'(theta)/theta (phi . phi') [phi]x^2,
    c'(theta) = -2/theta^3 + csc^2(theta/2) / (4 theta) + cot(theta/2) / (2 theta^2); the
    series below SERIES_ANGLE."""
    phi, phid = np.asarray(phi, dtype=float), np.asarray(phid, dtype=float)
    theta = float(np.linalg.norm(phi))
    if theta < SERIES_ANGLE:
        return jlog3_rate(phi, phid)

    def hat(v):
        return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])

    P, Pd = hat(phi), hat(phid)
    c = 1.0 / theta**2 - (1.0 + np.cos(theta)) / (2.0 * theta * np.sin(theta))
    half = theta / 2.0
    dc = -2.0 / theta**3 + 1.0 / (4.0 * theta * np.sin(half) ** 2) \
        + np.cos(half) / (np.sin(half) * 2.0 * theta**2)
    return Pd / 2.0 + c * (Pd @ P + P @ Pd) + dc / theta * float(phi @ phid) * (P @ P)


def load_model(model):
    """A ``mujoco.MjModel`` as given, or read from the MJCF (or URDF) file ``model``: a regular
    file of at most 16 MiB, with no DOCTYPE; ValueError naming the file otherwise."""
    mujoco = _mujoco()
    if isinstance(model, mujoco.MjModel):
        return model
    path = Path(model)
    where = f"MuJoCo model {str(path)!r}"
    if not path.exists():
        raise ValueError(f"{where} does not exist; pass the path of an MJCF .xml file or an "
                         f"MjModel")
    text = read_bounded(path, MAX_MJCF_BYTES, where).decode("utf-8", errors="replace")
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise ValueError(f"{where} declares a DOCTYPE or entities; MJCF needs neither")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:
        raise ValueError(f"cannot load {where}: {err}") from None


class MjcfArm(OneAtATime):

    """The arm of the joints ``joints`` (names, in the order of q; default: every joint of the
    model) of a MuJoCo model, with the task of the site ``site`` or the body ``body``:

    * ``task="position"``: y = p(q), the frame's origin in the world (m = 3), or the
      coordinates ``axes`` of it;
    * ``task="pose"``: y = (p(q), phi(q)), phi = log3(R_ref^T R(q)) with R_ref the frame's
      rotation at ``q_ref`` (default: the middle of the joint limits), as
      :class:`~ikgym.robots.UrdfArm` defines it.

    Every selected joint is a hinge or a slide with a finite range. The other joints stay at
    ``qpos0`` (the model's default, or the given full configuration). J'q' of the position
    rows is ``mj_jacDot``'s; the orientation rows' is d/dt Jlog3 along phi'
    (:func:`jlog3_rate_closed`) times the body rate plus Jlog3 times its derivative.

    >>> import mujoco
    >>> xml = ('<mujoco><worldbody><body><joint name="a" type="hinge" axis="0 0 1" '
    ...        'range="-3 3"/><geom size=".1" mass="1"/><body pos="1 0 0"><joint name="b" '
    ...        'type="hinge" axis="0 0 1" range="-3 3"/><geom size=".1" mass="1"/>'
    ...        '<site name="tip" pos="1 0 0"/></body></body></worldbody></mujoco>')
    >>> arm = MjcfArm(mujoco.MjModel.from_xml_string(xml), site="tip", axes=(0, 1))
    >>> arm.n, arm.m, arm.forward([0.0, 0.0]).round(12).tolist()
    (2, 2, [2.0, 0.0])
    """

    #: key of the env scenarios (``ikgym.envs.tasks``) for this arm, set by the presets
    scenario: str | None = None

    def __init__(self, model, site: str | None = None, body: str | None = None, *,
                 joints=None, task: str = "position", axes=None, q_ref=None, qpos0=None):
        mujoco = _mujoco()
        self.source = model if isinstance(model, (str, Path)) else "MjModel"
        m = load_model(model)
        if (site is None) == (body is None):
            raise ValueError("give the hand's frame as site='name' or body='name' (one of them)")
        kind, name = ("site", site) if site is not None else ("body", body)
        obj = mujoco.mjtObj.mjOBJ_SITE if kind == "site" else mujoco.mjtObj.mjOBJ_BODY
        self._id = mujoco.mj_name2id(m, obj, name)
        if self._id < 0:
            count = m.nsite if kind == "site" else m.nbody
            known = [mujoco.mj_id2name(m, obj, i) for i in range(count)]
            raise ValueError(f"unknown {kind} {name!r}; choose one of "
                             f"{', '.join(k for k in known if k)}")
        self.frame, self.frame_kind = name, kind
        names = [m.joint(i).name for i in range(m.njnt)]
        chosen = names if joints is None else [str(j) for j in joints]
        unknown = [j for j in chosen if j not in names]
        if unknown:
            raise ValueError(f"unknown joint(s) {', '.join(unknown)}; choose among "
                             f"{', '.join(names)}")
        if len(set(chosen)) != len(chosen) or not chosen:
            raise ValueError(f"joints must name distinct joints, got {chosen}")
        ids = [names.index(j) for j in chosen]
        bad = [names[i] for i in ids if int(m.jnt_type[i]) not in _HINGE_SLIDE]
        if bad:
            raise ValueError(f"joints {', '.join(bad)} are not hinge or slide joints (one "
                             f"coordinate each); leave them out of joints=")
        lo, hi = m.jnt_range[ids, 0].copy(), m.jnt_range[ids, 1].copy()
        if not np.all(lo < hi):
            raise ValueError(f"joints {', '.join(np.array(chosen)[~(lo < hi)])} have no range;"
                             f" give them range= in the MJCF")
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        self._m, self._d = m, mujoco.MjData(m)
        self._qadr, self._vadr = m.jnt_qposadr[ids].copy(), m.jnt_dofadr[ids].copy()
        self._qpos0 = m.qpos0.copy() if qpos0 is None else finite_array(qpos0, "qpos0", m.nq)
        if self._qpos0.shape != (m.nq,):
            raise ValueError(f"qpos0 must be the model's nq = {m.nq} positions, got "
                             f"{self._qpos0.shape}")
        self.joint_names, self.task, self.n = tuple(chosen), task, len(chosen)
        self.joint_limits = (lo, hi)
        self._rows, self.m = task_rows(task, axes, self.n)
        self.q_ref = (lo + hi) / 2 if q_ref is None else self._q(q_ref, "q_ref")
        self.gravity_vector = m.opt.gravity.copy()
        self._R_ref = self._kinematics(self.q_ref)[1].copy()

    def __repr__(self) -> str:
        where = Path(self.source).name if self.source != "MjModel" else self._model_name()
        return (f"MjcfArm({where!r}, {self.frame_kind}={self.frame!r}, joints="
                f"{list(self.joint_names)}, task={self.task!r})")

    def _model_name(self) -> str:
        name = bytes(self._m.names).split(b"\0", 1)[0].decode(errors="replace")
        return f"MjModel {name}"

    # -- one configuration ------------------------------------------------------------------------
    def _set(self, q, qd=None):
        d = self._d
        d.qpos[:] = self._qpos0
        d.qpos[self._qadr] = q
        d.qvel[:] = 0.0
        if qd is not None:
            d.qvel[self._vadr] = qd

    def _kinematics(self, q, qd=None):
        """Placement (p, R) of the frame at q (with qd: the velocities too)."""
        mujoco, m, d = _mujoco(), self._m, self._d
        self._set(q, qd)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        if self.frame_kind == "site":
            return d.site_xpos[self._id].copy(), d.site_xmat[self._id].reshape(3, 3).copy()
        return d.xpos[self._id].copy(), d.xmat[self._id].reshape(3, 3).copy()

    def _world_jacobians(self):
        """(Jp, Jr) 3 x n of the frame in world coordinates, after :meth:`_kinematics`."""
        mujoco, m, d = _mujoco(), self._m, self._d
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        if self.frame_kind == "site":
            mujoco.mj_jacSite(m, d, jacp, jacr, self._id)
        else:
            mujoco.mj_jacBody(m, d, jacp, jacr, self._id)
        return jacp[:, self._vadr], jacr[:, self._vadr]

    def _task(self, p, R, Jp, Jr):
        if self.task == "position":
            return p[self._rows], Jp[self._rows]
        phi = log3(self._R_ref.T @ R)
        return np.concatenate([p, phi]), np.vstack([Jp, jlog3_closed(phi) @ (R.T @ Jr)])

    def _one_jacobian(self, q):
        p, R = self._kinematics(q)
        return self._task(p, R, *self._world_jacobians())

    def _forward(self, q):
        def one(x):
            p, R = self._kinematics(x)
            if self.task == "position":
                return p[self._rows]
            return np.concatenate([p, log3(self._R_ref.T @ R)])
        return self._each(q, one, (self.m,))

    def _inertia_one(self, q):
        mujoco, m, d = _mujoco(), self._m, self._d
        self._set(q)
        mujoco.mj_fwdPosition(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        return M[np.ix_(self._vadr, self._vadr)]

    def _bias(self, q, qd):
        """C(q, q')q' + D(q) (MuJoCo's RNE without the inertial term) of the selected dofs."""
        mujoco, m, d = _mujoco(), self._m, self._d
        self._set(q, qd)
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_comVel(m, d)
        out = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 0, out)
        return out[self._vadr]

    def _gravity(self, q):
        return self._each(q, lambda x: self._bias(x, None), (self.n,))

    def _coriolis(self, q, qd):
        q, qd = np.broadcast_arrays(q, qd)
        both = np.concatenate([q, qd], axis=-1)
        return self._each_pair(both, lambda a, v: self._bias(a, v) - self._bias(a, None))

    def _each_pair(self, both, fn):
        flat = both.reshape(-1, 2 * self.n)
        out = np.array([fn(x[: self.n], x[self.n:]) for x in flat])
        return out.reshape(both.shape[:-1] + (self.n,))

    def _one_terms(self, q, qd):
        y, J = self._one_jacobian(q)
        M = self._inertia_one(q)
        if qd is None:
            return y, J, M, None, None
        return y, J, M, self._jdot_qd(q, qd), self._bias(q, qd)

    def _jdot_qd(self, q, qd):
        mujoco, m, d = _mujoco(), self._m, self._d
        p, R = self._kinematics(q, qd)
        mujoco.mj_comVel(m, d)
        Jp, Jr = self._world_jacobians()
        body = self._m.site_bodyid[self._id] if self.frame_kind == "site" else self._id
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacDot(m, d, jacp, jacr, p, int(body))
        linear = jacp[:, self._vadr] @ qd
        if self.task == "position":
            return linear[self._rows]
        # phi' = Jlog3(phi) w, w = R^T Jr q' (body rates); d/dt (R^T Jr) q' = R^T Jr' q'
        phi = log3(self._R_ref.T @ R)
        w, wdot = R.T @ (Jr @ qd), R.T @ (jacr[:, self._vadr] @ qd)
        Jlog = jlog3_closed(phi)
        return np.concatenate([linear, jlog3_rate_closed(phi, Jlog @ w) @ w + Jlog @ wdot])

    def joint_positions(self, q) -> np.ndarray:
        """The joint anchors and the frame's origin in the world, ``(..., n + 1, 3)`` (what the
        envs' renderer draws).

        >>> from ikgym.robots import make_robot
        >>> make_robot("panda-mjcf").joint_positions([0.0] * 7).shape
        (8, 3)
        """
        ids = [self._m.joint(j).id for j in self.joint_names]

        def one(x):
            p, _ = self._kinematics(x)
            return np.vstack([self._d.xanchor[ids], p])
        return self._each(self._q(q), one, (self.n + 1, 3))
