"""Hostile agent folders, weights, cards and test sets: each is refused or skipped with one line
that says why, never a traceback, a silent score or a file read from outside the folder.

The agents are tiny (a few PPO updates); the two ``ikgym heldout`` runs score 1 path, 1 cycle.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.cli import main
from ikgym.benchmarks.paths.closed import PathSampler, load_paths, save_paths
from ikgym.benchmarks.rl import agents as bench_agents
from ikgym.benchmarks.rl.generalize import (
    CARD,
    WEIGHTS,
    discover,
    load_policy,
    read_agent,
    train_path_agent,
)
from ikgym.benchmarks.rl.heldout import cached_units

#: one PPO rollout of 8 decisions: the policy is the yml's (net_arch [64, 64], SB3's default)
TINY = {"n_steps": 8, "batch_size": 8, "n_epochs": 1}


@pytest.fixture(scope="module")
def path_agent(tmp_path_factory) -> Path:
    _, folder = train_path_agent("planar3r", "ppo", 0, decisions=8, out=tmp_path_factory.mktemp(
        "paths"), hyperparams=TINY, evals=1, validation=1)
    return folder


@pytest.fixture(scope="module")
def bench_agent(tmp_path_factory) -> Path:
    from ikgym.benchmarks.rl.train import train

    _, folder = train("planar3r", "ppo", "episode", "cycle", 3840, seed=0,
                      out=tmp_path_factory.mktemp("agents"), progress=False)
    return folder


def copy_agent(src: Path, root: Path, name: str | None = None, card=None,
               weights: bytes | None = None) -> Path:
    """A copy of the agent ``src`` in ``root``, its card changed by ``card(card)`` and its
    weights replaced by ``weights`` (the card's hash then follows: only the bytes are hostile)."""
    dst = root / (name or src.name)
    shutil.copytree(src, dst)
    data = json.loads((dst / CARD).read_text())
    if card is not None:
        data = card(data)
    if weights is not None:
        (dst / WEIGHTS).write_bytes(weights)
        data["weights_sha256"] = hashlib.sha256(weights).hexdigest()
    (dst / CARD).write_text(json.dumps(data))
    return dst


def split(data: bytes) -> tuple[dict, bytes]:
    n = struct.unpack("<Q", data[:8])[0]
    return json.loads(data[8:8 + n]), data[8 + n:]


def join(header: dict, body: bytes) -> bytes:
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + body


def crafted(good: bytes, change) -> bytes:
    header, body = split(good)
    first = sorted(k for k in header if k != "__metadata__")[0]
    return change(header, body, first)


def _edit(header, name, key, value):
    header[name][key] = value
    return header


#: safetensors files that are not the weights of a policy, and what the refusal names
CRAFTED = {
    "random bytes": (lambda h, b, k: bytes(range(256)) * 8, "not a safetensors file"),
    "header length 2^62": (lambda h, b, k: struct.pack("<Q", 2**62) + join(h, b)[8:],
                           "not a safetensors file"),
    "too short": (lambda h, b, k: b"\x01\x02", "not a safetensors file"),
    "offsets out of range": (lambda h, b, k: join(_edit(h, k, "data_offsets", [0, 10**9]), b),
                             "data_offsets"),
    "dtype O": (lambda h, b, k: join(_edit(h, k, "dtype", "O"), b), "dtype 'O'"),
    "name ../../": (lambda h, b, k: join({("../../" + n if n == k else n): v
                                          for n, v in h.items()}, b), "not a parameter name"),
    "a tensor dropped": (lambda h, b, k: join({n: v for n, v in h.items() if n != k}, b),
                         "overlap or leave gaps"),
    "bytes after the data": (lambda h, b, k: join(h, b + b"\0" * 4), "bytes after"),
    "shape and span disagree": (lambda h, b, k: join(_edit(h, k, "shape", [10]), b), "spans"),
    "header a list": (lambda h, b, k: join([1], b), "not a JSON object"),
    "header not UTF-8": (lambda h, b, k: struct.pack("<Q", 4) + b"{\xff\xfe}" + b,
                         "not UTF-8"),
    "metadata not strings": (lambda h, b, k: join({**h, "__metadata__": {"a": 1}}, b),
                             "__metadata__"),
}


# -- finding 1: crafted weights whose hash matches the card ------------------------------------
@pytest.mark.parametrize("label", sorted(CRAFTED))
def test_crafted_path_agent_weights_are_one_line_refusals(path_agent, tmp_path, label):
    """The card and its hash are fine, the bytes are not: refused where they are loaded, before
    safetensors parses them (``ikgym heldout`` then skips the agent: see below)."""
    change, reason = CRAFTED[label]
    agent = read_agent(copy_agent(path_agent, tmp_path, weights=crafted(
        (path_agent / WEIGHTS).read_bytes(), change)))
    with pytest.raises(ValueError, match=reason) as err:
        load_policy(agent.folder, agent.card_text)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("label", sorted(CRAFTED))
def test_crafted_bench_agent_weights_are_one_line_refusals(bench_agent, tmp_path, label):
    """As for path agents, with the same reasons (the library's own messages were a list of
    every dtype it knows, or the first line of a state_dict dump)."""
    change, reason = CRAFTED[label]
    folder = copy_agent(bench_agent, tmp_path, weights=crafted(
        (bench_agent / WEIGHTS).read_bytes(), change))
    with pytest.raises(ValueError, match=reason) as err:
        bench_agents.load_policy(bench_agents.read_card(folder), folder)
    assert "\n" not in str(err.value) and len(str(err.value)) < 300


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_what_the_header_check_passes_the_library_loads(path_agent, data):
    """Fuzz: a valid file with bytes overwritten, cut or inserted is refused by
    check_safetensors with a ValueError, or safetensors loads it (never a library error)."""
    from safetensors.torch import load

    from ikgym.benchmarks.rl.weights import check_safetensors

    good = bytearray((path_agent / WEIGHTS).read_bytes())
    header, _ = split(bytes(good))
    expected = {k: v["shape"] for k, v in header.items() if k != "__metadata__"}
    header_end = 8 + struct.unpack("<Q", good[:8])[0]
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, header_end + 16))
        good[at:at + 1] = data.draw(st.binary(min_size=0, max_size=3))
    blob = bytes(good)
    try:
        check_safetensors(blob, expected)
    except ValueError as err:
        assert "\n" not in str(err)
        return
    assert {k: list(v.shape) for k, v in load(blob).items()} == expected


