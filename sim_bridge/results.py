"""What the Python API (:mod:`sim_bridge.api`) returns: arrays and records, no files.

Each result can give back the text of the file the command writes for it
(``summary_csv()``, ``run_csv()``, ``sweep_csv()``), equal byte for byte, and its rows as
records (lists of dicts, no pandas needed: ``pandas.DataFrame(result.to_records())``
makes a table of them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from . import experiment as ex
from .run_batch import METRICS, RunMetrics
from .output import run_csv_line
from .scenario import Scenario
from .stats import half_width


def _plain(row: dict) -> dict:
    """A record with Python numbers (numpy scalars as ints and floats)."""
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in row.items()}


@dataclass
class ExperimentResult:
    """Every strategy's runs of one experiment: per-step arrays ``(runs, T_f + 1)``."""

    scenario: Scenario  # as run (strategies, runs, seed included)
    results: list[ex.StrategyResult]
    elapsed_s: float
    out: Path | None = None  # the folder written, if any

    @property
    def strategies(self) -> tuple[str, ...]:
        return tuple(r.strategy for r in self.results)

    def __getitem__(self, strategy: str) -> RunMetrics:
        """The runs of one strategy: ``.found``, ``.true``, ``.false``, ``.uncertainty``,
        ``.alive``, each ``(runs, T_f + 1)``, and ``.runs`` (the run indices)."""
        for r in self.results:
            if r.strategy == strategy:
                return r.metrics
        raise KeyError(f"{strategy!r}: not a strategy of this experiment "
                       f"({', '.join(self.strategies)})")

    @property
    def arrays(self) -> dict[str, dict[str, np.ndarray]]:
        """``arrays[strategy][metric]``: the ``(runs, T_f + 1)`` array of that metric."""
        return {r.strategy: {m: getattr(r.metrics, m) for m in METRICS} for r in self.results}

    @cached_property
    def _summary(self) -> list[dict]:
        return [row for r in self.results for row in r.summary_rows()]

    @cached_property
    def _runs(self) -> list[dict]:
        return [row for r in self.results for row in r.run_rows()]

    def to_records(self, table: str = "summary") -> list[dict]:
        """The rows of ``summary`` (summary.csv: per strategy and step, means and standard
        deviations), ``runs`` (runs.csv: per strategy and run, the final values) or
        ``comparisons`` (paired differences, first minus second), as dicts."""
        tables = {"summary": lambda: self._summary, "runs": lambda: self._runs,
                  "comparisons": self.comparisons}
        if table not in tables:
            raise ValueError(f"table {table!r}: one of {', '.join(tables)}")
        return [_plain(row) for row in tables[table]()]

    def summary_csv(self) -> str:
        return ex.summary_csv(self._summary)

    def runs_csv(self) -> str:
        return ex.runs_csv(self._runs)

    def interval(self, strategy: str, metric: str, level: float = 0.95
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The mean of ``metric`` at every step and the half-width of its ``level``
        confidence interval (Student's t, runs - 1 degrees of freedom)."""
        a = getattr(self[strategy], metric)
        return a.mean(axis=0), half_width(a, axis=0, level=level)

    def comparisons(self) -> list[dict]:
        """Each pair of strategies on every final metric: mean, se, t, wins and losses of
        the paired difference first minus second (``t`` has the difference's sign)."""
        return ex.comparisons(self.results)

    def report(self) -> str:
        """What ``coopsearch experiment`` prints."""
        return ex.report(self.scenario, self.results, self.elapsed_s)


@dataclass
class RunResult:
    """One mission: its per-step metrics, each vehicle's path and its summary."""

    scenario: Scenario  # as flown (the run's config.toml)
    strategy: str
    seed: int
    transport: str
    columns: tuple[str, ...]  # run.csv's
    rows: list[dict]  # run.csv's rows, t = 0, 1, ...
    summary: dict[str, Any]  # summary.json's
    out: Path | None = None

    @property
    def metrics(self) -> dict[str, np.ndarray]:
        """Each column of run.csv as an array over the steps flown (``t`` included)."""
        return {c: np.array([float(r[c]) for r in self.rows]) for c in self.columns}

    @property
    def paths(self) -> list[list[int]]:
        """Each vehicle's cells, one per step it flew (from t = 0)."""
        return [list(v["cells"]) for v in self.summary["vehicles"]]

    @property
    def final(self) -> dict[str, Any]:
        return dict(self.summary["final"])

    @property
    def error(self) -> str | None:
        return self.summary.get("error")

    def to_records(self) -> list[dict]:
        return [_plain(r) for r in self.rows]

    def run_csv(self) -> str:
        """The text of run.csv."""
        from .output import csv_line

        return csv_line(self.columns) + "".join(run_csv_line(r, self.columns) for r in self.rows)


@dataclass
class SweepResult:
    """A sweep's rows: one per setting, strategy and run (sweep.csv's, unformatted)."""

    scenario: Scenario
    vary: list[tuple[str, list]]
    columns: list[str]
    rows: list[list]
    out: Path | None = None
    plot_errors: list[str] = field(default_factory=list)  # figures that were not drawn

    @property
    def path(self) -> Path | None:
        return None if self.out is None else self.out / "sweep.csv"

    def to_records(self) -> list[dict]:
        return [dict(zip(self.columns, row)) for row in self.rows]

    @property
    def records(self) -> list[dict]:
        return self.to_records()

    def sweep_csv(self) -> str:
        from .sweep import sweep_csv

        return sweep_csv(self.columns, self.rows)

    def summary(self, level: float = 0.95) -> list[dict]:
        """Per setting and strategy: runs, and each metric's mean and confidence
        half-width (``found_mean``, ``found_half``, ...; Student's t)."""
        groups: dict[tuple[str, str], list[dict]] = {}
        for rec in self.to_records():
            groups.setdefault((rec["setting"], rec["strategy"]), []).append(rec)
        out = []
        for (setting, strategy), recs in groups.items():
            row: dict[str, Any] = {"setting": setting, "strategy": strategy, "runs": len(recs)}
            for m in METRICS:
                v = np.array([r[m] for r in recs], dtype=float)
                row[f"{m}_mean"], row[f"{m}_half"] = float(v.mean()), float(half_width(v, level=level))
            out.append(row)
        return out


@dataclass
class PlanResult:
    """An open-loop plan: each vehicle's cells and mission, and its expected value."""

    scenario: Scenario
    strategy: str
    plan: Any  # mission_ctrl.search.open_loop.OpenLoopPlan
    threats: list[int]
    autopilot: str
    files: list[Path] = field(default_factory=list)
    out: Path | None = None

    @property
    def cells(self) -> list[list[int]]:
        """Each vehicle's cells at t = 0..T_f."""
        return [[int(c) for c in self.plan.cells[:, i]] for i in range(self.plan.cells.shape[1])]

    @property
    def expected(self) -> dict[str, float]:
        p = self.plan
        return {"coverage": float(p.expected_coverage),
                "uncertainty": float(p.expected_uncertainty),
                "survivors": float(p.expected_survivors)}

    @cached_property
    def missions(self) -> list[Any]:
        """Each vehicle's mission (:class:`mission_ctrl.plans.Plan`, ``.items``: takeoff,
        one waypoint per cell, RTL), as the plan's .plan and .waypoints files hold it."""
        from .output import mission_plans

        return mission_plans(self.scenario, self.cells, self.threats, self.autopilot)
