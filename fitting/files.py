"""Result files: atomic writes (a crashed run never leaves a half-written result behind), output
folders proven writable before any work is done, and one lock per output folder."""

from __future__ import annotations

import contextlib
import json
import os
import stat
import sys
import tempfile
import time
from pathlib import Path

LOCK = ".ikgym.lock"


def _umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _existing_mode(path: Path) -> int | None:
    """The permission bits of the regular file at ``path``, None if nothing is there; anything
    else there (a symlink, directory, device, FIFO, socket) is refused."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a symlink" if stat.S_ISLNK(st.st_mode) else "a directory"
                if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise FileExistsError(f"refusing to replace {str(path)!r}: it is {kind}, not a regular "
                              f"file; remove it or write elsewhere")
    return stat.S_IMODE(st.st_mode)


def write_atomic(path, data: str | bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``.

    Only regular files are written or replaced (FileExistsError for anything else at
    ``path``); a new file gets the permissions the user's umask gives (an existing one keeps
    its own), not mkstemp's 0600.
    """
    path = Path(path)
    mode = _existing_mode(path)
    mode = (0o666 & ~_umask()) if mode is None else mode
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
            f.flush()
            os.fchmod(f.fileno(), mode)
            os.fsync(f.fileno())
        _existing_mode(path)  # still nothing but a regular file there
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def output_folder(out) -> Path:
    """Create ``out`` if needed and prove it writable before any work is done."""
    if str(out).strip() == "":
        raise ValueError("--out is empty; give an output folder")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".probe"):
            pass
    except OSError as err:
        raise OSError(f"output folder {str(out)!r} is not writable ({err.strerror}); "
                      f"pass --out with a writable folder") from None
    return out


class FolderLocked(OSError):
    """Another run holds the lock of this output folder."""


@contextlib.contextmanager
def folder_lock(folder, command: str = "ikgym"):
    """Hold ``<folder>/.ikgym.lock`` for the block: a second run on the same folder is refused
    with a message naming the run that holds it (pid, start time). The lock is an advisory
    ``flock``, so the kernel releases it when its holder dies: a stale lock file of a dead run
    is simply taken over."""
    import fcntl

    path = Path(folder) / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    except OSError as err:
        raise OSError(f"cannot create the lock file {str(path)!r} ({err.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = json.loads(os.pread(fd, 4096, 0) or b"{}")
                who = (f"{holder.get('command', 'another run')} (pid {holder['pid']}, started "
                       f"{holder['started']})")
            except (ValueError, KeyError, TypeError, AttributeError):
                who = "another run"
            raise FolderLocked(f"output folder {str(folder)!r} is in use by {who}; wait for it "
                               f"to finish or pass another --out") from None
        info = {"pid": os.getpid(), "command": command,
                "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "argv": sys.argv}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the flock
