"""Sphinx extension: one page per registered ``ikgym/`` environment id, from its docstring.

At ``builder-inited`` it writes ``envs/<name>.md`` for every id in Gymnasium's registry under
``ikgym/`` and ``envs/index.md`` listing them. A page holds the id's registration (entry points,
registered arguments), the animation ``_static/envs/<name>.gif`` drawn by
``docs/render_envs.py`` from the env's own ``render()``, a runnable snippet, the action of each
inverse and the arguments with their defaults (read from the code: the core's signature, its
``Scenario``, ``Integrator`` and ``Reward`` with the env kind's defaults, its own ``options``
and the registration), then the environment's docstring in Gymnasium's format (Description,
Action Space, ...), converted from its reStructuredText roles to MyST.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

_ROLE = re.compile(r":(class|mod|func|meth|data|attr|exc):`([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")
_MATH = re.compile(r"^([ \t]*)\.\. math:: (.+)$", re.MULTILINE)


def myst(docstring: str) -> str:
    """A docstring's reStructuredText roles, literals and one-line math as MyST Markdown."""
    text = inspect.cleandoc(docstring)
    text = _MATH.sub(lambda m: f"{m[1]}$$\n{m[1]}{m[2]}\n{m[1]}$$", text)
    text = _ROLE.sub(lambda m: f"{{{'py:' + m[1]}}}`{m[2]}`", text)
    return _LITERAL.sub(lambda m: f"`{m[1]}`", text)


def _load(entry: str):
    module, _, name = entry.partition(":")
    return getattr(importlib.import_module(module), name)


def documented(entry: str) -> list[str]:
    """The docstrings that describe an entry point: a class's own, or a maker's and then the
    class its docstring names."""
    target = _load(entry)
    docs = [target.__doc__ or ""]
    if not inspect.isclass(target):
        named = _ROLE.search(docs[0])
        if named and named[1] == "class":
            path = named[2].lstrip("~")
            module, _, cls = path.rpartition(".")
            docs.append(getattr(importlib.import_module(module), cls).__doc__ or "")
    return docs


def env_class(entry: str):
    """The environment class of an entry point: itself, or the class a maker's docstring
    names."""
    target = _load(entry)
    if inspect.isclass(target):
        return target
    named = _ROLE.search(target.__doc__ or "")
    module, _, cls = named[2].lstrip("~").rpartition(".") if named else ("", "", "")
    return getattr(importlib.import_module(module), cls)


#: the core's keywords the table leaves out (the grouped forms and internals)
_GROUPED = {"self", "num", "scenario", "integrator", "reward", "flat", "task"}


def arguments(spec) -> list[tuple[str, object]]:
    """(argument, default) of an id, in the order the table gives them: the core's keywords
    (robot, inverse, the map, the inverse's scales, ...), the scenario's, the integrator's and
    the reward's fields with the env kind's defaults, the kind's own options; a maker's
    defaults and the registered arguments override them."""
    from dataclasses import fields

    from ikgym.envs.config import Integrator, Reward, Scenario
    from ikgym.envs.core import ArmCore

    entry = _entry_text(spec.entry_point)
    core = env_class(entry).Core
    found: dict[str, object] = {}
    for name, p in inspect.signature(ArmCore.__init__).parameters.items():
        if name not in _GROUPED and p.kind is not p.VAR_KEYWORD:
            found[name] = p.default
    for group, cls in (("scenario", Scenario), ("integrator", Integrator), ("reward", None)):
        for f in fields(cls or Reward):
            found[f.name] = core.defaults.get(group, {}).get(f.name, f.default)
    found.update(core.options)
    maker = _load(entry)
    if not inspect.isclass(maker):
        for name, p in inspect.signature(maker).parameters.items():
            if p.kind is not p.VAR_KEYWORD and p.default is not p.empty:
                found[name] = p.default
    found.update({k: v for k, v in spec.kwargs.items() if k != "id_robot"})
    if "robot" not in spec.kwargs:  # an id that makes its own robot (the Panda's) takes none
        found.pop("robot")
    return list(found.items())


