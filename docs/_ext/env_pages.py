"""Sphinx extension: one page per registered ``ikgym/`` environment id, from its docstring.

At ``builder-inited`` it writes ``envs/<name>.md`` for every id in Gymnasium's registry under
``ikgym/`` and ``envs/index.md`` listing them. A page holds the id's registration (entry points,
registered arguments), the picture ``_static/envs/<name>.png`` drawn by ``docs/render_envs.py``
and the environment's docstring in Gymnasium's format (Description, Action Space, ...),
converted from its reStructuredText roles to MyST.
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
    return (f"# {spec.id}\n\n"
            f"```{{image}} ../_static/envs/{name}.png\n:alt: {spec.id} rendered with "
            f"render_mode=\"rgb_array\"\n:width: 480px\n```\n\n{table}\n\n{docs}\n")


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
