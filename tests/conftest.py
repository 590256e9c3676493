"""Shared test helpers, fixtures and the hypothesis profiles.

Hypothesis profiles: ``dev`` (default; fast, for the edit-test loop) and ``ci`` (thorough; what
``.ci/run`` uses). Pick one with ``HYPOTHESIS_PROFILE=ci python -m pytest``. Test files set no
``max_examples`` of their own.

The helpers are imported by the test modules (``from conftest import ...``): central finite
differences, random orthogonal / well-conditioned / SPD matrices, and the robots the property
tests run over.
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import settings

import ikgym.envs  # noqa: F401  (registers the ids whose defaults are set below)
from ikgym.robots import PlanarArm, Puma560, planar3r

# The suite's envs run the engine they name: gym.make's default kernel="auto" would step the
# first envs of a run on a cold numba cache on numpy, their figures depending on when the
# background compile ends. tests/test_engine_choice.py tests "auto" itself.
for _spec in gym.registry.values():
    if _spec.id.startswith("ikgym/") and _spec.kwargs.get("kernel") == "auto":
        _spec.kwargs["kernel"] = "numba"

settings.register_profile("dev", max_examples=10, deadline=None)
settings.register_profile("ci", max_examples=50, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))


# -- robots -------------------------------------------------------------------------------------
#: the robots the property tests run over: the paper's two, uneven 3Rs, a 2R and a 4R
ROBOTS = {
    "3R-unit": planar3r(),
    "3R-uneven": PlanarArm((0.5, 1.2, 0.8), (2.0, 0.7, 1.5)),
    "3R-long-light": PlanarArm((2.0, 1.5, 0.3), (0.2, 0.4, 3.0), gravity=3.7),
    "2R": PlanarArm((1.0, 0.6), (1.0, 3.0)),
    "4R": PlanarArm((0.4, 0.9, 0.3, 1.1), (1.2, 0.5, 2.0, 0.8)),
    "puma560": Puma560(),
}
R3, PUMA = ROBOTS["3R-unit"], ROBOTS["puma560"]
R4 = PlanarArm((1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))  #: the unit planar 4R (s = 2)
R4_TAPERED = PlanarArm((1.0, 0.8, 0.6, 0.4), (1.0, 0.8, 0.6, 0.4))  #: links shorter outwards


# -- finite differences -------------------------------------------------------------------------
H = 1e-6  #: central differences: truncation O(H^2), round-off O(eps / H); both ~1e-10 here


def central_difference(f, q, h: float = H) -> np.ndarray:
    """d f / d q by central differences, the derivative index last: ``f(q).shape + (n,)``.
    ``q`` may carry batch axes in front."""
    q = np.asarray(q, dtype=float)
    cols = []
    for r in range(q.shape[-1]):
        e = np.zeros(q.shape[-1])
        e[r] = h
        cols.append((f(q + e) - f(q - e)) / (2 * h))
    return np.stack(cols, axis=-1)


# -- random matrices ----------------------------------------------------------------------------
def random_orthogonal(rng: np.random.Generator, n: int, batch: tuple = ()) -> np.ndarray:
    """Haar-distributed orthogonal n x n matrices of shape ``batch + (n, n)``."""
    Q, R = np.linalg.qr(rng.normal(size=batch + (n, n)))
    return Q * np.sign(np.diagonal(R, axis1=-2, axis2=-1))[..., None, :]


def random_matrix(rng: np.random.Generator, m: int, n: int, cond: float = 10.0) -> np.ndarray:
    """m x n with singular values log-uniform in [1/cond, 1] times a random scale."""
    sv = np.exp(rng.uniform(-np.log(cond), 0.0, m)) * np.exp(rng.uniform(-1, 1))
    return random_orthogonal(rng, m) @ np.diag(sv) @ random_orthogonal(rng, n)[:m]


def random_spd(rng: np.random.Generator, n: int, cond: float = 10.0,
               batch: tuple = ()) -> np.ndarray:
    """Symmetric positive definite n x n of shape ``batch + (n, n)``: eigenvalues log-uniform
    over a span of ``cond`` times a random scale, eigenvectors Haar-distributed."""
    eig = np.exp(rng.uniform(0.0, np.log(cond), batch + (n,)))
    eig = eig * np.exp(rng.uniform(-1, 1, batch + (1,)))
    Q = random_orthogonal(rng, n, batch)
    return (Q * eig[..., None, :]) @ np.swapaxes(Q, -1, -2)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test that takes it sees the same stream."""
    return np.random.default_rng(0)


def process_alive(pid: int, start: int) -> bool:
    """The same process (pid and start time in clock ticks) exists and is not a zombie (Linux)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
    except OSError:
        return False
    fields = stat[stat.rfind(")") + 2:].split()
    return fields[0] != "Z" and int(fields[19]) == start


def settles(condition, seconds: float = 10.0) -> bool:
    """``condition()`` becomes true within ``seconds`` (polled every 0.1 s): what a watchdog or
    a signal handler does on a loaded machine is bounded, not instant."""
    import time

    end = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.1)
    return True