def test_weights_that_do_not_fit_the_card_are_named(path_agent, tmp_path):
    """Well-formed safetensors the card's policy has no place for: the tensor is named."""
    misfit = copy_agent(path_agent, tmp_path, card=lambda c: {**c, "hyperparameters": {
        "policy_kwargs": {"net_arch": [16, 16]}}})
    agent = read_agent(misfit)  # the file itself is fine
    with pytest.raises(ValueError, match="do not fit the card's policy: tensor "
                                         "mlp_extractor.policy_net.0.weight has shape"):
        load_policy(agent.folder, agent.card_text)


def test_nan_weights_are_refused_where_they_are_loaded(path_agent, tmp_path):
    header, body = split((path_agent / WEIGHTS).read_bytes())
    name = "action_net.bias"
    begin, _ = header[name]["data_offsets"]
    body = body[:begin] + struct.pack("<f", float("nan")) + body[begin + 4:]
    agent = read_agent(copy_agent(path_agent, tmp_path, weights=join(header, body)))
    with pytest.raises(ValueError, match=f"tensor {name} holds NaN"):
        load_policy(agent.folder, agent.card_text)


# -- finding 2: one default for policy_kwargs --------------------------------------------------
def test_a_card_without_policy_kwargs_loads_with_the_checks_default(path_agent, tmp_path):
    """The card check and the loader read the same default (SB3's, net_arch [64, 64], which
    the tiny agent was trained with): no KeyError, the same actions."""
    bare = copy_agent(path_agent, tmp_path, card=lambda c: {**c, "hyperparameters": {}})
    agent, original = read_agent(bare), read_agent(path_agent)
    obs = np.linspace(-1, 1, 22)
    a = load_policy(agent.folder, agent.card_text).predict(obs, deterministic=True)[0]
    b = load_policy(original.folder, original.card_text).predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("change, match", [
    ({"algo": "sac", "hyperparameters": {"policy_kwargs": {"net_arch": {"vf": [8]}}}},
     "cannot be built"),
    ({"hyperparameters": {"policy_kwargs": {"use_sde": True}}}, "cannot be built"),
    ({"basis": "step"}, "do not fit"),
])
def test_cards_sb3_refuses_to_build_are_one_line(path_agent, tmp_path, change, match):
    agent = read_agent(copy_agent(path_agent, tmp_path, card=lambda c: {**c, **change}))
    with pytest.raises(ValueError, match=match) as err:
        load_policy(agent.folder, agent.card_text)
    assert "\n" not in str(err.value)


