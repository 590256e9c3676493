"""The Gymnasium environments of ``ikgym.envs``: API conformance, determinism, semantics.

What is checked, and why:

* both env checkers (Gymnasium's and stable-baselines3's) pass *without a single warning* on
  every registered id x every inverse (x both backends for the 3R dynamics);
* vectorisation (sync and async), seeding, pickling (SubprocVecEnv needs it);
* the zero action is the plain inverse (for "ej", the Ritz baseline, which conserves h(q));
* the paper's qualitative results through the env: EJ is repeatable on closed cycles, DC does
  not leak, EJ leaks less than the pseudo-inverse;
* the action really acts, and ``residual_mode="episode"`` freezes it;
* info keys, rendering, input validation, the baseline policy with SB3's evaluate_policy.

The dynamic environments run at roughly 100 steps/s, so they use short episodes
(``duration=0.2``, i.e. 10 steps of dt = 0.02) except in the one PUMA hold experiment.

Measured when written (for orientation, not asserted beyond the stated thresholds):
3R cycle closure errors, 3 cycles, zero action: EJ 6e-8, 3e-9, 2e-10; DC 0.44, 0.22, 0.054;
pinv 0.023, 0.022, 0.022. 3R reach mean leakage: EJ 3.8, pinv 10.9, DC 1e-30.
PUMA hold (2 s) max ee displacement: DC 5e-15, EJ 1.6e-3, pinv 2.5e-2.
"""

from __future__ import annotations

import itertools
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

from ikgym.envs import BACKENDS, ENV_IDS, INVERSES, DynamicEnv, KinematicEnv, baseline_policy
from ikgym.envs.tasks import REACH
from ikgym.inverses import (
    damped_least_squares,
    dynamically_consistent_inverse,
    extended_jacobian_inverse,
    pseudo_inverse,
)

#: the backends of the planar 3R (MuJoCo is for URDF arms and the PUMA: tests/test_urdf.py)
PLANAR_BACKENDS = ("analytic", "pymunk")

P3R, PUMA = "ikgym/Planar3R-v0", "ikgym/Puma560-v0"
P3R_DYN, PUMA_DYN = "ikgym/Planar3R-Dynamics-v0", "ikgym/Puma560-Dynamics-v0"
SHORT = {"duration": 0.2}  # 10 steps of the dynamic envs
INFO_KEYS = {"task_error", "leakage", "drift", "cycle", "ee_displacement", "q"}


# -- helpers ------------------------------------------------------------------------------------
def make(env_id: str, **kwargs) -> gym.Env:
    """The raw environment behind the registered id (the checkers want it unwrapped)."""
    if env_id in (P3R_DYN, PUMA_DYN):
        kwargs = {**SHORT, **kwargs}
    return gym.make(env_id, **kwargs).unwrapped


def zeros(env) -> np.ndarray:
    return np.zeros(env.action_space.shape, dtype=env.action_space.dtype)


def rollout(env, actions, seed=0):
    """Reset with ``seed``, apply ``actions`` (stopping at the episode end); return the reset
    (obs, info) and the list of step tuples. Every observation is finite and in the space."""
    obs, info = env.reset(seed=seed)
    steps = []
    for a in actions:
        step = env.step(np.asarray(a, dtype=env.action_space.dtype))
        assert np.all(np.isfinite(step[0])) and env.observation_space.contains(step[0])
        assert np.isfinite(step[1])
        steps.append(step)
        if step[2] or step[3]:
            break
    return (obs, info), steps


def full_episode(env, action=None, seed=0):
    a = zeros(env) if action is None else np.asarray(action, dtype=env.action_space.dtype)
    _, steps = rollout(env, itertools.repeat(a), seed=seed)
    assert not steps[-1][2], steps[-1][4].get("singular")  # truncated, never terminated
    return [s[4] for s in steps]


