"""Joint paths continued along closed task paths by Newton steps, compiled (numba) over a batch.

* :func:`quasi_static_leakage`: the planner's surrogate, the mean leakage of one cycle of the
  extended Jacobian's joint path, the level set {k(q) = y_d(t_k), h(q) = h(q0)}, for a batch of
  coefficient sets of the Ritz map (the numpy reference is
  :func:`~.planner.quasi_static_leakage`).
* :func:`follow_model`: the path sampler's model-level check (the numpy reference is
  :func:`~.paths.follow` without a map): a witness joint path of k(q) = y(sigma) by
  minimum-norm Newton steps q <- q - J^T (J J^T)^-1 (k(q) - y), clipped per joint.

Each row is one small system solved by Gaussian elimination (:func:`ikgym.inverses.compiled.solve`)
on the robots' compiled models (:func:`ikgym.robots.compiled.model`, the robot's kind and
parameters as run-time arguments) and the compiled Ritz basis (:mod:`ikgym.fitting.compiled`);
the tests hold both kernels to their numpy references.
"""

from __future__ import annotations

import numpy as np

from ...envs.jit import cached, first_call
from ...fitting import AugmentingMap
from ...fitting.compiled import augmenting_jacobian, augmenting_values, compiled_basis
from ...inverses import compiled as inv
from ...robots.compiled import model
from ...robots.inner import kernel
from ...robots.tree import work_rows

#: |det [J; Dh]| at or below this is singular (the numpy surrogate's test)
SINGULAR_DET = 1e-9
#: a level-set point is converged when |[k(q) - y_d; h(q) - h0]| is below this
CONVERGED = 1e-8


def compiled_arguments(robot) -> tuple:
    """(kind, P1, P2, P3) of ``robot``'s compiled model, or ValueError if it has none."""
    compiled = getattr(robot, "compiled_model", None)
    if compiled is None:
        raise ValueError(f"{robot!r} has no compiled model (compiled_model()); the compiled "
                         f"continuation runs the planar arms, the PUMA and the URDF arms")
    kind, params = compiled()
    return (kind, *params[:3])


def model_work(n: int) -> np.ndarray:
    """The work rows the compiled models take (as the env kernels')."""
    return np.empty((max(n + 1, work_rows(n)), n))


@kernel
def _determinant_clears(U, floor):
    """|det A| > floor from A's eliminated copy U (det A = +-prod U_ii); False for NaN."""
    det = 1.0
    for i in range(U.shape[0]):
        det *= U[i, i]
    return abs(det) > floor


@kernel
def _extended_system(kind, P1, P2, P3, basis, E, C, q, y_d, h0, need_M, y, J, M, h, Dh, Jbar,
                     F, T):
    """[J; Dh](q) into Jbar and F = [k(q) - y_d; h(q) - h0] into F (n, 1); returns |F|."""
    m, n = J.shape
    model(kind, q, P1, P2, P3, y, J, M, need_M, T)
    augmenting_values(basis, E, C, q, h)
    augmenting_jacobian(basis, E, C, q, Dh)
    r = 0.0
    for i in range(n):
        for j in range(n):
            Jbar[i, j] = J[i, j] if i < m else Dh[i - m, j]
        F[i, 0] = y[i] - y_d[i] if i < m else h[i - m] - h0[i - m]
        r += F[i, 0] * F[i, 0]
    return np.sqrt(r)


