"""Parameter sweeps: the Cartesian product of variations, each on the same paired runs.

Work is cut into tasks of (setting, strategy, block of runs). Every run is seeded by its
own (seed, run index), so a task's result does not depend on which worker computed it or
with what: the sweep's ``sweep.csv`` is the same on one core, on a local process pool or
on a Dask cluster. Each finished task is saved at once under ``parts/``; a sweep started
again in the same folder skips what is there. Every file is written whole (a temporary
name, renamed into place).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import os
import re
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mission_ctrl.plans.files import write_text_atomic

from .run_batch import METRICS, run_batch
from .output import new_figure, save_figure
from .scenario import Scenario, ScenarioError, from_dict, parse_values
from .stats import half_width

BLOCK = 50  # runs per task
MAX_WORKERS = 1024  # worker processes on this machine (each holds a copy of the planner)
_TCP = re.compile(r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")


def check_scheduler(address: str) -> str:
    """``local`` or ``tcp://HOST:PORT``; anything else is a one-line ScenarioError."""
    m = _TCP.fullmatch(address)
    if address != "local" and not (m and 1 <= int(m.group(2)) <= 65535):
        raise ScenarioError(f"--scheduler {address!r}: must be 'local' or tcp://HOST:PORT "
                            "(port 1..65535)")
    return address


def check_workers(workers: int | None) -> int | None:
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ScenarioError(f"--workers {workers}: must be in 1..{MAX_WORKERS}")
    return workers
SWEEP_COLUMNS_TAIL = ("strategy", "run", "found", "true", "false", "uncertainty", "alive")


def parse_vary(specs: Sequence[str]) -> list[tuple[str, list]]:
    """``["w_c=0,0.5,1", "T=2,3"]`` -> ``[("w_c", [0.0, 0.5, 1.0]), ("T", [2, 3])]``."""
    out: list[tuple[str, list]] = []
    for spec in specs:
        key, eq, values = spec.partition("=")
        key = key.strip()
        if not eq or not key or not values.strip():
            raise ScenarioError(f"--vary {spec!r}: expected key=v1,v2,...")
        vals = parse_values(key, values)
        if key in ("runs", "seed", "strategies"):
            raise ScenarioError(f"--vary {key}: not a parameter of the search")
        if any(k == key for k, _ in out):
            raise ScenarioError(f"--vary {key}: given twice")
        out.append((key, vals))
    return out


def vary_from(vary: Mapping[str, Any] | Sequence[str]) -> list[tuple[str, list]]:
    """Variations given as ``{"w_c": [0, 0.5, 1]}`` (or ``--vary`` strings), checked and
    coerced exactly as ``--vary`` (the same errors)."""
    if not isinstance(vary, Mapping):
        return parse_vary(list(vary))
    specs = []
    for key, values in vary.items():
        values = [values] if isinstance(values, (str, bytes)) or not isinstance(
            values, Iterable) else list(values)
        specs.append(f"{key}=" + ",".join(_value_text(v) for v in values))
    return parse_vary(specs)


def _value_text(v: Any) -> str:
    """A value as TOML writes it (``inf``, ``true``, ``"euclidean"``)."""
    import tomli_w

    v = v.item() if hasattr(v, "item") else v  # a numpy scalar
    return tomli_w.dumps({"v": v}).partition("=")[2].strip()


@dataclass(frozen=True)
class Setting:
    """One point of the product: the varied keys and their values."""

    values: tuple[tuple[str, object], ...]

    @property
    def label(self) -> str:
        return ",".join(f"{k}={v}" for k, v in self.values) or "base"


def settings(vary: Sequence[tuple[str, list]]) -> list[Setting]:
    keys = [k for k, _ in vary]
    return [Setting(tuple(zip(keys, combo))) for combo in itertools.product(*(v for _, v in vary))]


