"""Hostile inputs to ``ikgym report`` and ``ikgym bench``: a folder that is not the repository,
result files with non-finite numbers, empty rows or wrong layouts, names that would break a
Markdown table or a terminal, and progress bars written into a log."""

import json
import os
import re
import sys
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.benchmarks import bench as bench_module
from ikgym.benchmarks.cli import main
from ikgym.benchmarks.leaderboard import md
from ikgym.benchmarks.report import MAX_BYTES, regenerate, render, report

ESC = "\x1b[2J"
ROW = {"method": "ej-ritz", "seeds": None, "failure_rate": 0.0, "leakage_median": 1.5,
       "median_ci95": [1.0, 2.0],
       "vs_planner": {"lower": 0, "higher": 2, "median_difference": 1.0, "p_sign": 0.5}}
SOAK = {"id": "ikgym/Planar3R-v0", "steps": 10, "asked": 10, "episodes": 1, "terminated": 0,
        "non_finite": 0, "rss_warm_mb": 280.5, "rss_growth_mb": 0.0}


def files(method: str = "ej-ritz") -> dict[str, dict]:
    """A small, valid result file per block, with ``method`` as a method's (or env's) name."""
    row = {**ROW, "method": method, "seeds": 3}
    sweep = {"model": method, "guarded": True, "labels": 32, "label_seconds": 9.0,
             "train_seconds": 0.1, "failure_rate": 0.0, "leakage_median": 1.0}
    sets = {"model": {"paths": 2, "families": {"triangle": 1, "ellipse": 1},
                      "costs": {"planner": {"seconds_per_path": 3.0,
                                            "evaluations_per_path": 400.0, "on_box": 0.25},
                                "amortized-knn": {"train_seconds": 0.01,
                                                  "infer_seconds_per_path": 1e-4}},
                      "rows": [row, {**row, "method": "pinv", "seeds": 4}]}}
    board = {"robot": "planar3r", "method": method, "mode": "-", "final_error": 1e-4,
             "leakage_mean": 0.5, "repeatability_drift_K": 1e-9, "pareto": True, "seconds": 1.0}
    return json.loads(json.dumps({  # no list shared between files or calls
        "heldout.json": {"planar3r": {"meta": {"cycles": 3, "label_paths": {"paths": 4,
                                                                            "seconds": 2.0}},
                                      "sets": sets}},
        "leaderboard-planar3r.json": {"meta": {"version": "0.1", "seed": 0, "cycles": 2,
                                               "quick": True, "seconds": 3.0},
                                      "rows": [board]},
        "peers.json": {"bench": {"planar3r": {"cycles": 2}},
                       "rows": [{"robot": "planar3r", "method": method, "final_error": 0.1}]},
        "soak.json": {"rows": [{**SOAK, "id": method}]},
        "speed.json": {"columns": ["env", "steps_per_s"],
                       "rows": [{"env": method, "steps_per_s": 1e4}]},
        "fit_speed.json": {"results": {method: {"threads": {"wall [s]": 4.0, "fit [s]": 0.1,
                                                            "converged": True}}}},
        "amortized-study.json": {"rows": [{"robot": "planar3r", "model": method,
                                           "mean": 0.5}]},
        "heldout-mismatch.json": {"planar3r": {"meta": {"cycles": 3}, "sets": sets}},
        "rl-budget.json": {"planar3r": {"rows": [{"method": method, "decisions": 1024,
                                                  "seeds": 2, "wall_time_s": 30.0,
                                                  "failure_rate": 0.0,
                                                  "leakage_median": 2.0}]}},
        "label-sweep.json": {"planar3r": {"rows": [sweep], "planner": {
            "leakage_median": 0.25, "failure_rate": 0.0}}},
    }))


#: the blocks that read the files of :func:`files`
FILE_BLOCKS = {"heldout-planar3r": "heldout.json", "heldout-summary": "heldout.json",
               "leaderboard-planar3r": "leaderboard-planar3r.json", "peers": "peers.json",
               "soak": "soak.json", "speed": "speed.json", "fit-speed": "fit_speed.json",
               "amortized": "amortized-study.json", "mismatch-summary": "heldout-mismatch.json",
               "label-sweep": "label-sweep.json", "rl-budget": "rl-budget.json"}


def write(folder, contents: dict[str, dict | str]):
    folder.mkdir(parents=True, exist_ok=True)
    for name, body in contents.items():
        (folder / name).write_text(body if isinstance(body, str) else json.dumps(body))
    return folder


