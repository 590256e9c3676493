"""``ikgym report``: the report blocks of Markdown files equal the published result files."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from ikgym.benchmarks.cli import main
from ikgym.benchmarks.report import regenerate, render, report

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = Path(__file__).parent / "fixtures" / "report_blocks.md"


def results(folder: Path, leakage: float = 1.5) -> Path:
    row = {"method": "ej-ritz", "seeds": None, "failure_rate": 0.0, "failure_ci95": [0.0, 0.0],
           "leakage_median": leakage, "median_ci95": [1.0, 2.0],
           "vs_planner": {"lower": 0, "higher": 2, "median_difference": 1.0, "p_sign": 0.5}}
    held = {"schema": "ikgym.heldout/2", "planar3r": {
        "meta": {"cycles": 3, "label_paths": {"paths": 4, "seconds": 2.0},
                 "best_amortized": "amortized-knn+guard"},
        "sets": {"model": {"paths": 2, "families": {"triangle": 1, "ellipse": 1},
                           "costs": {"planner": {"seconds_per_path": 3.0,
                                                 "evaluations_per_path": 400.0,
                                                 "on_box": 0.25},
                                     "amortized-knn": {"train_seconds": 0.01,
                                                       "infer_seconds_per_path": 1e-4}},
                           "rows": [row]}}}}
    folder.mkdir(exist_ok=True)
    (folder / "heldout.json").write_text(json.dumps(held))
    (folder / "speed.json").write_text(json.dumps({"columns": ["env", "steps_per_s"],
                                                   "rows": [{"env": "3R", "steps_per_s": 1e4}]}))
    return folder


def test_report_regenerates_blocks_and_check_finds_a_difference(tmp_path):
    page = tmp_path / "page.md"
    shutil.copyfile(FIXTURE, page)
    res = results(tmp_path / "res")
    assert report(tmp_path, res, check=True, files=[page]) == [str(page)]  # "stale" differs
    assert report(tmp_path, res, files=[page]) == [str(page)]
    text = page.read_text()
    assert "| ej-ritz | - | 0 | [0, 0] | 1.5 | [1, 2] | - | +1 (0:2, p 0.5) |" in text
    assert "stale" not in text
    assert "Prose stays as it is." in text and "| 3R | 1e+04 |" in text
    assert main(["report", "--root", str(tmp_path), "--results", str(res), "--check",
                 str(page)]) == 0
    results(res, leakage=2.5)  # the files change: the page no longer equals them
    assert main(["report", "--root", str(tmp_path), "--results", str(res), "--check",
                 str(page)]) == 1


def test_unknown_unclosed_or_unbacked_blocks_are_errors(tmp_path):
    res = results(tmp_path / "res")
    with pytest.raises(ValueError, match="unknown report block 'tables'"):
        regenerate("<!-- report:tables -->\n<!-- /report:tables -->\n", res)
    with pytest.raises(ValueError, match="not closed"):
        regenerate("<!-- report:speed -->\n", res)
    with pytest.raises(ValueError, match="no results for puma560"):
        regenerate("<!-- report:heldout-puma560 -->\n<!-- /report:heldout-puma560 -->\n", res)
    assert regenerate("no blocks here\n", res) == "no blocks here\n"


def test_the_repositorys_pages_equal_the_published_results():
    """README.md and docs/**/*.md against docs/results/ (what ``ikgym report --check`` does)."""
    assert report(ROOT, check=True) == []


def test_publishing_held_out_results_keeps_the_earlier_files_in_the_manifest(tmp_path):
    from ikgym.benchmarks.studies.publish import publish

    board, held, to = tmp_path / "board", tmp_path / "held", tmp_path / "results"
    board.mkdir(), held.mkdir()
    (board / "leaderboard-planar3r.json").write_text(json.dumps({"meta": {"seconds": 9.0}}))
    (held / "heldout.json").write_text(json.dumps({"schema": "s", "planar3r": {
        "meta": {"seconds": 3.0, "test_set": "/x/t.json"}, "sets": {}}}))
    publish([board], to, ["ikgym bench"])
    manifest = publish([held], to, ["ikgym heldout"])
    assert {"leaderboard-planar3r.json", "heldout.json"} <= set(manifest["files"])
    assert manifest["commands"] == ["ikgym bench", "ikgym heldout"]
    assert manifest["made_by"] == {"leaderboard-planar3r.json": ["ikgym bench"],
                                   "heldout.json": ["ikgym heldout"]}
    assert set(manifest["made_on"]) == {"leaderboard-planar3r.json", "heldout.json"}
    assert manifest["made_on"]["heldout.json"]["cpus"] >= 1
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()
    again = publish([board], to, ["ikgym bench"], made_at="HEAD")  # made in a clean worktree
    assert again["commits"]["leaderboard-planar3r.json"] == head
    with pytest.raises(ValueError, match="no commit"):
        publish([board], to, ["ikgym bench"], made_at="0" * 40)
    assert manifest["wall_seconds"] == {"leaderboard-planar3r": 9.0, "heldout/planar3r": 3.0}


def test_publishing_copies_an_agents_weights_beside_its_card(tmp_path):
    from ikgym.benchmarks.studies.publish import publish

    card = {"weights_sha256": "ab", "wall_time_s": 3.0, "decisions": 1024, "robot": "planar3r",
            "algo": "ppo", "basis": "linear", "seed": 0}
    for name, weights in (("with_1", b"safetensors bytes"), ("without_1", None)):
        folder = tmp_path / "run" / "paths" / name
        folder.mkdir(parents=True)
        (folder / "card.json").write_text(json.dumps(card))
        if weights:
            (folder / "policy.safetensors").write_bytes(weights)
    manifest = publish([tmp_path / "run"], tmp_path / "results", ["ikgym train-paths"])
    agents = tmp_path / "results" / "agents"
    assert (agents / "with_1.safetensors").read_bytes() == b"safetensors bytes"
    assert manifest["agents"]["with_1"]["weights"] == "agents/with_1.safetensors"
    assert manifest["agents"]["without_1"]["weights"] is None
    assert not (agents / "without_1.safetensors").exists()
    assert manifest["agents"]["with_1"]["train"] == (
        "ikgym train-paths --robot planar3r --algo ppo --basis linear --seeds 0 --decisions 1024")
    metric = tmp_path / "run" / "paths" / "metric_1"
    metric.mkdir()
    (metric / "card.json").write_text(json.dumps({**card, "n_envs": 8, "reward": "metric"}))
    manifest = publish([tmp_path / "run"], tmp_path / "results", ["ikgym train-paths"])
    assert manifest["agents"]["metric_1"]["train"].endswith("--n-envs 8 --reward metric")
    metric.joinpath("card.json").unlink()
    metric.rmdir()
    manifest = publish([tmp_path / "run"], tmp_path / "results", ["ikgym train-paths"],
                       agents_under="agents/retrain")
    assert (agents / "retrain" / "with_1.safetensors").read_bytes() == b"safetensors bytes"
    assert manifest["agents"]["with_1"]["weights"] == "agents/retrain/with_1.safetensors"
    with pytest.raises(ValueError, match="must be a folder inside --to"):
        publish([tmp_path / "run"], tmp_path / "results", [], agents_under="../elsewhere")


def test_the_heldout_summary_keeps_the_references_and_every_rl_group(tmp_path):
    res = results(tmp_path / "res")
    held = json.loads((res / "heldout.json").read_text())
    rows = held["planar3r"]["sets"]["model"]["rows"]
    rows += [{"method": "ppo-linear", "seeds": 10, "leakage_median": 3.0},
             {"method": "amortized-knn", "seeds": None, "leakage_median": 9.0},
             {"method": "amortized-knn+guard", "seeds": None, "leakage_median": 8.0},
             {"method": "amortized-ridge+guard", "seeds": None, "leakage_median": 7.0}]
    (res / "heldout.json").write_text(json.dumps(held))
    text = regenerate("<!-- report:heldout-summary -->\n<!-- /report:heldout-summary -->\n", res)
    assert "| planar3r | ej-ritz | - | 0 | [0, 0] | 1.5 | [1, 2] | - | +1 (0:2, p 0.5) | - |" \
        in text
    assert "| planar3r | ppo-linear | 10 | - | - | 3 | - | - | - | - |" in text
    assert "| amortized-knn |" in text and "| amortized-knn+guard |" in text  # the best
    assert "amortized-ridge" not in text


def test_the_perf_blocks_come_from_the_scripts_files_and_name_a_bad_one(tmp_path):
    res = tmp_path / "res"
    res.mkdir()
    fit = {"wall [s]": 4.0, "process cpu [s]": 2.0, "fit [s]": 0.1, "rule": "duffy",
           "points": 2000, "converged": True}
    files = {
        "core-speed.json": {"models": {"columns": ["operation", "ms"],
                                       "rows": [{"operation": "jacobian", "ms": 1.25}]},
                            "fits": {"columns": ["fit", "points"],
                                     "rows": [{"fit": "3R linear", "points": 432}]}},
        "fit_speed.json": {"ikgym fit": {"threads": fit,
                                         "one BLAS thread": {"wall [s]": 9.0, "error": "boom"}}},
        "urdf_speed.json": {"kernel": {"panda pose": {"compiled tree [us/config]": 5.9}}},
        "opt-levels.json": {"levels": [{"NUMBA_OPT": 1, "compile_s": 44.6, "steps_per_s": 300000}]},
    }
    for name, body in files.items():
        (res / name).write_text(json.dumps({"manifest": {}, "results": body}))
    (res / "speed.json").write_text(json.dumps({
        "single": [{"env": "a", "cpu_ratio": 2.5, "target_ratio": 2},
                   {"env": "b", "cpu_ratio": 0.4, "target_ratio": 0.5}, {"env": "ref"}],
        "vector": [{"env": "c", "num_envs": 8, "steps_per_s": 9.0,
                    "target_steps_per_s": 10.0}]}))
    page = ("<!-- report:core-speed -->\n<!-- /report:core-speed -->\n"
            "<!-- report:fit-speed -->\n<!-- /report:fit-speed -->\n"
            "<!-- report:urdf-kernels -->\n<!-- /report:urdf-kernels -->\n"
            "<!-- report:speed -->\n<!-- /report:speed -->\n"
            "<!-- report:opt-levels -->\n<!-- /report:opt-levels -->\n")
    text = regenerate(page, res)
    assert "| 1 | 44.6 | 300000 |" in text
    assert "| jacobian | 1.25 |" in text and "| 3R linear | 432 |" in text
    assert "| `ikgym fit` | threads | 4 | 0.1 | 2 | duffy | 2000 | yes |" in text
    assert "| `ikgym fit` | one BLAS thread | 9 | - | - | - | - | boom |" in text
    assert "| panda pose | 5.9 | - | - |" in text
    assert "| a | - | - | - | 2.5 | 2 | met |" in text
    assert "| b | - | - | - | 0.4 | 0.5 | not met |" in text
    assert "| ref | - | - | - | - | - | - |" in text and "| 10 | not met |" in text
    (res / "urdf_speed.json").write_text(json.dumps({"manifest": {}, "results": {"kernel": []}}))
    with pytest.raises(ValueError, match="urdf_speed.json must hold an object under 'kernel'"):
        regenerate(page, res)
    (res / "opt-levels.json").write_text(json.dumps({"manifest": {}, "results": {
        "levels": [{"NUMBA_OPT": 1, "compile_s": 44.6}]}}))
    with pytest.raises(ValueError, match=r"levels\[0\] has no steps_per_s"):
        render("opt-levels", res)


def test_a_publish_records_the_commit_before_its_copies_dirty_the_checkout(tmp_path, monkeypatch):
    """docs/results is in the checkout: a commit read after the copies always read +dirty."""
    from ikgym.benchmarks.studies import publish as pub

    board, to = tmp_path / "board", tmp_path / "results"
    board.mkdir(), to.mkdir()
    (board / "leaderboard-planar3r.json").write_text(json.dumps({"meta": {"seconds": 9.0}}))
    monkeypatch.setattr(pub, "commit", lambda: "abc+dirty" if any(to.iterdir()) else "abc")
    manifest = pub.publish([board], to, ["ikgym bench"])
    assert manifest["commit"] == "abc" and manifest["commits"]["leaderboard-planar3r.json"] == "abc"


def test_the_agents_block_groups_the_cards_and_names_a_bad_one(tmp_path):
    agents = tmp_path / "res" / "agents"
    agents.mkdir(parents=True)
    for seed, (final, wall) in enumerate([(-8.0, 30.0), (-10.0, 50.0)]):
        (agents / f"a-s{seed}.json").write_text(json.dumps({
            "robot": "planar3r", "algo": "sac", "basis": "linear", "seed": seed,
            "decisions": 1024, "wall_time_s": wall,
            "learning_curve": [[512, -20.0], [1024, final]]}))
    text = regenerate("<!-- report:agents -->\n<!-- /report:agents -->\n", tmp_path / "res")
    assert ("| planar3r | - | sac | linear | 1 | 2 | 1024 | 40 | [30, 50] | -9 | 1.41 "
            "| [-10, -8] |") in text
    (agents / "a-s1.json").write_text(json.dumps({"robot": "planar3r", "learning_curve": []}))
    with pytest.raises(ValueError, match="a-s1.json must hold a learning_curve"):
        regenerate("<!-- report:agents -->\n<!-- /report:agents -->\n", tmp_path / "res")


def test_every_published_agent_weights_file_is_its_cards():
    import hashlib

    agents = ROOT / "docs" / "results" / "agents"
    weights = sorted(agents.rglob("*.safetensors"))  # the retrained groups' in agents/retrain
    assert weights  # the budget sweep's agents are published with their weights
    for file in weights:
        card = json.loads(file.with_suffix(".json").read_text())
        assert hashlib.sha256(file.read_bytes()).hexdigest() == card["weights_sha256"], file
