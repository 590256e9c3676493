"""The kinematic env's step compiled with numba: RK4, inverse, reward terms and observation of
every row in one call (the same equations as :class:`~ikgym.envs.core.KinematicCore`).

Rows the kernel cannot finish cleanly (a vanishing pivot or a blown-up J#) come back flagged;
the core then steps them through the numpy path, which gives the value or the reason. Robots
with a ``compiled_model()`` (the planar arms, the PUMA) and the inverses pinv, dc, dls, ej with
the linear basis and the pinv/dc blend run here; anything else runs in numpy.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..inverses import compiled as inv
from ..robots.planar import planar_model
from ..robots.puma560 import puma_model

#: inverse codes of the kernel
CODES = {"ej": 0, "pinv": 1, "dc": 2, "dls": 3, "blend": 4}


@njit(cache=True)
def _model(kind, q, P1, P2, P3, y, J, M, need_M):
    if kind == 0:
        planar_model(q, P1, P2, P3, y, J, M, need_M)
    else:
        puma_model(q, y, J, M, need_M)


@njit(cache=True)
def reference(wp, seg, t, y_d, yd_dot):
    """y_d(t), y_d'(t) through the waypoints wp (W, m), rest to rest (as tasks.evaluate)."""
    legs = wp.shape[0] - 1
    if legs == 0:
        y_d[:] = wp[0]
        yd_dot[:] = 0.0
        return
    i = min(int(t // seg), legs - 1)
    tau = min(max(t / seg - i, 0.0), 1.0)
    s, ds = tau * tau * (3 - 2 * tau), 6 * tau * (1 - tau)
    for k in range(wp.shape[1]):
        d = wp[i + 1, k] - wp[i, k]
        y_d[k] = wp[i, k] + d * s
        yd_dot[k] = d * ds / seg


@njit(cache=True)
def _matrix(code, J, M, Dh, w, damping, Jinv):
    if code == 0:
        return inv.extended_jacobian_inverse(J, Dh, Jinv)
    if code == 1:
        return inv.pseudo_inverse(J, Jinv)
    if code == 2:
        return inv.dynamically_consistent_inverse(J, M, Jinv)
    if code == 3:
        return inv.damped_least_squares(J, damping, Jinv)
    P = np.empty_like(Jinv)
    if not inv.pseudo_inverse(J, P) or not inv.dynamically_consistent_inverse(J, M, Jinv):
        return False
    Jinv[:, :] = (1 - w) * P + w * Jinv
    return True


@njit(cache=True)
def _qdot(kind, P1, P2, P3, code, Dh, a, null_scale, damping, gamma, wp, seg, t, q,
          y, J, M, Jinv, y_d, yd_dot, out):
    _model(kind, q, P1, P2, P3, y, J, M, code == 2 or code == 4)
    reference(wp, seg, t, y_d, yd_dot)
    v = yd_dot - gamma * (y - y_d)
    if code == 0:
        return inv.extended_velocity(J, Dh, v, out)
    if not _matrix(code, J, M, Dh, (1.0 + a[0]) / 2, damping, Jinv):
        return False
    out[:] = Jinv @ v
    if code != 4:
        out += null_scale * (a - Jinv @ (J @ a))
    for x in out:
        if not np.isfinite(x):
            return False
    return True


@njit(cache=True)
def kinematic_step(kind, P1, P2, P3, code, Dh, null_scale, damping, gamma, dt, substeps,
                   t, q, a, waypoints, seg, duration, y0, start_q, w_error, w_leakage, high,
                   q_out, y_out, task_error, leak, drift, ee, obs, reward, ok):
    """One env step of every row; outputs after ``q_out``; ok[i] False: redo row i in numpy."""
    N, n = q.shape
    m = waypoints.shape[2]
    y, y_d, yd_dot = np.empty(m), np.empty(m), np.empty(m)
    J, M, Jinv = np.empty((m, n)), np.empty((n, n)), np.empty((n, m))
    k1, k2, k3, k4, x = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    h = dt / substeps
    for i in range(N):
        wp, ai, Di = waypoints[i], a[i], Dh[i]
        qi, ti, good = q[i].copy(), t[i], True
        for _ in range(substeps):
            good = _qdot(kind, P1, P2, P3, code, Di, ai, null_scale, damping, gamma, wp, seg,
                         ti, qi, y, J, M, Jinv, y_d, yd_dot, k1)
            x[:] = qi + h / 2 * k1
            good = good and _qdot(kind, P1, P2, P3, code, Di, ai, null_scale, damping, gamma,
                                  wp, seg, ti + h / 2, x, y, J, M, Jinv, y_d, yd_dot, k2)
            x[:] = qi + h / 2 * k2
            good = good and _qdot(kind, P1, P2, P3, code, Di, ai, null_scale, damping, gamma,
                                  wp, seg, ti + h / 2, x, y, J, M, Jinv, y_d, yd_dot, k3)
            x[:] = qi + h * k3
            good = good and _qdot(kind, P1, P2, P3, code, Di, ai, null_scale, damping, gamma,
                                  wp, seg, ti + h, x, y, J, M, Jinv, y_d, yd_dot, k4)
            if not good:
                break
            qi += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            ti += h
        ok[i] = good
        if not good:
            continue
        t_new = t[i] + dt
        q_out[i] = qi
        _model(kind, qi, P1, P2, P3, y, J, M, True)
        reference(wp, seg, t_new, y_d, yd_dot)
        if not _matrix(code, J, M, Di, (1.0 + ai[0]) / 2, damping, Jinv):
            ok[i] = False
            continue
        y_out[i] = y
        e = y - y_d
        task_error[i] = np.sqrt(np.sum(e * e))
        leak[i] = inv.leakage(J, M, Jinv)
        dq = qi - start_q[i]
        drift[i] = np.sqrt(np.sum(dq * dq))
        dy = y - y0[i]
        ee[i] = np.sqrt(np.sum(dy * dy))
        reward[i] = -(w_error * task_error[i] ** 2 + w_leakage * leak[i]) * dt
        o = obs[i]
        o[:n], o[n:2 * n] = np.sin(qi), np.cos(qi)
        o[2 * n:2 * n + m], o[2 * n + m:2 * n + 2 * m] = e, yd_dot
        o[-1] = min(t_new / duration, 1.0)
        for k in range(o.shape[0]):
            o[k] = min(max(o[k], -high[k]), high[k])
