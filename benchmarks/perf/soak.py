"""Soak test: a million env steps through the public Gymnasium API, nothing NaN, memory flat.

Run: ``python -m ikgym.benchmarks.perf.soak [--steps 1000000] [--conservation 100000]``
(one process; minutes). It

1. steps every registered ``ikgym/`` id made by ``gym.make`` (so with Gymnasium's order
   enforcing and passive checker), cycling through the inverses, tasks and residual modes,
   with random actions from the action space and a new seed each episode, and checks that
   every observation, reward and state ``info["q"]`` is finite (an episode that ends by
   ``terminated`` is counted and reset, as a training loop would). The steps are shared out by
   the ids' speeds: the dynamic envs are ~10x slower, so they get a smaller share;
2. samples the resident set size (``/proc/self/statm``, or the peak RSS elsewhere) after the
   first tenth of the steps and at the end: memory must stay flat (growth under 20 MB);
3. runs one episode of ``--conservation`` steps of the ej env (the 3R's closed cycle, held
   Ritz map, zero residual) and checks that h(q) = c*^T q stays at h(q0) to 1e-8: the extended
   Jacobian's defining property, eq. (3).

Prints one line per id and a summary; exit code 1 if a check fails.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import resource
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.envs import ENV_IDS
from ikgym.fitting import fit
from ikgym.robots import planar3r

#: share of the steps per id (the dynamic envs step ~10x slower than the kinematic ones)
SHARE = {"ikgym/Planar3R-v0": 0.47, "ikgym/Puma560-v0": 0.47,
         "ikgym/Planar3R-Dynamics-v0": 0.03, "ikgym/Puma560-Dynamics-v0": 0.03}
INVERSES = ("ej", "pinv", "dc", "dls")
MAX_GROWTH_MB = 20.0


def rss_mb() -> float:
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def settings(env_id: str):
    """(kwargs, label) for successive episodes: every inverse, task and residual mode."""
    tasks = ("hold", "reach") if "Dynamics" in env_id else ("reach", "cycle")
    return itertools.cycle([({"inverse": inv, "task": task, "residual_mode": mode},
                             f"{inv}/{task}/{mode}")
                            for inv, task, mode in itertools.product(INVERSES, tasks,
                                                                     ("step", "episode"))])


def soak(env_id: str, steps: int, rng) -> dict:
    t0, done, episodes, ended, bad = time.perf_counter(), 0, 0, 0, []
    kinds = settings(env_id)
    envs = {}
    while done < steps:
        kwargs, label = next(kinds)
        if label not in envs:
            envs[label] = gym.make(env_id, **kwargs)
        env = envs[label]
        env.action_space.seed(int(rng.integers(2**31)))
        obs, info = env.reset(seed=int(rng.integers(2**31)))
        episodes += 1
        while done < steps:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            done += 1
            if not (np.all(np.isfinite(obs)) and np.isfinite(float(reward))
                    and np.all(np.isfinite(info["q"]))):
                bad.append(f"{label} step {done}")
            if terminated or truncated:
                ended += bool(terminated)
                break
    for env in envs.values():
        env.close()
    seconds = time.perf_counter() - t0
    return {"id": env_id, "steps": done, "episodes": episodes, "terminated": ended,
            "non_finite": len(bad), "first_bad": bad[:3], "seconds": seconds,
            "steps_per_second": done / seconds}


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
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.soak",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--conservation", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    gc.collect()
    rows: list[dict] = []
    start, sampled = rss_mb(), None
    plan = [(env_id, max(1, round(args.steps * SHARE.get(env_id, 0.05)))) for env_id in ENV_IDS]
    warm = max(1, args.steps // 10)
    for env_id, n in plan:
        first = min(n, max(0, warm - sum(r["steps"] for r in rows))) if sampled is None else 0
        parts = [soak(env_id, first, rng)] if first else []
        if first and sampled is None:
            gc.collect()
            sampled = rss_mb()
        if n > first:
            parts.append(soak(env_id, n - first, rng))
        row = {"id": env_id, **{k: sum(p[k] for p in parts) for k in
                                ("steps", "episodes", "terminated", "non_finite", "seconds")}}
        row["steps_per_second"] = row["steps"] / row["seconds"]
        rows.append(row)
        print(f"{env_id:28s} {row['steps']:8d} steps {row['episodes']:6d} episodes "
              f"{row['terminated']:4d} terminated {row['non_finite']:3d} non-finite "
              f"{row['seconds']:7.1f} s ({row['steps_per_second']:.0f} steps/s)", flush=True)
    gc.collect()
    end = rss_mb()
    growth = end - (sampled if sampled is not None else start)
    h = conservation(args.conservation)
    total = sum(r["steps"] for r in rows)
    print(f"total {total} steps; non-finite states: {sum(r['non_finite'] for r in rows)}; RSS "
          f"{start:.1f} MB at start, {sampled or start:.1f} MB after {warm} steps, {end:.1f} MB "
          f"at the end (growth {growth:+.1f} MB)")
    print(f"h(q) conservation, ej env, one episode of {h['steps']} steps: max |h - h(q0)| = "
          f"{h['max_h_change']:.2e} ({h['seconds']:.1f} s)")
    ok = (sum(r["non_finite"] for r in rows) == 0 and growth < MAX_GROWTH_MB
          and h["max_h_change"] < 1e-8 and h["steps"] == args.conservation)
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
