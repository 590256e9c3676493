"""The held-out study's answer in words, every figure read from its result files.

:func:`answer` writes the README's paragraph (the ``heldout-answer`` report block) from
``heldout.json``, ``rl-budget.json``, ``heldout-mismatch.json`` and ``rl-budget-mismatch.json``:
the primary endpoints (failure rate, median leakage) and the paired sign tests of the rows, on
the model test set of each robot. A ranking is said only where the files show it.
"""

from __future__ import annotations

from .leaderboard import fmt

NAMES = {"planar3r": "3R", "puma560": "PUMA", "panda": "Panda"}


def _rows(entry: dict, kind: str = "model") -> dict[str, dict]:
    return {r["method"]: r for r in entry["sets"][kind]["rows"]}


def _pct(rate: float) -> str:
    return f"{fmt(100 * rate)} %"


def _seeds(n: int) -> str:
    return f"{n} seed{'' if n == 1 else 's'}"


def _sign(versus: dict) -> str:
    """'lower on L and higher on H of N paths (sign test p P)'."""
    p = versus.get("p_sign")
    return (f"lower on {versus['lower']} and higher on {versus['higher']} of "
            f"{versus['paths']} paths (sign test p {fmt(p) if p is not None else '-'})")


def _groups(rows: dict[str, dict]) -> list[dict]:
    """The guarded RL groups (rows with seeds)."""
    return [r for m, r in rows.items() if isinstance(r.get("seeds"), int) and m.endswith("+guard")]


def _best(rows: list[dict]) -> dict | None:
    """The row with the lowest median leakage (a median that is none: every run stopped)."""
    found = [r for r in rows if r.get("leakage_median") is not None]
    return min(found, key=lambda r: r["leakage_median"]) if found else None


def planner_sentence(held: dict) -> str:
    robots = [r for r in NAMES if r in held]
    rows = {r: _rows(held[r]) for r in robots}
    fails = [rows[r]["planner"]["failure_rate"] for r in robots]
    parts = []
    for r in robots:
        p, e = rows[r]["planner"], rows[r]["ej-ritz"]
        parts.append(f"{fmt(p['leakage_median'])} on the {NAMES[r]} against the linear Ritz "
                     f"map's {fmt(e['leakage_median'])} ({_pct(e['failure_rate'])} failures)")
    wins = ", ".join(f"{rows[r]['ej-ritz']['vs_planner']['higher']} of "
                     f"{rows[r]['ej-ritz']['vs_planner']['paths']} ({NAMES[r]})" for r in robots)
    fail = "no failure" if not any(fails) else "failures " + ", ".join(
        f"{_pct(f)} ({NAMES[r]})" for r, f in zip(robots, fails, strict=True))
    return (f"the per-path planner has {fail}; its median leakage is {'; '.join(parts)}; it is "
            f"lower than `ej-ritz` on {wins} paths.")


def amortized_sentence(held: dict) -> str:
    out = []
    for r in (r for r in ("planar3r", "puma560") if r in held):
        rows = _rows(held[r])
        name = held[r]["meta"]["best_amortized"]
        b = rows[name]
        others = [x for m, x in rows.items() if m not in ("planner", name)
                  and x.get("leakage_median") is not None]
        second = all(b["leakage_median"] <= x["leakage_median"] for x in others)
        out.append(f"on the {NAMES[r]} `{name}` (chosen on validation paths) has median "
                   f"{fmt(b['leakage_median'])} and {_pct(b['failure_rate'])} failures"
                   f"{', second to the planner' if second else ''}, against `ej-ritz` "
                   f"{_sign(b['vs_ritz'])}")
    return "Under the guard the best amortised model: " + "; ".join(out) + "."


def rl_sentence(held: dict, budget: dict) -> str:
    out = []
    for r in (r for r in ("planar3r", "puma560") if r in held):
        groups = _groups(_rows(held[r]))
        out += [f"guarded `{g['method'].removesuffix('+guard')}` ({_seeds(g['seeds'])}, "
                f"{NAMES[r]}) against the best amortised model is "
                f"{_sign(g['vs_best_amortized'])}" for g in groups]
    text = ("RL at the published budget (1024 decisions a seed, the cycle return at dt 0.1 s): "
            + "; ".join(out) + ".")
    for reward, label in (("return", "the cycle return as the reward"),
                          ("metric", "the test's own score as the reward")):
        best = []
        for r in (r for r in ("planar3r", "puma560") if r in budget):
            rows = [x for x in budget[r]["rows"] if not x.get("published")
                    and x["method"].endswith("+guard")
                    and x["method"].endswith("-metric+guard") == (reward == "metric")]
            b = _best(rows)
            if b is not None:
                best.append(f"on the {NAMES[r]} `{b['method'].removesuffix('+guard')}` "
                            f"({_seeds(b['seeds'])}, {fmt(b['wall_time_s'])} s of training in "
                            f"all), median {fmt(b['leakage_median'])} and "
                            f"{_pct(b['failure_rate'])} failures, against the best amortised "
                            f"model {_sign(b['vs_best_amortized'])} and against the planner "
                            f"{_sign(b['vs_planner'])}")
        if best:
            text += (f" The lowest guarded median of the budget sweep with {label} (up to "
                     f"10^5 decisions a seed): " + "; ".join(best) + ".")
    return text


def mismatch_sentence(plant: dict, plant_rl: dict) -> str:
    out = []
    for r in (r for r in ("planar3r", "puma560") if r in plant):
        rows = _rows(plant[r])
        p = rows["planner"]
        trained = [x for x in plant_rl.get(r, {}).get("rows", [])
                   if x["method"].endswith("-plant+guard")]
        b = _best(trained)
        text = (f"on the {NAMES[r]} plant the planner (planning on the model) has median "
                f"{fmt(p['leakage_median'])} and {_pct(p['failure_rate'])} failures")
        if b is not None:
            text += (f"; the best guarded group trained on the plant, "
                     f"`{b['method'].removesuffix('+guard')}`, has median "
                     f"{fmt(b['leakage_median'])}, against the planner {_sign(b['vs_planner'])}")
        out.append(text)
    return ("Under model mismatch (the env's masses, inertias and payload differ from the "
            "model's): " + "; ".join(out) + ".")


def answer(held: dict, budget: dict, plant: dict, plant_rl: dict) -> str:
    """The paragraph (module docstring); the four files' objects."""
    return " ".join([
        "On 64 held-out closed paths per set, filtered only by the model, on the primary "
        "endpoints (failure rate, median leakage over paths, paired per-path sign tests; the "
        "guard falls back along a chain of untrained maps, its margin and the best amortised "
        "model chosen on validation paths):", planner_sentence(held),
        amortized_sentence(held), rl_sentence(held, budget),
        mismatch_sentence(plant, plant_rl)])
