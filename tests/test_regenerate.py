"""The one command of the held-out study: its steps are real commands, its agents the published
ones, and a step it runs is published with the commands that made it."""

import contextlib
import io
import json
import shlex
from pathlib import Path

import pytest

from ikgym.benchmarks.cli import main as ikgym
from ikgym.benchmarks.studies import regenerate as G

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _help(command: list[str]) -> str:
    """The --help text of a step's command, in this process."""
    import importlib

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        if command[0] == "ikgym":
            ikgym([command[1], "--help"])
        else:
            importlib.import_module(command[2]).main(["--help"])
    return out.getvalue()


def test_every_step_is_a_command_whose_options_exist(tmp_path):
    for step in G.STEPS:
        for command in step.commands:
            argv = G.expand(command, tmp_path, tmp_path / "agents")
            assert "{" not in " ".join(argv), argv  # nothing left to fill in
            text = _help(argv)
            for flag in (a for a in argv if a.startswith("--")):
                assert flag in text, (step.name, flag)


def test_every_published_study_file_has_a_step():
    made = {f for s in G.STEPS for f in s.files} - set(G.FIGURES)
    study = {"heldout.json", "heldout-mismatch.json", "validation.json", "label-sweep.json",
             "rl-budget.json", "rl-budget-mismatch.json",
             "amortized-study.json", "planner-rounding.json", "planner-rounding-numpy.json",
             "planner_gap.json", "heldout-reproduce.json"}
    assert study <= made
    assert all((RESULTS / f).is_file() for f in made)


def test_every_group_is_published_with_its_weights(tmp_path):
    laid = G.lay_out_agents(RESULTS / "agents", tmp_path, list(G.GROUPS))
    assert set(laid) == set(G.GROUPS) and min(laid.values()) >= 1
    assert laid["heldout-planar3r"] == laid["heldout-puma560"] == 20  # PPO and SAC, 10 seeds
    card = next((tmp_path / "heldout-planar3r").iterdir()) / "card.json"
    assert json.loads(card.read_text())["decisions"] == 1024


def test_a_card_without_its_weights_is_refused(tmp_path):
    source = tmp_path / "agents"
    (source / "retrain").mkdir(parents=True)
    (source / "retrain" / "planar3r-ppo-linear-s0.json").write_text("{}")
    with pytest.raises(ValueError, match="no weights beside it"):
        G.lay_out_agents(source, tmp_path / "out", ["heldout-planar3r"])


def test_train_commands_repeat_each_groups_settings():
    """--train: one ikgym train-paths per group and algorithm, with its cards' settings."""
    from ikgym.benchmarks.cli import parser

    commands = G.train_commands(RESULTS / "agents")
    assert len(commands) == len(G.GROUPS) + 2  # the 1024-decision groups: PPO and SAC each
    for command in commands:
        args = parser().parse_args(list(command[1:]))
        group = Path(args.out).name
        cards = [json.loads(c.read_text()) for c in
                 sorted((RESULTS / "agents").glob(G.GROUPS[group] + ".json"))
                 if json.loads(c.read_text())["algo"] == args.algo]
        assert sorted(int(s) for s in args.seeds.split(",")) == sorted(c["seed"] for c in cards)
        for c in cards:
            assert (c["robot"], c["basis"], c["decisions"], c.get("n_envs", 1),
                    c.get("plant"), c.get("reward", "return")) == (
                args.robot, args.basis, args.decisions, args.n_envs, args.plant, args.reward)


def test_a_step_is_published_with_the_commands_that_ran(tmp_path, capsys):
    to = tmp_path / "results"
    assert G.main(["--work", str(tmp_path / "work"), "--to", str(to), "--only",
                   "planner-gap"]) == 0
    manifest = json.loads((to / "manifest.json").read_text())
    made = manifest["made_by"]["planner_gap.json"]
    assert made[0] == (f"python -m ikgym.benchmarks.studies.regenerate --work "
                       f"{tmp_path / 'work'} --to {to} --only planner-gap")
    ran = made[1].rsplit(" (", 1)[0]
    assert shlex.split(ran)[1:3] == ["-m", "ikgym.benchmarks.studies.planner_gap"]
    assert json.loads((to / "planner_gap.json").read_text())["paths"] == 6
    assert "{" not in " ".join(made)
