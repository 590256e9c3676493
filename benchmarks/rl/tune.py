"""Hyperparameter search for the path agents with Optuna (``ikgym tune``).

A study (TPE sampler, seeded; median pruner on the EvalCallback's intermediate validation
returns) maximises the mean deterministic return of a path agent on the validation paths
(training distribution, :data:`~.generalize.VALIDATION_SEED`; never the held-out test set).
Several workers share one study through its storage: an SQLite file (``sqlite:///tune.db``)
or an Optuna journal file (``tune.log``, on a filesystem every worker sees), both kept under
``--out``. Workers run on the bench's executors (:mod:`ikgym.benchmarks.executors`):
local processes or Ray tasks, each calling ``study.optimize`` on its share of ``n_trials``.

A storage whose database is locked by another process, or whose study of that name was created
for another robot or algorithm, is a ValueError that says so; nothing is written over it.
The best setting is written to ``<out>/<study>.json`` (atomically) at the end.
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

from ...fitting.files import Interrupted, output_folder, under, write_atomic
from ...robots import positive_int, require_extra
from ...robots.validation import printable
from ..executors import make_executor
from ..pool import Terminated, check_workers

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


#: a study name is a plain file name: it names ``<out>/<study>.json``
STUDY = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
MAX_STORAGE_BYTES = 1 << 30  #: 1 GiB: a study of thousands of trials is a few MB


def study_name(name: str | None, robot: str, algo: str) -> str:
    """``--study`` checked: letters, digits, ``.``, ``_``, ``-`` (no path, no control text)."""
    name = f"{robot}-{algo}-paths" if name is None else name
    if not STUDY.fullmatch(name):
        raise ValueError(f"--study {printable(name)} must be 1-100 letters, digits, '.', '_' "
                         f"or '-', starting with a letter or digit (it names <out>/<study>.json)")
    return name


def storage_path(storage: str | None, out) -> tuple[str, Path] | None:
    """``--storage`` as (kind, file) under ``out``: ``sqlite:///tune.db`` or ``tune.db`` (an
    SQLite file), or any other name (an Optuna journal file). Other URLs (PostgreSQL, MySQL,
    ...), paths leaving ``out``, and targets that are not regular files (a FIFO, a device, a
    folder) or are larger than 1 GiB are refused with one line, before Optuna opens anything."""
    if storage is None:
        return None
    text = storage
    if "://" in text:
        if not text.startswith("sqlite:///"):
            raise ValueError(f"--storage {printable(storage)}: only sqlite:///<file> or a journal "
                             f"file under --out is accepted; give e.g. sqlite:///tune.db")
        text, kind = text[len("sqlite:///"):], "sqlite"
    else:
        kind = "sqlite" if text.endswith((".db", ".sqlite", ".sqlite3")) else "journal"
    path = under(out, text, "--storage")
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return kind, path
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"--storage {printable(storage)} is not a regular file; give a "
                         f"database or journal file")
    if st.st_size > MAX_STORAGE_BYTES:
        raise ValueError(f"--storage {printable(storage)} is {st.st_size} bytes, more than "
                         f"{MAX_STORAGE_BYTES}; give another storage")
    return kind, path


def storage_for(storage: tuple[str, Path] | None):
    """An Optuna storage from :func:`storage_path`'s (kind, file), or None (in memory)."""
    optuna = require_optuna()
    if storage is None:
        return None
    kind, path = storage
    if kind == "sqlite":
        return optuna.storages.RDBStorage(f"sqlite:///{path}",
                                          engine_kwargs={"connect_args": {"timeout": 2}})
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(str(path)))


def open_study(name: str, storage: tuple[str, Path] | None, robot: str, algo: str,
               seed: int = 0):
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
            where = printable(storage[1]) if storage else "memory"
            raise ValueError(
                f"study {name!r} in {where} is a study of {attrs.get('robot')!r} / "
                f"{attrs.get('algo')!r} ({attrs.get('schema')!r}), not {robot!r} / {algo!r}; "
                f"pass another --study name or --storage")
    except ValueError:
        raise
    except Exception as err:  # sqlalchemy's OperationalError ("database is locked"), a bad file
        where = printable(storage[1]) if storage else "memory"
        if "locked" in str(err).lower():
            raise ValueError(f"Optuna storage {where} is locked by another process; wait "
                             f"for it or pass another --storage") from None
        first = " ".join(str(err).split())[:200]
        raise ValueError(f"Optuna storage {where} cannot be opened ({type(err).__name__}: "
                         f"{first}); give an Optuna sqlite or journal file") from None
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


