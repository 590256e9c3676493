"""The compiled engine: which configurations run it (``core.engine``), and that it equals the
numpy reference to 1e-12 for every Ritz basis."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

import ikgym.envs  # noqa: F401 (registers the ids)
from ikgym.envs import ENV_IDS, INVERSES
from ikgym.envs.compiled import augmenting_jacobian
from ikgym.envs.core import BASIS_CODES
from ikgym.fitting import Fourier, Polynomial

BASES = (("linear", 1), ("polynomial", 2), ("fourier", 1))
#: configurations the kernels do not cover yet: the numpy path runs them, and this list says so
#: (a strict xfail turns into a failure once the kernel covers one, so the list stays true)
NOT_COMPILED: dict[str, str] = {}
#: the URDF arms' ids (robots extra), linear basis (each Panda env fits its own map)
PANDA_IDS = ("ikgym/Panda-v0", "ikgym/Panda-Dynamics-v0")


def _configurations():
    for env_id, inverse, (basis, degree) in itertools.product(ENV_IDS, INVERSES, BASES):
        if inverse not in ("ej", "blend") and basis != "linear":
            continue  # the basis is the extended Jacobian's alone
        dynamic = "Dynamics" in env_id
        tasks = ("reach", "cycle", "hold") if dynamic else ("reach", "cycle")
        backends = ("analytic", "pymunk") if env_id == "ikgym/Planar3R-Dynamics-v0" else (
            ("analytic",) if dynamic else (None,))
        for task, backend in itertools.product(tasks, backends):
            yield env_id, inverse, basis, degree, task, backend
    for env_id, inverse in itertools.product(PANDA_IDS, ("ej", "pinv", "dc")):
        task = "hold" if "Dynamics" in env_id else "cycle"
        yield env_id, inverse, "linear", 1, task, None


def _reason(env_id, backend):
    if backend == "pymunk":
        return "pymunk integrates; the controller's torque is computed in numpy"
    return NOT_COMPILED.get(env_id)


CONFIGS = [pytest.param(*c, marks=[pytest.mark.xfail(strict=True, raises=AssertionError,
                                                 reason=_reason(c[0], c[5]))]
                        if _reason(c[0], c[5]) else [], id="-".join(map(str, c)))
           for c in _configurations()]


@pytest.mark.parametrize("env_id,inverse,basis,degree,task,backend", CONFIGS)
def test_every_configuration_runs_compiled(env_id, inverse, basis, degree, task, backend):
    if env_id in PANDA_IDS:
        pytest.importorskip("pinocchio")
    kwargs = {"inverse": inverse, "basis": basis, "degree": degree, "task": task}
    if backend is not None:
        kwargs["backend"] = backend
    env = gym.make(env_id, **kwargs).unwrapped
    assert env.core.engine == "numba"


@pytest.mark.parametrize("env_id", ["ikgym/Planar3R-v0", "ikgym/Puma560-v0",
                                    "ikgym/Planar3R-Dynamics-v0"])
@pytest.mark.parametrize("basis,degree", BASES[1:])
def test_kernel_equals_numpy_for_the_nonlinear_bases(env_id, basis, degree):
    rng = np.random.default_rng(3)
    runs = []
    for kernel in ("numba", "numpy"):
        env = gym.make(env_id, inverse="ej", basis=basis, degree=degree, task="cycle",
                       kernel=kernel).unwrapped
        assert env.core.engine == kernel
        env.reset(seed=1)
        actions = rng.uniform(-1, 1, (12,) + env.action_space.shape)
        rng = np.random.default_rng(3)
        rows = [np.concatenate([env.step(a)[0], env.core.q[0]]) for a in actions]
        runs.append(np.array(rows))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("basis", [Polynomial(4, 3), Fourier(4, 2), Fourier(3, 1, False)])
def test_augmenting_jacobian_equals_the_basis(basis):
    rng = np.random.default_rng(0)
    q, C = rng.uniform(-2, 2, basis.n), rng.normal(size=(basis.p, 2))
    code = np.zeros(3, dtype=np.int64)
    E = np.zeros((1, 1), dtype=np.int64)
    if isinstance(basis, Polynomial):
        code[0], E = BASIS_CODES["polynomial"], basis.exponents.astype(np.int64)
    else:
        code[:] = BASIS_CODES["fourier"], basis.order, int(basis.linear)
    Dh = np.empty((2, basis.n))
    augmenting_jacobian(code, E, C, q, Dh)
    np.testing.assert_allclose(Dh, C.T @ basis.jacobian(q), rtol=0, atol=1e-12)


def test_path_cycle_env_runs_its_ellipse_paths_compiled():
    from ikgym.benchmarks.rl.path_env import PathCycleEnv
    from ikgym.benchmarks.rl.paths import CurveReference

    runs = []
    for kernel in ("numba", "numpy"):
        env = PathCycleEnv("planar3r", kernel=kernel)
        rng = np.random.default_rng(0)
        rows, ellipses = [], 0
        for episode in range(8):
            env.reset(seed=0 if episode == 0 else None)  # then the sampler draws on
            ellipses += isinstance(env.unwrapped.core.custom_reference, CurveReference)
            assert env.unwrapped.core.engine == kernel
            for a in rng.uniform(-1, 1, (8,) + env.action_space.shape):
                rows.append(np.concatenate([env.step(a)[0], env.unwrapped.core.q[0]]))
        assert ellipses >= 1  # the ellipse family was drawn
        runs.append(np.array(rows))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("family", ["ellipse", "eight"])
def test_compiled_curve_reference_equals_the_python_one(family):
    from ikgym.benchmarks.rl.paths import CurveReference
    from ikgym.envs.compiled import reference

    rng = np.random.default_rng(5)
    path = CurveReference(rng.normal(size=(3, 2)), period=3.0, duration=6.0, family=family)
    kind, points, period, cycles = path.compiled_form()
    ref = np.array([{"ellipse": 1.0, "eight": 2.0}[kind], period, cycles])
    y, yd = np.empty(2), np.empty(2)
    for t in np.linspace(0.0, 6.0, 41):
        reference(np.ascontiguousarray(points), 1.0, ref, t, y, yd)
        want, want_rate = path(t)
        np.testing.assert_allclose(y, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(yd, want_rate, rtol=0, atol=1e-12)
