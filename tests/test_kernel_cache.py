"""The env kernels' cache is keyed by the code of every kernel an entry calls
(:func:`ikgym.envs.jit.kernel_digest`): numba alone checks only the entry's own file, so an
edited callee in another file would load the stale compiled entry."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("numba")

CALLEE = '''
from numba import njit

BOUND = {bound}


@njit
def inner(x):
    """{doc}"""
    return x + BOUND
'''

ENTRY = '''
import sys

from ikgym.envs import jit

import callee


def outer(x):
    return callee.inner(x) * 2.0


outer = jit.cached(outer)
cached = jit.is_cached(outer)
print(cached, outer(1.0))
'''


def _run(folder) -> tuple[bool, float]:
    out = subprocess.run([sys.executable, "entry.py"], cwd=folder, capture_output=True,
                         text=True, check=True).stdout.split()
    return out[0] == "True", float(out[1])


def _write(folder, bound, doc="The callee.") -> None:
    (folder / "callee.py").write_text(textwrap.dedent(CALLEE.format(bound=bound, doc=doc)))


def test_an_edited_callee_recompiles_the_entry_and_a_docstring_does_not(tmp_path):
    (tmp_path / "entry.py").write_text(ENTRY)
    _write(tmp_path, 1.0)
    assert _run(tmp_path) == (False, 4.0)  # compiles and caches
    assert _run(tmp_path) == (True, 4.0)  # loads
    _write(tmp_path, 1.0, doc="Another docstring.")
    assert _run(tmp_path) == (True, 4.0)  # the code is the same: still cached
    _write(tmp_path, 2.0)  # a constant the callee reads changes
    assert _run(tmp_path) == (False, 6.0)  # numba alone would load the stale 4.0
    assert _run(tmp_path) == (True, 6.0)


def test_the_digest_follows_the_entry_kernels_callees():
    from ikgym.envs import compiled, jit

    kin, dyn = (jit.kernel_digest(k.py_func) for k in (compiled.kinematic_step,
                                                       compiled.dynamic_step))
    assert kin != dyn and len(kin) == 64
    assert jit.kernel_digest(compiled.kinematic_step.py_func) == kin  # deterministic


def test_the_digest_follows_an_overloaded_stub_to_what_compiles_it(monkeypatch):
    from ikgym.envs import compiled, jit
    from ikgym.robots import compiled as models

    kin = jit.kernel_digest(compiled.kinematic_step.py_func)
    monkeypatch.setattr(models.family_model, "compiled_by", lambda *args: None)
    assert jit.kernel_digest(compiled.kinematic_step.py_func) != kin


def test_each_family_of_robot_models_has_its_own_entry_kernels():
    """The planar arms and the PUMA step in kernels that do not compile the URDF tree."""
    from ikgym.envs.core import DynamicCore, KinematicCore
    from ikgym.envs.warmup import entries_for

    assert entries_for(["planar3r", "puma560"]) == ["kinematic_step", "dynamic_step"]
    assert entries_for(["panda-mjcf"]) == []  # numpy only
    pytest.importorskip("pinocchio")
    assert entries_for(["panda"]) == ["kinematic_step_tree", "dynamic_step_tree"]
    for Core in (KinematicCore, DynamicCore):
        assert Core(1, "puma560", "pinv").entry_name == Core.entry_family
        core = Core(1, "panda", "pinv")
        assert core.entry_name == Core.entry_family + "_tree"
        core.reset_rows([0], [np.random.default_rng(0)])
        assert core.engine == "numba"


def test_the_family_is_a_constant_of_the_kernel():
    from numba import njit
    from numba.core.errors import TypingError

    from ikgym.robots.compiled import family_model

    @njit
    def runtime_family(tree, q, P, y, J, M, T):
        family_model(tree, 0, q, P, P, P, y, J, M, False, T)

    z = np.zeros((3, 3))
    with pytest.raises(TypingError, match="tree must be a constant"):
        runtime_family(True, np.zeros(3), z, np.zeros(2), z[:2], z, z)
    with pytest.raises(TypeError, match="compiled kernels only"):
        family_model(True, 0, *[None] * 9)
