"""Native vector envs: row i is the single env seeded s + i; batched bad input; issue-11 errors."""

from __future__ import annotations

import pickle
import time

import gymnasium as gym
import numpy as np
import pytest

from ikgym.envs import (
    ENV_IDS,
    INVERSES,
    DynamicEnv,
    Integrator,
    KinematicEnv,
    Reward,
    Scenario,
    ritz_map_for,
)
from ikgym.fitting import AugmentingMap
from ikgym.robots import planar3r

P3R, PUMA = "ikgym/Planar3R-v0", "ikgym/Puma560-v0"
P3R_DYN, PUMA_DYN = "ikgym/Planar3R-Dynamics-v0", "ikgym/Puma560-Dynamics-v0"
N = 3
#: short episodes so that 14 steps pass at least one autoreset in every task
SHORT = {
    "reach": {"duration": 0.3},
    "cycle": {"cycles": 1, "segment_time": 0.1},
    "hold": {"duration": 0.1},
}


def cases():
    for env_id in ENV_IDS:
        dynamic = "Dynamics" in env_id
        tasks = ("reach", "cycle", "hold") if dynamic else ("reach", "cycle")
        for inverse in INVERSES:
            for task in tasks:
                kwargs = {"inverse": inverse, "task": task, **SHORT[task]}
                if dynamic and task == "cycle":
                    kwargs["segment_time"] = 0.04
                if dynamic and task == "reach":
                    kwargs["duration"] = 0.1
                if task == "reach" and inverse in ("pinv", "ej"):
                    kwargs["random_target"] = True
                yield pytest.param(env_id, kwargs, id=f"{env_id}-{inverse}-{task}")


def single_rows(env_id, kwargs, actions, seed):
    """What N single envs (seeded seed + i) give under next-step autoreset semantics."""
    out = []
    for i in range(actions.shape[1]):
        env = gym.make(env_id, **kwargs).unwrapped
        obs, _ = env.reset(seed=seed + i)
        rows, done = [], False
        for a in actions[:, i]:
            if done:
                obs, info = env.reset()
                rows.append((obs, 0.0, False, False, info))
                done = False
                continue
            obs, reward, terminated, truncated, info = env.step(a)
            rows.append((obs, reward, terminated, truncated, info))
            done = terminated or truncated
        out.append(rows)
    return out


def assert_rows_equal(vec_steps, singles):
    for k, (obs, reward, terminated, truncated, info) in enumerate(vec_steps):
        for i, rows in enumerate(singles):
            o, r, te, tr, inf = rows[k]
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-10, err_msg=f"step {k} row {i}")
            assert abs(reward[i] - r) <= 1e-10 and (terminated[i], truncated[i]) == (te, tr)
            np.testing.assert_allclose(info["q"][i], inf["q"], rtol=0, atol=1e-10)
            for key in ("task_error", "leakage", "t"):
                assert info[key][i] == pytest.approx(inf[key], rel=1e-10, abs=1e-10), key
            for key in ("closure_error", "singular", "diverged"):
                assert bool(info.get("_" + key, np.zeros(N, bool))[i]) == (key in inf), key


@pytest.mark.parametrize(("env_id", "kwargs"), list(cases()))
def test_vector_rows_equal_single_envs_through_autoresets(env_id, kwargs):
    vec = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)
    actions = np.random.default_rng(1).uniform(-1, 1, (14, N) + vec.single_action_space.shape)
    actions = actions.astype(np.float32)
    obs, infos = vec.reset(seed=7)
    assert vec.observation_space.contains(obs) and infos["_q"].all()
    steps = [vec.step(a) for a in actions]
    assert any(s[3].any() for s in steps)  # an episode ended and the rows went on
    assert_rows_equal(steps, single_rows(env_id, kwargs, actions, 7))


def test_a_diverging_row_ends_alone():
    """max_speed 15 rad/s: the hold diverges under the zero action (|q'| reaches 16), not under
    a = 1 (15 at most): rows 0 and 2 end terminated with info["diverged"], row 1 goes on."""
    kwargs = {"inverse": "pinv", "duration": 0.2, "max_speed": 15.0}
    vec = gym.make_vec(P3R_DYN, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)
    actions = np.zeros((12, N, 3), np.float32)
    actions[:, 1] = 1.0
    vec.reset(seed=0)
    steps = [vec.step(a) for a in actions]
    ended = [k for k, s in enumerate(steps) if s[2][0]]
    assert ended and all(not s[2][1] for s in steps)
    k = ended[0]
    assert steps[k][4]["_diverged"].tolist() == [True, False, True]
    assert "max_speed" in steps[k][4]["diverged"][0] and steps[k][1][0] == -100.0
    assert steps[k + 1][1][0] == 0.0 and steps[k + 1][4]["t"][0] == 0.0  # autoreset
    assert_rows_equal(steps, single_rows(P3R_DYN, kwargs, actions, 0))


