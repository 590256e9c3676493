"""Compile every env kernel ahead of the first step (``ikgym compile``, and
``python -m ikgym.envs.warmup NAME ...``, the background compile of ``kernel="auto"``).

One step of one small core per entry kernel compiles it (or loads it from numba's cache); the
kernels take the robot of their family, the inverse and the basis as run-time arguments, so
these steps cover every env id, inverse and vector size. The URDF arms' kernels (``*_tree``)
warm on the Panda, which needs the robots extra; without it they are skipped.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from ..robots.extras import MissingExtra
from . import compiled as compiled  # defines the entry kernels (jit.ENTRIES)
from . import jit
from .core import DynamicCore, KinematicCore, entry_of


class Compiled(NamedTuple):
    """What warming one entry kernel did."""

    kernel: str
    seconds: float
    from_cache: bool
    specialisations: int
    cache_folder: str | None


#: the core and the robot whose first step compiles each entry kernel
WARM_UP: dict[str, tuple[type, str]] = {
    "kinematic_step": (KinematicCore, "planar3r"), "dynamic_step": (DynamicCore, "planar3r"),
    "kinematic_step_tree": (KinematicCore, "panda"), "dynamic_step_tree": (DynamicCore, "panda")}


def entries_for(robots) -> list[str]:
    """The entry kernels the envs of ``robots`` (names or models) step with, in
    ``jit.ENTRIES``' order."""
    from ..robots import make_robot

    names = set()
    for robot in robots:
        model = getattr(make_robot(robot) if isinstance(robot, str) else robot,
                        "compiled_model", None)
        if model is not None:
            names |= {entry_of(Core.entry_family, model()[0])
                      for Core in (KinematicCore, DynamicCore)}
    return [k.py_func.__name__ for k in jit.ENTRIES if k.py_func.__name__ in names]


def warm(kernel, call) -> Compiled:
    """Compile (or load) ``kernel`` by running ``call()``, which calls it, without the notice."""
    cached = jit.is_cached(kernel)
    jit._ready.add(kernel)  # the caller reports; no notice
    start = time.perf_counter()
    call()
    return Compiled(kernel.py_func.__name__, time.perf_counter() - start, cached,
                    len(kernel.signatures), jit.cache_folder(kernel))


def compile_kernels(names=None, skipped: dict | None = None) -> list[Compiled]:
    """Compile (or load) every entry kernel (those named in ``names``), each under the
    machine's compile lock; one :class:`Compiled` per kernel. A kernel whose warm-up robot
    needs a missing extra is left out, with the reason in ``skipped``."""
    done = []
    for kernel in jit.ENTRIES:
        name = kernel.py_func.__name__
        if names is not None and name not in names:
            continue
        Core, robot = WARM_UP[name]
        try:
            core = Core(1, robot, "pinv", kernel="numba")
        except MissingExtra as e:
            if skipped is not None:
                skipped[name] = str(e)
            continue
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
