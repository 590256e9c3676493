"""No ``.ikgym.lock`` outlives a run: the holder removes it on a normal exit, an error, Ctrl-C,
SIGTERM and SIGHUP; after ``kill -9`` the stale file is taken over silently. Checked on
``ikgym heldout`` (the command that takes the lock earliest and runs longest) as a subprocess,
and on the lock itself."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ikgym.fitting.files import LOCK, folder_lock

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def heldout(out, *extra):
    # PYTHONFAULTHANDLER: a run that hangs prints every thread's stack on SIGABRT (see stopped)
    return subprocess.Popen([sys.executable, "-m", "ikgym", "heldout", "--paths", "64",
                             "--out", str(out), *extra], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONFAULTHANDLER": "1"})


def stopped(run, seconds: float) -> int:
    """The run's exit code within ``seconds``; else its stacks, as the test's failure."""
    try:
        return run.wait(seconds)
    except subprocess.TimeoutExpired:
        run.send_signal(signal.SIGABRT)
        _, err = run.communicate(timeout=30)
        raise AssertionError(f"still running {seconds:g} s after the signal:\n{err}") from None


def wait_for_lock(out, run, seconds=120.0) -> dict:
    """The holder's record, once the run has taken the lock."""
    end = time.monotonic() + seconds
    while time.monotonic() < end and run.poll() is None:
        try:
            return json.loads((out / LOCK).read_text())
        except (OSError, ValueError):
            time.sleep(0.05)
    raise AssertionError(f"no lock within {seconds} s (exit {run.poll()}): {run.stderr.read()}")


def test_the_lock_goes_on_a_normal_exit_and_on_an_error(tmp_path):
    with folder_lock(tmp_path, "ikgym heldout") as path:
        assert json.loads(path.read_text())["pid"] == os.getpid()
    assert not (tmp_path / LOCK).exists()
    with pytest.raises(RuntimeError), folder_lock(tmp_path):
        raise RuntimeError("a bug inside the lock")
    assert not (tmp_path / LOCK).exists()
    # an error of the command itself, after it took the lock: exit 2, one line, no lock
    (tmp_path / "bad.json").write_text("[1, 2")
    run = subprocess.run([sys.executable, "-m", "ikgym", "heldout", "--out", str(tmp_path),
                          "--test-set", str(tmp_path / "bad.json")], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert not (tmp_path / LOCK).exists()


@pytest.mark.parametrize("sig, code, said", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated by SIGTERM"),
                                             (signal.SIGHUP, 129, "terminated by SIGHUP")])
def test_the_lock_goes_when_heldout_is_stopped_by_a_signal(tmp_path, sig, code, said):
    run = heldout(tmp_path)
    try:
        assert wait_for_lock(tmp_path, run)["pid"] == run.pid
        time.sleep(0.5)  # inside the scoring
        os.killpg(run.pid, sig) if sig == signal.SIGINT else run.send_signal(sig)
        assert stopped(run, 60) == code
    finally:
        run.kill()
    err = run.stderr.read().strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not (tmp_path / LOCK).exists()


def test_a_lock_left_by_kill_9_is_taken_over_silently(tmp_path, capsys):
    run = heldout(tmp_path)
    try:
        dead = wait_for_lock(tmp_path, run)["pid"]
        run.send_signal(signal.SIGKILL)
        run.wait(30)
    finally:
        run.kill()
    assert (tmp_path / LOCK).exists()  # kill -9 runs no cleanup: the file stays, unlocked
    with folder_lock(tmp_path, "ikgym heldout") as path:
        assert json.loads(path.read_text())["pid"] == os.getpid() != dead
    assert capsys.readouterr() == ("", "") and not (tmp_path / LOCK).exists()



def _signal_state():
    return (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM),
            signal.getsignal(signal.SIGHUP), os.getpid())


