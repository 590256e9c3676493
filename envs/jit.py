"""Where and when the env kernels compile: numba's cache location and the cold-start notice.

Only the entry kernels (the functions the env calls from Python, :func:`entry`) are cached;
the robot and inverse kernels they call are compiled into them and cached with them. numba
keeps the cache beside the package (``__pycache__``) or in the user's cache folder; where
neither is writable (a read-only install and a read-only HOME) the kernels go to a private
temporary folder, with one warning, or, where that fails too, compile in every process.
The first call of an entry kernel that has to compile prints one line on stderr.

The entry kernels release the GIL: :func:`run_rows` steps a large batch as blocks of rows on
``NUMBA_NUM_THREADS`` threads (every core by default) with the one serial kernel, so using both
cores costs no second compilation.
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor

import numba
from numba import njit

#: the entry kernels, in the order they were defined
ENTRIES: list = []
#: rough cold compile time of one kernel on a 2-core machine (the notice says it): 40 s for
#: kinematic_step, 20 s for dynamic_step, 2-25 s for the planner's two, idle to loaded
COMPILE_SECONDS = "2-60 s"
_fallback: dict[str, str | None] = {}
_ready: set = set()


def _private_temp() -> str | None:
    """A cache folder under the temporary folder that only this user can write, or None."""
    try:
        uid = os.getuid() if hasattr(os, "getuid") else 0
        folder = os.path.join(tempfile.gettempdir(), f"ikgym-numba-{uid}")
        os.makedirs(folder, mode=0o700, exist_ok=True)
        info = os.stat(folder)
        if info.st_uid != uid or info.st_mode & 0o022:  # another user could plant cache files
            folder = tempfile.mkdtemp(prefix="ikgym-numba-")
        probe = tempfile.NamedTemporaryFile(dir=folder)  # noqa: SIM115 (a write probe)
        probe.close()
        return folder
    except OSError:
        return None


def _enable_cache(kernel) -> None:
    try:
        kernel.enable_caching()
        return
    except RuntimeError:  # "no locator available": package folder and cache folder read-only
        pass
    if "dir" not in _fallback:
        _fallback["dir"] = folder = _private_temp()
        if folder is not None:
            numba.config.CACHE_DIR = folder  # type: ignore[attr-defined]
            warnings.warn(f"ikgym: neither the package folder nor the user cache folder is "
                          f"writable; numba caches the env kernels in {folder}",
                          RuntimeWarning, stacklevel=3)
        else:
            warnings.warn("ikgym: no writable folder for numba's cache; the env kernels "
                          "compile in every process (set NUMBA_CACHE_DIR to a writable folder)",
                          RuntimeWarning, stacklevel=3)
    if _fallback["dir"] is not None:
        kernel.enable_caching()


def cached(fn):
    """Compile ``fn`` as a kernel called from Python, cached where a cache folder is writable
    (the same fallbacks as :func:`entry`, which adds the env's warm-up to it)."""
    kernel = njit(error_model="numpy", nogil=True)(fn)  # nogil: row blocks run on threads
    _enable_cache(kernel)
    return kernel


def entry(fn):
    """Compile ``fn`` as an env entry kernel (:func:`cached`; ``ikgym compile`` warms it)."""
    kernel = cached(fn)
    ENTRIES.append(kernel)
    return kernel


def cache_folder(kernel) -> str | None:
    """The folder holding ``kernel``'s cache files, or None when it compiles uncached."""
    cache = kernel._cache
    return getattr(cache, "_cache_path", None)


def is_cached(kernel) -> bool:
    """Whether ``kernel`` has compiled code in this process or a fresh entry in its cache."""
    if kernel.signatures:
        return True
    cache_file = getattr(kernel._cache, "_cache_file", None)
    try:
        return bool(cache_file is not None and cache_file._load_index())
    except Exception:  # an unreadable index: numba recompiles, so the notice is right
        return False


def announce(kernel) -> None:
    """Before ``kernel``'s first call in this process: one line on stderr if it compiles."""
    if kernel in _ready:
        return
    _ready.add(kernel)
    if not is_cached(kernel):
        where = cache_folder(kernel)
        after = (f"cached in {where}" if where else "not cached: no writable cache folder")
        print(f"ikgym: compiling the numba kernel {kernel.py_func.__name__} once (about "
              f"{COMPILE_SECONDS}; {after}; `ikgym compile` does it ahead)", file=sys.stderr,
              flush=True)


#: batches with fewer rows step in the calling thread (a thread hand-off costs ~20 us)
PARALLEL_ROWS = 64
_pool: dict[str, object] = {}


def _executor(threads: int) -> ThreadPoolExecutor:
    """The process's worker threads (made again in a forked child, whose threads are gone)."""
    if _pool.get("pid") != os.getpid() or _pool.get("threads") != threads:
        _pool.update(pid=os.getpid(), threads=threads,
                     executor=ThreadPoolExecutor(threads - 1, thread_name_prefix="ikgym-rows"))
    return _pool["executor"]  # type: ignore[return-value]


def run_rows(kernel, args: tuple, rows: tuple[int, ...]) -> None:
    """``kernel(*args)``, where ``args[i]`` for i in ``rows`` are the per-row arrays (first axis
    N): batches of PARALLEL_ROWS rows or more run as one block per thread. Blocks of a
    C-contiguous array are C-contiguous, so every block calls the same compiled kernel."""
    N = args[rows[0]].shape[0]
    threads = min(numba.config.NUMBA_NUM_THREADS, N // (PARALLEL_ROWS // 2))  # type: ignore[attr-defined]
    if N < PARALLEL_ROWS or threads < 2:
        kernel(*args)
        return
    cuts = [N * b // threads for b in range(threads + 1)]
    blocks = [tuple(a[lo:hi] if i in rows else a for i, a in enumerate(args))
              for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)]
    futures = [_executor(threads).submit(kernel, *block) for block in blocks[1:]]
    kernel(*blocks[0])
    for future in futures:
        future.result()
