"""The short hyperparameter search behind ``hyperparams/{ppo,sac}.yml`` (ikgym.benchmarks.rl).

Run: ``python -m ikgym.benchmarks.rl.search [--out DIR] [--workers 2]`` (planar 3R,
task "cycle"). For every algorithm and residual mode, three settings x two seeds are trained for
a fixed budget of environment steps, on top of the yml's values, and each trained policy is
scored by its deterministic return on the training env (one closed cycle; higher is better; the
Ritz baseline is the zero action, and the best constant residual found by Nelder-Mead on the
same return is the ceiling for episode mode). The setting with the best mean over the seeds
goes into the yml; the search budget is shorter than the yml's ``n_timesteps``, which the
learning curves recorded in the agents' cards justify. It writes ``train_search.{json,md}``;
the results of the run behind today's yml are in ``docs/train_search.md``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

from ...fitting.files import output_folder, write_atomic
from ..arguments import integer
from ..pool import check_workers, stop, worker_pool

#: (algo, mode) -> (search budget in env steps, {setting label: hyperparameter overrides})
GRID: dict[tuple[str, str], tuple[int, dict[str, dict]]] = {
    ("ppo", "episode"): (30_000, {
        "lr 1e-3, log_std -1": {"learning_rate": 1e-3, "policy_kwargs": {"log_std_init": -1.0}},
        "lr 3e-4, log_std -1": {"learning_rate": 3e-4, "policy_kwargs": {"log_std_init": -1.0}},
        "lr 1e-3, log_std 0": {"learning_rate": 1e-3, "policy_kwargs": {"log_std_init": 0.0}},
    }),
    ("sac", "episode"): (30_000, {
        "lr 1e-3, ent auto": {"learning_rate": 1e-3, "ent_coef": "auto"},
        "lr 3e-4, ent auto": {"learning_rate": 3e-4, "ent_coef": "auto"},
        "lr 1e-3, ent 0.01": {"learning_rate": 1e-3, "ent_coef": 0.01},
    }),
    ("ppo", "step"): (60_000, {
        "n 1024, b 128, ep 10, lr 3e-4, g 0.995": {"n_steps": 1024, "batch_size": 128,
                                                   "n_epochs": 10, "learning_rate": 3e-4,
                                                   "gamma": 0.995},
        "n 1024, b 128, ep 10, lr 3e-4, g 0.99": {"n_steps": 1024, "batch_size": 128,
                                                  "n_epochs": 10, "learning_rate": 3e-4,
                                                  "gamma": 0.99},
        "n 2048, b 256, ep 5, lr 1e-3, g 0.995": {"n_steps": 2048, "batch_size": 256,
                                                  "n_epochs": 5, "learning_rate": 1e-3,
                                                  "gamma": 0.995},
    }),
    ("sac", "step"): (30_000, {
        "lr 1e-3, train_freq 4": {"learning_rate": 1e-3, "train_freq": 4},
        "lr 3e-4, train_freq 4": {"learning_rate": 3e-4, "train_freq": 4},
        "lr 1e-3, train_freq 1": {"learning_rate": 1e-3, "train_freq": 1},
    }),
}
SEEDS = (0, 1)


def _run(algo: str, mode: str, budget: int, label: str, overrides: dict, seed: int) -> dict:
    from .train import train

    with tempfile.TemporaryDirectory() as tmp:
        card, _ = train("planar3r", algo, mode, "cycle", budget, seed, tmp, overrides,
                        progress=False)
    return {"algo": algo, "mode": mode, "setting": label, "seed": seed,
            "timesteps": card["timesteps"], "return": card["final_return"],
            "ritz_return": card["ritz_return"], "wall_time_s": card["wall_time_s"],
            "steps_per_second": card["steps_per_second"]}


def summarise(runs: list[dict]) -> list[dict]:
    rows: dict[tuple, list[dict]] = {}
    for r in runs:
        rows.setdefault((r["algo"], r["mode"], r["setting"]), []).append(r)
    out = []
    for (algo, mode, setting), rs in rows.items():
        rets = [r["return"] for r in rs]
        out.append({"algo": algo, "mode": mode, "setting": setting, "seeds": len(rs),
                    "timesteps": rs[0]["timesteps"], "return_mean": statistics.mean(rets),
                    "return_std": statistics.stdev(rets) if len(rets) > 1 else 0.0,
                    "returns": rets,
                    "wall_time_s": statistics.mean(r["wall_time_s"] for r in rs),
                    "steps_per_second": statistics.mean(r["steps_per_second"] for r in rs)})
    for (algo, mode) in GRID:
        group = [r for r in out if (r["algo"], r["mode"]) == (algo, mode)]
        best = max(group, key=lambda r: r["return_mean"])
        for r in group:
            r["chosen"] = r is best
    return out


def markdown(rows: list[dict]) -> str:
    lines = ["| algo | mode | setting | env steps | return (mean ± std, 2 seeds) | per seed | "
             "wall [s] | steps/s | chosen |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        per_seed = ", ".join(f"{x:.3f}" for x in r["returns"])
        lines.append(f"| {r['algo']} | {r['mode']} | {r['setting']} | {r['timesteps']} | "
                     f"{r['return_mean']:.3f} ± {r['return_std']:.3f} | {per_seed} | "
                     f"{r['wall_time_s']:.1f} | {r['steps_per_second']:.0f} | "
                     f"{'*' if r['chosen'] else ''} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.rl.search",
                                description=__doc__.split("\n")[0])
    p.add_argument("--out", default="results", help="writes train_search.{json,md} here")
    p.add_argument("--workers", type=integer, help="parallel processes (default: up to 2; at "
                   "most the machine's cores)")
    p.add_argument("--force-workers", action="store_true")
    args = p.parse_args(argv)
    try:
        args.workers = check_workers(args.workers, args.force_workers)
        out = output_folder(args.out)
    except (ValueError, OSError) as err:
        p.exit(2, f"{p.prog}: error: {err}\n")
    jobs = [(algo, mode, budget, label, overrides, seed)
            for (algo, mode), (budget, settings) in GRID.items()
            for label, overrides in settings.items() for seed in SEEDS]
    jobs.sort(key=lambda j: j[2] * (8 if j[1] == "step" else 1), reverse=True)  # long first
    t0 = time.perf_counter()
    pool = worker_pool(args.workers)
    try:
        runs = list(pool.map(_run, *zip(*jobs, strict=True)))
    except KeyboardInterrupt:
        stop(pool)
        p.exit(130, f"{p.prog}: interrupted; nothing written\n")
    pool.shutdown()
    rows = summarise(runs)
    rows.sort(key=lambda r: (r["algo"], r["mode"], -r["return_mean"]))
    meta = {"seconds": time.perf_counter() - t0, "workers": args.workers, "seeds": SEEDS}
    write_atomic(out / "train_search.json",
                 json.dumps({"meta": meta, "rows": rows, "runs": runs}, indent=2) + "\n")
    table = markdown(rows)
    write_atomic(out / "train_search.md", table + "\n")
    print(table)
    print(f"{len(runs)} runs in {meta['seconds']:.0f} s on {args.workers} workers; "
          f"wrote {out}/train_search.json and .md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
