"""Publish a study's result files to ``docs/results/`` with a manifest.

``python -m ikgym.benchmarks.studies.publish --run results/study --command "ikgym ..."``
copies the test sets, every ``leaderboard-<robot>.json`` and the path agents' cards with their
weights (``policy.safetensors`` beside the card, as ``agents/<name>.safetensors``; each card
lists its weights' SHA-256 and the command that trains it) from each ``--run`` folder into
``--to``, merges their ``heldout.json`` files (one entry per robot) into
one, and writes ``manifest.json`` last: the commit, the commands, package versions, the machine
and the wall times the files record, added to the earlier manifest's (a file published again
gets its new commit), and per file the commands of the publish that wrote it
(``made_by``) and the machine (``made_on``: platform, cores and load when it was published).
"""

from __future__ import annotations

import argparse
import json
import shutil
from datetime import datetime, timezone
from pathlib import Path

from ...fitting.files import write_atomic
from ..provenance import commit, machine, versions


def publish(runs: list[Path], to: Path, commands: list[str],
            extra: list[Path] | None = None, made_at: str | None = None,
            agents_under: str = "agents") -> dict:
    """Copy the runs' files into ``to`` and update its manifest (module docstring).
    ``made_at``: the commit the files were made at, when that is not this checkout's (a clean
    worktree of the same repository); it must name a commit of this repository.
    ``agents_under``: the folder of ``to`` the agents go to (a study's own agents, such as the
    published groups retrained, beside and not among the published groups' cards)."""
    if Path(agents_under).is_absolute() or ".." in Path(agents_under).parts:
        raise ValueError(f"--agents-under {agents_under!r} must be a folder inside --to")
    made = commit() if made_at is None else _known_commit(made_at)
    to.mkdir(parents=True, exist_ok=True)
    copied, walls, held = [], {}, {}
    for f in extra or []:  # a study's own result file, under its own name
        shutil.copyfile(f, to / f.name)
        copied.append(f.name)
    for run in runs:
        for f in sorted([*run.glob("heldout_paths_*.json"), *run.glob("leaderboard-*.json")]):
            shutil.copyfile(f, to / f.name)
            copied.append(f.name)
        if (run / "heldout.json").exists():
            held.update(json.loads((run / "heldout.json").read_text()))
        for f in run.glob("leaderboard-*.json"):
            walls[f.stem] = json.loads(f.read_text())["meta"]["seconds"]
    for robot, data in held.items():
        if isinstance(data, dict) and "meta" in data:
            walls[f"heldout/{robot}"] = data["meta"]["seconds"]
            data["meta"]["test_set"] = Path(data["meta"]["test_set"]).name
            for s in data["sets"].values():
                s["test_set"] = Path(s["test_set"]).name
    if held:  # runs without held-out results leave the published ones as they are
        write_atomic(to / "heldout.json", json.dumps(held, indent=1) + "\n")
        copied.append("heldout.json")
    agents = {}
    for card in sorted(c for run in runs for c in (run / "paths").glob("*/card.json")):
        data = json.loads(card.read_text())
        name = card.parent.name
        (to / agents_under).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(card, to / agents_under / f"{name}.json")
        weights = card.parent / "policy.safetensors"
        if weights.is_file():  # the weights beside their card: safetensors, data only
            shutil.copyfile(weights, to / agents_under / f"{name}.safetensors")
        agents[name] = {"weights_sha256": data["weights_sha256"],
                        "weights": f"{Path(agents_under).as_posix()}/{name}.safetensors"
                        if weights.is_file() else None,
                        "wall_time_s": data["wall_time_s"], "decisions": data["decisions"],
                        "train": " ".join(train_argv(data, str(data["seed"])))}
    earlier = json.loads((to / "manifest.json").read_text()) if (to / "manifest.json").exists() \
        else {}
    new = dict.fromkeys(copied, made)  # the files this publish wrote, and their commit
    made_by = {**earlier.get("made_by", {}), **{f: list(commands) for f in new}}
    here = machine()  # the files are published on the machine that made them
    made_on = {**earlier.get("made_on", {}), **{f: here for f in new}}
    # every publish adds to the earlier manifest: the files it did not write keep their entries
    commands = list(dict.fromkeys([*earlier.get("commands", []), *commands]))
    copied = [*earlier.get("files", []), *copied]
    agents = {**earlier.get("agents", {}), **agents}
    walls = {**earlier.get("wall_seconds", {}), **walls}
    commits = {**earlier.get("commits", dict.fromkeys(earlier.get("files", []),
                                                      earlier.get("commit"))), **new}
    manifest = {"commit": made, "commits": commits, "made_by": made_by, "made_on": made_on,
                "commands": commands,
                "files": list(dict.fromkeys(copied)), "agents": agents,
                "agent_weights": "agents/<name>.safetensors beside the card where an agent's "
                                 "'weights' names it; else not tracked (regenerate with its "
                                 "train command; the hash is that of policy.safetensors)",
                "versions": versions(), "machine": here,
                "wall_seconds": walls,
                "written": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    write_atomic(to / "manifest.json", json.dumps(manifest, indent=1) + "\n")
    return manifest


def train_argv(card: dict, seeds: str, rows: bool = False) -> tuple[str, ...]:
    """``ikgym train-paths`` with a path agent's card's settings for ``seeds``; ``--n-envs``
    only where the card ran more than one row, or always with ``rows``."""
    n = card.get("n_envs", 1)
    return ("ikgym", "train-paths", "--robot", card["robot"], "--algo", card["algo"],
            "--basis", card["basis"], "--seeds", seeds, "--decisions", str(card["decisions"]),
            *(("--n-envs", str(n)) if rows or n != 1 else ()),
            *(("--plant", card["plant"]) if card.get("plant") else ()),
            *(("--reward", card["reward"]) if card.get("reward", "return") != "return" else ()))


def _known_commit(sha: str) -> str:
    import subprocess

    found = subprocess.run(["git", "rev-parse", "--verify", "--quiet", f"{sha}^{{commit}}"],
                           cwd=Path(__file__).resolve().parent, capture_output=True, text=True)
    if found.returncode or not found.stdout.strip():
        raise ValueError(f"--made-at {sha!r} is no commit of this repository")
    return found.stdout.strip()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", action="append", help="a run folder (repeat; default "
                   "results/study)")
    p.add_argument("--to", default="docs/results")
    p.add_argument("--command", action="append", default=[],
                   help="a command that produced the files (repeat)")
    p.add_argument("--file", action="append", default=[],
                   help="a study's result file to publish as it is named (repeat)")
    p.add_argument("--made-at", metavar="SHA",
                   help="the commit the files were made at, when it is not the checkout's (a "
                        "clean worktree of this repository)")
    p.add_argument("--agents-under", default="agents", metavar="FOLDER",
                   help="the folder of --to the runs' agents go to (default agents)")
    args = p.parse_args(argv)
    try:
        m = publish([Path(r) for r in args.run or ["results/study"]], Path(args.to),
                    args.command, [Path(f) for f in args.file], args.made_at,
                    args.agents_under)
    except ValueError as err:
        p.error(str(err))
    print(f"published {len(m['files'])} files and {len(m['agents'])} agent cards to {args.to}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