# -- finding 3: symbolic links inside agent folders --------------------------------------------
def _linked_agents(agent, tmp_path, link: str):
    """An agents folder holding ``agent`` whose ``link`` (a file name, or "folder") is a
    symbolic link to a copy outside it."""
    outside, root = tmp_path / "outside", tmp_path / "agents"
    root.mkdir()
    if link == "folder":
        (root / agent.name).symlink_to(copy_agent(agent, tmp_path, "outside"))
    else:
        folder = copy_agent(agent, root)
        outside.mkdir()
        (folder / link).rename(outside / link)
        (folder / link).symlink_to(outside / link)
    return root


@pytest.mark.parametrize("link", [CARD, WEIGHTS, "folder"])
def test_symlinks_in_path_agent_folders_are_skipped(path_agent, tmp_path, link):
    root = _linked_agents(path_agent, tmp_path, link)
    with pytest.warns(UserWarning, match="is a symbolic link"):
        assert discover(root, "planar3r") == []


@pytest.mark.parametrize("link", [CARD, WEIGHTS, "folder"])
def test_symlinks_in_bench_agent_folders_are_skipped(bench_agent, tmp_path, link):
    root = _linked_agents(bench_agent, tmp_path, link)
    methods, skipped = bench_agents.scan(root)
    assert methods == [] and "symbolic link" in skipped[str(root / bench_agent.name)]


