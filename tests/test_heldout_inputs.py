"""The held-out benchmark's input files as untrusted data: path-agent cards, test sets and the
heldout.json cache each fail with one specific line, never a hang, a traceback or a stale score."""

import json
import os
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.paths.closed import PathSampler, load_paths, save_paths
from ikgym.benchmarks.rl.generalize import CARD, SCHEMA, WEIGHTS, base_map, discover, read_agent
from ikgym.benchmarks.rl.heldout import HeldoutMethod, check_unit, read_results, unit_key


@pytest.fixture(scope="module")
def card():
    weights = b"weights"
    import hashlib

    return {"schema": SCHEMA, "name": "x", "robot": "planar3r", "algo": "ppo", "seed": 0,
            "basis": "linear", "decisions": 10, "wall_time_s": 1.0, "residual_scale": 1.0,
            "kappa": 4.0, "w_leakage": 0.1,
            "hyperparameters": {"policy_kwargs": {"net_arch": [64, 64], "log_std_init": -0.5}},
            "ritz_map": base_map("planar3r", "linear").to_dict(),
            "weights_sha256": hashlib.sha256(weights).hexdigest()}


def folder_with(tmp_path, card, weights=b"weights"):
    folder = tmp_path / "agent"
    folder.mkdir(exist_ok=True)
    (folder / CARD).write_text(card if isinstance(card, str) else json.dumps(card))
    if weights is not None:
        (folder / WEIGHTS).write_bytes(weights)
    return folder


def test_a_valid_card_reads(tmp_path, card):
    agent = read_agent(folder_with(tmp_path, card))
    assert agent.name == "ppo-linear-s0" and agent.group == "ppo-linear"


@pytest.mark.parametrize("change, match", [
    ({"residual_scale": 1e6}, "residual_scale must be a number"),
    ({"hyperparameters": {"policy_kwargs": {"net_arch": [1000000, 1000000]}}}, "net_arch"),
    ({"hyperparameters": {"policy_kwargs": {"optimizer_class": "os.system"}}},
     "unknown keys optimizer_class"),
    ({"hyperparameters": {"policy_kwargs": {"net_arch": {"pi": [64] * 50}}}}, "net_arch"),
    ({"seed": True}, "seed"),
    ({"kappa": float("nan")}, "kappa"),
    ({"robot": ["planar3r"]}, "robot"),
    ({"ritz_map": {"basis": "x"}}, "ritz_map"),
    ({"weights_sha256": "0" * 64}, "does not match"),
])
def test_hostile_cards_are_one_line_errors(tmp_path, card, change, match):
    with pytest.raises(ValueError, match=match) as err:
        read_agent(folder_with(tmp_path, {**card, **change}))
    assert "\n" not in str(err.value)


def test_a_list_card_deep_nesting_a_fifo_and_dev_zero_are_refused_without_hanging(tmp_path,
                                                                                  card):
    with pytest.raises(ValueError, match="JSON object"):
        read_agent(folder_with(tmp_path, "[1, 2]"))
    with pytest.raises(ValueError, match="not valid JSON"):
        read_agent(folder_with(tmp_path, "[" * 100000 + "]" * 100000))
    fifo_dir = tmp_path / "fifo"
    fifo_dir.mkdir()
    os.mkfifo(fifo_dir / CARD)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="not a regular file"):
        read_agent(fifo_dir)
    assert time.perf_counter() - t0 < 5
    zero = tmp_path / "zero"
    zero.mkdir()
    (zero / CARD).write_text(json.dumps(card))
    os.symlink("/dev/zero", zero / WEIGHTS)
    with pytest.raises(ValueError, match="not a regular file"):
        read_agent(zero)
    card_dir = tmp_path / "dircard" / "a"
    (card_dir / CARD).mkdir(parents=True)
    with pytest.warns(UserWarning, match="skipping path agent"):
        assert discover(tmp_path / "dircard", "planar3r") == []


def test_test_sets_are_bounded_and_checked(tmp_path):
    paths = PathSampler("planar3r").sample(np.random.default_rng(0), 2)
    f = save_paths(tmp_path / "t.json", "planar3r", paths)
    with pytest.raises(ValueError, match="more than the 1 allowed"):
        load_paths(f, "planar3r", max_paths=1)
    data = json.loads(f.read_text())
    data["paths"][1]["q0"] = [0.1, "x", 0.3]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="path 1"):
        load_paths(tmp_path / "bad.json", "planar3r")
    data["paths"][1] = {"family": "spiral"}
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="family must be one of"):
        load_paths(tmp_path / "bad.json", "planar3r")
    os.mkfifo(tmp_path / "fifo.json")
    with pytest.raises(ValueError, match="not a regular file"):
        load_paths(tmp_path / "fifo.json", "planar3r")


def test_the_cache_key_covers_the_card_and_the_path(card):
    from ikgym.benchmarks.rl.generalize import PathAgent

    path = {"family": "triangle", "q0": [0.5, 0.5, 0.5], "points": [[1, 1], [1, 2], [2, 1]]}
    a = HeldoutMethod("a", "agent", agent=PathAgent("a", "g", "f", json.dumps(card)))
    b = HeldoutMethod("a", "agent", agent=PathAgent("a", "g", "f", json.dumps(
        {**card, "residual_scale": 0.5})))
    assert unit_key("unit", "planar3r", a.spec(), path, 3) != \
        unit_key("unit", "planar3r", b.spec(), path, 3)
    other = {**path, "q0": [0.5, 0.5, 0.6]}
    assert unit_key("unit", "planar3r", a.spec(), path, 3) != \
        unit_key("unit", "planar3r", a.spec(), other, 3)


UNIT = {"key": "k", "leakage": 1.0, "drift_K": 0.0, "cycles": 3, "closure_1": 1e-9,
        "singular": False, "margin": 0.3, "leaves_box": False, "z": [0.1, 0.2], "seconds": 1.0}


@settings(max_examples=60, deadline=None)
@given(field=st.sampled_from(sorted(UNIT)),
       value=st.one_of(st.none(), st.booleans(), st.floats(allow_nan=True), st.text(max_size=5),
                       st.lists(st.floats(), max_size=3), st.integers(-10**9, 10**9)))
def test_check_unit_takes_only_what_a_computed_unit_could_be(field, value):
    """Fuzz: a unit with one field replaced is accepted only if the value is of that field's
    type and range (never an exception)."""
    u = {**UNIT, field: value}
    ok = check_unit(u)
    assert isinstance(ok, bool)
    if field in ("leakage", "drift_K", "seconds") and ok:
        assert isinstance(value, (int, float)) and np.isfinite(value) and value >= 0
    if field == "singular" and ok:
        assert isinstance(value, bool)


def test_a_cache_of_another_schema_or_a_fifo_is_not_trusted(tmp_path):
    (tmp_path / "heldout.json").write_text(json.dumps({"planar3r": {"rows": []}}))
    with pytest.warns(UserWarning, match="nothing reused"):
        assert read_results(tmp_path) == {}
    fifo = tmp_path / "f"
    fifo.mkdir()
    os.mkfifo(fifo / "heldout.json")
    with pytest.raises(ValueError, match="not a regular file"):
        read_results(fifo)
