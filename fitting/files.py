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

from ..robots.validation import printable, read_bounded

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
    ``path``; a name of a result set, see :func:`stage_set`, updates that file of the current
    set); a new file gets the permissions the user's umask gives (an existing one keeps
    its own), not mkstemp's 0600.
    """
    path = Path(path)
    if path.is_symlink() and os.readlink(path) == _pointer(path.name):
        # a name of a result set (stage_set): a single-file writer updates the current set
        path = path.parent / CURRENT / path.name
        path = Path(os.path.realpath(path.parent)) / path.name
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
    is simply taken over. The holder removes the file when it is done (a lock file that
    another run unlinked under it is dropped and taken anew)."""
    import fcntl

    path = Path(folder) / LOCK
    for _ in range(10):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
        except OSError as err:
            raise OSError(f"cannot create the lock file {str(path)!r} "
                          f"({err.strerror})") from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:  # never write through it
            os.close(fd)
            kind = "a hard link to another file" if stat.S_ISREG(st.st_mode) else \
                "not a regular file"
            raise FolderLocked(f"refusing to use the lock file {printable(str(path))}: it is "
                               f"{kind}; remove it") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = json.loads(os.pread(fd, 4096, 0) or b"{}")
                who = (f"{printable(holder.get('command', 'another run'))} (pid "
                       f"{int(holder['pid'])}, started {printable(holder['started'])})")
            except (ValueError, KeyError, TypeError, AttributeError):
                who = "another run"
            os.close(fd)
            raise FolderLocked(f"output folder {printable(folder)} is in use by {who}; wait for "
                               f"it to finish or pass another --out") from None
        try:
            same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # its holder removed it as we opened it: take the new one
    else:
        raise FolderLocked(f"output folder {printable(folder)}: its lock file keeps changing; "
                           f"another run is starting there, pass another --out")
    try:
        info = {"pid": os.getpid(), "command": command,
                "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "argv": sys.argv}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        yield path
    finally:
        with contextlib.suppress(OSError):
            path.unlink()  # still ours: we hold the flock
        os.close(fd)  # releases the flock


#: a result set lives in ``<out>/.ikgym-runs/<run>/``; ``<out>/.ikgym-current`` points at one
RUNS, CURRENT = ".ikgym-runs", ".ikgym-current"


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _pointer(name: str) -> str:
    return os.path.join(CURRENT, name)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C after a command kept something: ``str(err)`` says exactly what."""


class InterruptedAfterWriting(Interrupted):
    """Ctrl-C arrived while a complete result set was being switched in: it was written."""

    def __str__(self) -> str:
        return "its results were written whole"


class StagedSet:
    """A complete result set written into a fresh folder, not yet visible: :meth:`commit`
    switches ``<out>/.ikgym-current`` to it with one rename (see :func:`stage_set`)."""

    def __init__(self, out: Path, folder: Path, legacy: list[str]):
        self.out, self.folder, self._legacy = out, folder, legacy

    def commit(self) -> Path:
        """Switch to this set (one atomic rename: readers see the old set or the new, whole),
        then tidy: older set folders go, regular files of the older layout become pointers."""
        out, current = self.out, self.out / CURRENT
        tmp = out / f"{CURRENT}.{os.getpid()}"
        tmp.unlink(missing_ok=True)
        os.symlink(os.path.join(RUNS, self.folder.name), tmp)
        os.replace(tmp, current)  # the commit point
        _fsync_dir(out)
        for name in self._legacy:  # once, when a folder of the older layout is first reused
            link = out / f".{name}.{os.getpid()}.link"
            link.unlink(missing_ok=True)
            os.symlink(_pointer(name), link)
            os.replace(link, out / name)
        discard_stale_sets(out, keep=self.folder.name)
        return self.folder

def _rmtree(folder: Path) -> None:
    import shutil

    shutil.rmtree(folder, ignore_errors=True)


def discard_stale_sets(out, keep: str | None = None) -> list[str]:
    """Remove the set folders under ``<out>/.ikgym-runs`` that ``.ikgym-current`` does not point
    at (a run killed before its commit leaves one); returns their names. Call under the lock."""
    out = Path(out)
    runs, current = out / RUNS, out / CURRENT
    if not runs.is_dir():
        return []
    live = {keep, Path(os.readlink(current)).name if current.is_symlink() else None}
    stale = [p for p in runs.iterdir() if p.name not in live]
    for p in stale:
        if p.is_dir() and not p.is_symlink():
            _rmtree(p)
        else:
            p.unlink(missing_ok=True)
    for p in out.glob(f"{CURRENT}.*"):
        p.unlink(missing_ok=True)
    return [p.name for p in stale]


def stage_set(out, files: dict[str, str | bytes]) -> StagedSet:
    """Write ``files`` (plain name -> text or bytes) as one result set, all or nothing.

    The files go into a new folder ``<out>/.ikgym-runs/<run>/`` (each fsynced); files of the
    current set that this run does not produce are carried over (hard links), so the set stays
    complete; every ``<out>/<name>`` is a symlink ``.ikgym-current/<name>``. Nothing a reader
    sees changes until :meth:`StagedSet.commit` renames one pointer: a run killed (even with
    SIGKILL) or out of disk before it leaves the previous set whole, and its folder is removed
    by the next run. Targets that are neither missing, a regular file nor that pointer (a
    foreign symlink, a directory, a FIFO) are refused before anything is written. Call it under
    :func:`folder_lock`.
    """
    out = Path(out)
    legacy = []
    for name in files:
        if not name or "/" in name or "\\" in name or name.startswith(".") or len(name) > 200:
            raise ValueError(f"result file name {name!r} must be a plain file name")
        path = out / name
        if path.is_symlink() and os.readlink(path) == _pointer(name):
            continue
        if _existing_mode(path) is not None:  # refuses symlinks elsewhere, folders, FIFOs
            legacy.append(name)
    runs = out / RUNS
    runs.mkdir(exist_ok=True)
    if runs.is_symlink() or not runs.is_dir():
        raise FileExistsError(f"refusing to use {str(runs)!r}: it is not a folder")
    discard_stale_sets(out)
    folder = Path(tempfile.mkdtemp(dir=runs, prefix=time.strftime("%Y%m%dT%H%M%S-")))
    os.chmod(folder, 0o777 & ~_umask())
    made: list[Path] = []
    try:
        for name, data in files.items():
            write_atomic(folder / name, data)
        current = out / CURRENT
        if current.is_symlink():
            for old in (out / os.readlink(current)).iterdir():
                if old.name not in files and old.is_file() and not old.is_symlink():
                    os.link(old, folder / old.name)
        _fsync_dir(folder)
        for name in files:  # pointers for new names (dangling until the commit: not yet there)
            path = out / name
            if not path.is_symlink() and name not in legacy:
                os.symlink(_pointer(name), path)
                made.append(path)
    except BaseException:
        for path in made:
            path.unlink(missing_ok=True)
        _rmtree(folder)
        raise
    return StagedSet(out, folder, legacy)


def under(out, name: str, what: str) -> Path:
    """The file ``name`` inside the output folder ``out`` (a name relative to it, or a path that
    resolves inside it); ValueError for an empty name, control characters, or a path that
    leaves ``out`` (``../x``, ``/etc/x``, a symlinked folder pointing away).

    >>> under("results", "maps/h.json", "--save").as_posix()
    'results/maps/h.json'
    >>> under("results", "../h.json", "--save")
    Traceback (most recent call last):
    ...
    ValueError: --save '../h.json' leaves the output folder 'results'; give a name inside it ...
    """
    if not str(name).strip() or any(ord(c) < 32 or ord(c) == 127 for c in str(name)):
        raise ValueError(f"{what} {printable(name)} is not a file name; give one such as h.json")
    path = Path(name) if Path(name).is_absolute() else Path(out) / name
    root = Path(out).resolve()
    target = path.parent.resolve() / path.name
    if ".." in Path(name).parts or not target.is_relative_to(root) or target == root:
        raise ValueError(f"{what} {printable(name)} leaves the output folder {printable(out)}; "
                         f"give a name inside it (or another --out)")
    return path


# -- files a user hands in: read once (read_bounded), bounded before parsing --------------------
#: bounds every loader applies before and while parsing a JSON file a user hands in
MAX_JSON_DEPTH, MAX_JSON_ITEMS = 32, 1 << 22


def json_depth(data: bytes) -> int:
    """The nesting depth of the JSON text ``data`` (brackets outside strings), found without
    parsing it: a file nested 10^5 deep is refused before it reaches the parser's recursion.

    >>> json_depth(b'{"a": [1, {"b": "[["}]}')
    3
    """
    depth = worst = 0
    in_string = escaped = False
    for byte in data:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):  # [ {
            depth += 1
            worst = max(worst, depth)
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return worst


#: most digits of an integer in a JSON file (Python refuses to convert more than 4300)
MAX_INT_DIGITS = 4300


def parse_json(data: bytes, what: str, depth: int = MAX_JSON_DEPTH,
               items: int = MAX_JSON_ITEMS):
    """JSON ``data`` of a file a user handed in: nesting at most ``depth`` (checked before
    parsing), at most ``items`` values in all, strict JSON (no NaN or Infinity); a ValueError
    naming ``what`` otherwise."""
    if json_depth(data) > depth:
        raise ValueError(f"{what} is nested deeper than {depth} levels")

    def constant(name):
        raise ValueError(f"{what} holds {name}, which is not JSON")

    def integer(text):  # within Python's own limit on the digits it converts (4300)
        if len(text.lstrip("-")) > MAX_INT_DIGITS:
            raise ValueError(f"{what} holds an integer of {len(text)} digits, more than "
                             f"{MAX_INT_DIGITS}")
        return int(text)

    try:
        value = json.loads(data, parse_constant=constant, parse_int=integer)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
        raise ValueError(f"{what} is not JSON ({' '.join(str(err).split())})") from None
    count, stack = 0, [value]
    while stack:
        v = stack.pop()
        count += 1
        if count > items:
            raise ValueError(f"{what} holds more than {items} values")
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)
    return value


def load_json(path, what: str, limit: int = 1 << 26, **bounds):
    """:func:`read_bounded` then :func:`parse_json`: a JSON file a user hands in."""
    return parse_json(read_bounded(path, limit, what), what, **bounds)
