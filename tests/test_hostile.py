"""Hostile and careless input (issue 11): agent folders are data, every size is bounded, files
are only ever regular files written whole, workers die with bench, every error is one line.

The agents are tiny (one hidden layer of 8, a few hundred env steps); the subprocess tests run
``ikgym bench --quick --methods pinv --robot planar3r`` sized work.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.cli import main
from ikgym.benchmarks.rl.agents import WEIGHTS, check_card, discover, load_policy, scan
from ikgym.benchmarks.rl.train import train
from ikgym.envs import KinematicEnv
from ikgym.fitting import AugmentingMap, Box
from ikgym.fitting.files import FolderLocked, folder_lock, write_atomic

TINY = {"ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]}},
        "sac": {"learning_starts": 8, "batch_size": 8, "buffer_size": 200,
                "policy_kwargs": {"net_arch": [8]}}}
SHORT = {"ppo": {"duration": 1.0}, "sac": {"duration": 0.5}}
CLI = [sys.executable, "-m", "ikgym.benchmarks.cli"]


@pytest.fixture(scope="module")
def agents(tmp_path_factory):
    """PPO step (trained twice: runs _1 and _2, seeds 1) and SAC episode agents."""
    out = tmp_path_factory.mktemp("hostile") / "agents"
    folders = {}
    for key, algo, mode, steps in (("ppo1", "ppo", "step", 64), ("ppo2", "ppo", "step", 64),
                                   ("sac", "sac", "episode", 100)):
        _, folders[key] = train("planar3r", algo, mode, "reach", steps, seed=1, out=out,
                                hyperparams=TINY[algo], env_kwargs=SHORT[algo], progress=False)
    return out, folders


def copy_agent(src: Path, root: Path, name: str | None = None) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    dst = root / (name or src.name)
    shutil.copytree(src, dst)
    return dst


def edit_card(folder: Path, change) -> None:
    card = json.loads((folder / "card.json").read_text())
    card = change(card)
    (folder / "card.json").write_text(json.dumps(card))


# -- agents are data ----------------------------------------------------------------------------
def test_training_numbers_its_runs_and_bench_scores_the_latest(agents):
    out, folders = agents
    assert folders["ppo1"].name.endswith("_1") and folders["ppo2"].name.endswith("_2")
    found, skipped = scan(out)
    assert {m.path for m in found} == {str(folders["ppo2"]), str(folders["sac"])}
    assert "superseded" in skipped[str(folders["ppo1"])]


def _malicious_zip(src: Path, dst: Path, marker: Path) -> None:
    """SB3's model.zip with its lr_schedule replaced by a pickle that writes ``marker``."""
    import pickle

    class Payload:
        def __reduce__(self):
            return (exec, (f"open({str(marker)!r}, 'w').write('pwned')",))

    with zipfile.ZipFile(src) as zin:
        entries = {n: zin.read(n) for n in zin.namelist()}
    data = json.loads(entries["data"])
    data["lr_schedule"][":serialized:"] = base64.b64encode(pickle.dumps(Payload())).decode()
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(dst, "w") as zout:
        for name, blob in entries.items():
            zout.writestr(name, blob)


def test_a_malicious_model_zip_is_never_executed(agents, tmp_path):
    _, folders = agents
    marker = tmp_path / "marker"
    root = tmp_path / "agents"
    folder = copy_agent(folders["ppo2"], root)
    _malicious_zip(folders["ppo2"] / "model.zip", folder / "model.zip", marker)
    # the payload is live: SB3's own loader (which the bench used to call) runs it
    from stable_baselines3 import PPO

    sandbox = tmp_path / "sandbox.zip"
    shutil.copy(folder / "model.zip", sandbox)
    PPO.load(sandbox, device="cpu")
    assert marker.read_text() == "pwned"
    marker.unlink()
    assert main(["bench", "--quick", "--robot", "planar3r", "--methods", "ppo-step-reach-s1",
                 "--cycles", "1", "--workers", "1", "--out", str(tmp_path / "out"),
                 "--agents", str(root)]) == 0
    assert not marker.exists()
    rows = json.loads((tmp_path / "out" / "leaderboard.json").read_text())["rows"]
    assert [r["method"] for r in rows] == ["ppo-step-reach-s1"]


