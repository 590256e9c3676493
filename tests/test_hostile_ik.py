"""Hostile input to the controllers (``ikgym.ik``) and the envs: every bad argument is one short
ValueError naming it (never a TypeError, which ``gym.make`` re-raises with all its kwargs), user
text is quoted escaped and bounded, nothing integrates without end, nothing non-finite comes back.
"""

from __future__ import annotations

import doctest
import math
import time

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ikgym.envs  # noqa: F401  (registers the ids)
import ikgym.ik.repeatable as repeatable
import ikgym.robots.validation as checks
from ikgym.envs.tasks import Reference
from ikgym.fitting import AugmentingMap, Linear
from ikgym.ik import RepeatableIK

MAP = AugmentingMap(Linear(3), [0.485, -0.064, 0.107])
IK = RepeatableIK("planar3r", MAP)
Q = np.array([np.pi / 6, np.pi / 2, np.pi / 3])
Y = IK.robot.forward(Q)
#: user text that must not come back whole or raw: a terminal escape, 100k characters, a newline
BIG = "\x1b[2J" + "a" * 100_000 + "\n"
ID = "ikgym/Planar3R-v0"


def still(t):
    return Y, np.zeros(2)


def circle(t):
    """A small circle about k(Q), period 2 pi s: it never stops moving."""
    return (Y + 0.1 * np.array([np.cos(t) - 1.0, np.sin(t)]),
            0.1 * np.array([-np.sin(t), np.cos(t)]))


def one_short_line(err: BaseException) -> str:
    message = str(err)
    assert len(message) < 1000 and message.isprintable(), message[:300]
    return message


def test_the_checks_examples_run():
    result = doctest.testmod(checks, optionflags=doctest.ELLIPSIS)
    assert result.attempted and result.failed == 0


# -- 1. velocity: non-finite targets ---------------------------------------------------------
@given(which=st.sampled_from(["y_d", "yd_dot"]), entry=st.integers(0, 1),
       bad=st.sampled_from([math.nan, math.inf, -math.inf]), rows=st.integers(1, 4))
def test_velocity_refuses_non_finite_targets(which, entry, bad, rows):
    args = {"y_d": np.tile(Y, (rows, 1)), "yd_dot": np.zeros((rows, 2))}
    args[which][-1, entry] = bad
    with pytest.raises(ValueError, match=f"{which} must be finite") as info:
        IK.velocity(Q, **args)
    one_short_line(info.value)


def test_finite_targets_whose_velocity_overflows_are_refused():
    with pytest.raises(ValueError, match="q' overflows the floats"):
        IK.velocity(Q, Y, [1e308, -1e308])


#: any finite float, the largest ones often
FLOATS = st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from([1e308, -1.7e308])


@given(y_d=st.lists(FLOATS, min_size=2, max_size=2), yd_dot=st.lists(FLOATS, min_size=2,
                                                                      max_size=2))
def test_velocity_is_finite_or_refused(y_d, yd_dot):
    try:
        qd = IK.velocity(Q, y_d, yd_dot)
    except ValueError as err:
        assert "overflows" in str(err)
    else:
        assert np.isfinite(qd).all()


# -- 2. parameters that are not the numbers they mean ------------------------------------------
@pytest.mark.parametrize("kwargs, name", [
    ({"gain": "0.5"}, "gain"), ({"gain": True}, "gain"), ({"gain": np.bool_(True)}, "gain"),
    ({"gain": -1.0}, "gain"), ({"gain": math.nan}, "gain"), ({"gain": [0.5]}, "gain"),
    ({"gain": 10**400}, "gain"), ({"ritz_map": None, "tol": -1.0}, "tol"),
    ({"ritz_map": None, "tol": "1e-4"}, "tol"), ({"ritz_map": 5}, "ritz_map"),
])
def test_repeatable_ik_refuses_parameters_that_are_not_numbers(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name} must be") as info:
        RepeatableIK("planar3r", **{"ritz_map": MAP, **kwargs})
    one_short_line(info.value)


