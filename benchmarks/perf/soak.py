"""Soak test: one long episode per env id through the public Gymnasium API, nothing NaN,
memory flat.

Run: ``python -m ikgym.benchmarks.perf.soak [--steps 1000000] [--ids ...] [--budget 600]
[--out docs/results]`` (one process; minutes). It

1. makes every registered ``ikgym/`` id (``--ids`` for a subset) with ``gym.make(id,
   duration=1e9)`` (so with Gymnasium's order enforcing and passive checker) and steps ONE
   episode of ``--steps`` random actions from the action space (or until ``--budget`` seconds
   pass: the row says how many steps ran), checking that every observation, reward and state
   ``info["q"]`` is finite. An episode that ends early by ``terminated`` (a diverged or
   singular state) is counted and reset, as a training loop would;
2. samples the resident set size (``/proc/self/statm``) after the warm-up (compiled kernels,
   caches: the first tenth of the id's steps or of its budget, whichever ends first), about
   20 times after it and at the end: the largest sample minus the warm-up sample is the id's
   growth, which must stay under 5 MB;
3. runs one episode of ``--conservation`` steps of the ej env (the 3R's closed cycle, held
   Ritz map, zero residual) and checks that h(q) = c*^T q stays at h(q0) to 1e-8: the extended
   Jacobian's defining property, eq. (3);
4. writes ``soak.json`` (rows, the command, commit, versions, machine, wall time) into
   ``--out`` (default ``results/``; the published one is ``docs/results/soak.json``) after
   every id, so a run that is stopped keeps the ids it finished (``complete`` is false until
   every id has run its ``--steps``).

The env kernels are compiled (or loaded from numba's cache) before the first id, so no
id's budget or warm-up goes to compiling. ``--total-budget`` bounds the whole run: each id
gets an equal share of the time left (an id that finishes early leaves its rest to the next
ones). Prints a progress line per id every ``--progress`` seconds, one line per id and a
summary; exit code 1 if a check fails.
"""

from __future__ import annotations

import argparse
import gc
import json
import resource
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.envs import ENV_IDS, PANDA_ENV_IDS
from ikgym.envs.warmup import compile_kernels
from ikgym.fitting import fit
from ikgym.fitting.files import output_folder, write_atomic
from ikgym.robots import planar3r

from ..provenance import provenance

INVERSES = ("ej", "pinv", "dc", "dls")
MAX_GROWTH_MB = 5.0
#: the env's duration [s]: no time limit within any soak
LONG = 1e9
RSS_SAMPLES = 20