def test_swapped_weights_are_refused_where_they_are_loaded(agents, tmp_path):
    _, folders = agents
    folder = copy_agent(folders["ppo2"], tmp_path / "agents")
    (method,) = discover(tmp_path / "agents")  # checked here, then the file is swapped
    shutil.copy(folders["sac"] / WEIGHTS, folder / WEIGHTS)
    env = KinematicEnv("planar3r", "ej", "reach", **method.env_kwargs)
    with pytest.raises(ValueError, match="does not match its card"):
        method.make_policy(env)


def test_rebuilt_policy_acts_as_sb3s_model(agents):
    from stable_baselines3 import PPO, SAC

    _, folders = agents
    rng = np.random.default_rng(0)
    for key, cls in (("ppo2", PPO), ("sac", SAC)):
        card = json.loads((folders[key] / "card.json").read_text())
        policy = load_policy(card, folders[key])
        model = cls.load(folders[key] / "model.zip", device="cpu")  # our own: trusted
        space = model.observation_space
        obs = rng.uniform(space.low, space.high, (64, *space.shape)).astype(space.dtype)
        ours, _ = policy.predict(obs, deterministic=True)
        theirs, _ = model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(ours, theirs)
        assert np.ptp(ours) > 0  # not a constant action


BAD_CARDS = {
    "a list": lambda c: [c],
    "no eval kwargs": lambda c: {k: v for k, v in c.items() if k != "eval_env_kwargs"},
    "missing eval kwarg": lambda c: {**c, "eval_env_kwargs": {"residual_mode": "step"}},
    "dt in eval kwargs": lambda c: {**c, "eval_env_kwargs": {**c["eval_env_kwargs"],
                                                              "dt": 1e-7}},
    "inverse pinv": lambda c: {**c, "inverse": "pinv"},
    "algo changed": lambda c: {**c, "algo": "sac"},
    "scale nan": lambda c: {**c, "eval_env_kwargs": {**c["eval_env_kwargs"],
                                                      "residual_scale": float("nan")}},
    "huge layer": lambda c: {**c, "policy": {**c["policy"], "kwargs": {
        **c["policy"]["kwargs"], "net_arch": [10**9]}}},
    "unknown policy kwarg": lambda c: {**c, "policy": {**c["policy"], "kwargs": {
        **c["policy"]["kwargs"], "features_extractor_class": "os.system"}}},
    "seed a string": lambda c: {**c, "seed": "1"},
    "ritz map broken": lambda c: {**c, "ritz_map": {"schema": "ikgym.augmenting_map/1"}},
    "old schema": lambda c: {**c, "schema": "ikgym.agent/1"},
}


def test_malformed_cards_are_refused_with_a_reason(agents):
    card = json.loads((agents[1]["ppo2"] / "card.json").read_text())
    check_card(card)
    for label, change in BAD_CARDS.items():
        with pytest.raises(ValueError) as info:
            check_card(change(json.loads(json.dumps(card))))
        assert "\n" not in str(info.value), label


