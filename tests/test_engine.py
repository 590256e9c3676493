"""The compiled engine: which configurations run it (``core.engine``), and that it equals the
numpy reference to 1e-12 for every Ritz basis and every blend of two inverses."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ikgym.envs  # noqa: F401 (registers the ids)
from ikgym.envs import ENV_IDS, INVERSES
from ikgym.envs.compiled import augmenting_jacobian, inverse_matrix
from ikgym.envs.inverse_choice import inverse_codes, make_inverse
from ikgym.fitting import Fourier, Polynomial
from ikgym.fitting.bases import BASIS_CODES
from ikgym.inverses import compiled as inv
from ikgym.robots import planar3r

BASES = (("linear", 1), ("polynomial", 2), ("fourier", 1))
#: configurations the kernels do not cover yet: the numpy path runs them, and this list says so
#: (a strict xfail turns into a failure once the kernel covers one, so the list stays true)
NOT_COMPILED: dict[str, str] = {}
#: the URDF arms' ids (robots extra), linear basis (each Panda env fits its own map)
PANDA_IDS = ("ikgym/Panda-v0", "ikgym/Panda-Dynamics-v0")


def _accepted_blends() -> list[tuple[str, str]]:
    """Every (first, second) the envs accept as ``blend=`` (make_inverse decides)."""
    pairs = []
    for pair in itertools.product(INVERSES, repeat=2):
        try:
            make_inverse("blend", planar3r(), blend=pair, ritz_map=_UNIT_MAP)
        except ValueError:
            continue
        pairs.append(pair)
    return pairs


def _unit_map():
    from ikgym.fitting import AugmentingMap, Linear

    return AugmentingMap(Linear(3), np.array([[1.0], [0.0], [0.0]]))


_UNIT_MAP = _unit_map()  #: a map for the acceptance probe (no fit)
BLENDS = _accepted_blends()
#: the two blends the held-out study and the path agents run, checked step by step
STUDY_BLENDS = (("dc", "ej"), ("pinv", "dc"))


def _configurations():
    for env_id, inverse, (basis, degree) in itertools.product(ENV_IDS, INVERSES, BASES):
        pairs = BLENDS if inverse == "blend" else [None]
        for pair in pairs:
            if basis != "linear" and (inverse != "ej" and "ej" not in (pair or ())):
                continue  # the basis is the extended Jacobian's alone
            dynamic = "Dynamics" in env_id
            tasks = ("reach", "cycle", "hold") if dynamic else ("reach", "cycle")
            backends = ("analytic", "pymunk") if env_id == "ikgym/Planar3R-Dynamics-v0" else (
                ("analytic",) if dynamic else (None,))
            for task, backend in itertools.product(tasks, backends):
                yield env_id, inverse, pair, basis, degree, task, backend
    for env_id, inverse in itertools.product(PANDA_IDS, ("ej", "pinv", "dc", "blend")):
        task = "hold" if "Dynamics" in env_id else "cycle"
        for pair in STUDY_BLENDS if inverse == "blend" else [None]:
            yield env_id, inverse, pair, "linear", 1, task, None


def _reason(env_id, backend):
    return NOT_COMPILED.get(env_id)


def _id(c) -> str:
    return "-".join("/".join(x) if isinstance(x, tuple) else str(x) for x in c if x is not None)


CONFIGS = [pytest.param(*c, marks=[pytest.mark.xfail(strict=True, raises=AssertionError,
                                                 reason=_reason(c[0], c[6]))]
                        if _reason(c[0], c[6]) else [], id=_id(c))
           for c in _configurations()]


def test_the_matrix_holds_every_accepted_blend():
    assert {("dc", "ej"), ("pinv", "dc")} <= set(BLENDS) and ("dls", "ej") not in BLENDS
    assert {c[2] for c in _configurations() if c[1] == "blend"} == set(BLENDS)


@pytest.mark.parametrize("env_id,inverse,blend,basis,degree,task,backend", CONFIGS)
def test_every_configuration_runs_compiled(env_id, inverse, blend, basis, degree, task,
                                           backend):
    if env_id in PANDA_IDS:
        pytest.importorskip("pinocchio")
    kwargs = {"inverse": inverse, "basis": basis, "degree": degree, "task": task}
    if blend is not None:
        kwargs["blend"] = blend
    if backend is not None:
        kwargs["backend"] = backend
    env = gym.make(env_id, **kwargs).unwrapped
    assert env.core.engine == "numba"


def _steps(env_id, kernel, steps=12, **kwargs) -> np.ndarray:
    """Observation and q after each of ``steps`` random-action steps under ``kernel``."""
    env = gym.make(env_id, kernel=kernel, **kwargs).unwrapped
    assert env.core.engine == kernel
    env.reset(seed=1)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (steps,) + env.action_space.shape)
    return np.array([np.concatenate([env.step(a)[0], env.core.q[0]]) for a in actions])


def _kernel_equals_numpy(env_id, **kwargs):
    np.testing.assert_allclose(_steps(env_id, "numba", **kwargs),
                               _steps(env_id, "numpy", **kwargs), rtol=0, atol=1e-12)


@pytest.mark.parametrize("env_id", ["ikgym/Planar3R-v0", "ikgym/Puma560-v0",
                                    "ikgym/Planar3R-Dynamics-v0"])
@pytest.mark.parametrize("basis,degree", BASES[1:])
def test_kernel_equals_numpy_for_the_nonlinear_bases(env_id, basis, degree):
    _kernel_equals_numpy(env_id, inverse="ej", basis=basis, degree=degree, task="cycle")


@pytest.mark.parametrize("env_id", list(ENV_IDS) + list(PANDA_IDS))
@pytest.mark.parametrize("blend", STUDY_BLENDS, ids="/".join)
def test_kernel_equals_numpy_for_the_blends(env_id, blend):
    if env_id in PANDA_IDS:
        pytest.importorskip("pinocchio")
    task = "hold" if "Dynamics" in env_id else "cycle"
    _kernel_equals_numpy(env_id, inverse="blend", blend=blend, task=task)


def test_kernel_equals_numpy_for_a_blend_of_a_polynomial_ej():
    _kernel_equals_numpy("ikgym/Planar3R-v0", inverse="blend", blend=("dc", "ej"),
                         basis="polynomial", degree=2, task="cycle")


def _kernel_inverse(inverse, q):
    """w -> (ok, J#, delta) of the compiled :func:`inverse_matrix` at q (weight w for a
    blend), with the numpy J, M and, for an ej part, its Dh."""
    robot = inverse.robot
    J, M = robot.jacobian(q), robot.inertia(q)
    ej = [p for p in (inverse, getattr(inverse, "first", None), getattr(inverse, "second", None))
          if p is not None and p.name == "ej"]
    Dh = ej[0].Dh(q, np.zeros(ej[0].action_dim)) if ej else np.zeros((robot.s, robot.n))
    Jinv, P, W = np.empty((robot.n, robot.m)), np.empty((robot.n, robot.m)), inv.work(robot.n)

    def at(w):
        ok = inverse_matrix(inverse_codes(inverse), J, M, np.ascontiguousarray(Dh), w, 0.05,
                            Jinv, W, P)
        return ok, Jinv.copy(), inv.leakage(J, M, Jinv, W)

    return at, J, M


@pytest.fixture(scope="module")
def blends3r():
    """Every accepted blend of the 3R and its ej alone, on the env's Ritz map."""
    robot = planar3r()
    return {pair: make_inverse("blend", robot, blend=pair) for pair in BLENDS} | {
        "ej": make_inverse("ej", robot)}


