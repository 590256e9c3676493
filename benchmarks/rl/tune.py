"""Hyperparameter search for the path agents with Optuna (``ikgym tune``).

A study (TPE sampler, seeded; median pruner on the EvalCallback's intermediate validation
returns) maximises the mean deterministic return of a path agent on the validation paths
(training distribution, :data:`~.generalize.VALIDATION_SEED`; never the held-out test set).
Several workers share one study through its storage: an RDB URL (``sqlite:///tune.db``, or a
PostgreSQL/MySQL URL on a cluster) or an Optuna journal file (``tune.log``, on a filesystem
every worker sees). Workers run on the bench's executors (:mod:`ikgym.benchmarks.executors`):
local processes or Ray tasks, each calling ``study.optimize`` on its share of ``n_trials``.

A storage whose database is locked by another process, or whose study of that name was created
for another robot or algorithm, is a ValueError that says so; nothing is written over it.
The best setting is written to ``<out>/<study>.json`` (atomically) at the end.
"""

from __future__ import annotations

import json
from pathlib import Path

from ...fitting.files import output_folder, write_atomic
from ...robots import require_extra
from ..executors import make_executor

SCHEMA = "ikgym.tune/1"


def require_optuna():
    return require_extra("scale", "optuna")


def suggest(trial, algo: str) -> dict:
    """The search space: learning rate, width, and per algorithm its exploration setting."""
    width = trial.suggest_categorical("width", [32, 64, 128])
    hp = {"learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)}
    if algo == "ppo":
        n_steps = trial.suggest_categorical("n_steps", [16, 32, 64])
        hp.update(n_steps=n_steps, batch_size=n_steps,
                  policy_kwargs={"net_arch": [width, width],
                                 "log_std_init": trial.suggest_float("log_std_init", -2.0, 0.0)})
    else:
        hp.update(ent_coef=trial.suggest_float("ent_coef", 1e-3, 1e-1, log=True),
                  batch_size=trial.suggest_categorical("batch_size", [32, 64, 128]),
                  policy_kwargs={"net_arch": [width, width]})
    return hp


def storage_for(storage: str | None):
    """An Optuna storage from a URL (``sqlite:///...``, ``postgresql://...``), a journal file
    path, or None (in memory: one process only)."""
    optuna = require_optuna()
    if storage is None:
        return None
    if "://" in storage:
        kwargs = {"connect_args": {"timeout": 2}} if storage.startswith("sqlite") else {}
        return optuna.storages.RDBStorage(storage, engine_kwargs=kwargs)
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(storage))


def open_study(name: str, storage: str | None, robot: str, algo: str, seed: int = 0):
    """Create or load the study ``name``; ValueError if the storage is locked or the study is
    of another robot or algorithm."""
    optuna = require_optuna()
    task = {"schema": SCHEMA, "robot": robot, "algo": algo}
    try:
        study = optuna.create_study(
            study_name=name, storage=storage_for(storage), load_if_exists=True,
            direction="maximize", sampler=optuna.samplers.TPESampler(seed=seed),
            pruner=optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=1))
        attrs = study.user_attrs
        if not attrs:
            for k, v in task.items():
                study.set_user_attr(k, v)
        elif {k: attrs.get(k) for k in task} != task:
            raise ValueError(
                f"study {name!r} in {storage!r} is a study of {attrs.get('robot')!r} / "
                f"{attrs.get('algo')!r} ({attrs.get('schema')!r}), not {robot!r} / {algo!r}; "
                f"pass another --study name or --storage")
    except Exception as err:  # sqlalchemy's OperationalError: "database is locked"
        if "locked" in str(err).lower():
            raise ValueError(f"Optuna storage {storage!r} is locked by another process; wait "
                             f"for it or pass another --storage") from None
        raise
    return study


def objective(trial, robot: str, algo: str, decisions: int, evals: int, validation: int):
    """Train with the trial's setting; report each validation return; prune on the median."""
    optuna = require_optuna()
    from .generalize import train_path_agent

    def report(step, value):
        trial.report(value, step)
        if trial.should_prune():
            raise optuna.TrialPruned()

    card, _ = train_path_agent(robot, algo, seed=trial.number, decisions=decisions,
                               out="unused", hyperparams=suggest(trial, algo), evals=evals,
                               report=report, save=False, validation=validation)
    trial.set_user_attr("wall_time_s", card["wall_time_s"])
    return card["learning_curve"][-1][1]


def worker(name: str, storage: str | None, robot: str, algo: str, n_trials: int,
           decisions: int, evals: int, validation: int, seed: int) -> int:
    """One worker's share of the study (a module-level function: it runs in pools and on Ray)."""
    optuna = require_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(name, storage, robot, algo, seed)
    study.optimize(lambda t: objective(t, robot, algo, decisions, evals, validation),
                   n_trials=n_trials)
    return n_trials


def tune(robot: str = "planar3r", algo: str = "ppo", n_trials: int = 8, study: str | None = None,
         storage: str | None = None, workers: int = 1, executor: str = "local",
         address: str | None = None, decisions: int = 600, evals: int = 4,
         validation: int = 16, seed: int = 0, out="results/tune") -> dict:
    """Run ``n_trials`` trials over ``workers`` workers; returns (and writes) the summary."""
    optuna = require_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if workers > 1 and storage is None:
        raise ValueError("several workers need a storage they share: pass --storage "
                         "sqlite:///tune.db or a journal file (tune.log)")
    name = study or f"{robot}-{algo}-paths"
    out = output_folder(out)
    handle = open_study(name, storage, robot, algo, seed)  # fails fast: locked, other study
    if workers == 1:
        handle.optimize(lambda t: objective(t, robot, algo, decisions, evals, validation),
                        n_trials=n_trials)
    else:
        shares = [n_trials // workers + (i < n_trials % workers) for i in range(workers)]
        with make_executor(executor, workers, address) as pool:
            pool.map(worker, [(name, storage, robot, algo, k, decisions, evals, validation,
                               seed + 1 + i) for i, k in enumerate(shares) if k])
        handle = open_study(name, storage, robot, algo, seed)
    trials = handle.get_trials(deepcopy=False)
    states = [t.state.name for t in trials]
    summary = {"schema": SCHEMA, "study": name, "robot": robot, "algo": algo,
               "storage": storage, "trials": len(trials),
               "complete": states.count("COMPLETE"), "pruned": states.count("PRUNED"),
               "decisions_per_trial": decisions, "best_value": None, "best_params": None}
    if summary["complete"]:
        summary.update(best_value=handle.best_value, best_params=handle.best_params,
                       best_trial=handle.best_trial.number)
    write_atomic(Path(out) / f"{name}.json", json.dumps(summary, indent=2) + "\n")
    return summary
