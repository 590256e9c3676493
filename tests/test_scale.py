"""Scale-out: the bench on a local Ray instance gives the local executor's leaderboard, and a Ray
address that does not answer is a clear error within seconds."""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ikgym.benchmarks.cli import main
from ikgym.benchmarks.executors import make_executor, probe

from conftest import process_alive, settles

pytest.importorskip("ray")

ARGS = ["bench", "--quick", "--robot", "planar3r", "--methods", "pinv,ej-ritz", "--workers", "2"]


def _rows(out):
    rows = json.loads((out / "leaderboard.json").read_text())["rows"]
    return {r["method"]: {k: v for k, v in r.items() if k != "seconds"} for r in rows}


def test_ray_bench_gives_the_local_leaderboard(tmp_path):
    t0 = time.perf_counter()
    assert main([*ARGS, "--out", str(tmp_path / "local")]) == 0
    t1 = time.perf_counter()
    assert main([*ARGS, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    t2 = time.perf_counter()
    local, ray = _rows(tmp_path / "local"), _rows(tmp_path / "ray")
    assert set(local) == {"pinv", "ej-ritz"}
    assert local == ray  # the deterministic methods: every figure identical
    meta = json.loads((tmp_path / "ray" / "leaderboard.json").read_text())["meta"]
    assert meta["executor"] == "ray"
    print(f"local {t1 - t0:.1f} s, ray {t2 - t1:.1f} s")


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nothing listens there once closed


def test_a_ray_address_that_does_not_answer_fails_fast(tmp_path, capsys):
    address = f"127.0.0.1:{_closed_port()}"
    t0 = time.perf_counter()
    code = main([*ARGS, "--out", str(tmp_path), "--executor", "ray", "--address", address])
    assert time.perf_counter() - t0 < 15
    assert code == 2
    err = capsys.readouterr().err
    assert address in err and "does not answer" in err and "ray start --head" in err
    assert not (tmp_path / "leaderboard.json").exists()


def test_bad_executor_arguments():
    with pytest.raises(ValueError, match="host:port"):
        probe("nonsense")
    with pytest.raises(ValueError, match="unknown executor"):
        make_executor("dask")
    with pytest.raises(ValueError, match="--executor ray only"):
        make_executor("local", address="auto")


def test_auto_pointing_at_a_stopped_cluster_fails_fast(tmp_path, monkeypatch, capsys):
    """A cluster file or $RAY_ADDRESS left by a head that has stopped: no minutes of retries."""
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{_closed_port()}")
    t0 = time.perf_counter()
    code = main([*ARGS, "--out", str(tmp_path), "--executor", "ray", "--address", "auto"])
    assert code == 2 and time.perf_counter() - t0 < 15
    assert "'auto' (= 127.0.0.1:" in capsys.readouterr().err


@pytest.mark.parametrize("reply", [b"", b"HTTP/1.1 200 OK\r\nContent-Length: 0\r\n\r\n",
                                   b"SSH-2.0-OpenSSH_9.2\r\n"])
def test_an_address_that_answers_tcp_but_is_not_ray_is_one_line_fast(tmp_path, capsys, reply):
    """A TCP server that is not Ray (silent, HTTP/1, SSH) passed the probe and hung > 200 s."""
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    port = server.getsockname()[1]
    done = threading.Event()

    def serve():
        server.settimeout(0.5)
        while not done.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            if reply:
                conn.sendall(reply)
            done.wait(20)
            conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        t0 = time.perf_counter()
        code = main([*ARGS, "--out", str(tmp_path), "--executor", "ray", "--address",
                     f"127.0.0.1:{port}"])
        assert code == 2 and time.perf_counter() - t0 < 15
        err = capsys.readouterr().err
        assert "answers, but not as Ray" in err and len(err.strip().splitlines()) == 1
    finally:
        done.set()
        thread.join(5)
        server.close()
    assert not (tmp_path / "leaderboard.json").exists()


# -- issue 20: a local Ray instance dies with its parent; every Ray wait is bounded -------------
def _ray_of(pid: int, seconds: float = 120):
    """The watchdog pid, the folder and the processes of the local Ray instance that process
    ``pid`` started, once its raylet has a worker (or None after ``seconds``)."""
    from ikgym.benchmarks import ray_watch

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        table = ray_watch.processes()
        for child, (ppid, _) in table.items():
            argv = ray_watch.cmdline(child).split()
            if ppid == pid and len(argv) == 5 and argv[2].endswith("ray_watch.py"):
                found = ray_watch.instance(pid, argv[4], table, child)
                names = [ray_watch.cmdline(p) for p in found]
                if any(n.startswith("ray::") for n in names) and any("raylet" in n for n in names):
                    return child, argv[4], {**found, child: table[child][1]}
        time.sleep(0.2)
    return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_kill_9_of_a_ray_bench_leaves_no_ray_process(tmp_path):
    """Ray's agents and workers of a kill -9ed driver lived 60-90 s; the watchdog ends them."""
    bench = subprocess.Popen([sys.executable, "-m", "ikgym", *ARGS, "--out",
                              str(tmp_path), "--executor", "ray"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        ray = _ray_of(bench.pid)
        assert ray is not None, "the bench started no Ray instance within 120 s"
    finally:
        bench.kill()
        bench.wait()
    _, folder, processes = ray
    t0 = time.monotonic()
    while any(process_alive(p, s) for p, s in processes.items()) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    gone = time.monotonic() - t0
    left = [p for p, s in processes.items() if process_alive(p, s)]
    for p in left:
        os.kill(p, 9)
    assert left == [] and not os.path.exists(folder)
    print(f"{len(processes)} processes gone {gone:.2f} s after kill -9")


SCRIPT = """
import os, sys, time
from ikgym.benchmarks import ray_watch
from ikgym.benchmarks.executors import make_executor

def nap(seconds):
    time.sleep(seconds)
    return seconds

with make_executor("ray", 1) as pool:
    print(pool.local.folder, flush=True)
    t0 = time.perf_counter()
    quick, stuck = pool.submit(nap, 0.1), pool.submit(nap, 600)
    assert quick.result(timeout=120) == 0.1
    mine = ray_watch.instance(os.getpid(), pool.local.folder, ray_watch.processes(),
                              pool.local.watchdog.pid)
    print(" ".join(f"{p}:{s}" for p, s in mine.items()), flush=True)
    try:
        stuck.result(timeout=120)
    except TimeoutError as err:
        print(f"{time.perf_counter() - t0:.2f}", flush=True)
        sys.exit(f"error: {err}")
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_ray_task_that_never_returns_is_one_line_and_is_stopped(tmp_path):
    script = tmp_path / "stuck.py"
    script.write_text(SCRIPT)
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "IKGYM_RAY_TIMEOUT": "3"})
    folder, pids, seconds = run.stdout.split("\n")[:3]
    err = run.stderr.strip().splitlines()
    assert run.returncode == 1 and len(err) == 1, run.stderr
    assert err[0].startswith("error: Ray task nap(600) did not return within 3 s")
    assert "IKGYM_RAY_TIMEOUT" in err[0]
    assert 3 <= float(seconds) < 3 + 10  # the timeout, plus the poll and a loaded machine
    processes = dict(map(int, p.split(":")) for p in pids.split())
    assert processes and settles(lambda: not any(process_alive(p, s)
                                                 for p, s in processes.items()))
    assert not os.path.exists(folder)


AS_SCRIPT = """
import resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]), resource.RLIM_INFINITY))
from ikgym.benchmarks.executors import make_executor

