"""The Ritz baselines of the registered envs' robots, fitted ahead and shipped in
``baselines.json``: making an ``ej`` env of the 3R or the PUMA then runs no fit (0.3 s and 1 s)
and imports no scipy. ``python -m ikgym.envs.baselines`` fits them again and writes the file;
a test holds every entry equal to a fresh fit.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..fitting import AugmentingMap

FILE = Path(__file__).with_name("baselines.json")
#: the fits the file holds: (robot name, basis, degree, tol), the defaults of the envs' ids
SHIPPED = (("planar3r", "linear", 2, 1e-4), ("puma560", "linear", 2, 1e-4))
_loaded: dict[str, dict] = {}


def key(robot, basis: str, degree: int, tol: float) -> str:
    """The file's key of a fit: the robot's type and repr (which name every parameter), the
    basis, degree and tol."""
    kind = type(robot)
    return f"{kind.__module__}.{kind.__qualname__}|{robot!r}|{basis}|{degree}|{tol!r}"


def shipped(robot, basis: str, degree: int, tol: float) -> AugmentingMap | None:
    """The shipped baseline of this fit, or None where the file has none."""
    if not _loaded:
        _loaded.update(json.loads(FILE.read_text()) if FILE.exists() else {})
    data = _loaded.get(key(robot, basis, degree, tol))
    return None if data is None else AugmentingMap.from_dict(data)


def fit_all() -> dict[str, dict]:
    """Every SHIPPED baseline fitted afresh, by key."""
    from ..fitting import fit
    from ..robots import make_robot

    maps = {}
    for name, basis, degree, tol in SHIPPED:
        robot = make_robot(name)
        maps[key(robot, basis, degree, tol)] = fit(robot, basis, degree=degree,
                                                   tol=tol).map.to_dict()
    return maps


if __name__ == "__main__":  # python -m ikgym.envs.baselines
    from ..fitting.files import write_atomic

    write_atomic(FILE, json.dumps(fit_all(), indent=1) + "\n")
    print(f"wrote {FILE}")