@pytest.mark.parametrize("kwargs, name", [
    ({"rtol": -1.0}, "rtol"), ({"rtol": 0.0}, "rtol"), ({"rtol": "1e-8"}, "rtol"),
    ({"rtol": True}, "rtol"), ({"atol": -1e-10}, "atol"), ({"atol": math.nan}, "atol"),
    ({"max_steps": 0}, "max_steps"), ({"max_steps": 2.5}, "max_steps"),
    ({"max_steps": "10"}, "max_steps"),
])
def test_track_refuses_tolerances_that_are_not_numbers(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name} must be"):
        IK.track(Q, still, [0.0, 1.0], **kwargs)


@given(gain=st.floats(0.0, 1e6))
def test_any_finite_non_negative_gain_is_taken(gain):
    assert RepeatableIK("planar3r", MAP, gain=gain).gain == gain


# -- 3. the tasks of mink and pink: one check for both -----------------------------------------
def _task(library):
    pytest.importorskip("pinocchio")
    pytest.importorskip(library)
    import importlib

    return importlib.import_module(f"ikgym.ik.{library}").AugmentingMapTask


BAD_TASK_ARGUMENTS = [
    ({"gain": math.nan}, "gain"), ({"gain": -5.0}, "gain"), ({"gain": 2.0}, "gain"),
    ({"gain": "1"}, "gain"), ({"gain": True}, "gain"), ({"lm_damping": math.nan}, "lm_damping"),
    ({"lm_damping": -1.0}, "lm_damping"), ({"lm_damping": "0"}, "lm_damping"),
    ({"cost": "1"}, "cost"), ({"cost": True}, "cost"), ({"cost": [1.0, 2.0]}, "cost"),
    ({"cost": [[1.0]]}, "cost"), ({"cost": -1.0}, "cost"), ({"cost": math.inf}, "cost"),
    ({"cost": None}, "cost"), ({"cost": 1j}, "cost"), ({"q0": [0.3, 0.4]}, "q0"),
]


@pytest.mark.parametrize("library", ["mink", "pink"])
@pytest.mark.parametrize("kwargs, name", BAD_TASK_ARGUMENTS)
def test_augmenting_map_tasks_refuse_bad_parameters_alike(library, kwargs, name):
    task = _task(library)
    with pytest.raises(ValueError, match=f"^{name} must be") as info:
        task(MAP, **{"q0": [0.3, 0.4, 0.5], **kwargs})
    one_short_line(info.value)


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_augmenting_map_tasks_keep_good_parameters(library):
    task = _task(library)(MAP, [0.3, 0.4, 0.5], cost=2, gain=0.5, lm_damping=0.1)
    assert task.cost.tolist() == [2.0] and task.gain == 0.5 and task.lm_damping == 0.1


# -- 4. track: a long span is bounded by steps, not only by samples ----------------------------
def test_track_of_a_long_span_stops_at_the_step_bound(monkeypatch):
    monkeypatch.setattr(repeatable, "MAX_STEPS", 100, raising=False)  # absent before
    calls = 0

    def moving(t):
        nonlocal calls
        calls += 1
        assert calls < 5_000, "track went on past its step bound"
        return circle(t)

    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="more than max_steps = 100 RK45 steps") as info:
        IK.track(Q, moving, [0.0, 1e12])
    assert "raise max_steps" in one_short_line(info.value)
    assert calls <= 6 * 100 + 2 and time.perf_counter() - t0 < 30


def test_max_steps_bounds_a_track_and_a_still_reference_needs_few():
    with pytest.raises(ValueError, match="max_steps = 5 "):
        IK.track(Q, circle, [0.0, 100.0], max_steps=5)
    q = IK.track(Q, still, [0.0, 1e12])  # RK45's steps grow where nothing moves
    np.testing.assert_allclose(q[-1], Q, atol=1e-9)


# -- 5. user text is quoted escaped and bounded -----------------------------------------------
def _env():
    return gym.make(ID, kernel="numpy").unwrapped


