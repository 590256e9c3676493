"""Steps per second of the ikgym envs beside Gymnasium's Acrobot-v1 and CartPoleVectorEnv.

Run: ``python -m ikgym.benchmarks.perf.env_speed`` (about a minute). ``--targets FILE`` instead
measures the target table of the engine (every env id of it beside Acrobot-v1, the vector envs
beside CartPoleVectorEnv and MuJoCo's ``rollout`` of the bare Panda, each with the engine it ran;
wall-time rates and CPU-time rates, which a loaded machine distorts less) and writes it as JSON
with its manifest (``docs/results/speed.json``); ``--single`` prints that table's single envs
only, ``--profile`` what one step of each of them costs (kernel, rest, reset). Prints, from one run:
single-env steps/s of every id and inverse (unwrapped, zero actions, resets included, best of
``REPEATS``); native vector-env steps/s at N = 1, 64, 1024, 4096 beside CartPoleVectorEnv; and
the latency of the first and of later ``gym.make`` / ``gym.make_vec`` calls. Compilation (numba,
cached on disk) is warmed up before timing.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import time
from pathlib import Path
from typing import NamedTuple

import gymnasium as gym
import numpy as np

from ikgym.envs import ENV_IDS, INVERSES

from ...fitting.files import write_atomic
from ..provenance import provenance

REPEATS = 2
SIZES = (1, 64, 1024, 4096)


def compile_first() -> None:
    """Fill numba's cache before timing: on an empty cache an env of ``kernel="auto"`` steps on
    numpy while its kernel compiles, and its rate would be numpy's."""
    from ikgym.envs.warmup import compile_missing

    compile_missing()


def zero_action(space):
    return 1 if isinstance(space, gym.spaces.Discrete) else np.zeros(space.shape, space.dtype)


def single_rate(env_id: str, steps: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs).unwrapped
    best = _rate(env, steps)
    env.close()
    return best


def vector_rate(make, num: int, seconds: float = 0.5) -> float:
    return vector_rates(make, num, seconds)[0]


class VectorRates(NamedTuple):
    wall: float  #: steps/s of wall time
    cpu: float  #: steps/s of this process's CPU time, summed over its threads
    engine: str | None  #: the engine the timed env stepped with (None: not an ikgym env)


def vector_rates(make, num: int, seconds: float = 0.5) -> VectorRates:
    """The rates of ``make(num)``, the best of REPEATS rounds of ``seconds`` each."""
    env = make(num)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
    if isinstance(env.single_action_space, gym.spaces.Discrete):
        a = np.ones(num, dtype=env.action_space.dtype)
    env.step(a)
    best, best_cpu = 0.0, 0.0
    for _ in range(REPEATS):
        steps, t0, c0 = 0, time.perf_counter(), time.process_time()
        while steps == 0 or time.perf_counter() - t0 < seconds:
            env.step(a)
            steps += 1
        best = max(best, steps * num / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, steps * num / max(time.process_time() - c0, 1e-9))
    env.close()
    return VectorRates(best, best_cpu, getattr(getattr(env, "core", None), "engine", None))


def native(env_id: str, **kwargs):
    return lambda num: gym.make_vec(env_id, num_envs=num,
                                    vectorization_mode="vector_entry_point", **kwargs)


def latency(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) * 1e3


def main() -> None:
    compile_first()
    first_make = latency(lambda: gym.make("ikgym/Puma560-v0"))
    later_make = min(latency(lambda: gym.make("ikgym/Puma560-v0")) for _ in range(5))
    make_vec = latency(lambda: native("ikgym/Puma560-v0")(8))
    make_vec_sync = latency(lambda: gym.make_vec("ikgym/Puma560-v0", num_envs=8,
                                                 vectorization_mode="sync"))
    print("latency [ms]: first gym.make('ikgym/Puma560-v0') after import "
          f"{first_make:.0f}, later makes {later_make:.1f}; make_vec of 8 PUMA envs: native "
          f"{make_vec:.1f}, sync {make_vec_sync:.1f}\n")

    acrobot = single_rate("Acrobot-v1", 5000)
    print(f"{'single env (unwrapped, zero action)':44s} {'steps/s':>9s} {'vs Acrobot':>11s}")
    print(f"{'Acrobot-v1':44s} {acrobot:9.0f} {1.0:10.2f}x")
    for env_id in ENV_IDS:
        dynamic = "Dynamics" in env_id
        for inverse in INVERSES:
            for backend in (("analytic", "pymunk") if env_id == "ikgym/Planar3R-Dynamics-v0"
                            else ("",)):
                kwargs = {"inverse": inverse, **({"backend": backend} if backend else {})}
                rate = single_rate(env_id, 150 if dynamic else 2000, **kwargs)
                label = f"{env_id} {inverse} {backend}".strip()
                print(f"{label:44s} {rate:9.0f} {rate / acrobot:10.2f}x")

    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    cases = {
        "CartPoleVectorEnv": CartPoleVectorEnv,
        "ikgym/Planar3R-v0 ej": native("ikgym/Planar3R-v0", inverse="ej"),
        "ikgym/Planar3R-v0 ej cycle": native("ikgym/Planar3R-v0", inverse="ej", task="cycle"),
        "ikgym/Puma560-v0 ej": native("ikgym/Puma560-v0", inverse="ej"),
        "ikgym/Planar3R-Dynamics-v0 ej": native("ikgym/Planar3R-Dynamics-v0", inverse="ej"),
    }
    print(f"\n{'native vector env, steps/s in total':32s}"
          + "".join(f"{'N = ' + str(n):>13s}" for n in SIZES))
    rates = {name: [vector_rate(make, n) for n in SIZES] for name, make in cases.items()}
    for name, row in rates.items():
        print(f"{name:32s}" + "".join(f"{r:13.0f}" for r in row))
    cart = rates["CartPoleVectorEnv"]
    for name, row in rates.items():
        if name != "CartPoleVectorEnv":
            print(f"{name:32s}" + "".join(f"{r / c:12.3f}x" for r, c in zip(row, cart,
                                                                             strict=True)))


