"""kernel="auto", gym.make's default: a single env runs its first episode on numpy (no numba
imported); from its next reset, where the compiled kernel would have to compile, it steps on numpy
while a background process compiles the kernel, and it takes the kernel at the first reset of
every row after that; an episode never changes engine, and both engines give the same figures."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from ikgym.envs import KinematicVectorEnv, core, jit
from ikgym.envs.compiled import kinematic_step


@pytest.fixture
def cold(monkeypatch):
    """kinematic_step as if neither compiled nor cached nor run in this process:
    ``state["ready"]`` says when the background compile is done, ``state["loaded"]`` whether
    the kernel ran in this process; ``state["started"]`` counts the compiles started."""
    state = {"ready": False, "loaded": False, "started": 0}
    monkeypatch.setattr(jit, "ready", lambda kernel: state["ready"])
    monkeypatch.setattr(core, "loaded", lambda name: state["loaded"])

    def behind(kernel):
        state["started"] += 1

    monkeypatch.setattr(jit, "compile_behind", behind)
    return state


def _episode(env, steps=60):
    obs, info = env.reset(seed=3)
    trace = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.full(env.action_space.shape, 0.3, np.float32))
        trace.append(obs)
    return info["engine"], np.array(trace)


def test_auto_steps_on_numpy_until_the_kernel_is_ready_then_on_numba(cold):
    env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle", kernel="auto")
    engine, on_numpy = _episode(env)
    assert engine == "numpy" and cold["started"] == 0  # the first episode: numba not touched
    assert _episode(env)[0] == "numpy" and cold["started"] == 1
    cold["ready"] = True
    engine, on_numba = _episode(env)
    assert engine == "numba" and env.unwrapped.core.engine == "numba"
    np.testing.assert_allclose(on_numba, on_numpy, rtol=0, atol=1e-12)


def test_a_vector_env_changes_engine_only_when_every_row_resets(cold):
    env = KinematicVectorEnv(4, "planar3r", "ej", "cycle", kernel="auto")
    env.reset(seed=0)
    env.reset(seed=0)
    assert env.core.engine == "numpy" and cold["started"] > 0
    cold["ready"] = True
    env.core.reset_rows([1], [np.random.default_rng(i) for i in range(4)])  # one row autoresets
    assert env.core.engine == "numpy"  # the other rows are mid-episode
    env.reset(seed=0)
    assert env.core.engine == "numba"


def test_a_large_vector_env_takes_the_kernel_at_its_first_reset(cold):
    cold["ready"] = True
    env = KinematicVectorEnv(jit.PARALLEL_ROWS, "planar3r", "ej", "cycle", kernel="auto")
    env.reset(seed=0)
    assert env.core.engine == "numba"


def test_a_kernel_that_already_ran_serves_the_first_episode(cold):
    cold["ready"] = cold["loaded"] = True
    env = KinematicVectorEnv(1, "planar3r", "ej", kernel="auto")
    env.reset(seed=0)
    assert env.core.engine == "numba"


def test_numba_waits_and_numpy_never_compiles(cold):
    assert KinematicVectorEnv(1, "planar3r", "ej", kernel="numba").core.engine == "numba"
    env = KinematicVectorEnv(1, "planar3r", "ej", kernel="numpy")
    env.reset(seed=0)
    assert env.core.engine == "numpy" and cold["started"] == 0


def test_one_background_compile_per_process_and_kernel(monkeypatch, capsys):
    started = []
    monkeypatch.setattr(jit, "_behind", {})
    monkeypatch.setattr(jit.subprocess, "Popen", lambda argv, **kw: started.append(argv))
    jit.compile_behind(kinematic_step)
    jit.compile_behind(kinematic_step)
    assert started == [[sys.executable, "-m", "ikgym.envs.warmup", "kinematic_step"]]
    assert capsys.readouterr().err.count("compiles in the background") == 1


def test_without_a_cache_folder_the_env_stays_on_numpy_and_says_so(monkeypatch, capsys):
    monkeypatch.setattr(jit, "_behind", {})
    monkeypatch.setattr(jit, "cache_folder", lambda kernel: None)
    monkeypatch.setattr(jit, "ready", lambda kernel: False)
    env = KinematicVectorEnv(1, "planar3r", "ej", kernel="auto")
    for _ in range(2):
        env.reset(seed=0)
        assert env.core.engine == "numpy"
    assert capsys.readouterr().err.count("no writable cache folder for numba") == 1


def test_gym_make_defaults_to_auto():
    spec = gym.spec("ikgym/Planar3R-v0")
    # tests/conftest.py sets the suite's envs to numba; the package's own default is auto
    from ikgym.envs import MAKE_DEFAULTS

    assert MAKE_DEFAULTS == {"kernel": "auto"} and spec.kwargs["kernel"] == "numba"


def test_the_background_compile_fills_the_cache_the_env_reads(tmp_path):
    """``python -m ikgym.envs.warmup kinematic_step``, the background process, leaves the kernel
    in the cache of the process that started it (here the suite's own cache, so that it loads
    instead of compiling again)."""
    env = dict(os.environ)
    run = subprocess.run([sys.executable, "-m", "ikgym.envs.warmup", "kinematic_step"],
                         env=env, capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert jit.is_cached(kinematic_step)


def test_the_notices_quote_the_measured_compile_time():
    """The stderr notices' "about N s" is docs/results/cold-start.json's wait for the compiler."""
    from pathlib import Path

    file = Path(__file__).resolve().parents[1] / "docs" / "results" / "cold-start.json"
    measured = json.loads(file.read_text())["results"]["first_step_numba_s"]
    assert jit.COMPILE_SECONDS == f"{round(measured, -1):.0f} s on 2 cores"
