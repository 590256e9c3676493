"""One command regenerates every file of the held-out study.

``python -m ikgym.benchmarks.studies.regenerate --work FOLDER [--to docs/results] [--only STEP
...] [--train] [--list]`` runs the study's steps (:data:`STEPS`) in order, each an ordinary
``ikgym`` or ``python -m ikgym...`` command writing under ``FOLDER``, then publishes each step's
files into ``--to`` with :mod:`.publish`: the manifest records, per file, this command and the
step's commands as they ran (``--work`` expanded, no placeholder), the commit and the machine.

The agents are data: by default their published weights (``<from>/agents``, safetensors beside
each card) are laid out as ``ikgym train-paths`` folders under ``FOLDER/agents`` and scored;
``--train`` trains every group again with its cards' settings and seeds (hours on 2 cores:
``rl-budget.json`` lists each group's wall time), scores those and publishes their weights
under ``agents/regenerated/<group>/``. A step whose
files are already in ``FOLDER`` is not run again (an interrupted run resumes; ``--only``
reruns the steps named). ``--list`` prints the commands and runs nothing.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..provenance import command_line
from . import publish

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"
ROBOTS = ("planar3r", "puma560")
#: the agent groups the study scores: (folder under ``agents``, the cards' glob under the
#: published ``agents``); a card's stem is its agent's folder name
GROUPS = {
    **{f"heldout-{r}": f"retrain/{r}-*-linear-s*" for r in ROBOTS},  # the 1024-decision groups
    **{f"{r}-ppo-{b}": f"{r}-ppo-linear-n8-d{b}-s*" for r in ROBOTS for b in (10240, 102400)},
    **{f"{r}-ppo-{b}-plant": f"{r}-ppo-linear-n8-d{b}-plant-s*" for r in ROBOTS
       for b in (10240, 102400)},
    **{f"{r}-sac-10240": f"{r}-sac-linear-d10240-s*" for r in ROBOTS},
    **{f"{r}-ppo-{b}-metric": f"metric/{r}-ppo-linear-n8-d{b}-metric-s*" for r in ROBOTS
       for b in (1024, 10240, 102400)},
}
RL_BUDGET = [g for g in GROUPS if not g.startswith("heldout-") and not g.endswith("-plant")]


@dataclass(frozen=True)
class Step:
    """One step: its commands (argv, ``{work}``, ``{from}`` and ``{agents}`` expanded when it
    runs) and the files it writes under ``{work}/out`` (published to ``--to``)."""

    name: str
    commands: tuple[tuple[str, ...], ...]
    files: tuple[str, ...]


def _ikgym(*args: str) -> tuple[str, ...]:
    return ("ikgym", *args)


def _module(name: str, *args: str) -> tuple[str, ...]:
    return ("python", "-m", f"ikgym.benchmarks.{name}", *args)


def _agents(*groups: str) -> tuple[str, ...]:
    return tuple(a for g in groups for a in ("--agents", f"{{agents}}/{g}"))


HELDOUT = tuple(_ikgym("heldout", "--robot", r, "--paths", "64", "--out", "{work}/heldout",
                       "--agents", f"{{agents}}/heldout-{r}" if r in ROBOTS else "{agents}/none")
                for r in (*ROBOTS, "panda"))
STEPS = (
    Step("heldout", HELDOUT, ("heldout.json", *(f"heldout_paths_{r}{s}.json"
                                                 for r in (*ROBOTS, "panda")
                                                 for s in ("", "_shifted")))),
    Step("heldout-reproduce",
         (*(tuple(a.replace("{work}/heldout", "{work}/rerun") for a in c) for c in HELDOUT),
          _module("studies.heldout_reproduce", "--run", "{work}/rerun", "--against",
                  "{work}/heldout/heldout.json", "--out", "{work}/out/heldout-reproduce.json")),
         ("heldout-reproduce.json",)),
    Step("mismatch", (_module("studies.mismatch", "--out", "{work}/heldout", "--against",
                              "{work}/heldout", "--no-progress"),), ("heldout-mismatch.json",)),
    Step("validation", (_module("studies.validation", "--out", "{work}/out", "--no-progress"),),
         ("validation.json",)),
    Step("planner-gap", (_module("studies.planner_gap", "--paths", "6", "--out",
                                 "{work}/out/planner_gap.json"),), ("planner_gap.json",)),
    Step("amortized-study", (_module("rl.amortized_study", "planar3r", "puma560", "--against",
                                     "{work}/heldout", "--out",
                                     "{work}/out/amortized-study.json"),),
         ("amortized-study.json",)),
    Step("planner-rounding", (
        _module("studies.planner_rounding", "--folder", "{work}/heldout", "--out",
                "{work}/out/planner-rounding.json"),
        _module("studies.planner_rounding", "--folder", "{work}/heldout", "--engine", "numpy",
                "--paths", "8", "--out", "{work}/out/planner-rounding-numpy.json")),
         ("planner-rounding.json", "planner-rounding-numpy.json")),
    Step("rl-budget", (
        _module("studies.rl_budget", "--robot", "planar3r,puma560", *_agents(*RL_BUDGET),
                "--against", "{work}/heldout", "--out", "{work}/out/rl-budget.json",
                "--no-progress"),
        _module("studies.rl_budget", "--plant", "--robot", "planar3r,puma560",
                *_agents(*GROUPS),
                "--against", "{work}/heldout", "--out", "{work}/out/rl-budget-mismatch.json",
                "--no-progress")),
         ("rl-budget.json", "rl-budget-mismatch.json")),
    Step("label-sweep", (_module("studies.label_sweep", "--out", "{work}/label-sweep",
                                 "--against", "{work}/heldout", "--no-progress"),),
         ("label-sweep.json",)),
    Step("figure", (_module("studies.label_sweep", "--plot", "{work}/out/label-sweep.json",
                            "{work}/out/label_sweep.png", "--rl", "{work}/out/rl-budget.json"),),
         ("label_sweep.png",)),
)
#: where a step's file is published, if not beside the others in ``--to``
FIGURES = {"label_sweep.png": Path("..") / "label_sweep.png"}
#: the steps' input files under ``{work}`` that are not published (copied into ``out``)
COPIED = {"label-sweep.json": "label-sweep/label-sweep.json",
          "heldout-mismatch.json": "heldout/heldout-mismatch.json"}


def expand(command: tuple[str, ...], work: Path, agents: Path) -> list[str]:
    """A step's argv with the folders in place."""
    return [a.replace("{work}", str(work)).replace("{agents}", str(agents)) for a in command]