def test_vector_env_pickles_mid_episode():
    vec = gym.make_vec(P3R, num_envs=4, vectorization_mode="vector_entry_point",
                       inverse="ej", random_target=True).unwrapped
    vec.reset(seed=3)
    a = np.full((4, 3), 0.3, np.float32)
    for _ in range(3):
        vec.step(a)
    copy = pickle.loads(pickle.dumps(vec))
    for _ in range(3):
        (o1, r1, *_), (o2, r2, *_) = vec.step(a), copy.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)


def test_seed_list_and_none():
    vec = gym.make_vec(P3R, num_envs=2, vectorization_mode="vector_entry_point",
                       random_target=True, inverse="pinv")
    a, _ = vec.reset(seed=[5, 6])
    b, _ = vec.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="list of 2 seeds"):
        vec.reset(seed=[1, 2, 3])


# -- bad input ----------------------------------------------------------------------------------
def test_bad_vector_actions_name_the_row():
    vec = gym.make_vec(P3R, num_envs=4, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    a = np.zeros((4, 3), np.float32)
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match="row 2"):
        vec.step(a)
    a[2, 1] = 0
    a[3, 0] = np.inf
    with pytest.raises(ValueError, match="row 3"):
        vec.step(a)
    for shape in [(3, 3), (4, 2), (4,), (4, 3, 1)]:
        with pytest.raises(ValueError, match="shape"):
            vec.step(np.zeros(shape, np.float32))
    for bad in (np.zeros((4, 3), complex), np.full((4, 3), "x"), np.zeros((4, 3), bool)):
        with pytest.raises(ValueError, match="dtype"):
            vec.step(bad)
    assert np.all(vec.unwrapped.core.t == 0)  # nothing stepped


@pytest.mark.parametrize("num_envs", [0, -1, 1.5, True])
def test_bad_num_envs(num_envs):
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec(P3R, num_envs=num_envs, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("mode", ["single", "vector"])
def test_unknown_kwargs_are_refused(mode):
    with pytest.raises(ValueError, match="'colour'"):
        if mode == "single":
            KinematicEnv(colour="red")
        else:
            gym.make_vec(P3R, num_envs=2, vectorization_mode="vector_entry_point", colour=1)


def test_pymunk_stays_single_env():
    with pytest.raises(ValueError, match="analytic"):
        gym.make_vec(P3R_DYN, num_envs=2, vectorization_mode="vector_entry_point",
                     backend="pymunk")


@pytest.mark.parametrize("kwargs", [
    {"w_error": float("nan")}, {"w_leakage": -1.0}, {"w_closure": float("inf")},
    {"random_target": "no"}, {"random_target": 1}, {"dt": True}, {"gamma": float("nan")},
])
def test_invalid_weights_and_flags(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        KinematicEnv(**kwargs)


@pytest.mark.parametrize("cls", [KinematicEnv, DynamicEnv])
@pytest.mark.parametrize("inverse", ["pinv", "dc", "ej"])
def test_singular_start_is_a_value_error_naming_q0(cls, inverse):
    env = cls(inverse=inverse, q0=[0.0, 0.0, 0.0], task="reach")
    with pytest.raises(ValueError, match=r"q0 = \[0.0, 0.0, 0.0\] is a singular"):
        env.reset(seed=0)
    env = cls(inverse=inverse, task="reach")
    with pytest.raises(ValueError, match="singular"):
        env.reset(seed=0, options={"q0": [0.0, 0.0, 0.0]})


@pytest.mark.parametrize("env_id", [P3R, P3R_DYN])
def test_step_after_the_end_raises_also_unwrapped(env_id):
    env = gym.make(env_id, duration=0.1).unwrapped
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(env.action_space.shape, np.float32))
    env.reset(seed=0)
    done = False
    while not done:
        *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        done = terminated or truncated
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(env.action_space.shape, np.float32))


# -- arguments ----------------------------------------------------------------------------------
def test_grouped_arguments_equal_the_flat_ones():
    flat = KinematicEnv(task="cycle", cycles=1, segment_time=1.0, dt=0.1, w_error=2.0)
    grouped = KinematicEnv(scenario=Scenario(task="cycle", cycles=1, segment_time=1.0),
                           integrator=Integrator(dt=0.1), reward=Reward(w_error=2.0))
    for env in (flat, grouped):
        env.reset(seed=0)
    for _ in range(5):
        a = np.zeros(3, np.float32)
        (o1, r1, *_), (o2, r2, *_) = flat.step(a), grouped.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
    with pytest.raises(ValueError, match="inside scenario="):
        KinematicEnv(scenario=Scenario(), cycles=2)