# -- findings 1, 4, 6 through the command line -------------------------------------------------
def test_heldout_skips_agents_that_do_not_load_in_one_line_each(path_agent, tmp_path, capsys,
                                                                monkeypatch, recwarn):
    """Weights that do not fit their card's policy and weights that are no safetensors file
    (both found in the worker), a card that fails its checks and a heldout.json of another
    schema: one stderr line each, no warning, no traceback; the run scores the rest and records
    why in meta["skipped"]. --force-workers lets --workers exceed the cores (here: one)."""
    from ikgym.benchmarks import pool

    root, out = tmp_path / "agents", tmp_path / "out"
    misfit = copy_agent(path_agent, root, "misfit_1", card=lambda c: {**c, "hyperparameters": {
        "policy_kwargs": {"net_arch": [16]}}})
    corrupt = copy_agent(path_agent, root, "corrupt_1", card=lambda c: {**c, "seed": 1},
                         weights=struct.pack("<Q", 2**62) + b"{}")
    broken = copy_agent(path_agent, root, "broken_1", card=lambda c: {**c, "seed": True})
    out.mkdir()
    (out / "heldout.json").write_text(json.dumps({"schema": "ikgym.heldout/0"}))
    monkeypatch.setattr(pool, "max_workers", lambda: 1)
    assert main(["heldout", "--agents", str(root), "--out", str(out), "--paths", "1",
                 "--cycles", "1", "--methods", "ppo-linear", "--workers", "2",
                 "--force-workers"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines()
           if not line.startswith("ikgym: ")]  # a notice of a kernel compiled on first use
    assert len(err) == 4 and all(line.startswith("ikgym heldout: skipped ") for line in err)
    assert not [w for w in recwarn if "skipping" in str(w.message)
                or "nothing reused" in str(w.message)]  # said once, on stderr, not warned
    text = " ".join(err)
    assert f"{misfit}': the weights do not fit the card's policy" in text
    assert f"{corrupt}': policy.safetensors is not a safetensors file" in text
    assert f"{broken}': card.json: seed must be" in text and "nothing reused" in text
    meta = json.loads((out / "heldout.json").read_text())["planar3r"]["meta"]
    assert set(meta["skipped"]) == {str(misfit), str(corrupt), str(broken),
                                    str(out / "heldout.json")}
    assert meta["workers"] == 2


def test_heldout_refuses_more_workers_than_cores_like_bench(tmp_path, capsys, monkeypatch):
    from ikgym.benchmarks import pool

    monkeypatch.setattr(pool, "max_workers", lambda: 1)
    assert main(["heldout", "--out", str(tmp_path), "--agents", str(tmp_path / "none"),
                 "--paths", "1", "--cycles", "1", "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert "workers must be at most 1" in err and "--force-workers" in err
    assert list(tmp_path.iterdir()) == []  # refused before any work


# -- finding 5: test-set numbers ---------------------------------------------------------------
@pytest.fixture(scope="module")
def test_set(tmp_path_factory) -> dict:
    paths = PathSampler("planar3r").sample(np.random.default_rng(0), 2)
    f = save_paths(tmp_path_factory.mktemp("set") / "t.json", "planar3r", paths)
    return json.loads(f.read_text())


HOSTILE_NUMBERS = st.one_of(
    st.text(alphabet="0123456789.-e", min_size=1, max_size=6), st.booleans(), st.none(),
    st.just(10**400), st.floats(allow_nan=True, allow_infinity=True).filter(
        lambda x: not np.isfinite(x)), st.lists(st.floats(-1, 1), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1))


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(["q0", "points"]), at=st.integers(0, 5), value=HOSTILE_NUMBERS)
def test_test_set_numbers_must_be_json_numbers(test_set, tmp_path, field, at, value):
    """Fuzz: one number of a test set replaced by a string ("0.1"), a bool, null, an integer
    too large for a float, NaN/inf, a list or an object: refused, naming the path and field."""
    data = json.loads(json.dumps(test_set))
    p = data["paths"][1]
    if field == "q0":
        p["q0"][at % 3] = value
    else:
        p["points"][at % 3][at % 2] = value
    f = tmp_path / "t.json"
    f.write_text(json.dumps(data))  # NaN and inf are written as the non-JSON NaN, Infinity
    with pytest.raises(ValueError, match=r"path 1: " + field + "|not JSON") as err:
        load_paths(f, "planar3r")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("change, match", [
    (lambda d: d["paths"][0].__setitem__("q0", "0.1"), "path 0: q0"),
    (lambda d: d["paths"][0]["points"].__setitem__(0, "12"), "path 0: points"),
    (lambda d: d["paths"][0]["q0"].append(0.1), "path 0: q0 must be a list of 3"),
    (lambda d: d["paths"][0].__setitem__("extra", 1), "exactly the fields"),
    (lambda d: d.__setitem__("seed", "1"), "seed must be null or an integer"),
])
def test_test_set_fields_are_checked(test_set, tmp_path, change, match):
    data = json.loads(json.dumps(test_set))
    change(data)
    (tmp_path / "t.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=match):
        load_paths(tmp_path / "t.json", "planar3r")


@pytest.mark.parametrize("change, match", [
    (lambda p: p.__setitem__("q0", [x + 0.7 for x in p["q0"]]), r"k\(q0\) is not the path's"),
    (lambda p: p.__setitem__("points", [[50.0, 50.0], [51.0, 50.0], [50.0, 52.0]]),
     "not a test path"),
    (lambda p: p.__setitem__("points", [p["points"][0]] * 3), "not a test path"),
])
def test_test_set_paths_must_be_paths_the_model_follows(test_set, tmp_path, change, match):
    """Numbers of the right type that are no test path (q0 off its start, a path out of
    reach, no area) were scored, as failures of every method."""
    data = json.loads(json.dumps(test_set))
    change(data["paths"][1])
    (tmp_path / "t.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="path 1: not a test path") as err:
        load_paths(tmp_path / "t.json", "planar3r")
    assert err.match(match)


def test_a_path_given_at_reset_takes_numbers_only():
    from ikgym.benchmarks.paths.path_env import PathCycleEnv

    path = PathSampler("planar3r").sample(np.random.default_rng(0), 1)[0]
    env = PathCycleEnv("planar3r", cycles=1)
    given_ = {"family": path.family, "points": [list(x) for x in path.points],
              "q0": list(path.q0)}
    env.reset(options={"path": given_})
    for change, match in (({"q0": [str(x) for x in path.q0]}, "q0 must be 3 finite"),
                          ({"q0": 5}, "q0 must be 3 finite"),
                          ({"q0": [10**400, 0, 0]}, "q0 must be 3 finite"),
                          ({"points": [[str(v) for v in x] for x in path.points]}, "3 finite")):
        with pytest.raises(ValueError, match=match):
            env.reset(options={"path": {**given_, **change}})


# -- more hostile numbers: integers too large for a float --------------------------------------
@pytest.mark.parametrize("change, match", [
    ({"decisions": 10**400}, "decisions"), ({"residual_scale": 10**400}, "residual_scale"),
    ({"kappa": 10**400}, "kappa"), ({"w_leakage": 10**400}, "w_leakage"),
    ({"hyperparameters": {"policy_kwargs": {"log_std_init": 10**400}}}, "log_std_init"),
    ({"algo": ["ppo"]}, "algo must be one of"), ({"robot": "panda"}, "robot must be one of"),
])
def test_huge_or_unhashable_path_card_values_are_one_line(path_agent, tmp_path, change, match):
    with pytest.raises(ValueError, match=match) as err:
        read_agent(copy_agent(path_agent, tmp_path, card=lambda c: {**c, **change}))
    assert "\n" not in str(err.value) and len(str(err.value)) < 300


@pytest.mark.parametrize("where, match", [
    (lambda c: c["eval_env_kwargs"], "eval_env_kwargs residual_scale"),
    (lambda c: c["policy"]["kwargs"], "policy log_std_init"),
])
def test_huge_bench_card_values_are_one_line(bench_agent, where, match):
    card = json.loads((bench_agent / CARD).read_text())
    where(card)[match.split()[-1]] = 10**400
    with pytest.raises(ValueError, match=match) as err:
        bench_agents.check_card(card)
    assert len(str(err.value)) < 300
    where(card)[match.split()[-1]] = 0.1
    card["policy"]["observation_space"]["low"][0] = "-1.0"  # was taken as the number -1
    with pytest.raises(ValueError, match="observation_space bounds must be 10 finite numbers"):
        bench_agents.check_card(card)


def test_a_hostile_heldout_cache_is_recomputed_not_a_traceback():
    unit = {"key": "k", "leakage": 10**400, "drift_K": 0.0, "cycles": 3, "closure_1": 0.0,
            "singular": False, "margin": None, "leaves_box": False, "z": None, "seconds": 1.0}
    results = {"planar3r": {"sets": {"model": {"per_path": {"ej-ritz": [unit]}}},
                            "labels": {"units": 5}}}
    assert cached_units(results, "planar3r") == ({}, {}, 1)


def test_scan_returns_the_reasons_without_warning(path_agent, tmp_path, recwarn):
    from ikgym.benchmarks.rl.generalize import scan

    copy_agent(path_agent, tmp_path, "bad_1", card=lambda c: {**c, "seed": -1})
    good = copy_agent(path_agent, tmp_path, "good_1")
    agents, skipped = scan(tmp_path, "planar3r")
    assert [a.folder for a in agents] == [str(good)]
    assert list(skipped) == [str(tmp_path / "bad_1")] and not recwarn.list


# -- heldout.json: other robots' entries and interrupted runs ----------------------------------
def test_an_interrupted_or_malformed_entry_of_another_robot_is_not_rendered():
    """An interrupted run's checkpoint (meta "partial", no cycles) or a hand-edited entry of
    another robot made the run that came after it fail at its very end, writing nothing."""
    from ikgym.benchmarks.rl.heldout import PROTOCOL, files

    results = {"schema": PROTOCOL, "planar3r": 5,
               "puma560": {"meta": {"partial": True}, "sets": {"model": {"paths": 2}}}}
    md = files(results)["heldout.md"]
    assert md.count("no complete results in heldout.json") == 2


def test_an_interrupted_run_keeps_the_units_the_earlier_run_cached(tmp_path):
    """The first checkpoint of a rerun still holds every unit of the run before it (it held
    the labels only, so an interrupted rerun recomputed everything)."""
    from ikgym.benchmarks.rl.heldout import heldout, read_results, score

    heldout(out=tmp_path, agents_dir=tmp_path / "none", count=1, cycles=1, workers=1,
            methods=["ej-ritz"], progress=False)
    before = read_results(tmp_path)["planar3r"]["sets"]
    seen = []

    def checkpoint(results):
        seen.append(json.loads(json.dumps(results["planar3r"]["sets"])))
        raise KeyboardInterrupt  # stopped at the first checkpoint

    with pytest.raises(KeyboardInterrupt):
        score("planar3r", tmp_path / "none", tmp_path, 1, 1, workers=1, methods=["ej-ritz"],
              progress=False, checkpoint=checkpoint)
    assert seen == [before]