def argv_of(command: list[str]) -> list[str]:
    """What runs: ``ikgym`` and ``python`` as this interpreter's modules."""
    if command[0] == "ikgym":
        return [sys.executable, "-m", "ikgym.benchmarks.cli", *command[1:]]
    return [sys.executable, *command[1:]]


def groups_of(step: Step) -> list[str]:
    """The agent groups a step's commands read (``{agents}/<group>``)."""
    return list(dict.fromkeys(m for c in step.commands for a in c
                              for m in re.findall(r"\{agents\}/([a-z0-9-]+)", a)
                              if m != "none"))


def lay_out_agents(source: Path, agents: Path, groups: list[str]) -> dict[str, int]:
    """Each group's published cards and weights as ``ikgym train-paths`` folders
    (``agents/<group>/<name>/card.json``, ``policy.safetensors``); {group: agents}. A card
    without its weights is an error: its rows could not be regenerated."""
    found = {}
    (agents / "none").mkdir(parents=True, exist_ok=True)
    for group in groups:
        pattern = GROUPS[group]
        cards = sorted(source.glob(pattern + ".json"))
        if not cards:
            raise ValueError(f"no published cards {pattern}.json under {source} (group {group})")
        for card in cards:
            weights = card.with_suffix(".safetensors")
            if not weights.is_file():
                raise ValueError(f"{card} has no weights beside it ({weights.name}): train "
                                 f"with --train")
            folder = agents / group / card.stem
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(card, folder / "card.json")
            shutil.copyfile(weights, folder / "policy.safetensors")
        found[group] = len(cards)
    return found


