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
  a ConnectionError that says so, never a hang. Needs the ``scale`` extra.
"""

from __future__ import annotations

import os
import socket
import tempfile
from concurrent.futures import Future
from pathlib import Path

from ..robots import require_extra
from .pool import stop, worker_pool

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
                                  f"{err}") from None
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ValueError(f"Ray address {address!r} must be auto, host:port or ray://host:port "
                         f"(e.g. 127.0.0.1:6379)")
    try:
        conn = socket.create_connection((host, int(port)), timeout=timeout)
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


class RayExecutor:
    """Ray tasks of one CPU each, on a local instance or a running cluster."""

    kind = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        self.ray = require_extra("scale", "ray")
        if address is not None:
            probe(address)
        self.owns = not self.ray.is_initialized()
        if self.owns:
            kwargs: dict[str, bool | int] = {"include_dashboard": False, "log_to_driver": False,
                      "configure_logging": False}
            if address is None:  # "local": a new instance, even if a cluster is running
                kwargs["num_cpus"] = workers or default_workers()
            try:
                self.ray.init(address=address or "local", **kwargs)
            except ConnectionError as err:
                raise ConnectionError(f"cannot join the Ray cluster at {address!r} ({err}); "
                                      f"start one with `ray start --head`") from None
        self.workers = int(self.ray.cluster_resources().get("CPU", 1))
        self._remote: dict = {}

    def submit(self, fn, *args) -> Future:
        if fn not in self._remote:
            self._remote[fn] = self.ray.remote(num_cpus=1, max_retries=0)(fn)
        return self._remote[fn].remote(*args).future()

    def map(self, fn, arguments) -> list:
        return [f.result() for f in [self.submit(fn, *a) for a in arguments]]

    def __enter__(self):
        return self

    def stop(self) -> None:
        self.close()

    def close(self) -> None:
        if self.owns:
            self.ray.shutdown()

    def __exit__(self, *exc):
        self.close()


def make_executor(kind: str = "local", workers: int | None = None,
                  address: str | None = None):
    """A :class:`LocalExecutor` or :class:`RayExecutor` (see the module docstring)."""
    if kind not in EXECUTORS:
        raise ValueError(f"unknown executor {kind!r}; choose one of {', '.join(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers
                                or workers < 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if kind == "local":
        if address is not None:
            raise ValueError("--address applies to --executor ray only")
        return LocalExecutor(workers)
    return RayExecutor(workers, address)