angles = st.lists(st.floats(0.2, 1.3), min_size=3, max_size=3)


@given(q=angles, w=st.floats(0.0, 1.0))
def test_the_compiled_blend_is_a_right_inverse_equal_to_numpy(blends3r, q, w):
    q = np.array(q)
    for pair in BLENDS:
        blend = blends3r[pair]
        at, J, M = _kernel_inverse(blend, q)
        ok, Jinv, _ = at(w)
        assert ok, pair
        np.testing.assert_allclose(J @ Jinv, np.eye(2), rtol=0, atol=1e-10)
        want = blend.matrix(q, J, M, np.array([2 * w - 1]))
        np.testing.assert_allclose(Jinv, want, rtol=0, atol=1e-12 * max(1, np.abs(want).max()))


@given(q=angles, w=st.floats(0.0, 1.0))
def test_the_compiled_dc_ej_blend_leaks_alpha_squared_the_ej(blends3r, q, w):
    """J M^-1 (I - J^T J#^T) = alpha J M^-1 (I - J^T J^E#T) with alpha = w (blend.py)."""
    q = np.array(q)
    ok, _, leak = _kernel_inverse(blends3r[("dc", "ej")], q)[0](w)
    ok_ej, _, leak_ej = _kernel_inverse(blends3r["ej"], q)[0](0.0)
    assert ok and ok_ej and leak_ej > 0
    np.testing.assert_allclose(leak, w**2 * leak_ej, rtol=1e-9, atol=1e-20)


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
    from ikgym.benchmarks.paths.closed import CurveReference
    from ikgym.benchmarks.paths.path_env import PathCycleEnv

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
    from ikgym.benchmarks.paths.closed import CurveReference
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


@pytest.mark.parametrize("env_id,kernel_name", [("ikgym/Planar3R-v0", "kinematic_step"),
                                                ("ikgym/Planar3R-Dynamics-v0", "dynamic_step")])
def test_the_blends_run_the_one_specialisation_of_the_entry_kernel(env_id, kernel_name):
    """The inverse and the blend's parts are run-time arguments: no compile per pair (nor for
    the torque the pymunk backend integrates)."""
    from ikgym.envs import compiled

    kernel = getattr(compiled, kernel_name)
    backends = ({"backend": "pymunk"},) if "Dynamics" in env_id else ()  # the torque alone
    for kwargs in ({"inverse": "ej"}, {"inverse": "dls"}, *({"inverse": "blend", "blend": b}
                                                            for b in BLENDS), *backends):
        env = gym.make(env_id, **kwargs).unwrapped
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))
        assert env.core.engine == "numba"
    assert len(kernel.signatures) == 1


def test_a_blend_of_two_ej_parts_loaded_from_one_map_file_runs_compiled(tmp_path):
    """Each ej part loads its own copy of the file: equal maps, one Dh for the kernels."""
    from ikgym.envs.inverse_choice import ritz_map_for

    path = tmp_path / "map.json"
    ritz_map_for(planar3r()).save(str(path))
    env = gym.make("ikgym/Planar3R-v0", inverse="blend", blend=("ej", "ej"),
                   ritz_map=str(path)).unwrapped
    assert env.core.inverse.first.map is not env.core.inverse.second.map
    assert env.core.engine == "numba"