@kernel
def _cycle_leakage(kind, P1, P2, P3, basis, E, C, q0, Y, newton, closure, q, y, J, M, h0, h, Dh,
                   Jbar, F, X, Eye, Jinv, W, T):
    """Mean leakage of J^E# (the first m columns of [J; Dh]^-1) at the level-set points of the
    targets Y (K, m), each reached by ``newton`` Newton steps from the last; inf where a step
    meets |det [J; Dh]| <= SINGULAR_DET, a point does not converge or the cycle does not close
    (|q(T) - q0| >= closure)."""
    n = q0.shape[0]
    for i in range(n):
        q[i] = q0[i]
    augmenting_values(basis, E, C, q, h0)
    total = 0.0
    for t in range(Y.shape[0]):
        for _ in range(newton):
            _extended_system(kind, P1, P2, P3, basis, E, C, q, Y[t], h0, False, y, J, M, h, Dh,
                             Jbar, F, T)
            if not (inv.solve(Jbar, F, X, W[2]) and _determinant_clears(W[2], SINGULAR_DET)):
                return np.inf
            for i in range(n):
                q[i] -= X[i, 0]
        r = _extended_system(kind, P1, P2, P3, basis, E, C, q, Y[t], h0, True, y, J, M, h, Dh,
                             Jbar, F, T)
        if not (r < CONVERGED and inv.solve(Jbar, Eye, Jinv, W[2])
                and _determinant_clears(W[2], SINGULAR_DET)):
            return np.inf
        total += inv.leakage(J, M, Jinv, W)
    d = 0.0
    for i in range(n):
        d += (q[i] - q0[i]) ** 2
    if not np.sqrt(d) < closure:
        return np.inf
    return total / Y.shape[0]


@cached
def quasi_static_kernel(kind, P1, P2, P3, basis, E, C, q0, Y, newton, closure, T, out):
    """:func:`_cycle_leakage` of every coefficient set C[a] (A, p, s) into out (A,)."""
    A, n, m = C.shape[0], q0.shape[0], Y.shape[1]
    s_ = n - m
    q, y, J, M = np.empty(n), np.empty(m), np.empty((m, n)), np.empty((n, n))
    h0, h, Dh = np.empty(s_), np.empty(s_), np.empty((s_, n))
    Jbar, F, X = np.empty((n, n)), np.empty((n, 1)), np.empty((n, 1))
    Eye, Jinv, W = np.zeros((n, m)), np.empty((n, m)), np.empty((inv.WORK, n, n))
    for i in range(m):
        Eye[i, i] = 1.0
    for a in range(A):
        out[a] = _cycle_leakage(kind, P1, P2, P3, basis, E, C[a], q0, Y, newton, closure, q, y,
                                J, M, h0, h, Dh, Jbar, F, X, Eye, Jinv, W, T)


def quasi_static_leakage(robot, ritz_map: AugmentingMap, q0, targets, newton: int,
                         closure: float):
    """The compiled surrogate (module docstring) of one path, from q0 through the step targets
    (K, m) y_d(t_k): a function of coefficient sets (A, p, s) of ``ritz_map``'s basis that
    returns their (A,) mean leakages, inf where infeasible."""
    kind, P1, P2, P3 = compiled_arguments(robot)
    basis, E = compiled_basis(ritz_map.basis)
    shape = (-1, *ritz_map.coefficients.shape)
    q0, targets = np.asarray(q0, dtype=float), np.ascontiguousarray(targets, dtype=float)
    T = model_work(robot.n)

    def f(coefficients) -> np.ndarray:
        c = np.array(coefficients, dtype=float).reshape(shape)  # a writable copy: one type
        out = np.empty(len(c))
        with first_call(quasi_static_kernel):  # one line on stderr if it compiles
            quasi_static_kernel(kind, P1, P2, P3, basis, E, c, q0, targets, int(newton),
                                float(closure), T, out)
        return out
    return f


#: |det [J; Dh]| at or below this stops a Newton step of :func:`follow_kernel` (paths.follow's)
FOLLOW_DET = 1e-12


@kernel
def _clipped_step(q, X, clip):
    for i in range(q.shape[0]):
        q[i] -= min(max(X[i, 0], -clip), clip)


