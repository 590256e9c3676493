"""Worker processes that die with their parent and stop at once on Ctrl-C.

:func:`worker_pool` is a ``ProcessPoolExecutor`` whose workers (1) ask the Linux kernel for
SIGKILL when their parent dies (``prctl(PR_SET_PDEATHSIG)``), (2) also watch their parent
(a thread polling ``os.getppid()``, for other systems and for a parent that died before the
prctl), and (3) ignore SIGINT: Ctrl-C reaches the whole foreground process group, and only the
parent should act on it. :func:`stop` cancels the queued work and kills the running workers,
so an interrupted bench ends within a fraction of a second.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

PR_SET_PDEATHSIG = 1
POLL = 0.2  # s: how often a worker checks that its parent is alive


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(POLL)
        if os.getppid() != parent:
            os._exit(1)


def _init_worker(parent: int) -> None:
    """Pool initializer: die with ``parent`` and leave SIGINT to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL))
    if os.getppid() != parent:  # the parent died before the prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="ikgym-parent-watch").start()


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes bound to this one (see the module docstring)."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                               initargs=(os.getpid(),))


def stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued work and kill the workers now (after Ctrl-C or an error)."""
    processes = list(getattr(pool, "_processes", {}).values())  # the executor's own table
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.kill()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(timeout=1.0)


@contextlib.contextmanager
def deferred_sigint():
    """Hold SIGINT while the block runs (writing results), then raise it: files are written
    all or none. Outside the main thread, a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt
