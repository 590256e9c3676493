"""Where and when the env kernels compile: numba's cache location and the cold-start notice.

Only the entry kernels (the functions the env calls from Python, :func:`entry`) are cached;
the robot and inverse kernels they call are compiled into them and cached with them. numba
checks a cached kernel against its own file only, so the cache index key here adds
:func:`kernel_digest`, the code of every kernel the entry calls: an edited callee in another
file recompiles the entry instead of loading the stale one. numba
keeps the cache beside the package (``__pycache__``) or in the user's cache folder; where
neither is writable (a read-only install and a read-only HOME) the kernels go to a private
temporary folder, with one warning, or, where that fails too, compile in every process.
The first call of an entry kernel that has to compile prints one line on stderr, and compiles
under a lock in the cache folder: of the processes that need a kernel at once (the workers of
a bench, a test run, a user's envs) one compiles it, the others wait and load it from the cache.

An env made with ``kernel="auto"`` (the ``gym.make`` default) never waits for the compiler. A
single env (fewer than PARALLEL_ROWS rows) runs its first episode on the numpy path, so a short
script imports no numba at all (``ikgym.envs.core.entry_kernel`` imports it at the kernel's
first use); from its next reset, or from the first one of a larger batch or of a kernel that
already ran in the process, it takes the compiled kernel where the cache has it, and otherwise
steps on numpy while :func:`compile_behind` starts one background process that fills the cache
(``python -m ikgym.envs.warmup``); the env takes the compiled kernel at the first reset after
that process is done.

The entry kernels release the GIL: :func:`run_rows` steps a large batch as blocks of rows on
``NUMBA_NUM_THREADS`` threads (every core by default) with the one serial kernel, so using both
cores costs no second compilation.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import sys
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from types import CodeType, ModuleType

#: the entry kernels, in the order they were defined
ENTRIES: list = []
#: what the notices say a cold compile of an entry kernel costs: docs/results/cold-start.json's
#: first_step_numba_s, rounded (a test keeps them equal)
COMPILE_SECONDS = "20 s on 2 cores"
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


def kernel_digest(fn) -> str:
    """SHA-256 of the compiled behaviour of the Python function ``fn`` and of every numba kernel
    it calls, transitively (an overloaded stub by the function that compiles it): their
    bytecode, names and constants (docstrings left out) and the values of the plain constants
    they read from their modules (a bound, a code)."""
    from numba.core.dispatcher import Dispatcher

    h, seen = hashlib.sha256(), set()

    def constant(value) -> None:
        if isinstance(value, bool | int | float | str | tuple):
            h.update(repr(value).encode())
        elif type(value).__name__ == "ndarray":
            h.update(f"{value.dtype}{value.shape}".encode() + value.tobytes())

    def visit(func) -> None:
        if func in seen:
            return
        seen.add(func)
        codes = [func.__code__]
        while codes:
            code = codes.pop()
            h.update(code.co_code + repr((code.co_names, code.co_varnames)).encode())
            for c in code.co_consts:
                if isinstance(c, CodeType):
                    codes.append(c)
                elif not (code is func.__code__ and c is func.__doc__ and c is not None):
                    constant(c)
            for name in code.co_names:
                value = func.__globals__.get(name)
                for v in ([getattr(value, n, None) for n in code.co_names]
                          if isinstance(value, ModuleType) else [value]):
                    if isinstance(v, Dispatcher):
                        visit(v.py_func)
                    elif callable(choose := getattr(v, "compiled_by", None)):  # overloaded stub
                        visit(choose)
                    else:
                        constant(v)

    visit(fn)
    return h.hexdigest()


_cache_class: list = []


def _keyed_cache(py_func):
    """numba's FunctionCache for ``py_func`` whose index key adds :func:`kernel_digest`."""
    if not _cache_class:
        from numba.core.caching import FunctionCache

        class CalleeKeyedCache(FunctionCache):
            _digest = ""  #: kernel_digest of the cached function

            def _index_key(self, sig, codegen):
                sig, magic, hashes = super()._index_key(sig, codegen)
                return sig, magic, (*hashes, self._digest)

        _cache_class.append(CalleeKeyedCache)
    cache = _cache_class[0](py_func)
    cache._digest = kernel_digest(py_func)
    return cache


def _enable_cache(kernel) -> None:
    import numba

    try:
        kernel._cache = _keyed_cache(kernel.py_func)  # what kernel.enable_caching() does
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
        kernel._cache = _keyed_cache(kernel.py_func)  # what kernel.enable_caching() does