@cached
def follow_kernel(kind, P1, P2, P3, extended, basis, E, C, q0, targets, newton, clip, T, out,
                  singular, redo):
    """The Newton continuation of :func:`~.paths.follow` for every path b: from q0[b] through
    the targets (B, S + 1, m), ``newton`` steps at each, each step clipped to +-``clip`` per
    joint; the joint path into out (B, S + 1, n). ``extended``: steps of [J; Dh] on
    [k(q) - y; h(q) - h(q0)] (coefficients C), a step with |det| <= FOLLOW_DET is skipped and
    flagged in singular[b, k]; else minimum-norm steps J^T (J J^T)^-1 (k(q) - y). redo[b] is
    set where the pseudo-inverse kernel declines (a vanishing pivot or a blow-up): numpy
    redoes that path."""
    B, n, m = q0.shape[0], q0.shape[1], targets.shape[2]
    s_ = n - m
    q, y, J, M = np.empty(n), np.empty(m), np.empty((m, n)), np.empty((n, n))
    h0, h, Dh = np.empty(max(s_, 1)), np.empty(max(s_, 1)), np.empty((max(s_, 1), n))
    Jbar, F, X = np.empty((n, n)), np.empty((n, 1)), np.empty((n, 1))
    P, W = np.empty((n, m)), np.empty((inv.WORK, n, n))
    for b in range(B):
        for i in range(n):
            q[i] = q0[b, i]
        if extended:
            augmenting_values(basis, E, C, q, h0)
        for k in range(targets.shape[1]):
            y_d = targets[b, k]
            for _ in range(newton):
                if extended:
                    _extended_system(kind, P1, P2, P3, basis, E, C, q, y_d, h0, False, y, J, M,
                                     h, Dh, Jbar, F, T)
                    if inv.solve(Jbar, F, X, W[2]) and _determinant_clears(W[2], FOLLOW_DET):
                        _clipped_step(q, X, clip)
                    else:
                        singular[b, k] = True
                    continue
                model(kind, q, P1, P2, P3, y, J, M, False, T)
                if not inv.pseudo_inverse(J, P, W):
                    redo[b] = True
                    break
                for i in range(n):
                    s = 0.0
                    for j in range(m):
                        s += P[i, j] * (y[j] - y_d[j])
                    X[i, 0] = s
                _clipped_step(q, X, clip)
            if redo[b]:
                break
            for i in range(n):
                out[b, k, i] = q[i]


def follow(robot, ritz_map: AugmentingMap | None, q0, targets, newton: int,
           clip: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`follow_kernel` for the start configurations q0 (B, n) and the targets
    (B, S + 1, m), with ``ritz_map``'s extended Jacobian or (None) minimum-norm steps:
    (joint paths (B, S + 1, n), step singular (B, S + 1), redo (B,))."""
    kind, P1, P2, P3 = compiled_arguments(robot)
    q0 = np.ascontiguousarray(q0, dtype=float)
    targets = np.ascontiguousarray(targets, dtype=float)
    B, S = targets.shape[:2]
    if ritz_map is None:
        basis, E, C = np.zeros(3, dtype=np.int64), np.zeros((1, 1), dtype=np.int64), np.zeros(
            (robot.n, 1))
    else:
        (basis, E), C = compiled_basis(ritz_map.basis), np.array(ritz_map.coefficients,
                                                                 dtype=float)  # writable
    out = np.full((B, S, robot.n), np.nan)
    singular, redo = np.zeros((B, S), dtype=np.bool_), np.zeros(B, dtype=np.bool_)
    with first_call(follow_kernel):
        follow_kernel(kind, P1, P2, P3, ritz_map is not None, basis, E, C, q0, targets,
                      int(newton), float(clip), model_work(robot.n), out, singular, redo)
    return out, singular, redo


def compile_kernels() -> list:
    """Compile (or load) the surrogate's and the check's kernels ahead (``ikgym compile``): one
    call of each on the 3R's linear basis; one :class:`~ikgym.envs.warmup.Compiled` each."""
    from ...envs.warmup import warm
    from ...fitting import make_basis
    from ...robots import make_robot

    robot = make_robot("planar3r")
    ritz = AugmentingMap(make_basis("linear", robot.n), np.ones((robot.n, 1)))
    q0 = np.array([0.3, 0.6, 0.9])
    y = robot.forward(q0)[None]
    surrogate = quasi_static_leakage(robot, ritz, q0, y, 1, 1.0)
    return [warm(quasi_static_kernel, lambda: surrogate(ritz.coefficients[None])),
            warm(follow_kernel, lambda: follow(robot, ritz, q0[None], y[None], 1, 0.1))]
