"""Worker processes: as many as the machine has cores (unless forced), dying with their parent,
stopping at once on Ctrl-C.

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

from ..robots import MissingExtra, positive_int

PR_SET_PDEATHSIG = 1
POLL = 0.2  # s: how often a worker checks that its parent is alive


def _parent_gone(parent: int, direct: bool) -> bool:
    if direct:  # forked by the parent: orphans are re-parented
        return os.getppid() != parent
    try:  # started by a fork server: ask after the parent itself
        os.kill(parent, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass
    return False


def _watch_parent(parent: int, direct: bool) -> None:
    while not _parent_gone(parent, direct):
        time.sleep(POLL)
    os._exit(1)


def _init_worker(parent: int) -> None:
    """Pool initializer: die with ``parent`` and leave SIGINT to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):  # forked while the parent held them
        ignored = _FORK_HANDLERS.get(sig) == signal.SIG_IGN  # e.g. SIGHUP under nohup
        signal.signal(sig, signal.SIG_IGN if ignored else signal.SIG_DFL)
    direct = os.getppid() == parent
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL))
    if _parent_gone(parent, direct):  # the parent died before the prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent, direct), daemon=True,
                     name="ikgym-parent-watch").start()


def max_workers() -> int:
    """The cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def check_workers(workers, force: bool = False) -> int:
    """``workers`` (default: up to 2) checked: at most the machine's cores unless ``force``."""
    if workers is None:
        return min(2, max_workers())
    if force:
        return positive_int(workers, "workers", maximum=4096)
    try:
        return positive_int(workers, "workers", maximum=max_workers())
    except ValueError as err:
        if "at most" not in str(err):
            raise
        raise ValueError(f"workers must be at most {max_workers()}, the cores this run has "
                         f"(more processes only compete for them and cost memory), got "
                         f"{workers!r}; pass --force-workers to override") from None


@contextlib.contextmanager
def _held(signals):
    """While the block runs (in the main thread), ``signals`` are recorded instead of acted
    on; yields the list they are recorded in."""
    caught: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return
    previous = {sig: signal.signal(sig, lambda sig, _: caught.append(sig)) for sig in signals}
    try:
        yield caught
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


#: the parent's handlers of the signals a fork holds, as they were (a forked worker reads them)
_FORK_HANDLERS: dict = {}
_FORK_HELD = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class _WorkerPool(ProcessPoolExecutor):
    def submit(self, fn, /, *args, **kwargs):
        # The pool forks its workers here. A signal handler that raises (KeyboardInterrupt,
        # Terminated) inside the interpreter's after-fork hooks is lost ("Exception ignored
        # in: _releaseLock"), and the run would go on: so the signals wait for the fork.
        if threading.current_thread() is threading.main_thread():
            _FORK_HANDLERS.update({sig: signal.getsignal(sig) for sig in _FORK_HELD})
        with _held(_FORK_HELD) as caught:
            future = super().submit(fn, *args, **kwargs)
        for sig in dict.fromkeys(caught):
            signal.raise_signal(sig)
        return future


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes bound to this one (see the module docstring)."""
    return _WorkerPool(max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),))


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


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived: raised like KeyboardInterrupt, so every ``finally`` (folder
    locks, temporary files, workers) runs before the process exits."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: the signals :func:`terminate_cleanly`'s handlers received, in order. A handler's exception
#: raised while a library runs a C callback is dropped there (Python's "Exception ignored in":
#: scipy's Sobol set-up, llvmlite's cache notice), and the run would go on to write its
#: results: :func:`raise_received` raises it again where the run checks.
_RECEIVED: list[int] = []


def _exception(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def raise_received() -> None:
    """Raise what the first signal received should have raised (the run's checkpoints: each
    finished unit, and before results are written)."""
    if _RECEIVED:
        raise _exception(_RECEIVED[0])


@contextlib.contextmanager
def terminate_cleanly():
    """While the block runs (in the main thread), SIGTERM and SIGHUP raise :class:`Terminated`
    instead of ending the process at once (their default), so ``finally`` blocks run, and
    SIGINT raises KeyboardInterrupt; each is recorded for :func:`raise_received`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def received(signum, _frame):
        _RECEIVED.append(signum)
        raise _exception(signum)

    # a dropped signal's exception is not printed (raise_received acts on it): libraries
    # drop it through sys.unraisablehook, and Cython first prints it through sys.excepthook
    hooks = sys.unraisablehook, sys.excepthook
    signals = (KeyboardInterrupt, Terminated)

    def unraisable(info):
        if not isinstance(info.exc_value, signals):
            hooks[0](info)

    def excepthook(kind, value, tb):
        if not isinstance(value, signals):
            hooks[1](kind, value, tb)

    held = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    _RECEIVED.clear()
    previous = {sig: signal.signal(sig, received) for sig in held}
    sys.unraisablehook, sys.excepthook = unraisable, excepthook
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        sys.unraisablehook, sys.excepthook = hooks
        _RECEIVED.clear()


@contextlib.contextmanager
def deferred_sigint(raises: type[BaseException] = KeyboardInterrupt):
    """Hold SIGINT and SIGTERM while the block runs (writing results), then act on them: the
    files are written all or none; ``raises`` is what a held SIGINT raises after the block.
    Outside the main thread, a no-op."""
    raise_received()  # a signal a library dropped: nothing is written
    with _held((signal.SIGINT, signal.SIGTERM)) as caught:
        yield
    if signal.SIGTERM in caught:
        signal.raise_signal(signal.SIGTERM)  # now with its own handler
    if caught:
        raise raises


def run_units(runner, jobs: list, progress: bool, desc: str, tolerate=()) -> list:
    """The results of ``jobs`` ((fn, args) each), in order. A job whose index is in ``tolerate``
    (an agent's) that fails with ValueError or MissingExtra (its policy does not load) has that
    error as its result; any other failure is raised."""
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    futures = {runner.submit(fn, *args): i for i, (fn, args) in enumerate(jobs)}
    out: list = [None] * len(jobs)
    for fut in tqdm(as_completed(futures), total=len(futures), desc=desc, disable=not progress):
        i = futures[fut]
        try:
            out[i] = fut.result()
        except (ValueError, MissingExtra) as err:
            if i not in tolerate:
                raise
            out[i] = err
        raise_received()
    return out