def worker(name: str, storage: tuple[str, Path] | None, robot: str, algo: str, n_trials: int,
           decisions: int, evals: int, validation: int, seed: int) -> int:
    """One worker's share of the study (a module-level function: it runs in pools and on Ray)."""
    optuna = require_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(name, storage, robot, algo, seed)
    study.optimize(lambda t: objective(t, robot, algo, decisions, evals, validation),
                   n_trials=n_trials)
    return n_trials


def interrupted_trials(name, where, robot, algo, seed, before: set) -> str:
    """After Ctrl-C: mark this run's RUNNING trials FAIL; say what the storage kept."""
    optuna = require_optuna()
    if where is None:
        return "nothing written (the study was in memory; pass --storage to keep trials)"
    handle = open_study(name, where, robot, algo, seed)
    FAIL = optuna.trial.TrialState.FAIL
    for t in handle.get_trials(deepcopy=False):
        if t.number not in before and t.state == optuna.trial.TrialState.RUNNING:
            handle.tell(t.number, state=FAIL)  # a worker stopped inside it
    trials = handle.get_trials(deepcopy=False)
    complete = sum(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    failed = sum(t.state == FAIL for t in trials if t.number not in before)
    return (f"study {name!r} in {printable(where[1])} keeps {len(trials)} trials ({complete} "
            f"complete; {failed} of this run interrupted, marked FAIL); rerun the same command "
            f"to continue")


def tune(robot: str = "planar3r", algo: str = "ppo", n_trials: int = 8, study: str | None = None,
         storage: str | None = None, workers: int = 1, executor: str = "local",
         address: str | None = None, decisions: int = 600, evals: int = 4,
         validation: int = 16, seed: int = 0, out="results/tune",
         progress: bool = False, force_workers: bool = False) -> dict:
    """Run ``n_trials`` trials over ``workers`` workers; returns (and writes) the summary.

    Everything is checked before any work: the study name (a plain file name), the storage (a
    file under ``out``, :func:`storage_path`), the sizes. Ctrl-C marks the trials this run left
    RUNNING as FAIL and raises :class:`~ikgym.fitting.files.Interrupted` saying what the
    storage kept (a rerun with the same ``--study`` and ``--storage`` continues the study)."""
    optuna = require_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    n_trials = positive_int(n_trials, "n_trials", maximum=10_000)
    workers = check_workers(workers, force_workers)
    decisions = positive_int(decisions, "decisions", maximum=10**8)
    name = study_name(study, robot, algo)
    if workers > 1 and storage is None:
        raise ValueError("several workers need a storage they share: pass --storage "
                         "sqlite:///tune.db or a journal file (tune.log), kept under --out")
    out = output_folder(out)
    where = storage_path(storage, out)
    handle = open_study(name, where, robot, algo, seed)  # fails fast: locked, other study
    before = {t.number for t in handle.get_trials(deepcopy=False)}
    try:
        if workers == 1:
            handle.optimize(lambda t: objective(t, robot, algo, decisions, evals, validation),
                            n_trials=n_trials, show_progress_bar=progress)
        else:
            shares = [n_trials // workers + (i < n_trials % workers) for i in range(workers)]
            with make_executor(executor, workers, address) as pool:
                pool.map(worker, [(name, where, robot, algo, k, decisions, evals, validation,
                                   seed + 1 + i) for i, k in enumerate(shares) if k])
            handle = open_study(name, where, robot, algo, seed)
    except KeyboardInterrupt:
        raise Interrupted(interrupted_trials(name, where, robot, algo, seed, before)) from None
    except Terminated:  # SIGTERM/SIGHUP: the same bookkeeping, then the signal's exit
        interrupted_trials(name, where, robot, algo, seed, before)
        raise
    trials = handle.get_trials(deepcopy=False)
    states = [t.state.name for t in trials]
    summary = {"schema": SCHEMA, "study": name, "robot": robot, "algo": algo,
               "storage": None if where is None else str(where[1]), "trials": len(trials),
               "complete": states.count("COMPLETE"), "pruned": states.count("PRUNED"),
               "decisions_per_trial": decisions, "best_value": None, "best_params": None}
    if summary["complete"]:
        summary.update(best_value=handle.best_value, best_params=handle.best_params,
                       best_trial=handle.best_trial.number)
    write_atomic(Path(out) / f"{name}.json", json.dumps(summary, indent=2) + "\n")
    return summary