#: the single envs of the target table: (label, maker, steps timed, target ratio vs Acrobot)
def _single_targets():
    from ..paths.path_env import PathCycleEnv

    return [
        ("ikgym/Planar3R-v0 ej", lambda: gym.make("ikgym/Planar3R-v0"), 3000, 2.0),
        ("ikgym/Puma560-v0 ej", lambda: gym.make("ikgym/Puma560-v0"), 3000, 2.0),
        ("PathCycleEnv 3R ej", lambda: PathCycleEnv("planar3r"), 1000, 1.0),
        ("ikgym/Panda-v0 ej", lambda: gym.make("ikgym/Panda-v0"), 300, 1.0),
        ("ikgym/Planar3R-Dynamics-v0 ej", lambda: gym.make("ikgym/Planar3R-Dynamics-v0"), 1000,
         0.5),
        ("ikgym/Puma560-Dynamics-v0 ej", lambda: gym.make("ikgym/Puma560-Dynamics-v0"), 100,
         0.5),
        ("ikgym/Panda-Dynamics-v0 ej", lambda: gym.make("ikgym/Panda-Dynamics-v0"), 60, 0.1),
    ]


def _rate(env, steps: int) -> float:
    return _rates(env, steps)[0]


def _rates(env, steps: int) -> tuple[float, float]:
    """(steps/s of wall time, steps/s of CPU time), each the best of REPEATS rounds. CPU time
    is what a step costs on a machine other processes share; wall time is what it takes."""
    a = zero_action(env.action_space)
    best, best_cpu = 0.0, 0.0
    for _ in range(REPEATS + 1):  # the first round warms up
        env.reset(seed=0)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        best = max(best, steps / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, steps / max(time.process_time() - c0, 1e-9))
    return best, best_cpu


def single_targets() -> list[dict]:
    """The target table's single envs beside Acrobot-v1 of the same run."""
    compile_first()
    acrobot_env = gym.make("Acrobot-v1").unwrapped
    acrobot, acrobot_cpu = _rates(acrobot_env, 5000)
    single = [{"env": "Acrobot-v1", "steps_per_s": acrobot, "ratio": 1.0,
               "cpu_steps_per_s": acrobot_cpu, "cpu_ratio": 1.0}]
    for label, make, steps, target in _single_targets():
        env = make().unwrapped
        rate, cpu = _rates(env, steps)
        single.append({"env": label, "steps_per_s": rate, "ratio": rate / acrobot,
                       "cpu_steps_per_s": cpu, "cpu_ratio": cpu / acrobot_cpu,
                       "target_ratio": target, "engine": env.core.engine})
    return single


def _per_call(fn, calls: int) -> float:
    """CPU microseconds a call of fn, the best of REPEATS + 1 rounds of ``calls`` calls."""
    best = np.inf
    for _ in range(REPEATS + 1):
        c0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - c0) / calls)
    return best * 1e6


def step_profile() -> list[dict]:
    """What one step of each single env of the target table costs, in CPU microseconds: the
    step (zero action, resets included), the compiled kernel called alone on the env's own
    arguments (the numba dispatch included), the rest of the step (Python), and a reset."""
    compile_first()
    acrobot = gym.make("Acrobot-v1").unwrapped
    rows = [{"env": "Acrobot-v1", "step_us": 1e6 / _rates(acrobot, 5000)[1]}]
    for label, make, steps, _ in _single_targets():
        env = make().unwrapped
        step = 1e6 / _rates(env, steps)[1]
        core = env.core
        kernel, args, _ = core._kernel_call(np.zeros((1, core.inverse.action_dim)))
        call = _per_call(functools.partial(kernel, *args), 2000)
        env.reset(seed=0)
        reset = _per_call(env.reset, 5 if "PathCycle" in label else 50)
        rows.append({"env": label, "step_us": step, "kernel_us": call, "rest_us": step - call,
                     "reset_us": reset})
    return rows


