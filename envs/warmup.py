"""Compile every env kernel ahead of the first step (``ikgym compile``).

One step of one small core per entry kernel compiles it (or loads it from numba's cache); the
kernels take the robot, the inverse and the basis as run-time arguments, so these steps cover
every env id, inverse and vector size.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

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


def compile_kernels() -> list[Compiled]:
    """Compile (or load) every entry kernel; one :class:`Compiled` per kernel."""
    done = []
    for kernel in jit.ENTRIES:
        Core, kwargs = WARM_UP[kernel.py_func.__name__]
        core = Core(1, "planar3r", "ej", **kwargs)
        core.reset_rows([0], [np.random.default_rng(0)])
        done.append(warm(kernel, lambda c=core: c.step(np.zeros((1, c.inverse.action_dim)))))
    return done