def test_reset_options_q0_and_target():
    env = KinematicEnv(inverse="pinv")
    _, info = env.reset(seed=0, options={"q0": [0.3, 0.6, 0.9], "target": [0.5, 1.5]})
    np.testing.assert_array_equal(info["q"], [0.3, 0.6, 0.9])
    np.testing.assert_array_equal(env.reference(0.0)[0], [0.5, 1.5])
    with pytest.raises(ValueError, match="reset option"):
        env.reset(options={"velocity": 1})
    with pytest.raises(ValueError, match="outside the workspace"):
        env.reset(options={"target": [5.0, 0.0]})


def test_ritz_map_is_fitted_once_and_an_explicit_map_wins():
    robot = planar3r()
    first = ritz_map_for(robot)
    t0 = time.perf_counter()
    env = KinematicEnv(robot, inverse="ej")
    later = time.perf_counter() - t0
    assert env.inverse.map is first and later < 0.5  # no refit (a fit takes longer)
    assert gym.make(P3R, inverse="ej").unwrapped.inverse.map is first  # same model, same key
    other = AugmentingMap(first.basis, first.coefficients + 0.01)
    assert KinematicEnv(robot, inverse="ej", ritz_map=other).inverse.map is other
    heavy = planar3r(masses=(2.0, 1.0, 1.0))
    assert ritz_map_for(heavy) is not first


# -- stable-baselines3 --------------------------------------------------------------------------
def test_sb3_vec_env_runs_ppo_under_vec_check_nan():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan

    from ikgym.envs import KinematicVectorEnv
    from ikgym.envs.sb3 import SB3VecEnv

    venv = VecCheckNan(SB3VecEnv(KinematicVectorEnv(4, "planar3r", "ej", "cycle", cycles=1,
                                                    segment_time=0.2)), raise_exception=True)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0,
                device="cpu")
    model.learn(128)
    assert model.num_timesteps >= 128
    obs = venv.reset()
    ended = []
    for _ in range(15):  # past the 12-step episode end: SB3's same-step reset
        obs, rewards, dones, infos = venv.step(np.zeros((4, 3), np.float32))
        assert np.all(np.isfinite(obs)) and obs.shape == (4, 11)
        ended += [(obs[i], info) for i, info in enumerate(infos) if dones[i]]
    assert len(ended) == 4  # every row once, at step 12
    for first, info in ended:
        assert info["terminal_observation"].shape == (11,) and info["TimeLimit.truncated"]
        assert first[-1] == 0.0  # the returned observation is the next episode's first