def cached(fn):
    """Compile ``fn`` as a kernel called from Python, cached where a cache folder is writable
    (the same fallbacks as :func:`entry`, which adds the env's warm-up to it)."""
    from numba import njit

    kernel = njit(error_model="numpy", nogil=True)(fn)  # nogil: row blocks run on threads
    _enable_cache(kernel)
    return kernel


def rows(fn):
    """Compile ``fn`` as the body of entry kernels: not cached itself, compiled into each entry
    that calls it (with the entry's constants)."""
    from numba import njit

    return njit(error_model="numpy", nogil=True, inline="always")(fn)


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
    """Whether ``kernel`` has compiled code in this process or a fresh entry in its cache, one
    made from the kernels' present code (:func:`kernel_digest`)."""
    if kernel.signatures:
        return True
    cache = kernel._cache
    cache_file = getattr(cache, "_cache_file", None)
    try:
        if cache_file is None:
            return False
        hashes = cache._index_key(None, kernel.targetctx.codegen())[2]
        return any(key[2] == hashes for key in cache_file._load_index())
    except Exception:  # an unreadable index: numba recompiles, so the notice is right
        return False


@contextlib.contextmanager
def compile_lock(kernel):
    """Hold the machine's lock of ``kernel``'s compile (an advisory ``flock`` on a file in its
    cache folder, released by the kernel when its holder dies); nothing where it has no cache
    folder (every process compiles its own then)."""
    import fcntl

    where = cache_folder(kernel)
    if where is None:
        yield
        return
    os.makedirs(where, exist_ok=True)
    fd = os.open(os.path.join(where, f"{kernel.py_func.__name__}.ikgym-compile.lock"),
                 os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the flock


@contextlib.contextmanager
def first_call(kernel):
    """Around ``kernel``'s first call in this process: the call runs under
    :func:`compile_lock`, with one line on stderr if it compiles (a process that waited for
    another's compile loads the kernel from the cache instead)."""
    if kernel in _ready:
        yield
        return
    with compile_lock(kernel):
        if not is_cached(kernel):
            where = cache_folder(kernel)
            after = (f"cached in {where}" if where else "not cached: no writable cache folder")
            print(f"ikgym: compiling the numba kernel {kernel.py_func.__name__} once (about "
                  f"{COMPILE_SECONDS}; {after}; `ikgym compile` does it ahead)",
                  file=sys.stderr, flush=True)
        yield
    _ready.add(kernel)


#: the background compiles this process started, by kernel name
_behind: dict[str, subprocess.Popen | None] = {}


def compile_behind(kernel) -> None:
    """Start, once per process, a background process that compiles ``kernel`` into its cache
    (``python -m ikgym.envs.warmup NAME``, under :func:`compile_lock`, so a machine compiles it
    once); one line on stderr says so, or says that there is no cache folder to fill."""
    name = kernel.py_func.__name__
    if name in _behind:
        return
    if cache_folder(kernel) is None:
        _behind[name] = None
        print(f"ikgym: no writable cache folder for numba, so the env steps on numpy (set "
              f"NUMBA_CACHE_DIR to a writable folder, or pass kernel='numba' to compile "
              f"{name} in this process)", file=sys.stderr, flush=True)
        return
    env = dict(os.environ)
    if _fallback.get("dir"):  # the private cache folder this process fell back to
        env["NUMBA_CACHE_DIR"] = str(_fallback["dir"])
    _behind[name] = subprocess.Popen(
        [sys.executable, "-m", "ikgym.envs.warmup", name], env=env, stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)  # a Ctrl-C of the user's program does not stop it
    print(f"ikgym: the env steps on numpy while the numba kernel {name} compiles in the "
          f"background (about {COMPILE_SECONDS}, once per machine); it runs compiled from the "
          f"first reset after that (kernel='numba' waits for it instead)", file=sys.stderr,
          flush=True)


def ready(kernel) -> bool:
    """Whether ``kernel`` can run without compiling (:func:`is_cached`); a background compile
    that failed is said once on stderr (the env then stays on numpy)."""
    name = kernel.py_func.__name__
    proc = _behind.get(name)
    if proc is not None and proc.poll():  # it ended with an error
        print(f"ikgym: the background compile of {name} failed (exit code {proc.returncode});"
              f" the env stays on numpy (kernel='numba' compiles in this process)",
              file=sys.stderr, flush=True)
        _behind[name] = None  # said once, not started again
    return is_cached(kernel)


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
    import numba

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