def rss_mb() -> float:
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def long_episode(env_id: str, steps: int, budget: float, rng, progress: float = 0.0) -> dict:
    """One episode of ``steps`` random actions (fewer if ``budget`` seconds pass first); a
    progress line every ``progress`` seconds (0: none)."""
    env = gym.make(env_id, duration=LONG)
    env.action_space.seed(int(rng.integers(2**31)))
    env.reset(seed=int(rng.integers(2**31)))
    warm, every = max(1, steps // 10), max(1, (steps - steps // 10) // RSS_SAMPLES)
    t0, done, episodes, ended, bad = time.perf_counter(), 0, 1, 0, []
    samples: list[float] = []
    last = shown = t0
    while done < steps:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        done += 1
        if not (np.all(np.isfinite(obs)) and np.isfinite(float(reward))
                and np.all(np.isfinite(info["q"]))):
            bad.append(done)
        if terminated or truncated:
            ended += bool(terminated)
            episodes += 1
            env.reset(seed=int(rng.integers(2**31)))
        now = time.perf_counter()
        # the warm-up ends after a tenth of the steps or of the budget, whichever comes first;
        # then a sample every twentieth of the rest (steps or time)
        if (not samples and (done == warm or now - t0 > budget / 10)) or (
                samples and ((done - warm) % every == 0 or now - last > budget / RSS_SAMPLES)):
            gc.collect()
            samples.append(rss_mb())
            last = now
        if progress and now - shown > progress:
            shown = now
            print(f"  {env_id}: {done} of {steps} steps, {done / (now - t0):.0f} steps/s, "
                  f"RSS {rss_mb():.1f} MB", flush=True)
        if now - t0 > budget:
            break
    gc.collect()
    samples.append(rss_mb())
    env.close()
    seconds = time.perf_counter() - t0
    growth = max(samples) - samples[0]
    return {"id": env_id, "steps": done, "asked": steps, "episodes": episodes,
            "terminated": ended, "non_finite": len(bad), "first_bad": bad[:3],
            "rss_warm_mb": samples[0], "rss_growth_mb": growth,
            "rss_samples": len(samples), "seconds": seconds, "steps_per_second": done / seconds}


def conservation(steps: int) -> dict:
    """max |h(q(t)) - h(q(0))| over one ej episode of ``steps`` steps (zero residual)."""
    ritz = fit(planar3r(), "linear", tol=1e-4).map
    cycles = int(np.ceil(steps * 0.05 / 6.0))  # a cycle is 3 segments of 2 s at dt = 0.05 s
    env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle", cycles=cycles,
                   ritz_map=ritz, residual_mode="episode")
    _, info = env.reset(seed=0)
    h0, worst, zero = ritz.h(info["q"]), 0.0, np.zeros(env.action_space.shape or (), np.float32)
    t0 = time.perf_counter()
    done = 0
    while done < steps:
        _, _, terminated, truncated, info = env.step(zero)
        done += 1
        worst = max(worst, float(np.max(np.abs(ritz.h(info["q"]) - h0))))
        if terminated or truncated:
            break
    env.close()
    return {"steps": done, "max_h_change": worst, "terminated": bool(terminated),
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.soak",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1_000_000, help="steps per env id")
    p.add_argument("--ids", default=None, help="comma-separated env ids (default: all)")
    p.add_argument("--budget", type=float, default=3600.0, help="seconds per env id at most")
    p.add_argument("--total-budget", type=float, default=None,
                   help="seconds for all ids at most (each gets an equal share of the rest)")
    p.add_argument("--progress", type=float, default=60.0,
                   help="seconds between progress lines (0: none)")
    p.add_argument("--conservation", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results", help="folder of soak.json")
    args = p.parse_args(argv)
    ids = list(ENV_IDS) + list(PANDA_ENV_IDS) if args.ids is None else args.ids.split(",")
    unknown = [i for i in ids if i not in gym.registry]
    total = args.total_budget if args.total_budget is not None else args.budget * len(ids)
    if (unknown or not 0 < args.steps <= 10**8 or not 0 < args.budget <= 86400
            or not 0 < total <= 7 * 86400 or not 0 <= args.progress <= 86400):
        p.error(f"--ids must be registered ikgym ids (unknown: {unknown}), 0 < --steps <= 1e8, "
                f"0 < --budget <= 86400, 0 < --total-budget <= 604800, 0 <= --progress <= 86400")
    out = output_folder(args.out)
    compiled = compile_kernels()
    print("kernels ready: " + ", ".join(f"{k.kernel} {k.seconds:.1f} s" for k in compiled),
          flush=True)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    rows: list[dict] = []
    # the commit the run starts from, not the one it ends at
    started = provenance("python -m ikgym.benchmarks.perf.soak " + " ".join(argv))

    def write(h=None, done=False) -> tuple[bool, Path]:
        ok = (all(r["non_finite"] == 0 and r["rss_growth_mb"] < MAX_GROWTH_MB for r in rows)
              and (h is None or (h["max_h_change"] < 1e-8 and h["steps"] == args.conservation)))
        result = {"schema": "ikgym.soak/1", "ok": ok, "max_growth_mb": MAX_GROWTH_MB,
                  "complete": done and len(rows) == len(ids)
                  and all(r["steps"] == r["asked"] for r in rows),
                  "pending": ids[len(rows):], "rows": rows, "conservation": h,
                  "manifest": {**started,
                               "wall_time_s": round(time.perf_counter() - t0, 1)}}
        return ok, write_atomic(out / "soak.json", json.dumps(result, indent=1) + "\n")

    for i, env_id in enumerate(ids):
        share = (total - (time.perf_counter() - t0)) / (len(ids) - i)
        row = long_episode(env_id, args.steps, max(1.0, min(args.budget, share)), rng,
                           args.progress)
        rows.append(row)
        write()
        print(f"{env_id:28s} {row['steps']:8d} steps {row['episodes']:6d} episodes "
              f"{row['terminated']:4d} terminated {row['non_finite']:3d} non-finite "
              f"RSS {row['rss_warm_mb']:.1f} MB after warm-up, growth "
              f"{row['rss_growth_mb']:+.2f} MB, {row['seconds']:7.1f} s "
              f"({row['steps_per_second']:.0f} steps/s)", flush=True)
    h = conservation(args.conservation) if args.conservation else None
    if h is not None:
        print(f"h(q) conservation, ej env, one episode of {h['steps']} steps: max |h - h(q0)| = "
              f"{h['max_h_change']:.2e} ({h['seconds']:.1f} s)")
    ok, path = write(h, done=True)
    print(f"{'OK' if ok else 'FAILED'}; wrote {path}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