@dataclass(frozen=True)
class Task:
    setting: Setting
    strategy: str
    runs: tuple[int, int]  # [lo, hi)

    def key(self, base: Scenario) -> str:
        doc = json.dumps([base.to_dict(), list(self.setting.values), self.strategy, self.runs],
                         sort_keys=True, default=str)
        return hashlib.sha256(doc.encode()).hexdigest()[:20]


def run_task(base: Scenario, task: Task) -> list[list]:
    """Final metrics of the task's runs: one row per run (picklable, for any worker)."""
    s = from_dict(dict(task.setting.values), base)
    m = run_batch(s, task.strategy, range(*task.runs))
    f = m.final()
    return [[int(r)] + [float(f[k][i]) for k in METRICS] for i, r in enumerate(m.runs)]


def plan_tasks(base: Scenario, vary: Sequence[tuple[str, list]], block: int = BLOCK) -> list[Task]:
    sets = settings(vary)
    for st in sets:  # refuse a bad combination before anything runs
        from_dict(dict(st.values), base)
    e = base.experiment
    return [Task(st, strat, (lo, min(lo + block, e.runs)))
            for st in sets for strat in e.strategies for lo in range(0, e.runs, block)]


def _save_part(path: Path, rows: list[list]) -> None:
    write_text_atomic(path, json.dumps(rows))