def test_pool_workers_leave_ctrl_c_to_the_parent():
    """Each worker ignores SIGINT and lives through it (SIGTERM and SIGHUP are the default, or
    ignored where the parent ignores them); the parent's own handlers are as they were."""
    from ikgym.benchmarks.pool import stop, worker_pool

    parent = _signal_state()[:3]
    pool = worker_pool(2)
    try:
        states = [f.result(timeout=120) for f in [pool.submit(_signal_state) for _ in range(4)]]
        for pid in {pid for *_, pid in states}:
            os.kill(pid, signal.SIGINT)
        after = [f.result(timeout=120) for f in [pool.submit(_signal_state) for _ in range(4)]]
    finally:
        stop(pool)
    # SIGTERM and SIGHUP: the default, unless the parent ignores them (SIGHUP under nohup)
    kept = tuple(signal.SIG_IGN if h == signal.SIG_IGN else signal.SIG_DFL for h in parent[1:])
    assert [s[:3] for s in states + after] == [(signal.SIG_IGN, *kept)] * 8
    assert _signal_state()[:3] == parent


@pytest.mark.parametrize("sig, raised", [("SIGINT", "KeyboardInterrupt"),
                                         ("SIGHUP", "Terminated")])
def test_a_signal_while_the_pool_forks_is_not_lost(sig, raised):
    """A signal that arrives while the pool forks a worker is acted on once the fork is done.
    (It used to raise inside the interpreter's after-fork hooks, where an exception is only
    printed as "Exception ignored", and the run went on: a CI run hung there.)"""
    script = f"""
import os, signal
from ikgym.benchmarks.pool import Terminated, stop, terminate_cleanly, worker_pool
os.register_at_fork(after_in_parent=lambda: os.kill(os.getpid(), signal.{sig}))
pool = worker_pool(1)
try:
    with terminate_cleanly():
        pool.submit(abs, -1).result(timeout=60)
    print("lost")
except (KeyboardInterrupt, Terminated) as err:
    print(type(err).__name__)
finally:
    stop(pool)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert run.stdout.split() == [raised] and "Exception ignored" not in run.stderr, run.stderr


@pytest.mark.parametrize("sig, raised", [("SIGINT", "KeyboardInterrupt"),
                                         ("SIGTERM", "Terminated")])
def test_a_signal_a_library_drops_is_raised_at_the_next_checkpoint(sig, raised):
    """A handler's exception raised inside a C callback is only printed ("Exception ignored
    in": scipy's Sobol set-up, llvmlite's cache notice, a __del__) and dropped; 4 of 20 Ctrl-C
    to `ikgym heldout` ran on and wrote their results. Now the signal is recorded, not printed,
    and raised again at the run's next checkpoint (here, before the results are written).
    Cython prints it through sys.excepthook before dropping it: not printed either."""
    script = f"""
import signal, sys
from ikgym.benchmarks.pool import Terminated, deferred_sigint, terminate_cleanly

class Library:
    def __del__(self):  # an exception raised here is unraisable: Python drops it
        try:
            signal.raise_signal(signal.{sig})
        except BaseException as err:  # Cython's noexcept functions print it first
            sys.excepthook(type(err), err, err.__traceback__)
            raise

try:
    with terminate_cleanly():
        Library()
        print("dropped")
        with deferred_sigint():
            print("written")
except (KeyboardInterrupt, Terminated) as err:
    print(type(err).__name__)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert run.stdout.split() == ["dropped", raised], run.stdout + run.stderr
    assert run.stderr == "", run.stderr


@pytest.mark.parametrize("kind", ["hard link", "symlink", "fifo"])
def test_the_lock_never_writes_through_a_link(tmp_path, kind):
    """A ``.ikgym.lock`` that is a hard link (or symlink, or FIFO) is refused in one line; the
    file it links to keeps its content."""
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    out = tmp_path / "out"
    out.mkdir()
    if kind == "hard link":
        os.link(precious, out / LOCK)
    elif kind == "symlink":
        (out / LOCK).symlink_to(precious)
    else:
        os.mkfifo(out / LOCK)
    with pytest.raises(OSError, match="lock file"), folder_lock(out):
        pass
    assert precious.read_text() == "keep me\n"