def test_bench_skips_malformed_agents_and_lists_why(agents, tmp_path, capsys):
    _, folders = agents
    root = tmp_path / "agents"
    for i, change in enumerate(BAD_CARDS.values()):
        edit_card(copy_agent(folders["ppo2"], root, f"bad{i}"), change)
    # a card the checks pass whose weights do not fit: found when the worker loads it
    misfit = copy_agent(folders["ppo2"], root, "misfit")
    edit_card(misfit, lambda c: {**c, "policy": {**c["policy"], "kwargs": {
        **c["policy"]["kwargs"], "net_arch": [16]}}})
    copy_agent(folders["sac"], root)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["bench", "--quick", "--robot", "planar3r", "--methods",
                 "pinv,sac-episode-reach-s1", "--cycles", "1", "--workers", "1", "--out",
                 str(out), "--agents", str(root)]) == 0
    assert time.perf_counter() - t0 < 60
    err = capsys.readouterr().err
    data = json.loads((out / "leaderboard.json").read_text())
    skipped = data["meta"]["skipped_agents"]
    assert {Path(k).name for k in skipped} == {f"bad{i}" for i in range(len(BAD_CARDS))}
    assert {r["method"] for r in data["rows"]} == {"pinv", "sac-episode-reach-s1"}
    assert "Skipped agents" in (out / "leaderboard.md").read_text()
    assert err.count("skipped agent") == len(BAD_CARDS)
    # the misfit is scored only when asked for, and then skipped from the worker
    out2 = tmp_path / "out2"
    assert main(["bench", "--quick", "--robot", "planar3r", "--methods",
                 "pinv,ppo-step-reach-s1", "--cycles", "1", "--workers", "1", "--out",
                 str(out2), "--agents", str(root)]) == 0
    data = json.loads((out2 / "leaderboard.json").read_text())
    assert "do not fit" in data["meta"]["skipped_agents"][str(misfit)]
    assert [r["method"] for r in data["rows"]] == ["pinv"]


def test_a_run_that_matches_no_method_writes_nothing(agents, tmp_path, capsys):
    (tmp_path / "leaderboard.json").write_text("earlier")
    code = main(["bench", "--quick", "--robot", "puma560", "--methods", "sac-episode-reach-s1",
                 "--out", str(tmp_path), "--agents", str(agents[0])])
    assert code == 2 and "no method to run on puma560" in capsys.readouterr().err
    assert (tmp_path / "leaderboard.json").read_text() == "earlier"


# -- files --------------------------------------------------------------------------------------
def test_write_atomic_writes_only_regular_files(tmp_path):
    target = tmp_path / "target"
    target.write_text("keep")
    (tmp_path / "link").symlink_to(target)
    (tmp_path / "dir").mkdir()
    os.mkfifo(tmp_path / "fifo")
    for name, kind in (("link", "symlink"), ("dir", "directory"), ("fifo", "FIFO")):
        with pytest.raises(FileExistsError, match=f"it is a {kind}"):
            write_atomic(tmp_path / name, "x")
    assert target.read_text() == "keep" and (tmp_path / "link").is_symlink()
    if Path("/dev/null").exists():
        with pytest.raises(FileExistsError, match="device"):
            write_atomic("/dev/null", "x")
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_write_atomic_follows_the_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        path = write_atomic(tmp_path / "new.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode
    path.chmod(0o640)  # an existing file keeps its mode
    write_atomic(path, "[]")
    assert stat.S_IMODE(path.stat().st_mode) == 0o640 and path.read_text() == "[]"


def test_one_bench_per_output_folder(tmp_path, capsys):
    with folder_lock(tmp_path, "ikgym bench"):
        with pytest.raises(FolderLocked, match=rf"pid {os.getpid()}, started"):
            with folder_lock(tmp_path):
                pass
        assert main(["bench", "--quick", "--robot", "planar3r", "--methods", "pinv",
                     "--out", str(tmp_path)]) == 2
        assert f"in use by 'ikgym bench' (pid {os.getpid()}" in capsys.readouterr().err
    # a lock file left by a dead run is taken over
    (tmp_path / ".ikgym.lock").write_text(json.dumps({"pid": 999999, "started": "then"}))
    with folder_lock(tmp_path) as path:
        assert json.loads(path.read_text())["pid"] == os.getpid()


# -- parsers (hypothesis) -----------------------------------------------------------------------
@settings(max_examples=150, deadline=None)
@given(st.text(alphabet="0123456789.:,pi/*+-()e_ xT", max_size=40))
def test_region_parser_raises_only_value_error(text):
    try:
        box = Box.parse(text)
    except ValueError as err:
        assert "\n" not in str(err)
    else:
        assert np.all(np.isfinite(box.lo)) and np.all(np.subtract(box.hi, box.lo) > 0)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(0.01, 10)), min_size=1, max_size=6))