class Executor:
    """Where tasks run: ``serial``, a local process pool, or a Dask scheduler."""

    def __init__(self, kind: str = "pool", workers: int | None = None,
                 scheduler: str | None = None) -> None:
        if scheduler is not None:
            check_scheduler(scheduler)
        self.kind, self.workers, self.scheduler = kind, check_workers(workers), scheduler

    def map(self, fn: Callable, base: Scenario, tasks: Sequence[Task]) -> Iterable[tuple[Task, list]]:
        if self.kind == "serial" or not tasks:
            for t in tasks:
                yield t, fn(base, t)
        elif self.kind == "pool":
            with ProcessPoolExecutor(max_workers=self.workers or os.cpu_count() or 1) as ex:
                futures = {ex.submit(fn, base, t): t for t in tasks}
                for fut in as_completed(futures):
                    yield futures[fut], fut.result()
        else:
            yield from self._dask(fn, base, tasks)

    def _dask(self, fn, base, tasks):
        try:
            from dask.distributed import Client, LocalCluster, as_completed as dask_completed
        except ImportError:
            raise ScenarioError("--scheduler: needs dask.distributed (pip install 'coopsearch[dask]')") from None
        cluster = None
        if self.scheduler == "local":
            cluster = LocalCluster(n_workers=self.workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(self.scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as e:
                raise ScenarioError(f"--scheduler {self.scheduler}: cannot connect ({e})") from None
        try:
            futures = {client.submit(fn, base, t, pure=False): t for t in tasks}
            for fut in dask_completed(futures):
                yield futures[fut], fut.result()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def run_tasks(base: Scenario, tasks: Sequence[Task], executor: Executor | None = None,
              parts: Path | None = None,
              on_task: Callable[[int, int], None] | None = None) -> dict[str, list[list]]:
    """Every task's rows by :meth:`Task.key`; with ``parts``, each saved there as it
    finishes and the ones already there read back instead of run again."""
    results: dict[str, list[list]] = {}
    todo = []
    for t in tasks:
        saved = parts / f"{t.key(base)}.json" if parts is not None else None
        if saved is not None and saved.exists():
            results[t.key(base)] = json.loads(saved.read_text())
        else:
            todo.append(t)
    done = len(tasks) - len(todo)
    if on_task:
        on_task(done, len(tasks))
    for task, rows in (executor or Executor()).map(run_task, base, todo):
        if parts is not None:
            _save_part(parts / f"{task.key(base)}.json", rows)
        results[task.key(base)] = rows
        done += 1
        if on_task:
            on_task(done, len(tasks))
    return results


def run_sweep(base: Scenario, vary: Sequence[tuple[str, list]], out: Path,
              executor: Executor | None = None, block: int = BLOCK,
              on_task: Callable[[int, int], None] | None = None) -> Path:
    """Run (or finish) a sweep in ``out``; returns the path of ``sweep.csv``."""
    sweep_into(base, vary, plan_tasks(base, vary, block), out, executor, on_task)
    return Path(out) / "sweep.csv"


def sweep_into(base: Scenario, vary: Sequence[tuple[str, list]], tasks: Sequence[Task],
               out: Path, executor: Executor | None = None,
               on_task: Callable[[int, int], None] | None = None) -> dict[str, list[list]]:
    """Run (or finish) the tasks of a sweep in ``out`` and write its ``sweep.csv``;
    returns every task's rows (:func:`run_tasks`)."""
    out = Path(out)
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "config.toml", base.to_toml())
    write_text_atomic(out / "vary.json", json.dumps([[k, v] for k, v in vary]))
    results = run_tasks(base, tasks, executor, parts, on_task)
    write_text_atomic(out / "sweep.csv", sweep_csv(*sweep_table(base, vary, tasks, results)))
    return results


def sweep_table(base: Scenario, vary: Sequence[tuple[str, list]], tasks: Sequence[Task],
                results: dict[str, list[list]]) -> tuple[list[str], list[list]]:
    """sweep.csv's columns and rows (setting, strategy, run order), values unformatted."""
    columns = ["setting", *(k for k, _ in vary), *SWEEP_COLUMNS_TAIL]
    rows = []
    for t in tasks:
        vals = [v for _, v in t.setting.values]
        for run, *metrics in results[t.key(base)]:
            rows.append([t.setting.label, *vals, t.strategy, run, *metrics])
    return columns, rows


def sweep_csv(columns: Sequence[str], rows: Sequence[Sequence]) -> str:
    """The text of sweep.csv: metrics to 10 significant digits."""
    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(columns)
    n = len(SWEEP_COLUMNS_TAIL) - 2  # the metrics after strategy and run
    for row in rows:
        w.writerow([*row[:-n], *(f"{x:.10g}" for x in row[-n:])])
    return f.getvalue()


def assemble(base: Scenario, vary: Sequence[tuple[str, list]], out: Path,
             tasks: Sequence[Task]) -> Path:
    """sweep.csv from the saved parts, in a fixed order (setting, strategy, run)."""
    results = {t.key(base): json.loads((out / "parts" / f"{t.key(base)}.json").read_text())
               for t in tasks}
    return write_text_atomic(out / "sweep.csv", sweep_csv(*sweep_table(base, vary, tasks, results)))


def plot_sweep(csv_path: Path, png: Path) -> None:
    """sweep.png: final found and uncertainty per setting and strategy, 95% intervals
    (Student's t)."""
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    labels = list(dict.fromkeys(r["setting"] for r in rows))
    strategies = list(dict.fromkeys(r["strategy"] for r in rows))
    fig = new_figure((max(8, 1.1 * len(labels) + 4), 4.8), layout="constrained")
    axes = fig.subplots(1, 2)
    width = 0.8 / max(len(strategies), 1)
    for ax, metric, name in ((axes[0], "found", "targets found at T_f"),
                             (axes[1], "uncertainty", "residual uncertainty U(T_f)")):
        for j, strat in enumerate(strategies):
            means, halves = [], []
            for lab in labels:
                v = np.array([float(r[metric]) for r in rows
                              if r["setting"] == lab and r["strategy"] == strat])
                means.append(v.mean())
                halves.append(half_width(v))
            x = np.arange(len(labels)) + (j - (len(strategies) - 1) / 2) * width
            ax.errorbar(x, means, yerr=halves, fmt="o", capsize=3, label=strat)
        ax.set_xticks(np.arange(len(labels)))
        ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("sweep: mean over paired runs, bars = 95% confidence interval (Student's t)")
    save_figure(fig, png, dpi=110)
