"""The one registry of methods: every row of every suite is found here by name.

Three sources, one kind of entry (a row spec of :mod:`ikgym.benchmarks.methods`):

1. built in: the inverses of the envs (:data:`~ikgym.benchmarks.methods.BASELINES`) and the
   peers (:data:`~ikgym.benchmarks.peers.PEERS`, protocol methods);
2. plugins: the entry-point group ``ikgym.methods`` of installed packages (name = object
   reference, ``theirs = "theirpkg.methods:make_method"``), selected by their entry-point name;
3. named on the command line: ``--method module:attribute`` (:func:`spec_row`).

:func:`run_unit` scores one (scenario, robot, row) unit: a built-in inverse in its env (the
compiled kernel where it has one), a protocol method through :func:`.runner.run_method`.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from ...envs import INVERSES
from ...robots.validation import choice, printable
from ..methods import BASELINES, Method, PolicyRow, ProtocolRow, is_policy, load_spec
from ..paths.path_env import make_path_env
from ..peers import PEERS, PeerMethod
from ..scenarios import rollout, run_scenario
from .method import check_method, method_name, one_line
from .runner import TIME_LIMIT, path_unit, run_method, run_path, time_limit

#: the entry-point group an installed package registers its methods in
GROUP = "ikgym.methods"


def plugin_rows() -> list[ProtocolRow]:
    """The methods installed packages register (entry-point group :data:`GROUP`)."""
    return [ProtocolRow(ep.name, "-", spec=ep.value) for ep in entry_points(group=GROUP)
            if ep.name not in BASELINES and ep.name not in PEERS]


def spec_row(spec: str) -> Method:
    """The row of ``--method module:attribute``: the object is made once here to check it
    follows the protocol (a velocity-level method, or a residual policy for the envs:
    :class:`~ikgym.benchmarks.methods.PolicyRow`) and to learn its ``name`` (and
    ``scenarios``)."""
    method = load_spec(spec)
    if is_policy(method):
        name = method_name(method)
        inverse = choice(method.inverse, f"--method {printable(spec)}: inverse", INVERSES)
        return PolicyRow(name, inverse, "linear" if inverse == "ej" else None, spec=spec,
                         mode="policy")
    try:
        check_method(method)
    except ValueError as err:
        raise ValueError(f"--method {printable(spec)}: {err}") from None
    declared = getattr(method, "scenarios", None)
    declared = (declared,) if isinstance(declared, str) else declared
    return ProtocolRow(method.name, "-", spec=spec,
                       scenarios=None if declared is None else tuple(map(str, declared)))


def builtin_rows() -> list[Method]:
    """Every built-in row: the env inverses, then the peers."""
    return list(BASELINES.values()) + list(PEERS.values())


def make(row: ProtocolRow, ritz_map=None):
    """The protocol method of ``row`` (a peer gets the Ritz map of its ``+ritz`` form)."""
    return row.make(ritz_map) if isinstance(row, PeerMethod) else row.make()


def run_unit(scenario: str, robot: str, row: Method, ritz_map, quick: bool, cycles: int,
             seed: int, limit: float = TIME_LIMIT, rest: float = 0.0):
    """One (scenario, robot, row) unit: (figures, trace). Picklable for process pools."""
    if isinstance(row, ProtocolRow):
        return run_method(make(row, ritz_map), scenario, robot, quick, cycles, limit, rest)
    if isinstance(row, PolicyRow):  # an outside policy's failure is its row, as a method's
        with time_limit(limit):
            try:
                return run_scenario(scenario, robot, row, ritz_map, quick, cycles, seed, rest)
            except Exception as err:
                return {f"{scenario}_failed": f"the policy: {one_line(err)}"}, None
    return run_scenario(scenario, robot, row, ritz_map, quick, cycles, seed, rest)


def run_path_unit(row: Method, robot: str, path: dict, cycles: int, ritz_map=None,
                  limit: float = TIME_LIMIT) -> dict:
    """One (row, closed path) unit of a held-out suite: a protocol method through
    :func:`.runner.run_path`, a built-in inverse in the path env (its compiled kernel; the
    held-out study's ``fixed`` units). Picklable."""
    if isinstance(row, ProtocolRow):
        return run_path(make(row, ritz_map), robot, path, cycles, limit)
    if type(row).make_policy not in (Method.make_policy, PolicyRow.make_policy):
        raise ValueError(f"{row.name!r} is a trained agent of the paper's scenarios, not a "
                         f"method of closed paths; the held-out study scores path agents")
    env = make_path_env(robot, inverse=row.inverse, ritz_map=ritz_map, path=path,
                        cycles=cycles, **row.env_kwargs)
    trace = rollout(env, row.make_policy(env))
    env.close()
    return path_unit(trace, robot)
