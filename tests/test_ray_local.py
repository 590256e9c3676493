"""The pieces of a local Ray instance that need no Ray: the watchdog that kills an instance's
processes when their parent dies (a fake instance of plain Python processes), the object
store sized for an address-space limit, and the bounded waits."""

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from ikgym.benchmarks import ray_watch
from ikgym.benchmarks.ray_local import (
    MIN_ADDRESS_SPACE,
    Lifetime,
    bounded,
    object_store_bytes,
    seconds_from_env,
)

from conftest import process_alive, settles

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")

WATCH = Path(ray_watch.__file__)


def fake_instance(tmp_path, marker: str):
    """A parent that starts the watchdog, then two 'Ray' children whose command line holds
    the marker (each with a grandchild, as the raylet has workers) and one unrelated child.
    Returns the parent and the pids it printed."""
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(f"""
        import os, subprocess, sys, time
        watch = subprocess.Popen([sys.executable, "-I", {str(WATCH)!r}, str(os.getpid()),
                                  {marker!r}], start_new_session=True)
        nap = "import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', " \\
              "'import time; time.sleep(300)']); time.sleep(300)"
        ray = [subprocess.Popen([sys.executable, "-c", nap, "--log-dir={marker}/logs"])
               for _ in range(2)]
        other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)"])
        time.sleep(1.5)  # the grandchildren start, the watchdog sees them
        print(watch.pid, other.pid, *[p.pid for p in ray], flush=True)
        time.sleep(300)
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    watchdog, other, *ray = map(int, parent.stdout.readline().split())
    return parent, watchdog, other, ray


def test_the_watchdog_kills_the_instance_when_its_parent_is_killed(tmp_path):
    marker = str(tmp_path / "ikgym-ray-test")
    parent, watchdog, other, ray = fake_instance(tmp_path, marker)
    table = ray_watch.processes()
    found = ray_watch.instance(parent.pid, marker, table, watchdog)
    assert set(ray) <= set(found) and len(found) == 4  # 2 children + 2 grandchildren
    assert other not in found and watchdog not in found
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 5
    while any(process_alive(p, s) for p, s in found.items()) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p for p, s in found.items() if process_alive(p, s)]
    try:
        assert left == []  # within 5 s (0.2 s poll), where Ray's agents lived 60-90 s
        assert process_alive(other, table[other][1])  # not of the instance: left alone
    finally:
        for pid in [other, *left]:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 5
    while process_alive(watchdog, table[watchdog][1]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not process_alive(watchdog, table[watchdog][1])  # and the watchdog itself is gone


def test_the_sweep_spares_a_recycled_pid():
    """A recorded pid whose start time differs is another process now: never signalled."""
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        start = ray_watch.processes()[sleeper.pid][1]
        assert ray_watch.sweep({sleeper.pid: start + 1}, seconds=0.2) == 0
        assert sleeper.poll() is None
        assert ray_watch.sweep({sleeper.pid: start}, seconds=2) == 1
        assert sleeper.wait(5) == -signal.SIGKILL
    finally:
        sleeper.kill()


def test_the_sweep_kills_an_orphan_that_holds_the_marker(tmp_path):
    """An agent the raylet started just before the sweep killed the raylet is re-parented,
    not gone: the sweep finds it by its command line (the start given up in CI left Ray's
    runtime-env agent alive)."""
    marker = str(tmp_path / "ikgym-ray-orphan")
    nap = "import time; time.sleep(60)"
    orphan = subprocess.run(  # started by a shell that exits at once: re-parented
        ["sh", "-c", f"{sys.executable} -c '{nap}' --temp-dir={marker} >/dev/null 2>&1 & echo $!"],
        capture_output=True, text=True, check=True)
    pid = int(orphan.stdout)
    other = subprocess.Popen([sys.executable, "-c", nap])
    try:
        table = ray_watch.processes()
        assert table[pid][0] != os.getpid()  # not a child of this process any more
        assert ray_watch.sweep({}, seconds=2, marker=(os.getpid(), marker)) == 1
        assert settles(lambda: not process_alive(pid, table[pid][1]), 5)
        assert other.poll() is None  # its command line does not hold the marker
    finally:
        other.kill()
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def test_the_object_store_fits_the_address_space_limit():
    assert object_store_bytes(2**63) == 2**61
    assert object_store_bytes(8_000_000 * 1024) == 2_048_000_000  # ulimit -v 8000000
    with pytest.raises(ValueError) as err:
        object_store_bytes(2 * 2**30)
    msg = str(err.value)
    assert "\n" not in msg and "ulimit -v 2097152" in msg and "--executor local" in msg
    assert object_store_bytes(MIN_ADDRESS_SPACE) == MIN_ADDRESS_SPACE // 4


@pytest.mark.parametrize("text", ["0", "-1", "1e9", "nan", "٣", "3_0", "700000", "x"])
def test_timeouts_from_the_environment_are_bounded(monkeypatch, text):
    monkeypatch.setenv("IKGYM_TEST_TIMEOUT", text)
    with pytest.raises(ValueError, match="IKGYM_TEST_TIMEOUT.*in \\[1, 604800\\]"):
        seconds_from_env("IKGYM_TEST_TIMEOUT", 5.0)
    monkeypatch.setenv("IKGYM_TEST_TIMEOUT", " 2.5 ")
    assert seconds_from_env("IKGYM_TEST_TIMEOUT", 5.0) == 2.5
    monkeypatch.delenv("IKGYM_TEST_TIMEOUT")
    assert seconds_from_env("IKGYM_TEST_TIMEOUT", 5.0) == 5.0


def test_bounded_calls_and_lifetimes_give_up_on_time():
    never = threading.Event()
    t0 = time.perf_counter()
    with pytest.raises(TimeoutError, match="waiting did not finish within 0.2 s"):
        bounded(never.wait, 0.2, "waiting")
    with pytest.raises(TimeoutError, match="starting did not finish within 0.2 s"):
        Lifetime(never.wait, lambda: None, 0.2, "starting")
    assert time.perf_counter() - t0 < 2
    with pytest.raises(KeyError):
        bounded(lambda: {}["x"], 1, "failing")
    # start and stop run in one thread, which lives in between
    threads = []
    life = Lifetime(lambda: threads.append(threading.get_ident()),
                    lambda: threads.append(threading.get_ident()), 1, "living")
    assert len(threads) == 1 and life.close() and threads[0] == threads[1]
    assert threads[0] != threading.get_ident()
    stuck = Lifetime(lambda: None, never.wait, 0.2, "stuck")
    assert stuck.close() is False


def test_a_long_temporary_folder_is_not_given_to_ray(tmp_path, monkeypatch):
    """Ray's socket paths (about 66 bytes more) must fit in 107: a long $TMPDIR made the start
    fail with an OSError traceback."""
    from ikgym.benchmarks.ray_local import MAX_BASE, LocalRay

    deep = tmp_path / ("x" * 60)
    deep.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(deep))
    local = LocalRay()
    try:
        assert os.path.dirname(local.folder) == "/tmp" and len("/tmp") <= MAX_BASE
        time.sleep(0.5)  # its SIGTERM handler is set (Ray's start takes seconds)
        assert local.watchdog.poll() is None  # watching
    finally:
        local.stop()
    assert local.watchdog.returncode == 0 and not os.path.exists(local.folder)
