"""Where the units of a sweep run: a local process pool (default) or a Ray cluster.

``make_executor("local" | "ray", workers, address)`` gives a context manager with ``submit(fn,
*args) -> concurrent.futures.Future`` and ``map(fn, iterable_of_args) -> list`` (in order), so a
sweep is written once and runs on either. ``fn`` must be a module-level function (both pickle
it by reference) and its arguments plain, picklable values.

* ``local``: :class:`concurrent.futures.ProcessPoolExecutor` with ``workers`` processes; needs no
  extra.
* ``ray``: each unit is a Ray task of one CPU (Ray's ``ObjectRef.future()`` is a concurrent
  future, so callers' ``as_completed`` loops are unchanged). Without ``address`` a local Ray
  instance of ``workers`` CPUs is started for the sweep and shut down after it; with
  ``address`` (``auto``, ``host:port`` or ``ray://host:port``) the sweep joins a running
  cluster (``ray start --head`` on the head node, ``ray start --address=<head>:6379`` on the
  others). An address that does not answer within :data:`PROBE_TIMEOUT` seconds, or answers
  but not as a gRPC server (Ray's GCS and Ray Client are; checked with an HTTP/2 preface), is
  a ConnectionError that says so, never a hang. Every other Ray wait is bounded too (see
  :class:`RayExecutor`). Needs the ``scale`` extra.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import socket
import tempfile
import threading
import time
from concurrent.futures import Future
from pathlib import Path

from ..robots import require_extra
from ..robots.validation import positive_int, printable, shown
from .pool import stop, worker_pool
from .ray_local import (
    MAX_SECONDS,
    Lifetime,
    LocalRay,
    address_space_limit,
    bounded,
    object_store_bytes,
    seconds_from_env,
)

EXECUTORS = ("local", "ray")
#: seconds to wait for a Ray address to answer
PROBE_TIMEOUT = 3.0


def default_workers() -> int:
    return min(2, os.cpu_count() or 1)


class LocalExecutor:
    """A process pool of ``workers`` processes bound to this one (:func:`pool.worker_pool`:
    they die with it, and ignore Ctrl-C, which the parent handles)."""

    kind = "local"

    def __init__(self, workers: int | None = None):
        self.workers = workers or default_workers()
        self.pool = worker_pool(self.workers)

    def stop(self) -> None:
        """Cancel queued work and kill the workers now (after Ctrl-C or an error)."""
        stop(self.pool)

    def close(self) -> None:
        self.pool.shutdown(wait=True)

    def submit(self, fn, *args) -> Future:
        return self.pool.submit(fn, *args)

    def map(self, fn, arguments) -> list:
        return [f.result() for f in [self.submit(fn, *a) for a in arguments]]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop() if exc[0] is not None else self.close()


#: where ``ray start`` records the address of the cluster it started (Ray's default temp dir)
CURRENT_CLUSTER = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"


def resolve(address: str) -> str | None:
    """``auto`` as Ray resolves it: $RAY_ADDRESS, else the last cluster ``ray start`` started
    on this machine; None if there is none (then Ray itself fails at once)."""
    if address != "auto":
        return address
    if os.environ.get("RAY_ADDRESS"):
        return os.environ["RAY_ADDRESS"]
    try:
        return CURRENT_CLUSTER.read_text().strip() or None
    except OSError:
        return None


#: a host: a name or IPv4 address in ASCII letters, digits, '-', '_' and '.' (RFC 1123), or an
#: IPv6 address in brackets; a port: 1 to 5 ASCII digits. Written out, not \d or str.isdigit,
#: which take any Unicode digit (int("６３７９") is 6379)
_HOST = re.compile(r"[A-Za-z0-9_](?:[A-Za-z0-9_.-]{0,252})|\[[0-9A-Fa-f:.]{2,45}\]")
_PORT = re.compile(r"[0-9]{1,5}")


def host_port(address: str) -> tuple[str, int]:
    """``host:port`` or ``ray://host:port`` as (host, port), ASCII only, port in [1, 65535];
    ValueError otherwise, naming the part to change (an IPv6 host is written in brackets,
    ``[::1]:6379``)."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    quoted = printable(address, 80)
    if not sep:
        raise ValueError(f"Ray address {quoted} must be auto, host:port or ray://host:port "
                         f"(e.g. 127.0.0.1:6379)")
    if not _PORT.fullmatch(port) or not 1 <= int(port) <= 65535:
        raise ValueError(f"Ray address {quoted}: the port {printable(port, 20)} must be a number "
                         f"in [1, 65535] in ASCII digits 0-9 (e.g. 127.0.0.1:6379)")
    if not _HOST.fullmatch(host):
        raise ValueError(f"Ray address {quoted}: the host {printable(host, 60)} must be a name or "
                         f"IPv4 address in ASCII letters, digits, '-', '_' and '.' (an IPv6 "
                         f"address in brackets, [::1]); write an internationalised name in "
                         f"punycode (xn--...)")
    return host.removeprefix("[").removesuffix("]"), int(port)