def assert_same_steps(steps_a, steps_b):
    assert len(steps_a) == len(steps_b)
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(steps_a, steps_b, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        assert i1.keys() == i2.keys()
        for key in i1:
            np.testing.assert_array_equal(i1[key], i2[key], err_msg=key)


def configurations():
    """(id, kwargs) for every registered id x inverse (x backend for the planar dynamics)."""
    for env_id in ENV_IDS:
        for inverse in INVERSES:
            if env_id == P3R_DYN:
                for backend in PLANAR_BACKENDS:
                    yield pytest.param(env_id, {"inverse": inverse, "backend": backend},
                                       id=f"{env_id}-{inverse}-{backend}")
            else:
                yield pytest.param(env_id, {"inverse": inverse}, id=f"{env_id}-{inverse}")


# -- the env checkers ---------------------------------------------------------------------------
@pytest.mark.parametrize("checker", ["gymnasium", pytest.param("sb3", marks=pytest.mark.rl)])
@pytest.mark.parametrize(("env_id", "kwargs"), list(configurations()))
def test_env_checkers_pass_without_warnings(env_id, kwargs, checker):
    env = make(env_id, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if checker == "gymnasium":
            gym_check_env(env, skip_render_check=True)
        else:
            env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
            env_checker.check_env(env)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_gym_make_passive_checker_is_silent(env_id):
    """Through gym.make (PassiveEnvChecker + OrderEnforcing): reset and a few steps, no warning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kwargs = SHORT if "Dynamics" in env_id else {}
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(3):
            env.step(env.action_space.sample())
        env.close()
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("inverse", INVERSES)
def test_pymunk_backend_rejects_the_puma(inverse):
    with pytest.raises(ValueError, match="planar"):
        gym.make(PUMA_DYN, inverse=inverse, backend="pymunk")


# -- vectorisation, seeding, pickling -----------------------------------------------------------
@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize(("env_id", "kwargs"), [
    (P3R, {"inverse": "ej", "random_target": True, "duration": 0.5}),  # 10 steps
    (P3R_DYN, {"inverse": "pinv", **SHORT}),
])
def test_make_vec(env_id, kwargs, mode):
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, **kwargs)
    try:
        obs, infos = vec.reset(seed=0)
        assert obs.shape == (2,) + vec.single_observation_space.shape
        actions = np.random.default_rng(0).uniform(-1, 1, (13,) + vec.action_space.shape)
        history = []
        for a in actions.astype(np.float32):  # 13 steps: past the 10-step episode end
            obs, rewards, terminated, truncated, infos = vec.step(a)
            history.append(obs)
            assert obs.shape[0] == rewards.shape[0] == 2 and np.all(np.isfinite(obs))
            assert INFO_KEYS <= infos.keys()
        assert not np.any(terminated)
    finally:
        vec.close()
    # sub-env i was reset with seed 0 + i: it matches a single env seeded so
    for i in range(2):
        single = make(env_id, **kwargs)
        _, steps = rollout(single, actions[:5, i], seed=i)
        for k in range(5):
            np.testing.assert_array_equal(history[k][i], steps[k][0])


@pytest.mark.parametrize(("env_id", "kwargs"), [
    (P3R, {"inverse": "ej", "random_target": True}),
    (PUMA, {"inverse": "pinv", "random_target": True, "task": "cycle"}),
    (P3R_DYN, {"inverse": "ej", "backend": "pymunk"}),
    (P3R_DYN, {"inverse": "dc", "backend": "analytic", "task": "reach"}),
    (PUMA_DYN, {"inverse": "dls"}),
])
def test_same_seed_same_trajectory(env_id, kwargs):
    env_a, env_b = make(env_id, **kwargs), make(env_id, **kwargs)
    actions = np.random.default_rng(1).uniform(-1, 1, (10,) + env_a.action_space.shape)
    (obs_a, info_a), steps_a = rollout(env_a, actions, seed=7)
    (obs_b, info_b), steps_b = rollout(env_b, actions, seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert_same_steps(steps_a, steps_b)
    assert len(steps_a) == 10


@pytest.mark.parametrize("env_id", [P3R, PUMA])
def test_random_target_seeding(env_id):
    env = make(env_id, random_target=True, inverse="pinv")
    targets = {}
    for seed in range(5):
        env.reset(seed=seed)
        targets[seed] = env.reference.waypoints.copy()
    for seed in range(5):  # the same seed again, after other resets: the same target
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(env.reference.waypoints, targets[seed])
    other = make(env_id, random_target=True, inverse="pinv")
    other.reset(seed=3)
    np.testing.assert_array_equal(other.reference.waypoints, targets[3])
    distinct = {tuple(t.ravel()) for t in targets.values()}
    assert len(distinct) == 5
    # and without random_target the seed does not matter: the paper's target
    fixed = make(env_id, inverse="pinv")
    fixed.reset(seed=0)
    first = fixed.reference.waypoints.copy()
    fixed.reset(seed=1)
    np.testing.assert_array_equal(fixed.reference.waypoints, first)
    np.testing.assert_array_equal(first[0], REACH["planar3r" if env_id == P3R else "puma560"][1])


@pytest.mark.parametrize("env_id", [P3R, PUMA])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_targets_are_reachable(env_id, seed):
    """random_target draws y_d = k(q) for a q in the joint box, so the pseudo-inverse reaches
    it: the error decays like exp(-gamma t) (15 s, gamma = 0.5: a factor ~5e-4).

    (Not asserted for "ej": its motion is confined to the level set h(q) = h(q(0)), and for some
    random targets (3R seed 0, PUMA seeds 0, 2) it ends near an algorithmic singularity with
    the error not decaying; no termination is raised because J_E stays well-conditioned enough.)
    """
    env = make(env_id, random_target=True, inverse="pinv")
    _, info0 = env.reset(seed=seed)
    start = info0["task_error"]
    infos = full_episode(env, seed=seed)
    assert infos[-1]["task_error"] < 1e-2 * start


@pytest.mark.parametrize(("env_id", "kwargs"), [
    (P3R, {"inverse": "ej", "task": "cycle"}),
    (PUMA, {"inverse": "dc"}),
    (PUMA_DYN, {"inverse": "ej", "task": "reach"}),
    (P3R_DYN, {"inverse": "pinv", "backend": "analytic"}),
])
def test_pickle_round_trip_mid_episode_is_exact(env_id, kwargs):
    env = make(env_id, **kwargs)
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, (6,) + env.action_space.shape).astype(np.float32)
    env.reset(seed=0)
    env.step(actions[0])
    copy = pickle.loads(pickle.dumps(env))
    assert_same_steps([env.step(a) for a in actions[1:]], [copy.step(a) for a in actions[1:]])


def test_pickle_round_trip_pymunk():
    """Right after reset the copy is exact. Mid-episode it agrees to round-off only: pymunk's
    Space pickling does not carry the constraints' accumulated impulses (solver warm start),
    so the copy's first solve starts cold (measured: |obs difference| ~ 1e-14)."""
    env = make(P3R_DYN, inverse="ej", backend="pymunk")
    actions = np.random.default_rng(3).uniform(-1, 1, (6, 3)).astype(np.float32)
    env.reset(seed=0)
    copy = pickle.loads(pickle.dumps(env))
    assert_same_steps([env.step(a) for a in actions[:3]], [copy.step(a) for a in actions[:3]])
    copy = pickle.loads(pickle.dumps(env))
    for a in actions[3:]:
        (o1, *_, i1), (o2, *_, i2) = env.step(a), copy.step(a)
        np.testing.assert_allclose(o2, o1, rtol=0, atol=1e-9)
        np.testing.assert_allclose(i2["q"], i1["q"], rtol=0, atol=1e-9)


# -- the zero action ----------------------------------------------------------------------------
@pytest.mark.parametrize("residual", [0.0, 0.6])
def test_ej_conserves_h_along_reach(residual):
    """With "ej" the joints stay on h_a(q) = (c* + residual_scale a)^T phi(q) = const: for a = 0
    the Ritz baseline; for a constant a (frozen, residual_mode="episode") still an exact EJ."""
    env = make(P3R, inverse="ej", residual_mode="episode")
    a = np.full(env.action_space.shape, residual, dtype=np.float32)
    coefficients = env.inverse.coefficients(a)
    basis = env.inverse.map.basis
    env.reset(seed=0)
    h0 = basis.values(env.q) @ coefficients
    infos = full_episode(env, action=a)
    h = np.array([basis.values(info["q"]) @ coefficients for info in infos])
    assert len(infos) == 300
    assert np.abs(h - h0).max() < 1e-6
    assert infos[-1]["task_error"] < 1e-2  # and it does reach the paper's target


INVERSE_MATRIX = {
    "ej": lambda env, q, J: extended_jacobian_inverse(J, env.inverse.map.Dh(q)),
    "dc": lambda env, q, J: dynamically_consistent_inverse(J, env.robot.inertia(q)),
    "pinv": lambda env, q, J: pseudo_inverse(J),
    "dls": lambda env, q, J: damped_least_squares(J, 0.05),
    "blend": lambda env, q, J: 0.5 * (pseudo_inverse(J)
                                      + dynamically_consistent_inverse(J, env.robot.inertia(q))),
}


@pytest.mark.parametrize("inverse", INVERSES)
@pytest.mark.parametrize("env_id", [P3R, PUMA])
def test_zero_action_is_the_plain_inverse(env_id, inverse):
    """One env step with a = 0 equals one hand-written RK4 step of q' = J#(q)(-gamma (k(q) - y_d))
    with J# from ikgym.inverses (reach: y_d constant, the paper's q(0) and y_d)."""
    env = make(env_id, inverse=inverse)
    q0, y_d = (np.array(x) for x in REACH["planar3r" if env_id == P3R else "puma560"])
    gamma, dt = 0.5, 0.05
    assert (env.gamma, env.dt) == (gamma, dt)

    def qdot(q):
        J = env.robot.jacobian(q)
        return INVERSE_MATRIX[inverse](env, q, J) @ (-gamma * (env.robot.forward(q) - y_d))

    k1 = qdot(q0)
    k2 = qdot(q0 + dt / 2 * k1)
    k3 = qdot(q0 + dt / 2 * k2)
    k4 = qdot(q0 + dt * k3)
    expected = q0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["q"], q0)
    *_, info = env.step(zeros(env))
    np.testing.assert_allclose(info["q"], expected, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("inverse", ["ej", "dc", "pinv"])
@pytest.mark.parametrize("env_id", [P3R, PUMA])
def test_zero_action_velocity_realises_the_task_velocity(env_id, inverse):
    """J q' = v for the exact inverses with a = 0 (and Dh q' = 0 for "ej")."""
    env = make(env_id, inverse=inverse)
    rng = np.random.default_rng(4)
    for q in rng.uniform(0.2, 1.3, (20, env.robot.n)):
        J = env.robot.jacobian(q)
        v = rng.normal(size=env.robot.m)
        qd = env.inverse.velocity(q, J, v, zeros(env))
        np.testing.assert_allclose(J @ qd, v, rtol=1e-9, atol=1e-9)
        if inverse == "ej":
            np.testing.assert_allclose(env.inverse.Dh(q, zeros(env)) @ qd, 0, atol=1e-9)


# -- the paper's qualitative results through the env (zero action) ------------------------------
def test_cycle_repeatability_3r():
    closures, steps_at = {}, {}
    for inverse in ("ej", "dc", "pinv"):
        infos = full_episode(make(P3R, inverse=inverse, task="cycle"))
        assert len(infos) == 360  # 3 cycles x 3 legs x 2 s / 0.05 s
        steps_at[inverse] = [k + 1 for k, i in enumerate(infos) if "closure_error" in i]
        closures[inverse] = np.array([i["closure_error"] for i in infos if "closure_error" in i])
        assert steps_at[inverse] == [120, 240, 360]
    assert np.all(closures["ej"] < 1e-6), closures["ej"]
    assert np.all(closures["dc"] > 1e-3), closures["dc"]
    assert np.all(closures["pinv"] > 1e-3), closures["pinv"]


def test_reach_leakage_3r():
    leak = {inv: np.array([i["leakage"] for i in full_episode(make(P3R, inverse=inv))])
            for inv in ("ej", "dc", "pinv")}
    assert np.all(np.isfinite(leak["ej"])) and np.all(np.isfinite(leak["pinv"]))
    assert leak["ej"].mean() < 0.5 * leak["pinv"].mean()
    assert leak["dc"].max() < 1e-12


def test_dynamic_hold_puma():
    """Paper Section 5.3 through Puma560-Dynamics-v0 (task hold, 2 s = 100 steps)."""
    disp = {}
    for inverse in ("dc", "ej", "pinv"):
        infos = full_episode(make(PUMA_DYN, inverse=inverse, task="hold", duration=2.0))
        assert len(infos) == 100
        disp[inverse] = max(i["ee_displacement"] for i in infos)
    assert disp["dc"] < 1e-8
    assert disp["ej"] < disp["pinv"]


# -- the action acts ----------------------------------------------------------------------------
@pytest.mark.parametrize(("env_id", "kwargs", "steps"), [
    (P3R, {}, 40), (PUMA, {}, 40), (P3R_DYN, {"backend": "analytic"}, 10),
    (P3R_DYN, {"backend": "pymunk"}, 10),
])
def test_ej_residual_changes_the_trajectory(env_id, kwargs, steps):
    env = make(env_id, inverse="ej", **kwargs)
    _, base = rollout(env, [zeros(env)] * steps)
    _, moved = rollout(env, [np.full(env.action_space.shape, 0.5)] * steps)
    assert np.abs(base[-1][4]["q"] - moved[-1][4]["q"]).max() > 1e-3


@pytest.mark.parametrize(("env_id", "inverse"), [
    (P3R, "ej"), (PUMA, "ej"), (P3R, "pinv"), (P3R_DYN, "ej"), (PUMA_DYN, "dc"),
])
def test_residual_mode_episode_freezes_the_first_action(env_id, inverse):
    rng = np.random.default_rng(5)
    frozen = make(env_id, inverse=inverse, residual_mode="episode")
    actions = rng.uniform(-1, 1, (10,) + frozen.action_space.shape)
    _, varying = rollout(frozen, actions)
    _, repeated = rollout(frozen, [actions[0]] * 10)
    assert_same_steps(varying, repeated)
    # the next episode freezes its own first action
    _, second = rollout(frozen, actions[::-1])
    _, second_repeated = rollout(frozen, [actions[-1]] * 10)
    assert_same_steps(second, second_repeated)
    # contrast: per-step residuals do change the trajectory
    stepwise = make(env_id, inverse=inverse, residual_mode="step")
    _, varying_step = rollout(stepwise, actions)
    assert np.abs(varying_step[-1][4]["q"] - repeated[-1][4]["q"]).max() > 1e-6


@pytest.mark.parametrize("inverse", ["dc", "pinv"])
def test_null_space_velocity_moves_joints_not_the_task(inverse):
    """For the exact inverses the action is a self-motion (I - J# J) a: q changes, y(t) does not
    (up to RK4 error; measured 2.5e-8 for DC, 2e-9 for pinv)."""
    env = make(P3R, inverse=inverse)
    _, base = rollout(env, [zeros(env)] * 60)
    _, moved = rollout(env, [np.array([0.5, -0.5, 0.5])] * 60)
    assert np.abs(base[-1][4]["q"] - moved[-1][4]["q"]).max() > 0.1
    errors = np.array([[b[4]["task_error"], m[4]["task_error"]]
                       for b, m in zip(base, moved, strict=True)])
    assert np.abs(errors[:, 0] - errors[:, 1]).max() < 1e-6


def test_dc_null_space_torque_does_not_move_the_end_effector():
    """Eq. (8) through the env: an extra null-space torque with DC moves the PUMA's joints and
    leaves the end-effector where it is."""
    env = make(PUMA_DYN, inverse="dc", task="hold")
    _, base = rollout(env, [zeros(env)] * 10)
    _, pushed = rollout(env, [np.ones(4)] * 10)
    assert np.abs(base[-1][4]["q"] - pushed[-1][4]["q"]).max() > 1e-3
    assert max(s[4]["ee_displacement"] for s in pushed) < 1e-8


def test_actions_are_clipped_to_the_box():
    env = make(P3R, inverse="ej")
    _, unit = rollout(env, [np.ones(3)] * 5)
    _, large = rollout(env, [np.full(3, 5.0)] * 5)
    assert_same_steps(unit, large)


# -- info -------------------------------------------------------------------------------------
@pytest.mark.parametrize(("env_id", "kwargs"), [
    (P3R, {}), (PUMA, {"task": "cycle"}), (P3R_DYN, {"backend": "pymunk"}),
    (PUMA_DYN, {"task": "reach"}),
])
def test_info_keys_every_step(env_id, kwargs):
    env = make(env_id, **kwargs)
    env.action_space.seed(0)
    (_, info0), steps = rollout(env, [env.action_space.sample() for _ in range(10)])
    for info in [info0] + [s[4] for s in steps]:
        assert INFO_KEYS <= info.keys()
        for key in INFO_KEYS - {"q", "cycle"}:
            assert isinstance(info[key], float) and np.isfinite(info[key]), key
        assert isinstance(info["cycle"], int)
        assert info["q"].shape == (env.robot.n,) and np.all(np.isfinite(info["q"]))


@pytest.mark.parametrize(("env_id", "kwargs", "steps_per_cycle"), [
    (P3R, {"inverse": "pinv"}, 120),
    (PUMA, {"inverse": "dls", "segment_time": 0.5, "cycles": 2}, 30),
    (P3R_DYN, {"inverse": "pinv", "segment_time": 0.3, "cycles": 2}, 45),
])
def test_closure_error_at_cycle_ends(env_id, kwargs, steps_per_cycle):
    """closure_error appears exactly on the step that closes a cycle. That step's info still
    describes the cycle just closed (its ``cycle`` index and ``drift`` = closure error); the
    next step starts the following cycle (drift measured from the new start)."""
    env = make(env_id, task="cycle", **kwargs)
    infos = full_episode(env)
    cycles = kwargs.get("cycles", 3)
    assert len(infos) == cycles * steps_per_cycle
    ends = [k + 1 for k, info in enumerate(infos) if "closure_error" in info]
    assert ends == [steps_per_cycle * (c + 1) for c in range(cycles)]
    for c, k in enumerate(ends):
        end = infos[k - 1]
        assert end["closure_error"] > 0 and np.isfinite(end["closure_error"])
        assert end["cycle"] == c
        assert end["drift"] == pytest.approx(end["closure_error"], rel=1e-12)
    assert [i["cycle"] for i in infos] == [k // steps_per_cycle for k in range(len(infos))]


def test_divergence_terminates_with_a_finite_state():
    """|q'| > max_speed ends the episode: terminated, reward -100, info["diverged"], and the
    state keeps its last valid value (here the start: the first step already diverges)."""
    env = make(PUMA_DYN, inverse="pinv", max_speed=1e-3)
    obs0, info0 = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(zeros(env))
    assert terminated and not truncated and reward == -100.0
    assert "max_speed" in info["diverged"] and "singular" not in info
    np.testing.assert_array_equal(obs, obs0)
    np.testing.assert_array_equal(info["q"], info0["q"])
    assert env.t == 0.0 and np.all(np.isfinite(obs))


# -- rendering ----------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [P3R, PUMA])
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        first = env.render()
        env.action_space.seed(0)
        for _ in range(5):
            env.step(env.action_space.sample())
        frame = env.render()
        for img in (first, frame):
            assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
            assert img.min() < img.max()  # not a constant image
        assert not np.array_equal(first, frame)  # the arm moved
        # a pickled copy drops the matplotlib figure and renders again
        copy = pickle.loads(pickle.dumps(env.unwrapped))
        assert copy.render().shape == frame.shape
        copy.close()
    finally:
        env.close()


def test_render_without_render_mode_warns_and_returns_none():
    env = make(P3R)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


# -- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("cls", "kwargs", "choices"), [
    (KinematicEnv, {"inverse": "jacobi"}, INVERSES),
    (DynamicEnv, {"inverse": "jacobi"}, INVERSES),
    (KinematicEnv, {"task": "wave"}, ("reach", "cycle")),
    (KinematicEnv, {"task": "hold"}, ("reach", "cycle")),
    (DynamicEnv, {"task": "wave"}, ("reach", "cycle", "hold")),
    (DynamicEnv, {"backend": "bullet"}, BACKENDS),
    (KinematicEnv, {"robot": "iiwa14"}, ("planar3r", "puma560")),
    (DynamicEnv, {"robot": "iiwa14"}, ("planar3r", "puma560")),
    (KinematicEnv, {"residual_mode": "sometimes"}, ("step", "episode")),
    (DynamicEnv, {"residual_mode": "sometimes"}, ("step", "episode")),
    (KinematicEnv, {"render_mode": "ansi"}, ("rgb_array", "human")),
    (DynamicEnv, {"render_mode": "ansi"}, ("rgb_array", "human")),
])
def test_bad_choice_lists_valid_choices(cls, kwargs, choices):
    with pytest.raises(ValueError) as err:
        cls(**kwargs)
    bad = next(iter(kwargs.values()))
    assert repr(bad) in str(err.value)
    for choice in choices:
        assert choice in str(err.value)


@pytest.mark.parametrize("kwargs", [
    {"dt": 0.0}, {"dt": float("nan")}, {"duration": -1.0}, {"cycles": 0}, {"cycles": 1.5},
    {"substeps": 0}, {"residual_scale": 0.0}, {"damping": float("inf"), "inverse": "dls"},
])
def test_bad_numbers_raise(kwargs):
    with pytest.raises(ValueError):
        KinematicEnv(**kwargs)


def test_bad_dynamic_numbers_raise():
    with pytest.raises(ValueError, match="max_speed"):
        DynamicEnv(max_speed=1e6)
    with pytest.raises(ValueError, match="substeps"):
        DynamicEnv(substeps=0)


@pytest.mark.parametrize("env_id", [P3R, PUMA_DYN])
@pytest.mark.parametrize("inverse", ["ej", "pinv"])
def test_bad_actions_raise(env_id, inverse):
    env = make(env_id, inverse=inverse)
    env.reset(seed=0)
    d = env.action_space.shape[0]
    for value in (np.nan, np.inf, -np.inf):
        a = zeros(env)
        a[0] = value
        with pytest.raises(ValueError, match="finite"):
            env.step(a)
    for shape in [(d - 1,), (d + 1,), (1, d), ()]:
        with pytest.raises(ValueError, match="shape"):
            env.step(np.zeros(shape, dtype=np.float32))
    # the failed steps left the state untouched
    np.testing.assert_array_equal(env.q, np.array(REACH[
        "planar3r" if env_id == P3R else "puma560"][0]))
    assert env.t == 0.0


# -- baseline policy ----------------------------------------------------------------------------
@pytest.mark.parametrize(("env_id", "inverse"), [(P3R, "ej"), (PUMA, "dls"), (P3R_DYN, "dc")])
def test_baseline_policy_predicts_zeros(env_id, inverse):
    env = gym.make(env_id, inverse=inverse, **(SHORT if "Dynamics" in env_id else {}))
    obs, _ = env.reset(seed=0)
    policy = baseline_policy(env)
    action, state = policy.predict(obs)
    assert state is None
    assert action.shape == env.action_space.shape and action.dtype == env.action_space.dtype
    assert not np.any(action)
    batch, _ = policy.predict(np.stack([obs, obs]))
    assert batch.shape == (2,) + env.action_space.shape and not np.any(batch)


@pytest.mark.rl
def test_baseline_policy_with_evaluate_policy():
    evaluate_policy = pytest.importorskip("stable_baselines3.common.evaluation").evaluate_policy
    Monitor = pytest.importorskip("stable_baselines3.common.monitor").Monitor
    env = Monitor(gym.make(P3R, inverse="ej", duration=1.0))  # 20 steps
    policy = baseline_policy(env)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rewards, lengths = evaluate_policy(policy, env, n_eval_episodes=1,
                                           return_episode_rewards=True)
    assert [str(w.message) for w in caught] == []
    assert lengths == [20]
    manual = make(P3R, inverse="ej", duration=1.0)
    _, steps = rollout(manual, [zeros(manual)] * 25)
    assert len(steps) == 20 and steps[-1][3]
    # Monitor rounds the episode return to 6 digits
    assert rewards[0] == pytest.approx(sum(s[1] for s in steps), abs=1e-6)
    assert rewards[0] < 0


@pytest.mark.parametrize("env_id, target", [("ikgym/Planar3R-v0", (3.5, 0.0)),
                                            ("ikgym/Planar3R-v0", (1.0, 2.9)),
                                            ("ikgym/Puma560-v0", (2.0, 0.0, 0.0)),
                                            ("ikgym/Puma560-v0", (0.05, 0.0, 0.0))])
def test_a_target_outside_the_workspace_fails_at_reset(env_id, target):
    env = gym.make(env_id, target=target)
    with pytest.raises(ValueError, match="outside the workspace"):
        env.reset(seed=0)


def test_an_explicit_reachable_target_is_reached():
    env = gym.make("ikgym/Planar3R-v0", inverse="pinv", target=(0.5, 1.5))
    env.reset(seed=0)
    for _ in range(300):
        *_, terminated, truncated, info = env.step(np.zeros(3, np.float32))
        if terminated or truncated:
            break
    assert info["task_error"] < 1e-2


def test_human_render_mode_draws_and_returns_none():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make("ikgym/Planar3R-v0", render_mode="human")
        env.reset(seed=0)
        env.step(np.zeros(3, np.float32))
        assert env.render() is None
        env.close()
    assert not [w for w in caught if "render" in str(w.message).lower()]
