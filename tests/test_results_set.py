"""A result set is all or nothing (issue 20): written into a new folder, switched by one rename.
kill -9 at any point, a full disk or Ctrl-C while writing leave the previous set whole."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ikgym.benchmarks.cli import main
from ikgym.fitting import files as result_files
from ikgym.fitting.files import CURRENT, LOCK, RUNS, folder_lock, stage_set

OLD = {"leaderboard.json": "old json", "leaderboard.md": "old md", "a.png": b"old png"}
NEW = {"leaderboard.json": "new json", "leaderboard.md": "new md", "a.png": b"new png"}


def publish(out: Path, files: dict) -> None:
    with folder_lock(out):
        stage_set(out, files).commit()


def seen(out: Path) -> dict:
    return {name: (out / name).read_bytes() for name in OLD}


def as_bytes(files: dict) -> dict:
    return {k: v.encode() if isinstance(v, str) else v for k, v in files.items()}


def test_a_set_is_switched_whole_and_older_sets_go(tmp_path):
    publish(tmp_path, OLD)
    publish(tmp_path, NEW)
    assert seen(tmp_path) == as_bytes(NEW)
    assert len(list((tmp_path / RUNS).iterdir())) == 1
    assert all((tmp_path / n).is_symlink() for n in NEW)
    assert not (tmp_path / LOCK).exists()  # no lock file outlives the run


def test_files_a_run_does_not_write_are_carried_over(tmp_path):
    publish(tmp_path, {**OLD, "heldout.json": "kept"})
    publish(tmp_path, NEW)
    assert (tmp_path / "heldout.json").read_text() == "kept"


@pytest.mark.parametrize("where", ["staging", "before-commit", "after-commit", "tidying"])
def test_kill_9_anywhere_leaves_one_whole_set(tmp_path, where):
    """A child stages and commits the new set and SIGKILLs itself at ``where``; the reader
    sees the old set or the new one, never a mix; the next run cleans up."""
    publish(tmp_path, OLD)
    hook, nth = {  # the call (and which one) at which the child dies
        "staging": ("result_files.write_atomic", 2),
        "before-commit": ("os.replace", len(NEW) + 1),  # after the 3 files' own renames
        "after-commit": ("result_files._fsync_dir", 2),  # the first syncs the staged folder
        "tidying": ("result_files.discard_stale_sets", 2)}[where]
    child = textwrap.dedent(f"""
        import os, signal, sys
        from pathlib import Path
        from ikgym.fitting import files as result_files
        calls = []
        target, nth = {hook!r}, {nth}
        module, name = target.rsplit(".", 1)
        owner = os if module == "os" else result_files
        real = getattr(owner, name)
        def die(*a, **k):
            calls.append(1)
            if len(calls) == nth:
                os.kill(os.getpid(), signal.SIGKILL)
            return real(*a, **k)
        setattr(owner, name, die)
        out = Path(sys.argv[1])
        with result_files.folder_lock(out):
            result_files.stage_set(out, {NEW!r}).commit()
    """)
    run = subprocess.run([sys.executable, "-c", child, str(tmp_path)], timeout=60)
    assert run.returncode == -signal.SIGKILL
    got = seen(tmp_path)
    assert got in (as_bytes(OLD), as_bytes(NEW)), got
    expect = as_bytes(NEW) if where in ("after-commit", "tidying") else as_bytes(OLD)
    assert got == expect
    publish(tmp_path, NEW)  # the next run takes the stale lock and removes the dead set
    assert seen(tmp_path) == as_bytes(NEW)
    assert len(list((tmp_path / RUNS).iterdir())) == 1
    assert not list(tmp_path.glob(f"{CURRENT}.*"))


@pytest.mark.parametrize("error", [OSError(errno.ENOSPC, "No space left on device"),
                                   KeyboardInterrupt()])
def test_full_disk_or_ctrl_c_while_writing_leaves_the_old_set(tmp_path, monkeypatch, error):
    publish(tmp_path, OLD)
    real, calls = result_files.write_atomic, []

    def fail_second(path, data):
        calls.append(path)
        if len(calls) == 2:
            raise error
        return real(path, data)

    monkeypatch.setattr(result_files, "write_atomic", fail_second)
    with pytest.raises(type(error)), folder_lock(tmp_path):
        stage_set(tmp_path, {**NEW, "new.png": b"x"}).commit()
    assert seen(tmp_path) == as_bytes(OLD)
    assert not (tmp_path / "new.png").is_symlink()  # no dangling pointer left behind
    assert len(list((tmp_path / RUNS).iterdir())) == 1


def test_foreign_symlink_or_folder_at_a_result_name_is_refused_before_writing(tmp_path):
    publish(tmp_path, OLD)
    victim = tmp_path / "victim"
    victim.write_text("keep")
    (tmp_path / "b.png").symlink_to(victim)
    (tmp_path / "c.png").mkdir()
    for name in ("b.png", "c.png"):
        with pytest.raises(FileExistsError, match="refusing"):
            stage_set(tmp_path, {**NEW, name: b"x"})
    assert victim.read_text() == "keep" and seen(tmp_path) == as_bytes(OLD)


def test_an_older_layout_of_regular_files_is_taken_over(tmp_path):
    for name, data in OLD.items():
        (tmp_path / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    publish(tmp_path, NEW)
    assert seen(tmp_path) == as_bytes(NEW)
    assert all((tmp_path / n).is_symlink() for n in NEW)


def test_ctrl_c_during_the_switch_says_the_results_were_written(tmp_path, monkeypatch, capsys):
    """SIGINT while the new set is switched in: the set is complete, and the message says so
    (it said "nothing written" after writing everything)."""
    real = result_files.StagedSet.commit

    def commit_with_ctrl_c(self):
        os.kill(os.getpid(), signal.SIGINT)  # held by deferred_sigint until the switch is done
        return real(self)

    monkeypatch.setattr(result_files.StagedSet, "commit", commit_with_ctrl_c)
    code = main(["bench", "--quick", "--methods", "pinv", "--robot", "planar3r", "--out",
                 str(tmp_path)])
    assert code == 130
    assert "written whole" in capsys.readouterr().err
    assert (tmp_path / "leaderboard.json").read_text().startswith("{")
    assert not (tmp_path / LOCK).exists()


def test_a_single_file_writer_updates_the_current_set(tmp_path):
    """``ikgym heldout`` writes heldout.json alone: through the set's name it replaces that
    file of the current set (atomically), and the name stays the set's pointer."""
    publish(tmp_path, {**OLD, "heldout.json": "first"})
    result_files.write_atomic(tmp_path / "heldout.json", "second")
    assert (tmp_path / "heldout.json").read_text() == "second"
    assert (tmp_path / "heldout.json").is_symlink() and seen(tmp_path) == as_bytes(OLD)
    publish(tmp_path, NEW)
    assert (tmp_path / "heldout.json").read_text() == "second"  # carried over
