"""A local Ray instance that ikgym starts: sized for the address-space limit, started within a
bounded time, and stopped with its parent.

* :func:`object_store_bytes`: Ray maps its whole object store (by default 30 % of the memory)
  into every worker, so under ``ulimit -v`` a worker's ``mmap`` fails and the start hangs
  (400 s at 8 GB). With a finite ``RLIMIT_AS`` the store is sized to a quarter of it; below
  :data:`MIN_ADDRESS_SPACE` the start is refused in one line that names the limit.
* :class:`LocalRay`: the instance's own temporary folder and the watchdog
  (:mod:`ikgym.benchmarks.ray_watch`) that kills the instance's processes when this process
  disappears, ``kill -9`` included, and after a normal shutdown.
* :class:`Lifetime`: ``ray.init`` and, later, ``ray.shutdown`` run in one thread of their own
  that lives in between, each waited for at most a timeout; :func:`bounded` does the same for
  one call. So no Ray call ikgym makes waits without a bound.
* :func:`seconds_from_env`: the bounds themselves, overridable by environment variables.
"""

from __future__ import annotations

import contextlib
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

#: below this address-space limit a local Ray instance cannot run ikgym's tasks [bytes]
MIN_ADDRESS_SPACE = 4 * 2**30
#: s the watchdog gets to sweep after a normal shutdown
WATCHDOG_EXIT = 10.0
MAX_SECONDS = 7 * 86400
#: the longest temporary folder a local instance is put in: Ray adds about 66 bytes
#: (``/ikgym-ray-*/session_<date>_<pid>/sockets/plasma_store``) and a socket path may hold 107
MAX_BASE = 32


def seconds_from_env(name: str, default: float) -> float:
    """``$name`` as a plain decimal number of seconds in [1, 604800], else ``default``."""
    text = os.environ.get(name)
    if text is None or not text.strip():
        return default
    if not re.fullmatch(r"[0-9]+(\.[0-9]*)?", text.strip()) or not (
            1 <= float(text) <= MAX_SECONDS):
        raise ValueError(f"{name}={text!r} must be a number of seconds in [1, {MAX_SECONDS}]")
    return float(text)


def address_space_limit() -> int | None:
    """The soft ``RLIMIT_AS`` of this process in bytes (``ulimit -v`` KiB x 1024), None if
    unlimited."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else soft


def object_store_bytes(limit: int | None = None) -> int | None:
    """The object store for a local instance under the address-space limit ``limit`` (default:
    this process's): None (Ray's own default) without a limit, a quarter of it with one;
    ValueError below :data:`MIN_ADDRESS_SPACE`."""
    limit = address_space_limit() if limit is None else limit
    if limit is None:
        return None
    if limit < MIN_ADDRESS_SPACE:
        raise ValueError(
            f"a local Ray instance needs an address space of at least "
            f"{MIN_ADDRESS_SPACE / 2**30:g} GiB, but this process is limited to "
            f"{limit / 2**30:.2f} GiB (RLIMIT_AS, `ulimit -v {limit // 1024}`); raise it "
            f"(`ulimit -v unlimited`) or use --executor local")
    return limit // 4


def bounded(call, seconds: float, what: str):
    """``call()`` in a daemon thread; its result, its exception, or TimeoutError after
    ``seconds`` (the thread is left behind: the caller stops what it started)."""
    box: dict = {}

    def run():
        try:
            box["value"] = call()
        except BaseException as err:  # handed to the caller
            box["error"] = err

    thread = threading.Thread(target=run, daemon=True, name=f"ikgym-{what}")
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        raise TimeoutError(f"{what} did not finish within {seconds:g} s")
    if "error" in box:
        raise box["error"]
    return box.get("value")


class Lifetime:
    """``start()`` now and ``stop()`` at :meth:`close`, both in one thread that lives in
    between, each waited for at most ``seconds`` (TimeoutError names ``what``).

    One thread, not two calls of :func:`bounded`: Ray asks the kernel to kill its GCS server
    and raylet when the thread that started them ends (``PR_SET_PDEATHSIG`` follows the thread,
    not the process), so the starting thread must live as long as the instance.
    """

    def __init__(self, start, stop, seconds: float, what: str):
        self.seconds, self.what = seconds, what
        self._started, self._closing, self._done = (threading.Event() for _ in range(3))
        self._error: list[BaseException] = []
        threading.Thread(target=self._run, args=(start, stop), daemon=True,
                         name=f"ikgym-{what}").start()
        if not self._started.wait(seconds):
            raise TimeoutError(f"{what} did not finish within {seconds:g} s")
        if self._error:
            raise self._error[0]

    def _run(self, start, stop) -> None:
        try:
            start()
        except BaseException as err:  # handed to the caller
            self._error.append(err)
            self._started.set()
            self._done.set()
            return
        self._started.set()
        self._closing.wait()
        try:
            stop()
        finally:
            self._done.set()

    def close(self) -> bool:
        """Run ``stop()``; whether it finished within the timeout."""
        self._closing.set()
        return self._done.wait(self.seconds)


class LocalRay:
    """The temporary folder of one local instance (Ray's ``_temp_dir``) and its watchdog."""

    def __init__(self):
        base = tempfile.gettempdir()
        if len(base) > MAX_BASE and os.access("/tmp", os.W_OK):
            base = "/tmp"  # Ray's socket paths inside it must stay within 107 bytes
        self.folder = tempfile.mkdtemp(prefix="ikgym-ray-", dir=base)
        script = Path(__file__).with_name("ray_watch.py")
        self.watchdog = subprocess.Popen(
            [sys.executable, "-I", str(script), str(os.getpid()), self.folder],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True)

    def stop(self) -> None:
        """Let the watchdog kill what is left of the instance, then remove its folder."""
        with contextlib.suppress(OSError):
            self.watchdog.terminate()
        try:
            self.watchdog.wait(WATCHDOG_EXIT)
        except subprocess.TimeoutExpired:
            self.watchdog.kill()
            self.watchdog.wait()
        shutil.rmtree(self.folder, ignore_errors=True)