TEXT_ERRORS = {
    "robot name": lambda: RepeatableIK(BIG),
    "gain": lambda: RepeatableIK("planar3r", MAP, gain=BIG),
    "y_d": lambda: IK.velocity(Q, [BIG, 0.0], [0.0, 0.0]),
    "q": lambda: IK.velocity([BIG] * 3, Y, [0.0, 0.0]),
    "q0": lambda: IK.track([BIG] * 3, still, [0.0, 1.0]),
    "times": lambda: IK.track(Q, still, [BIG]),
    "env robot": lambda: gym.make(ID, robot=BIG),
    "env inverse": lambda: gym.make(ID, inverse=BIG),
    "env task": lambda: gym.make(ID, task=BIG),
    "env gamma": lambda: gym.make(ID, gamma=BIG),
    "env cycles": lambda: gym.make(ID, cycles=BIG),
    "env q0": lambda: gym.make(ID, q0=[BIG, 0.0, 0.0]),
    "env kernel": lambda: gym.make(ID, kernel=BIG),
    "env basis": lambda: gym.make(ID, basis=BIG),
    "env scenario": lambda: gym.make(ID, scenario=BIG),
    "env random_target": lambda: gym.make(ID, random_target=BIG),
    "env keyword": lambda: gym.make(ID, **{BIG: 1}),
    "vector autoreset_mode": lambda: gym.make_vec(ID, num_envs=2, autoreset_mode=BIG,
                                                  vectorization_mode="vector_entry_point"),
    "reset option name": lambda: _env().reset(options={BIG: 1}),
    "reset q0": lambda: _env().reset(options={"q0": BIG}),
    "reset reference": lambda: _env().reset(options={"reference": BIG}),
}


@pytest.mark.parametrize("where", TEXT_ERRORS)
def test_user_text_is_quoted_escaped_and_bounded(where):
    with pytest.raises(ValueError) as info:
        TEXT_ERRORS[where]()
    assert "aaaa" in one_short_line(info.value)  # quoted, cut short


@given(text=st.text(min_size=1), times=st.integers(1, 2_000))
def test_any_unknown_robot_name_is_one_short_printable_line(text, times):
    name = text * times
    if name in ("planar3r", "puma560", "panda", "xarm7", "ur5"):
        return
    with pytest.raises(ValueError, match="^unknown robot") as info:
        RepeatableIK(name)
    one_short_line(info.value)


# -- 6. reset options: a dict or None; reset_mask is the vector env's ----------------------------
@pytest.mark.parametrize("vector", [False, True])
@pytest.mark.parametrize("options", [[], "q0", 5, (("q0", Q),), {"q0"}])
def test_reset_options_must_be_a_dict(vector, options):
    env = (gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point",
                        kernel="numpy") if vector else _env())
    with pytest.raises(ValueError, match="options must be a dict \\(or None\\), got"):
        env.reset(options=options)


def test_reset_mask_on_a_single_env_is_refused_and_kept_for_the_vector_env():
    with pytest.raises(ValueError, match="reset_mask.* is for a vector env's reset"):
        _env().reset(options={"reset_mask": np.array([True])})
    envs = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", kernel="numpy")
    envs.reset(seed=0)
    envs.reset(options={"reset_mask": np.array([True, False])})


# -- beyond the list: types that raised TypeError or AttributeError, silent wrong results ------
@pytest.mark.parametrize("seed", [5.5, "abc", [1, 2], {0: 1, 1: 2, 2: 3}])
def test_a_vector_seed_is_an_int_or_one_per_row(seed):
    envs = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", kernel="numpy")
    with pytest.raises(ValueError, match="seed must be an int or a list of 3 seeds"):
        envs.reset(seed=seed)