def actions(spec) -> list[tuple[str, str, str]]:
    """(inverse, action shape, meaning) of every built-in inverse on this id (made on the numpy
    path; an id whose extra is missing gives none)."""
    import gymnasium as gym

    from ikgym.envs import INVERSES
    from ikgym.robots import MissingExtra

    rows = []
    for name in INVERSES:
        try:
            env = gym.make(spec.id, inverse=name, kernel="numpy")
        except MissingExtra:
            return []
        inverse = env.unwrapped.core.inverse
        rows.append((name, str(env.action_space.shape), inverse.action_meaning))
        env.close()
    return rows


def snippet(spec) -> str:
    """A runnable example of the id (a random policy over 20 steps)."""
    return (f"```python\nimport gymnasium as gym\n\nimport ikgym.envs  # registers the ids\n\n"
            f"env = gym.make(\"{spec.id}\")\nobs, info = env.reset(seed=0)\n"
            f"for _ in range(20):\n"
            f"    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())\n"
            f"    if terminated or truncated:\n        obs, info = env.reset()\n"
            f"print(info[\"task_error\"], info[\"leakage\"])\nenv.close()\n```\n")


def _table(header: tuple, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def _entry_text(entry) -> str:
    return entry if isinstance(entry, str) else f"{entry.__module__}:{entry.__qualname__}"


def page(spec) -> str:
    """The MyST page of one registered env spec."""
    name = spec.id.split("/", 1)[1]
    kwargs = ", ".join(f"{k}={v!r}" for k, v in spec.kwargs.items())
    make = f'gym.make("{spec.id}")'
    rows = [("Make", f"`{make}`"), ("Entry point", f"`{_entry_text(spec.entry_point)}`")]
    if spec.vector_entry_point is not None:
        rows.append(("Vector entry point", f"`{_entry_text(spec.vector_entry_point)}` "
                     "(`vectorization_mode=\"vector_entry_point\"`)"))
    rows.append(("Registered arguments", f"`{kwargs}`" if kwargs else "none"))
    entry = _entry_text(spec.entry_point)
    if "panda" in entry:
        rows.append(("Needs", "the `robots` extra (Pinocchio, example-robot-data, MuJoCo)"))
    table = "\n".join(["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)])
    docs = "\n\n".join(myst(d) for d in documented(entry))
    acts = actions(spec)
    action_table = ("## Actions by inverse\n\n" + _table(("inverse", "shape", "action"), [
        (f"`{n}`", f"`{shape}`", meaning) for n, shape, meaning in acts]) + "\n\n"
        if acts else "")
    args = _table(("argument", "default"), [(f"`{k}`", f"`{v!r}`") for k, v in arguments(spec)])
    return (f"# {spec.id}\n\n"
            f"```{{image}} ../_static/envs/{name}.gif\n:alt: {spec.id} over one episode, "
            f"rendered with render_mode=\"rgb_array\"\n:width: 360px\n```\n\n{table}\n\n"
            f"## Usage\n\n{snippet(spec)}\n{action_table}"
            f"## Arguments and their defaults\n\nEvery argument of `gym.make(\"{spec.id}\", ...)`"
            f" (the scenario, integrator and reward ones may also be given grouped, see "
            f"Arguments below):\n\n{args}\n\n{docs}\n")


def write_pages(app) -> None:
    import gymnasium as gym

    import ikgym.envs  # noqa: F401  (registers the ids)

    folder = Path(app.srcdir) / "envs"
    folder.mkdir(exist_ok=True)
    specs = [s for i, s in gym.registry.items() if i.startswith("ikgym/")]
    names = []
    for spec in specs:
        name = spec.id.split("/", 1)[1]
        text = page(spec)
        path = folder / f"{name}.md"
        if not path.exists() or path.read_text() != text:  # unchanged pages are not rebuilt
            path.write_text(text)
        names.append(name)
    index = ("# Environments\n\nEvery registered id, with its docstring and a frame drawn with "
             "`render_mode=\"rgb_array\"` (`python docs/render_envs.py`).\n\n"
             "```{toctree}\n:maxdepth: 1\n\n" + "\n".join(names) + "\n```\n")
    path = folder / "index.md"
    if not path.exists() or path.read_text() != index:
        path.write_text(index)


def setup(app):
    app.connect("builder-inited", write_pages)
    return {"parallel_read_safe": True, "version": "1"}