def probe(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """Raise ConnectionError unless the Ray address answers (TCP) within ``timeout`` s.

    ``auto`` is resolved first (:func:`resolve`): a cluster file left by a head that has since
    stopped would otherwise make Ray retry for minutes.
    """
    resolved = resolve(address)
    if resolved is None or resolved == "auto":
        return
    if resolved != address:
        try:
            probe(resolved, timeout)
        except ConnectionError as err:
            raise ConnectionError(f"Ray address 'auto' (= {resolved}) does not answer: "
                                  f"{err}") from None  # resolved is checked ASCII by now
        except ValueError as err:
            raise ValueError(f"Ray address 'auto' resolves to {printable(resolved, 80)} "
                             f"($RAY_ADDRESS, else {CURRENT_CLUSTER}): {err}") from None
        return
    host, port = host_port(address)
    try:
        conn = socket.create_connection((host, port), timeout=timeout)
    except OSError as err:
        raise ConnectionError(
            f"Ray address {address!r} does not answer within {timeout:g} s ({err}); start a "
            f"cluster with `ray start --head` (then --address auto), or use --executor local"
        ) from None
    with conn:
        try:
            speaks = _speaks_grpc(conn, timeout)
        except OSError:  # silent until the timeout, or reset
            speaks = False
    if not speaks:
        raise ConnectionError(
            f"Ray address {address!r} answers, but not as Ray (no gRPC/HTTP-2 reply within "
            f"{timeout:g} s); give the address of a Ray head (`ray start --head` prints it)")


#: the HTTP/2 client connection preface and an empty SETTINGS frame (RFC 9113, 3.4 and 6.5)
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"


def _speaks_grpc(conn: socket.socket, timeout: float) -> bool:
    """Whether the server on ``conn`` answers an HTTP/2 preface with a SETTINGS frame, as the
    gRPC servers of Ray's GCS and Ray Client do (a plain TCP or HTTP/1 server does not)."""
    conn.settimeout(timeout)
    conn.sendall(_H2_PREFACE)
    head = b""
    while len(head) < 9:
        chunk = conn.recv(9 - len(head))
        if not chunk:
            return False
        head += chunk
    return head[3] == 0x04  # frame type SETTINGS


#: s a sweep waits for one of its Ray tasks to finish ($IKGYM_RAY_TIMEOUT overrides it): a
#: day, since one task of ``ikgym tune`` runs a worker's whole share of the trials
TASK_TIMEOUT = 86400.0
#: s to start (or join) a Ray instance, and to shut it down ($IKGYM_RAY_START_TIMEOUT)
START_TIMEOUT = 120.0
#: s between two looks at the tasks in flight
WAIT_POLL = 0.5


def _task_name(fn, args) -> str:
    text = ", ".join(repr(a) for a in args)
    return f"{fn.__name__}({text[:80] + '...' if len(text) > 80 else text})"


class RayExecutor:
    """Ray tasks of one CPU each, on a local instance or a running cluster.

    Every Ray call is bounded: starting or joining (``ray.init`` and the first
    ``cluster_resources``) and shutting down take at most ``start_timeout`` s; a sweep whose
    tasks in flight see none finish within ``timeout`` s fails the oldest of them with a
    TimeoutError that names it, and what was started is stopped. A local instance is sized
    for ``ulimit -v`` (:func:`ray_local.object_store_bytes`) and dies with this process, even
    by ``kill -9`` (:class:`ray_local.LocalRay`).
    """

    kind = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None,
                 timeout: float | None = None, start_timeout: float | None = None):
        self.ray = require_extra("scale", "ray")
        for value in (timeout, start_timeout):
            if value is not None and not 0 < value <= MAX_SECONDS:
                raise ValueError(f"Ray timeouts must be in (0, {MAX_SECONDS}] s, got {value!r}")
        self.timeout = timeout or seconds_from_env("IKGYM_RAY_TIMEOUT", TASK_TIMEOUT)
        self.start_timeout = start_timeout or seconds_from_env("IKGYM_RAY_START_TIMEOUT",
                                                               START_TIMEOUT)
        if address is not None:
            probe(address)
        self.owns = not self.ray.is_initialized()
        self.local: LocalRay | None = None
        self._pending: dict = {}  # ObjectRef -> (Future, task name)
        self._lock = threading.Condition()
        self._closed = False
        self.lifetime: Lifetime | None = None
        if self.owns:
            kwargs: dict = {"include_dashboard": False, "log_to_driver": False,
                            "configure_logging": False}
            if address is None:  # "local": a new instance, even if a cluster is running
                store = object_store_bytes()
                kwargs.update(num_cpus=workers or default_workers(),
                              _node_ip_address="127.0.0.1")
                if store is not None:
                    kwargs["object_store_memory"] = store
                self.local = LocalRay()
                kwargs["_temp_dir"] = self.local.folder
            try:
                self.lifetime = Lifetime(lambda: self._init(address or "local", kwargs),
                                         self.ray.shutdown, self.start_timeout, "starting Ray")
            except TimeoutError:
                self._abandon()
                limit = address_space_limit()
                raise TimeoutError(
                    ("a local Ray instance did not start" if address is None
                     else f"joining the Ray cluster at {address!r} did not finish")
                    + f" within {self.start_timeout:g} s"
                    + (f" (address space limited to {limit / 2**30:.2f} GiB by ulimit -v)"
                       if limit is not None else "")
                    + "; stopped it; set IKGYM_RAY_START_TIMEOUT to wait longer, or use "
                    "--executor local") from None
            except ConnectionError as err:
                self._abandon()
                raise ConnectionError(f"cannot join the Ray cluster at {address!r} ({err}); "
                                      f"start one with `ray start --head`") from None
            except BaseException:
                self._abandon()
                raise
        try:
            resources = bounded(self.ray.cluster_resources, self.start_timeout,
                                "asking Ray for its resources")
        except BaseException:
            self.stop()
            raise
        self.workers = int(resources.get("CPU", 1))
        self._remote: dict = {}
        self._waiter = threading.Thread(target=self._wait_loop, daemon=True,
                                        name="ikgym-ray-wait")
        self._waiter.start()

    def _init(self, address: str, kwargs: dict) -> None:
        """ray.init, without Ray's warning that a thread other than the main one sets no
        SIGTERM handler (ikgym's commands handle their signals themselves)."""
        log = logging.getLogger("ray._private.worker")
        level = log.level
        log.setLevel(logging.ERROR)
        try:
            self.ray.init(address=address, **kwargs)
        finally:
            log.setLevel(level)

    def _abandon(self) -> None:
        """After a failed start: stop what was started (the watchdog sweeps the instance)."""
        if self.local is not None:
            self.local.stop()
            self.local = None

    def submit(self, fn, *args) -> Future:
        if fn not in self._remote:
            self._remote[fn] = self.ray.remote(num_cpus=1, max_retries=0)(fn)
        future: Future = Future()
        future.set_running_or_notify_cancel()
        ref = self._remote[fn].remote(*args)
        with self._lock:
            self._pending[ref] = (future, _task_name(fn, args))
            self._lock.notify()
        return future

    def _wait_loop(self) -> None:
        """Hand finished tasks to their futures; fail the oldest when none finishes within
        the timeout (its worker is killed)."""
        last = time.monotonic()
        while True:
            with self._lock:
                while not self._pending and not self._closed:
                    self._lock.wait()
                    last = time.monotonic()
                if self._closed:
                    return
                refs = list(self._pending)
            try:
                ready, _ = self.ray.wait(refs, num_returns=1, timeout=WAIT_POLL)
            except Exception:  # the instance went away under us (stop, shutdown)
                ready = []
                if self._closed:
                    return
            for ref in ready:
                with self._lock:
                    entry = self._pending.pop(ref, None)
                if entry is None:  # stopped meanwhile
                    continue
                try:  # a task's exception is raised by ray.get as its own type
                    entry[0].set_result(self.ray.get(ref, timeout=self.timeout))
                except Exception as err:
                    entry[0].set_exception(err)
                last = time.monotonic()
            if not ready and time.monotonic() - last > self.timeout:
                with self._lock:
                    if not self._pending:
                        continue
                    ref = next(iter(self._pending))
                    future, name = self._pending.pop(ref)
                with contextlib.suppress(Exception):
                    self.ray.cancel(ref, force=True)
                future.set_exception(TimeoutError(
                    f"Ray task {name} did not return within {self.timeout:g} s (no task of the "
                    f"sweep finished in that time); stopped it; set IKGYM_RAY_TIMEOUT to wait "
                    f"longer"))
                last = time.monotonic()

    def map(self, fn, arguments) -> list:
        return [f.result() for f in [self.submit(fn, *a) for a in arguments]]

    def __enter__(self):
        return self

    def stop(self) -> None:
        """Cancel the tasks in flight and stop what this executor started."""
        with self._lock:
            pending, self._pending = dict(self._pending), {}
        for ref, (future, _) in pending.items():
            with contextlib.suppress(Exception):
                self.ray.cancel(ref, force=True)
            if not future.done():
                future.set_exception(RuntimeError("the Ray executor was stopped"))
        self.close()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        if self.owns and self.lifetime is not None:
            self.lifetime.close()  # at most start_timeout; the watchdog sweeps what is left
            self.lifetime = None
        self._abandon()

    def __exit__(self, *exc):
        self.stop() if exc[0] is not None else self.close()


def make_executor(kind: str = "local", workers: int | None = None,
                  address: str | None = None):
    """A :class:`LocalExecutor` or :class:`RayExecutor` (see the module docstring)."""
    if kind not in EXECUTORS:
        raise ValueError(f"unknown executor {kind!r}; choose one of {', '.join(EXECUTORS)}")
    if workers is not None:
        try:
            workers = positive_int(workers, "workers")
        except ValueError:  # one message for 0, 2.5, nan, inf and "2"
            raise ValueError(f"workers must be a positive integer, got {shown(workers)}") from None
    if kind == "local":
        if address is not None:
            raise ValueError("--address applies to --executor ray only")
        return LocalExecutor(workers)
    return RayExecutor(workers, address)