def one():
    return 1

t0 = time.perf_counter()
try:
    with make_executor("ray", 1) as pool:
        assert pool.submit(one).result(timeout=120) == 1
except ValueError as err:
    sys.exit(f"error: {err}")
print(f"{time.perf_counter() - t0:.1f}")
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS")
def test_a_local_ray_under_an_address_space_limit_runs_or_fails_in_one_line(tmp_path):
    """Under ``ulimit -v 8000000`` a local Ray hung 400 s (its object store, 30 % of the
    memory, did not fit in a worker); now the store is sized to the limit, and a limit too
    small for Ray is one line before anything starts."""
    script = tmp_path / "limited.py"
    script.write_text(AS_SCRIPT)
    run = subprocess.run([sys.executable, str(script), str(8_000_000 * 1024)],
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-2000:]
    print(f"ulimit -v 8000000: a task returned {run.stdout.strip()} s after the start")
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, str(script), str(3 * 2**30)], capture_output=True,
                         text=True, timeout=120)
    err = run.stderr.strip().splitlines()
    assert run.returncode == 1 and len(err) == 1, run.stderr[-2000:]
    assert "RLIMIT_AS" in err[0] and "ulimit -v 3145728" in err[0]
    assert time.perf_counter() - t0 < 60


START_SCRIPT = """
import sys
from ikgym.benchmarks.executors import make_executor
try:
    make_executor("ray", 1)
except TimeoutError as err:
    sys.exit(f"error: {err}")
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_ray_start_past_its_timeout_is_one_line_and_leaves_nothing(tmp_path):
    import tempfile

    from ikgym.benchmarks import ray_watch

    script = tmp_path / "start.py"
    script.write_text(START_SCRIPT)
    tmp_path = Path(tempfile.mkdtemp(prefix="ikt", dir="/tmp"))  # short: Ray's socket paths
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "IKGYM_RAY_START_TIMEOUT": "1",
                                           "TMPDIR": str(tmp_path)})
    tmp_path.rmdir()  # empty: the instance's folder was removed
    assert time.perf_counter() - t0 < 30
    err = run.stderr.strip().splitlines()
    assert run.returncode == 1 and len(err) == 1, run.stderr[-2000:]
    assert "did not start within 1 s; stopped it; set IKGYM_RAY_START_TIMEOUT" in err[0]
    assert settles(lambda: not [p for p in ray_watch.processes()
                                if str(tmp_path) in ray_watch.cmdline(p)])