@pytest.mark.parametrize("env_id, kwargs, name", [
    (ID, {"robot": []}, "unknown robot"), (ID, {"robot": {}}, "unknown robot"),
    (ID, {"basis": []}, "unknown basis"), (ID, {"degree": []}, "degree"),
    (ID, {"ritz_map": 5}, "ritz_map"), (ID, {"ritz_map": []}, "ritz_map"),
    (ID, {"singular": "1"}, "singular"), (ID, {"inverse": "blend", "blend": 5}, "blend"),
    ("ikgym/Planar3R-Dynamics-v0", {"max_speed": "1"}, "max_speed"),
])
def test_mistyped_env_arguments_are_value_errors(env_id, kwargs, name):
    with pytest.raises(ValueError, match=name) as info:
        gym.make(env_id, **kwargs)
    assert "was raised from the environment creator" not in one_short_line(info.value)


@pytest.mark.parametrize("kwargs, name", [({"robot": "planar3r"}, "the Panda's ids"),
                                          ({"basis": []}, "unknown basis"),
                                          ({"robot_task": []}, "unknown robot_task"),
                                          ({"inverse": "blend", "blend": 5}, "blend")])
def test_mistyped_panda_arguments_are_value_errors(kwargs, name):
    pytest.importorskip("pinocchio")
    with pytest.raises(ValueError, match=name):
        gym.make("ikgym/Panda-v0", **kwargs)


class _Curve:
    """A callable reference without a compiled form (a single env's own y_d(t))."""

    waypoints = [[0.0, 0.0]]
    segment_time, duration = 2.0, 1.0

    def __call__(self, t):
        return np.array([math.nan, 0.0]), np.zeros(2)


@pytest.mark.parametrize("options, name", [
    ({"q0": [1j, 0.0, 0.0]}, "options\\['q0'\\] must be numbers"),
    ({"q0": {}}, "options\\['q0'\\] must be numbers"),
    ({"reference": Reference(np.zeros((1, 2)), "2", 1.0)}, "segment_time must be"),
    ({"reference": Reference(np.zeros((1, 2)), 2.0, "1")}, "duration must be"),
    # in a list the callable was never called: its waypoints were followed instead
    ({"reference": [_Curve()]}, "as a list takes References"),
])
def test_mistyped_reset_options_are_value_errors(options, name):
    with pytest.raises(ValueError, match=name):
        _env().reset(options=options)


def test_a_ritz_map_path_is_loaded(tmp_path):
    path = tmp_path / "map.json"
    MAP.save(str(path))
    assert RepeatableIK("planar3r", path).map.to_dict() == MAP.to_dict()
    assert gym.make(ID, ritz_map=path).unwrapped.inverse.map.to_dict() == MAP.to_dict()


def _peer(library):
    pytest.importorskip("pinocchio")
    pytest.importorskip(library)
    from ikgym.ik.mink import MinkIK
    from ikgym.ik.pink import PinkIK

    return {"mink": MinkIK, "pink": PinkIK}[library]


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_peer_targets_are_checked_before_the_solver(library):
    ik = _peer(library)("planar3r", 0.05, q0=Q)
    with pytest.raises(ValueError, match="y_d must be the m = 2"):  # its last entry was dropped
        ik.velocity(Q, [*Y, 0.0])
    with pytest.raises(ValueError, match="y_d must be finite"):  # not the library's failure
        ik.velocity(Q, [math.nan, Y[1]])


@pytest.mark.parametrize("library", ["mink", "pink"])
@pytest.mark.parametrize("kwargs, name", [
    ({"dt": True}, "dt"), ({"dt": "0.05"}, "dt"), ({"robot": []}, "unknown robot"),
    ({"limits": 5}, "limits"), ({"limits": ("a", "b")}, "limits"),
    ({"q0": np.zeros(10**5)}, "q0"), ({"ritz_map": 5}, "ritz_map"),
    ({"ritz_map": MAP, "ritz_cost": "1"}, "cost"),
])
def test_peer_arguments_are_one_short_value_error(library, kwargs, name):
    args = {"robot": "planar3r", "dt": 0.05, "q0": Q, **kwargs}
    with pytest.raises(ValueError, match=name) as info:
        _peer(library)(args.pop("robot"), args.pop("dt"), **args)
    one_short_line(info.value)