def page(*names: str) -> str:
    return "".join(f"<!-- report:{n} -->\n<!-- /report:{n} -->\n" for n in names)


# -- finding 1: a folder that is not the repository is an error, not a silent exit 0 ---------------

@pytest.mark.parametrize("layout, message", [
    ("missing", "is not a folder"),
    ("empty", "holds no README.md and no docs"),
    ("no blocks", "no report block"),
    ("no results", "no results folder 'docs/results'"),
])
def test_report_outside_the_repository_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys,
                                                              layout, message):
    root = tmp_path / "root"
    if layout != "missing":
        root.mkdir()
    if layout == "no blocks":
        (root / "README.md").write_text("# a project\n")
    if layout == "no results":
        (root / "README.md").write_text(page("speed"))
    monkeypatch.chdir(tmp_path if layout == "missing" else root)
    argv = ["report", "--root", str(root), "--check"] if layout == "missing" else ["report"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ikgym report: error:")
    assert re.search(message, err)
    assert "README.md" in err and "docs/results" in err


def test_named_files_without_any_block_are_an_error(tmp_path):
    (tmp_path / "a.md").write_text("no blocks\n")
    with pytest.raises(ValueError, match="no report block"):
        report(tmp_path, tmp_path, files=[tmp_path / "a.md"])


# -- finding 2: non-finite numbers and rows without their fields -----------------------------------

def _numbers(value, path=()):
    """The paths of every number (not bool) in ``value``."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _numbers(v, (*path, i))
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path


LEAVES = [(block, path) for block, name in FILE_BLOCKS.items() for path in _numbers(files()[name])]
SENTINEL = 123456789.125


def test_the_small_result_files_render(tmp_path):
    """The base of the tests below: every block renders from :func:`files`."""
    res = write(tmp_path, files())
    for block in FILE_BLOCKS:
        assert re.search(r"\| `?ej-ritz`? \|", render(block, res)), block


@settings(max_examples=40)
@given(leaf=st.sampled_from(LEAVES), text=st.sampled_from(["1e400", "-1e400", "Infinity",
                                                           "NaN"]))
def test_a_non_finite_number_anywhere_is_refused_naming_the_file_and_the_field(
        tmp_path_factory, leaf, text):
    block, path = leaf
    name = FILE_BLOCKS[block]
    data = files()
    where = data[name]
    for key in path[:-1]:
        where = where[key]
    where[path[-1]] = SENTINEL
    body = json.dumps(data[name]).replace(repr(SENTINEL), text)
    res = write(tmp_path_factory.mktemp("res"), {**data, name: body})
    with pytest.raises(ValueError) as err:
        render(block, res)
    message = str(err.value)
    assert name in message
    if text.endswith("1e400"):  # parsed as inf: the field is named
        field = "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in path).lstrip(".")
        assert f"{name}: {field} is not a finite number" in message


def test_soak_rows_without_the_soak_fields_are_refused(tmp_path):
    res = write(tmp_path, {"soak.json": {"rows": [SOAK, {"note": "no soak fields"}]}})
    with pytest.raises(ValueError, match=r"soak.json: rows\[1\] has no id, steps"):
        render("soak", res)


@pytest.mark.parametrize("name, change", [
    ("heldout.json", lambda d: d["planar3r"]["sets"]["model"].update(costs=[])),
    ("heldout.json", lambda d: d["planar3r"]["sets"]["model"].pop("rows")),
    ("heldout.json", lambda d: d["planar3r"].update(sets={})),
    ("leaderboard-planar3r.json", lambda d: d["rows"].append("row")),
    ("leaderboard-planar3r.json", lambda d: d.update(meta="meta")),
    ("leaderboard-planar3r.json", lambda d: d["meta"].pop("version")),
    ("leaderboard-planar3r.json", lambda d: d["rows"][0].update(
        final_error_diverged_at="soon", group="g", seed=[1], leakage_mean=10**400)),
    ("peers.json", lambda d: d["rows"][0].update(robot={"a": 1})),
    ("speed.json", lambda d: d.update(columns=[["env"]])),
    ("speed.json", lambda d: d["rows"].append({})),
    ("fit_speed.json", lambda d: d["results"].update(x=[])),
])
def test_a_wrong_layout_is_one_valueerror_naming_the_file(tmp_path, name, change):
    data = files()
    change(data[name])
    res = write(tmp_path, data)
    blocks = [b for b, n in FILE_BLOCKS.items() if n == name]
    with pytest.raises(ValueError, match=name.replace(".", r"\.")) as err:
        for block in blocks:
            render(block, res)
    assert "\n" not in str(err.value)


def test_an_agent_card_without_a_wall_time_is_refused_not_shown_as_nan(tmp_path):
    agents = tmp_path / "agents"
    card = {"robot": "planar3r", "algo": "sac", "basis": "linear", "seed": 0,
            "decisions": 1024, "learning_curve": [[1024, -8.0]]}
    write(agents, {"a-s0.json": {**card, "wall_time_s": 30.0}, "a-s1.json": card})
    with pytest.raises(ValueError, match="a-s1.json must hold a number as wall_time_s"):
        render("agents", tmp_path)


def test_huge_deep_or_special_result_files_are_refused_without_parsing(tmp_path):
    res = tmp_path / "res"
    res.mkdir()
    with open(res / "soak.json", "wb") as f:  # sparse: no disk used
        f.truncate(MAX_BYTES + 1)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="soak.json is larger than"):
        render("soak", res)
    (res / "speed.json").write_text("[" * 10**5 + "]" * 10**5)
    with pytest.raises(ValueError, match="speed.json is nested deeper"):
        render("speed", res)
    os.mkfifo(res / "peers.json")
    with pytest.raises(ValueError, match="peers.json is not a regular file"):
        render("peers", res)
    assert time.perf_counter() - t0 < 5


def test_many_unclosed_blocks_are_refused_in_linear_time(tmp_path):
    text = "<!-- report:speed -->\n" + "x" * 40 + "\n"
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="not closed"):
        regenerate(text * 6000, tmp_path)
    assert time.perf_counter() - t0 < 2  # a lazy block pattern took minutes
    with pytest.raises(ValueError, match="closes no open block"):
        regenerate("<!-- /report:speed -->\n", tmp_path)


# -- finding 3: names reach a terminal escaped and a Markdown table as one cell --------------------

def _tables(text: str) -> list[list[list[tuple[str, set]]]]:
    """Every table of ``text`` as rows of (cell text, inline token types but text), parsed as
    the docs are (markdown-it with GFM tables and strikethrough, MyST's dollar math)."""
    markdown_it = pytest.importorskip("markdown_it")
    dollarmath = pytest.importorskip("mdit_py_plugins.dollarmath")
    parser = markdown_it.MarkdownIt("commonmark").enable(["table", "strikethrough"]) \
        .use(dollarmath.dollarmath_plugin)
    tables, row = [], None
    for tok in parser.parse(text):
        if tok.type == "table_open":
            tables.append([])
        elif tok.type == "tr_open":
            row = []
            tables[-1].append(row)
        elif tok.type == "inline" and row is not None:
            kinds = {c.type for c in tok.children or []} - {"text"}
            row.append(("".join(c.content for c in tok.children or []), kinds))
        elif tok.type == "table_close":
            row = None
    return tables


def visible(text: str) -> str:
    """How a cell shows ``text``: non-printable code points as their Python escapes."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text).strip(" ")


def _pipes(line: str) -> int:
    """The cell separators of a table line: the pipes no backslash escapes."""
    return len(re.findall(r"(?<!\\)(?:\\\\)*\|", line))


@settings(max_examples=300)
@given(st.text(st.characters(exclude_categories=())))  # surrogates too
def test_any_text_is_one_markdown_cell_that_renders_as_itself(text):
    line = f"| {md(text)} | {md(text)}x |"
    assert _pipes(line) == 3 and "\n" not in line
    [table] = _tables(f"| a | b |\n|---|---|\n{line}\n")
    (cell, kinds), (after, _) = table[1]
    assert cell == visible(text) and not kinds
    assert after == visible(text + "x")


@settings(max_examples=30)
@given(st.one_of(st.text(min_size=1), st.sampled_from(
    ["a|b", "x\n| 1 | 2 |", "<script>alert(1)</script>", "`code`", f"pinv{ESC}", "**bold**",
     "[x](javascript:alert(1))", "$x$", "~~s~~", "a\\|b", "_x_", "&lt;",
     "<!-- report:soak -->"])))
def test_a_name_in_a_result_file_is_one_cell_of_every_generated_table(tmp_path_factory, text):
    res = write(tmp_path_factory.mktemp("res"), files(text))
    for block in FILE_BLOCKS:
        body = render(block, res)
        assert all(c.isprintable() or c == "\n" for c in body) and "<!--" not in body
        lines = body.splitlines()
        for i, line in enumerate(lines):  # a table line has its header's separators
            if line.startswith("|") and i and lines[i - 1].startswith("|"):
                assert _pipes(line) == _pipes(lines[i - 1]), (block, line)
        tables = _tables(body)
        assert tables
        for row in (row for table in tables for row in table):
            for cell, kinds in row:  # no markup, link, math or HTML from the name
                assert kinds <= {"code_inline"}, (block, cell, kinds)
        shown = [cell for table in tables for row in table for cell, _ in row]
        assert visible(text) in shown, block


def test_skipped_agent_folders_are_escaped_in_the_leaderboard():
    from ikgym.benchmarks.leaderboard import markdown

    meta = {"version": "0", "seed": 0, "cycles": 2, "quick": True, "seconds": 1.0,
            "skipped_agents": {f"agents/x`\n| y{ESC}": "bad <b>card</b>"}}
    text = markdown([{"robot": "planar3r", "method": "pinv", "mode": "-"}], meta)
    assert "\x1b" not in text and "<b>" not in text and "\n| y" not in text
    assert "- agents/x\\`\\n\\| y\\x1b[2J: bad &lt;b&gt;card&lt;/b&gt;" in text


def test_bench_echoes_method_and_robot_names_escaped(tmp_path, capsys):
    assert main(["bench", "--methods", f"pinv{ESC}", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "pinv\\x1b[2J" in err and err.count("\n") == 1
    with pytest.raises(ValueError, match=r"unknown method\(s\) 'x{150}") as long:
        bench_module.select_methods(["x" * 10**5] * 3 + ["pinv"])
    assert len(str(long.value)) < 1000  # cut, not 300 000 characters in one line
    assert main(["bench", "--robot", f"3r{ESC}", "--out", str(tmp_path / "o")]) == 2
    assert "\x1b" not in capsys.readouterr().err


def test_report_echoes_file_and_block_names_escaped(tmp_path, capsys):
    res = write(tmp_path / "res", files())
    named = tmp_path / f"p{ESC}.md"
    named.write_text(page("speed"))
    assert main(["report", "--root", str(tmp_path), "--results", str(res), str(named)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "p\\x1b[2J.md: report blocks regenerated" in out
    for text in (page(f"x{ESC}"), "<!-- report:speed -->\n"):
        named.write_text(text)
        assert main(["report", "--root", str(tmp_path), "--results", str(res), str(named)]) == 2
        err = capsys.readouterr().err
        assert "\x1b" not in err and "p\\x1b[2J.md" in err and err.count("\n") == 1
    assert main(["report", "--root", str(tmp_path), "--results", str(res),
                 str(tmp_path / f"gone{ESC}.md")]) == 2
    assert "\x1b" not in capsys.readouterr().err


# -- finding 4: bench's progress bars only on a terminal -------------------------------------------

def test_bench_draws_progress_bars_only_when_stderr_is_a_terminal(tmp_path, monkeypatch, capsys):
    assert main(["bench", "--quick", "--methods", "pinv", "--robot", "planar3r", "--workers",
                 "1", "--out", str(tmp_path / "log")]) == 0
    assert "ikgym bench:" not in capsys.readouterr().err  # stderr is a pipe here: no bars
    seen = []
    monkeypatch.setattr(bench_module, "_bench", lambda *a: seen.append(a[9]) or ([], {}))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    bench_module.bench("planar3r", ["pinv"], out=tmp_path / "tty")
    bench_module.bench("planar3r", ["pinv"], out=tmp_path / "off", progress=False)
    assert seen == [True, False]



def test_a_run_that_stops_singular_writes_no_inf_figure():
    """An env step at a singular configuration reports an inf leakage: the bench's figures
    hold None there (refused by ikgym report otherwise), the ``_singular`` field says why."""
    import numpy as np

    from ikgym.benchmarks.scenarios import Trace, metrics

    n = np.array([0.0, 0.05, 0.1])
    trace = Trace(t=n, q=np.zeros((3, 3)), task_error=np.array([1.0, 0.5, 0.2]),
                  leakage=np.array([0.0, 0.1, np.inf]), ee_displacement=n,
                  closures=np.array([]), reward=0.0, terminated=True, singular="det 0",
                  diverged=None, seconds=0.1)
    figures = metrics("ik", trace)
    assert figures["leakage_mean"] is None and figures["leakage_max"] is None
    assert figures["final_error"] == 0.2 and figures["time_to_1e-3"] is None
    assert metrics("cycle", trace)["cycle_leakage_mean"] is None