def targets() -> dict:
    """The target table: steps/s, the ratio to the reference of the same run, the engine."""
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    single = single_targets()
    cart = {n: vector_rates(CartPoleVectorEnv, n) for n in (1024, 4096)}
    vector = [{"env": "CartPoleVectorEnv", "num_envs": n, "steps_per_s": r, "ratio": 1.0,
               "cpu_steps_per_s": c} for n, (r, c, _) in cart.items()]
    mujoco = mujoco_rollout_rate(4096)
    vector.append({"env": "MuJoCo rollout, bare Panda", "num_envs": 4096, "steps_per_s": mujoco,
                   "ratio": mujoco / cart[4096][0]})
    for env_id, n, target in (("ikgym/Planar3R-v0", 4096, 1e6),
                              ("ikgym/Planar3R-Dynamics-v0", 1024, 1e5),
                              ("ikgym/Panda-v0", 4096, mujoco)):
        make = native(env_id, inverse="ej")
        rate, cpu, engine = vector_rates(make, n)
        vector.append({"env": f"{env_id} ej", "num_envs": n, "steps_per_s": rate,
                       "ratio": rate / cart[n][0], "cpu_steps_per_s": cpu,
                       "target_steps_per_s": target, "engine": engine})
    return {"single": single, "vector": vector}


def mujoco_rollout_rate(num: int, nstep: int = 10) -> float:
    """Physics steps/s of MuJoCo's multithreaded ``rollout`` on ``num`` copies of the bare Panda
    (the geometry-free URDF the mujoco backend loads, MuJoCo's default integrator and timestep,
    zero torque), one MjData per core, best of REPEATS after a warm-up."""
    import mujoco
    from mujoco import rollout

    from ikgym.robots import panda
    from ikgym.robots.urdf import without_geometry

    arm = panda("pose")
    model = mujoco.MjModel.from_xml_string(without_geometry(arm.urdf, arm.locked_joints))
    datas = [mujoco.MjData(model) for _ in range(os.cpu_count() or 1)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, datas[0], start, spec)
    state0 = np.tile(start, (num, 1))
    control = np.zeros((num, nstep, model.nu))
    best = 0.0
    with rollout.Rollout(nthread=len(datas)) as pool:
        for _ in range(REPEATS + 1):
            t0 = time.perf_counter()
            pool.rollout(model, datas, state0, control, nstep=nstep)
            best = max(best, num * nstep / (time.perf_counter() - t0))
    return best


def write_targets(path: str) -> dict:
    Path(path).parent.mkdir(parents=True, exist_ok=True)  # fails now, not after the run
    start = time.perf_counter()
    result = targets()
    command = "python -m ikgym.benchmarks.perf.env_speed --targets " + path
    result["manifest"] = provenance(command, time.perf_counter() - start)
    write_atomic(path, json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", metavar="FILE", help="measure the target table and write "
                        "it as JSON (docs/results/speed.json)")
    parser.add_argument("--single", action="store_true", help="only the target table's single "
                        "envs (printed, nothing written), with the load average")
    parser.add_argument("--profile", action="store_true", help="what one step of each "
                        "single env costs: the kernel, the rest, a reset (CPU microseconds)")
    args = parser.parse_args()
    if args.profile:
        print(f"load average {os.getloadavg()[0]:.2f}")
        print(f"{'CPU us':32s} {'step':>7s} {'kernel':>7s} {'rest':>7s} {'reset':>9s}")
        for row in step_profile():
            print(f"{row['env']:32s} {row['step_us']:7.1f}" + "".join(
                f" {row[k]:{w}.1f}" for k, w in (("kernel_us", 7), ("rest_us", 7),
                                                 ("reset_us", 9)) if k in row))
        print(f"load average {os.getloadavg()[0]:.2f}")
    elif args.single:
        print(f"load average {os.getloadavg()[0]:.2f}")
        for row in single_targets():
            print(f"{row['env']:32s} {row['cpu_steps_per_s']:9.0f} CPU steps/s "
                  f"{row['cpu_ratio']:6.2f}x (target {row.get('target_ratio', 1.0)}x), "
                  f"wall {row['steps_per_s']:9.0f} {row['ratio']:6.2f}x")
        print(f"load average {os.getloadavg()[0]:.2f}")
    elif args.targets:
        for row in (out := write_targets(args.targets))["single"] + out["vector"]:
            print(json.dumps(row), file=sys.stdout)
    else:
        main()