def train_commands(source: Path) -> list[tuple[str, ...]]:
    """``ikgym train-paths`` of every group, from its first card's settings and its seeds,
    into ``{agents}/<group>``."""
    out = []
    for group, pattern in GROUPS.items():
        cards = [json.loads(c.read_text()) for c in sorted(source.glob(pattern + ".json"))]
        by: dict[str, list[dict]] = {}
        for c in cards:
            by.setdefault(c["algo"], []).append(c)
        for cs in by.values():
            seeds = ",".join(str(x["seed"]) for x in cs)
            out.append((*publish.train_argv(cs[0], seeds, rows=True),
                        "--out", f"{{agents}}/{group}", "--workers", "2"))
    return out


def run_step(step: Step, work: Path, agents: Path, log) -> list[str]:
    """Run a step's commands; the commands as they ran."""
    ran = []
    for command in step.commands:
        argv = expand(command, work, agents)
        line = shlex.join(argv)
        log(f"$ {line}")
        t0 = time.perf_counter()
        done = subprocess.run(argv_of(argv))
        if done.returncode:
            raise SystemExit(f"step {step.name} failed (exit {done.returncode}): {line}")
        ran.append(f"{line} ({time.perf_counter() - t0:.0f} s)")
    for name, inner in COPIED.items():
        if name in step.files:
            shutil.copyfile(work / inner, work / "out" / name)
    return ran


def done(step: Step, work: Path) -> bool:
    """Whether a step's files are all in ``{work}/out``; ``heldout`` always runs again (its
    units are cached in its folder's heldout.json: an interrupted run resumes)."""
    return step.name != "heldout" and all((work / "out" / f).is_file() for f in step.files)


def publish_step(step: Step, work: Path, to: Path, commands: list[str]) -> None:
    if step.name == "heldout":
        publish.publish([work / "heldout"], to, commands)
        return
    results = [work / "out" / f for f in step.files if f not in FIGURES]
    publish.publish([], to, commands, results)
    for name, where in FIGURES.items():
        if name in step.files:
            shutil.copyfile(work / "out" / name, to / where)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--work", required=True, help="the folder the steps write under")
    p.add_argument("--from", dest="source", default=str(PUBLISHED),
                   help="the published results whose agents are scored (default docs/results)")
    p.add_argument("--to", default=str(PUBLISHED),
                   help="where the files are published (default docs/results)")
    p.add_argument("--only", action="append", choices=[s.name for s in STEPS],
                   help="run only this step, again if done (repeat)")
    p.add_argument("--train", action="store_true",
                   help="train every agent group again instead of scoring the published weights")
    p.add_argument("--list", action="store_true", help="print the commands and run nothing")
    args = p.parse_args(argv)
    work, source, to = Path(args.work).resolve(), Path(args.source), Path(args.to)
    agents = work / "agents"
    me = command_line("ikgym.benchmarks.studies.regenerate", argv)
    steps = [s for s in STEPS if not args.only or s.name in args.only]
    training = train_commands(source / "agents") if args.train else []
    if args.list:
        for command in training:
            print(shlex.join(expand(command, work, agents)))
        for s in steps:
            for command in s.commands:
                print(shlex.join(expand(command, work, agents)))
        return 0
    (work / "out").mkdir(parents=True, exist_ok=True)
    log = lambda text: print(f"[regenerate] {text}", flush=True)  # noqa: E731
    trained = []
    if args.train and not agents.is_dir():
        (agents / "none").mkdir(parents=True)
        trained = run_step(Step("train", tuple(training), ()), work, agents, log)
    for step in steps:
        if done(step, work) and not args.only:
            log(f"{step.name}: done, not run again")
            continue
        if not args.train:
            try:
                laid = lay_out_agents(source / "agents", agents,
                                      [g for g in groups_of(step) if not (agents / g).is_dir()])
            except ValueError as err:
                p.error(str(err))
            if laid:
                log(f"agents laid out: {laid}")
        ran = run_step(step, work, agents, log)
        publish_step(step, work, to, [me, *trained, *ran])
        log(f"{step.name}: published {', '.join(step.files)}")
    for group in GROUPS if trained else ():  # publish's layout: <run>/paths/<name>/card.json
        run = work / "publish" / group
        run.mkdir(parents=True, exist_ok=True)
        if not (run / "paths").exists():
            (run / "paths").symlink_to(agents / group, target_is_directory=True)
        publish.publish([run], to, [me, *trained], agents_under=f"agents/regenerated/{group}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