def test_region_parser_reads_what_it_is_given(pairs):
    text = ",".join(f"{lo!r}:{lo + w!r}" for lo, w in pairs)
    box = Box.parse(text)
    assert box.lo == tuple(lo for lo, _ in pairs)


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet="0123456789.,-+eE_ xn", max_size=30))
def test_lengths_parser_raises_only_value_error(text):
    from ikgym.benchmarks.cli import make_robot

    try:
        robot = make_robot("planar", text)
    except ValueError as err:
        assert "\n" not in str(err)
    else:
        assert np.all(robot.lengths > 0) and "_" not in text


JSON = st.recursive(st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True)
                    | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.text(max_size=12), inner, max_size=4), max_leaves=12)
GOOD_MAP = {"schema": "ikgym.augmenting_map/1", "basis": {"name": "linear", "n": 3},
            "coefficients": [0.485, -0.064, 0.107]}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["schema", "basis", "coefficients", "meta", None]), JSON)
def test_map_loader_raises_only_value_error(key, value):
    data = value if key is None else {**GOOD_MAP, key: value}
    try:
        AugmentingMap.from_dict(data)
    except ValueError as err:
        assert "\n" not in str(err)


def test_map_files_that_are_not_maps_are_value_errors(tmp_path):
    for i, text in enumerate(["[]", "{", "null", '{"schema": "ikgym.augmenting_map/1"}',
                              json.dumps({**GOOD_MAP, "basis": {"name": "linear", "k": 3}})]):
        (tmp_path / f"{i}.json").write_text(text)
        with pytest.raises(ValueError, match=f"{i}.json"):
            AugmentingMap.load(tmp_path / f"{i}.json")


# -- the command line, as a user runs it --------------------------------------------------------
BAD_ARGV = [
    (["fit", "--region", "0:1/0,0:1,0:1"], "divides by zero"),
    (["fit", "--robot", "planar", "--lengths", "0,1,1"], "lengths must be positive"),
    (["fit", "--robot", "planar", "--lengths", "1,1"], "needs a redundant arm"),
    (["fit", "--robot", "planar", "--lengths", ""], "--lengths"),
    (["fit", "--lengths", "1_0,1,1"], "plain decimals"),
    (["fit", "--points", "1_0"], "not a plain decimal integer"),
    (["fit", "--save", ""], "--save"),
    (["fit", "--robot", "puma560", "--points", "1000000000"], "ask for fewer points"),
    (["fit", "--basis", "polynomial", "--degree", "100000"], "lower the degree"),
    (["bench", "--methods", ""], "--methods has an empty name"),
    (["bench", "--workers", "0"], "--workers: 0 is not in [1, 4096]"),
    (["bench", "--workers", "4000"], "--force-workers"),
    (["bench", "--seed", "-1"], "--seed: -1 is not in [0, 4294967295]"),
    (["bench", "--cycles", "10000000"], "cycles must be at most"),
    (["bench", "--agents", "{tmp}/missing"], "is not a folder"),  # {tmp}: the test's tmp_path
    (["train", "--timesteps", "1"], "below the minimum"),
    # issue 20: one argument discipline for every subcommand
    (["heldout", "--paths", "\u0662"], "not a plain decimal integer"),  # Arabic-Indic two
    (["heldout", "--paths", "0_2"], "not a plain decimal integer"),
    (["heldout", "--paths", "100000"], "not in [1, 4096]"),
    (["heldout", "--workers", "0"], "not in [1, 4096]"),
    (["tune", "--workers", "0"], "not in [1, 4096]"),
    (["tune", "--n-trials", "-1"], "not in [1, 10000]"),
    (["tune", "--robot", "panda"], "invalid choice: 'panda'"),
    (["train", "--robot", "panda"], "invalid choice: 'panda'"),
    (["train-paths", "--robot", "panda"], "invalid choice: 'panda'"),
    (["train-paths", "--decisions", "-5"], "not in [1, 100000000]"),
    (["train-paths", "--workers", "99999"], "not in [1, 4096]"),
    (["train", "--seeds", "0-1000000000"], "at most 1024 seeds"),
    (["train", "--seeds", "\u0660-\u0662"], "ASCII digits"),
    (["train", "--n-envs", "100000000"], "not in [1, 1024]"),
    (["tune", "--workers", "4000"], "--force-workers"),  # a flag the message names exists
    (["train", "--seeds", "0,1", "--workers", "4000"], "--force-workers"),
    (["fit", "--save", "../escape.json"], "leaves the output folder"),
    (["fit", "--save", "{tmp}/escape.json"], "leaves the output folder"),
]