# -- compiled and numpy kernels -----------------------------------------------------------------
@pytest.mark.parametrize("robot", ["planar3r", "puma560", "planar3r-dynamics"])
@pytest.mark.parametrize("inverse", INVERSES)
@pytest.mark.parametrize("task", ["reach", "cycle"])
def test_compiled_step_agrees_with_numpy(robot, inverse, task):
    """The numba kernel and the numpy path give the same step from the same state (random
    actions, 4 rows, an autoreset in the cycle task). The state is copied over after every
    step: along some random-action runs the null-space flow amplifies rounding by ~100 a step,
    which is the flow's, not the kernels'."""
    from ikgym.envs.vector import DynamicVectorEnv, KinematicVectorEnv

    kwargs = {"task": task, "random_target": task == "reach", "cycles": 1, "segment_time": 0.2}
    cls = KinematicVectorEnv
    if robot.endswith("-dynamics"):
        robot, cls = "planar3r", DynamicVectorEnv
        kwargs.update(segment_time=0.08, duration=0.2)
    fast = cls(4, robot, inverse, **kwargs)
    slow = cls(4, robot, inverse, kernel="numpy", **kwargs)
    actions = np.random.default_rng(2).uniform(-1, 1, (15, 4) + fast.single_action_space.shape)
    fast.reset(seed=1), slow.reset(seed=1)
    for a in actions:
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = fast.step(a), slow.step(a)
        # one step from the same state; random null-space actions pass near singular
        # configurations, where rounding grows with the conditioning (the kernels themselves
        # agree to 1e-13: test_compiled_kernels_agree_with_numpy)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-8)
        np.testing.assert_allclose(r1, r2, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(i1["leakage"], i2["leakage"], rtol=1e-8, atol=1e-10)
        assert (te1 == te2).all() and (tr1 == tr2).all()
        for key in ("q", "qd", "t", "cycle_start_q", "y", "y0", "waypoints"):
            setattr(slow.core, key, getattr(fast.core, key).copy())
    assert fast.core._kernel and not slow.core._kernel


@pytest.mark.parametrize("robot", ["planar3r", "puma560"])
def test_compiled_kernels_agree_with_numpy(robot):
    """Model, inverses and leakage of the numba kernels against the numpy ones."""
    from ikgym.inverses import compiled as C
    from ikgym.inverses import (
        damped_least_squares,
        dynamically_consistent_inverse,
        extended_jacobian_inverse,
        leakage,
        pseudo_inverse,
    )
    from ikgym.robots import make_robot
    from ikgym.robots.compiled import model as _model

    r = make_robot(robot)
    kind, (P1, P2, P3, _) = r.compiled_model()
    n, m = r.n, r.m
    W, T = C.work(n), np.empty((n + 1, n))
    y, J, M, out = np.empty(m), np.empty((m, n)), np.empty((n, n)), np.empty((n, m))
    rng = np.random.default_rng(5)
    Dh = rng.normal(size=(n - m, n))
    for q in rng.uniform(0.1, 1.4, (50, n)):
        _model(kind, q, P1, P2, P3, y, J, M, True, T)
        terms = r.terms(q)
        for got, want in ((y, terms.y), (J, terms.J), (M, terms.M)):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)
        for kernel, ref in (
            (lambda o: C.pseudo_inverse(J, o, W), pseudo_inverse(J)),
            (lambda o: C.dynamically_consistent_inverse(J, M, o, W),
             dynamically_consistent_inverse(J, M)),
            (lambda o: C.damped_least_squares(J, 0.05, o, W), damped_least_squares(J, 0.05)),
            (lambda o: C.extended_jacobian_inverse(J, Dh, o, W),
             extended_jacobian_inverse(J, Dh)),
        ):
            assert kernel(out)
            np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
            assert C.leakage(J, M, out, W) == pytest.approx(leakage(J, M, ref), rel=1e-11)
    J[:] = 0.0  # a zero Jacobian: flagged, never NaN
    assert not C.pseudo_inverse(J, out, W)


def test_train_with_n_envs_steps_the_native_vector_env(tmp_path):
    from ikgym.benchmarks.rl.train import train

    card, folder = train("planar3r", "ppo", "step", "cycle", timesteps=64, out=tmp_path,
                         hyperparams={"n_steps": 16, "batch_size": 32, "n_epochs": 1},
                         env_kwargs={"segment_time": 0.2}, progress=False, n_envs=4)
    assert card["agent_steps"] >= 64 and (folder / "card.json").exists()
    with pytest.raises(ValueError, match="mode='step'"):
        train("planar3r", "ppo", "episode", "cycle", timesteps=64, out=tmp_path, n_envs=4,
              progress=False)


@pytest.mark.parametrize("env_id", [P3R, P3R_DYN])
def test_rows_stepped_on_threads_equal_one_thread(env_id, monkeypatch):
    """A batch of PARALLEL_ROWS rows or more runs as one block per thread: bit for bit what
    one thread gives, through autoresets."""
    import numba

    from ikgym.envs import jit

    num = 2 * jit.PARALLEL_ROWS + 3
    kwargs = {"inverse": "ej", "task": "cycle", **SHORT["cycle"]}
    if "Dynamics" in env_id:
        kwargs["segment_time"] = 0.04
    actions = np.random.default_rng(2).uniform(-1, 1, (12, num, 3)).astype(np.float32)
    runs = []
    for threads in (1, 2):
        monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", threads)
        vec = gym.make_vec(env_id, num_envs=num, vectorization_mode="vector_entry_point",
                           **kwargs)
        vec.reset(seed=3)
        runs.append([vec.step(a) for a in actions])
    assert any(s[3].any() for s in runs[0])
    for one, two in zip(*runs, strict=True):
        np.testing.assert_array_equal(one[0], two[0])
        np.testing.assert_array_equal(one[1], two[1])
        np.testing.assert_array_equal(one[4]["q"], two[4]["q"])


def test_panda_vector_rows_equal_single_envs():
    pytest.importorskip("pinocchio")
    kwargs = {"inverse": "ej", "task": "cycle", **SHORT["cycle"]}
    vec = gym.make_vec("ikgym/Panda-v0", num_envs=N, vectorization_mode="vector_entry_point",
                       **kwargs)
    actions = np.random.default_rng(1).uniform(-1, 1, (14, N) + vec.single_action_space.shape)
    actions = actions.astype(np.float32)
    vec.reset(seed=7)
    steps = [vec.step(a) for a in actions]
    assert vec.core.engine == "numba" and any(s[3].any() for s in steps)
    assert_rows_equal(steps, single_rows("ikgym/Panda-v0", kwargs, actions, 7))
