"""Compile every env kernel ahead of the first step (``ikgym compile``, and
``python -m ikgym.envs.warmup NAME ...``, the background compile of ``kernel="auto"``).

One step of one small core per entry kernel compiles it (or loads it from numba's cache); the
kernels take the robot, the inverse and the basis as run-time arguments, so these steps cover
every env id, inverse and vector size.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from . import compiled as compiled  # defines the entry kernels (jit.ENTRIES)
from . import jit
from .core import DynamicCore, KinematicCore


class Compiled(NamedTuple):
    """What warming one entry kernel did."""

    kernel: str
    seconds: float
    from_cache: bool
    specialisations: int
    cache_folder: str | None


#: the core whose first step compiles each entry kernel
WARM_UP: dict[str, tuple[type, dict]] = {"kinematic_step": (KinematicCore, {}),
                                         "dynamic_step": (DynamicCore, {})}


def warm(kernel, call) -> Compiled:
    """Compile (or load) ``kernel`` by running ``call()``, which calls it, without the notice."""
    cached = jit.is_cached(kernel)
    jit._ready.add(kernel)  # the caller reports; no notice
    start = time.perf_counter()
    call()
    return Compiled(kernel.py_func.__name__, time.perf_counter() - start, cached,
                    len(kernel.signatures), jit.cache_folder(kernel))


def compile_kernels(names=None) -> list[Compiled]:
    """Compile (or load) every entry kernel (those named in ``names``), each under the
    machine's compile lock; one :class:`Compiled` per kernel."""
    done = []
    for kernel in jit.ENTRIES:
        if names is not None and kernel.py_func.__name__ not in names:
            continue
        Core, kwargs = WARM_UP[kernel.py_func.__name__]
        core = Core(1, "planar3r", "ej", kernel="numba", **kwargs)
        core.reset_rows([0], [np.random.default_rng(0)])
        with jit.compile_lock(kernel):
            done.append(warm(kernel, lambda c=core: c.step(np.zeros((1, c.inverse.action_dim)))))
    return done


def compile_missing(names=None) -> dict[str, float]:
    """Compile the entry kernels (those in ``names``) that are not yet in numba's cache, each in
    its own process at once (``python -m ikgym.envs.warmup NAME``, under the machine's compile
    lock), and wait for them: {kernel: seconds}. A caller that then starts workers has them load
    the kernels instead of compiling them side by side."""
    import subprocess
    import sys

    missing = [k.py_func.__name__ for k in jit.ENTRIES if not jit.is_cached(k)
               and (names is None or k.py_func.__name__ in names)]
    start = time.perf_counter()
    procs = {name: subprocess.Popen([sys.executable, "-m", "ikgym.envs.warmup", name],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
             for name in missing}
    seconds = {}
    try:
        for name, proc in procs.items():
            if proc.wait() != 0:
                raise RuntimeError(f"compiling the numba kernel {name} failed (exit code "
                                   f"{proc.returncode})")
            seconds[name] = time.perf_counter() - start
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
    return seconds


if __name__ == "__main__":  # the background compile: python -m ikgym.envs.warmup NAME ...
    import sys

    compile_kernels(sys.argv[1:] or None)
