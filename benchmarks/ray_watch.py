"""The watchdog of a local Ray instance: it stops the instance when the process that started it
disappears (``kill -9`` included), instead of leaving Ray's agents alive for a minute or more.

Run by path with the standard library only (``python -I ray_watch.py PARENT MARKER``), as a
child of the process that starts Ray (:mod:`ikgym.benchmarks.ray_local`). Every
:data:`POLL` seconds it records the instance's processes: the parent's children whose command
line holds ``MARKER`` (the instance's own temporary folder, which Ray passes to its GCS server,
raylet, log monitor, dashboard and agents) and all their descendants (workers, which rename
themselves ``ray::...``), each with its start time, so a recycled pid is never touched. When
the parent is gone (this process was re-parented) or on SIGTERM (the parent's normal
shutdown, or a start given up), it kills every recorded process still alive, and any process
born since that holds ``MARKER`` or descends from one of them (an agent the raylet started
just before it was killed is re-parented, not gone), removes the folder ``MARKER`` if the
parent is gone, and exits. Linux only (``/proc``); elsewhere it exits at once.
"""

from __future__ import annotations

import os
import shutil
import signal
import sys
import time

#: s between two looks at the parent and the process table
POLL = 0.2
#: s the final sweep keeps looking for children born during it
SWEEP = 2.0


def processes() -> dict[int, tuple[int, int]]:
    """pid -> (parent pid, start time in clock ticks) of every process now."""
    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()  # after "pid (comm) "
        table[int(name)] = (int(fields[1]), int(fields[19]))
    return table


def cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def instance(parent: int, marker: str, table: dict[int, tuple[int, int]],
             watchdog: int | None = None) -> dict[int, int]:
    """pid -> start time of the instance's processes: every process whose command line holds
    ``marker`` (but the ``parent`` and the ``watchdog``, by default this process), whoever its
    parent is now, and their descendants."""
    watchdog = os.getpid() if watchdog is None else watchdog
    children: dict[int, list[int]] = {}
    for pid, (ppid, _) in table.items():
        children.setdefault(ppid, []).append(pid)
    todo = [p for p in table if p not in (parent, watchdog) and marker in cmdline(p)]
    found: dict[int, int] = {}
    while todo:
        pid = todo.pop()
        if pid not in found and pid in table:
            found[pid] = table[pid][1]
            todo.extend(children.get(pid, []))
    return found


def sweep(known: dict[int, int], seconds: float = SWEEP,
          marker: tuple[int, str] | None = None) -> int:
    """SIGKILL every process of ``known`` (pid -> start time) that is still the same process,
    their children, and (with ``marker`` = (parent, marker)) every process of
    :func:`instance`, until none is left or ``seconds`` pass; returns how many were killed."""
    killed: set[int] = set()
    end = time.monotonic() + seconds
    while True:
        table = processes()
        if marker is not None:
            for pid, start in instance(*marker, table).items():
                known.setdefault(pid, start)
        for pid, (ppid, start) in table.items():  # adopt children born since the last look
            if ppid in known and table.get(ppid, (0, -1))[1] == known[ppid]:
                known.setdefault(pid, start)
        alive = [p for p, start in known.items() if table.get(p, (0, -1))[1] == start
                 and p not in killed]
        for pid in alive:
            try:
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)
            except OSError:
                pass
        if not alive or time.monotonic() > end:
            return len(killed)
        time.sleep(0.05)


def watch(parent: int, marker: str) -> int:
    stopping: list[int] = []
    signal.signal(signal.SIGTERM, lambda sig, _: stopping.append(sig))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    known: dict[int, int] = {}
    while not stopping and os.getppid() == parent:
        known.update(instance(parent, marker, processes()))
        time.sleep(POLL)
    sweep(known, marker=(parent, marker))
    if not stopping and os.path.basename(marker).startswith("ikgym-ray-"):
        shutil.rmtree(marker, ignore_errors=True)  # the parent cannot remove it any more
    return 0


if __name__ == "__main__":
    if not sys.platform.startswith("linux") or len(sys.argv) != 3:
        sys.exit(0)
    sys.exit(watch(int(sys.argv[1]), sys.argv[2]))