def _in(tmp_path, argv: list[str]) -> list[str]:
    """``argv`` with ``{tmp}`` replaced by the test's folder (no fixed system path is used)."""
    return [a.replace("{tmp}", str(tmp_path)) for a in argv]


@pytest.mark.parametrize("argv, message", BAD_ARGV)
def test_cli_errors_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    out = ["--out", str(tmp_path)] if argv[0] != "fit" else []
    argv = _in(tmp_path, argv)
    try:
        code = main([*argv, *out])
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("ikgym") and message in err, err
    assert not list(tmp_path.rglob("leaderboard*")) and not list(tmp_path.rglob("*_1"))


def test_cli_errors_as_a_user_sees_them(tmp_path):
    """The same, from a shell: exit code 2, one line, no traceback."""
    cases = [case for case in BAD_ARGV if case[0][0] != "train"][::3]
    procs = [(subprocess.Popen([*CLI, *_in(tmp_path, argv),
                                *(["--out", str(tmp_path)] if argv[0] != "fit" else [])],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
              argv, message) for argv, message in cases]
    for proc, argv, message in procs:
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, (argv, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
        assert err.startswith("ikgym") and message in err, (argv, err)


# -- processes ----------------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    kids = []
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat_file.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat_file.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start_bench(out: Path):
    proc = subprocess.Popen([*CLI, "bench", "--quick", "--methods", "pinv", "--robot",
                             "planar3r", "--workers", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while len(workers := _children(proc.pid)) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, "bench never started workers"
        time.sleep(0.05)
    time.sleep(0.3)  # the workers are in their scenarios
    return proc, workers


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


@needs_proc
def test_killed_bench_leaves_no_worker_behind(tmp_path):
    proc, workers = _start_bench(tmp_path)
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 5
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)


@needs_proc
def test_ctrl_c_stops_bench_at_once_without_traceback(tmp_path):
    (tmp_path / "leaderboard.json").write_text("earlier")
    proc, workers = _start_bench(tmp_path)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
    _, err = proc.communicate(timeout=30)
    stopped = time.monotonic() - t0
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("ikgym bench: "
                                                                              "interrupted")
    assert stopped < 2.0, stopped
    assert (tmp_path / "leaderboard.json").read_text() == "earlier"
    assert not list(tmp_path.glob("*.png"))
    time.sleep(0.5)
    assert not any(_alive(w) for w in workers)


def test_trusted_old_agents_migrate_to_data(agents, tmp_path):
    from ikgym.benchmarks.rl.migrate import main as migrate_main

    src = agents[1]["ppo2"]
    folder = copy_agent(src, tmp_path / "agents")
    (folder / WEIGHTS).unlink()
    edit_card(folder, lambda c: {**{k: v for k, v in c.items() if k not in
                                    ("policy", "weights_file", "weights_sha256", "inverse")},
                                 "schema": "ikgym.agent/1"})
    assert "retrain" in next(iter(scan(tmp_path / "agents")[1].values()))
    with pytest.raises(SystemExit) as refused:  # without --trust: refused
        migrate_main([str(folder)])
    assert refused.value.code == 2 and not (folder / WEIGHTS).exists()
    assert migrate_main(["--trust", str(folder)]) == 0
    (method,) = discover(tmp_path / "agents")
    assert (folder / WEIGHTS).read_bytes() == (src / WEIGHTS).read_bytes()


@needs_proc
def test_a_worker_killed_under_bench_is_one_error_line(tmp_path):
    (tmp_path / "leaderboard.json").write_text("earlier")
    proc, workers = _start_bench(tmp_path)
    os.kill(workers[0], signal.SIGKILL)  # e.g. the kernel's out-of-memory killer
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("ikgym bench: error: a bench worker")
    assert (tmp_path / "leaderboard.json").read_text() == "earlier"


def test_soak_script_runs_its_checks(capsys, tmp_path):
    from ikgym.benchmarks.perf.soak import main as soak_main

    ids = ("ikgym/Planar3R-v0", "ikgym/Puma560-Dynamics-v0")
    assert soak_main(["--steps", "400", "--conservation", "300", "--ids", ",".join(ids),
                      "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert all(env_id in out for env_id in ids) and "OK; wrote" in out
    result = json.loads((tmp_path / "soak.json").read_text())
    assert result["ok"] and [r["id"] for r in result["rows"]] == list(ids)
    assert all(r["steps"] == 400 and r["rss_samples"] >= 2 for r in result["rows"])
    assert result["manifest"]["command"].startswith("python -m ikgym.benchmarks.perf.soak")
    assert result["complete"] and result["pending"] == []
    with pytest.raises(SystemExit):
        soak_main(["--steps", "0"])
    with pytest.raises(SystemExit):
        soak_main(["--total-budget", "-1"])


def test_a_soak_past_its_total_budget_publishes_the_steps_each_id_reached(tmp_path, capsys):
    """The time left is shared by the ids still to run; the file says how far each got."""
    from ikgym.benchmarks.perf.soak import main as soak_main

    ids = ("ikgym/Planar3R-v0", "ikgym/Puma560-v0")
    t0 = time.perf_counter()
    assert soak_main(["--steps", "100000000", "--total-budget", "4", "--conservation", "0",
                      "--progress", "1", "--ids", ",".join(ids), "--out", str(tmp_path)]) == 0
    assert time.perf_counter() - t0 < 60
    result = json.loads((tmp_path / "soak.json").read_text())
    assert result["ok"] and not result["complete"]
    assert [r["id"] for r in result["rows"]] == list(ids)
    assert all(0 < r["steps"] < r["asked"] == 10**8 for r in result["rows"])
    assert "of 100000000 steps" in capsys.readouterr().out  # the progress lines


# -- issue 20: long episodes keep bounded memory -------------------------------------------------
def test_long_episode_keeps_a_bounded_path_of_copies():
    """ArmEnv.path was a list of views, one per step, each keeping its step's output alive:
    0.47 KB per step without bound in a duration=1e9 episode. Now the last PATH_WINDOW rows."""
    from ikgym.envs.base import PATH_WINDOW

    env = KinematicEnv("planar3r", "pinv", duration=1e9)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(PATH_WINDOW + 50):
        env.step(zero)
    assert len(env.path) == PATH_WINDOW
    assert all(row.base is None for row in env.path)  # own memory, not a view into a step


@pytest.mark.parametrize("command", ["bench", "train", "train-paths", "heldout", "tune", "fit"])
def test_an_empty_out_is_refused_before_anything_is_written(tmp_path, capsys, command,
                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main([command, "--out", ""])
    assert info.value.code == 2 and "empty folder name" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_new_run_folder_is_bounded(tmp_path):
    """Past 9 digits the run number was never found again and mkdir looped forever."""
    from ikgym.benchmarks.rl.train import MAX_RUN, new_run_folder

    (tmp_path / f"x_{MAX_RUN}").mkdir()
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="already holds run 999999999"):
        new_run_folder(tmp_path, "x")
    assert time.perf_counter() - t0 < 5
    assert new_run_folder(tmp_path, "y").name == "y_1"


def test_user_text_is_printed_escaped(tmp_path, capsys):
    """A study name or file name with a newline or a terminal escape is never echoed raw."""
    evil = "x\n\x1b[2Jowned"
    code = main(["fit", "--points", "64", "--out", str(tmp_path), "--save", evil])
    err = capsys.readouterr().err
    assert code == 2 and "\x1b" not in err and len(err.strip().splitlines()) == 1
