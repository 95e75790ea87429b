"""The Monte Carlo experiment of the paper's Section V: strategies x runs x steps.

Every strategy meets the same environments (run r of seed S has the same targets,
threats and sensor/threat draws for all strategies), so strategies compare pairwise: each
paired difference is first minus second, its t-statistic has its sign
(:func:`paired_comparison`). Intervals are 95% with Student's t (:mod:`.stats`).
Results are written as they complete: ``status.json`` and ``config.toml`` first, then
``summary.csv`` and ``runs.csv`` after each strategy (each file rewritten whole and renamed
into place, so it always holds whole strategies), ``figures.png`` at the end, then
``status.json`` says ``complete``. Until then it says ``running`` and which strategies are
done: a killed experiment's folder is marked incomplete.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from mission_ctrl.config import ConfigError
from mission_ctrl.plans.files import write_text_atomic

from .run_batch import METRICS, RunMetrics, chunks, run_batch
from .output import new_figure, record_plot_error, save_figure, set_status
from .scenario import Scenario, validate
from .stats import half_width

SUMMARY_COLUMNS = (
    "strategy", "t", "runs", "found_mean", "found_std", "true_mean", "false_mean",
    "uncertainty_mean", "uncertainty_std", "alive_mean",
)
# added when a strategy flies under the networked model (empty for shared-map strategies,
# whose UAVs all hold the fused map)
NET_SUMMARY_COLUMNS = ("local_uncertainty_mean",)
RUNS_COLUMNS = ("strategy", "run", "found", "true", "false", "uncertainty", "alive")
ABLATION = ("cooperative:w_c=0", "cooperative:T=1", "cooperative:T=2", "cooperative:T=4")
# each ingredient of coordinated taken out in turn: the two-scan reward, the claims, the
# survival beyond the look-ahead (pi_v = 1), the depth
COORDINATED_ABLATION = ("coordinated:w_f2=0", "coordinated:claim=1", "coordinated:pi_v=1",
                        "coordinated:T=2")
BATCH = 64  # runs stepped together; bounds memory, amortises numpy overhead
# every step of every run is kept (5 metrics, 8 bytes each): at most 2 GB of them
MAX_RUN_STEPS = 50_000_000


def check_size(scenario: Scenario) -> None:
    """Refuse (ConfigError) an experiment whose per-step results would not fit in memory."""
    runs, T_f = scenario.experiment.runs, scenario.search.T_f
    if runs * (T_f + 1) > MAX_RUN_STEPS:
        raise ConfigError(f"runs, T_f = {runs}, {T_f}: runs x (T_f + 1) = {runs * (T_f + 1):,}, "
                          f"at most {MAX_RUN_STEPS:,} (every step of every run is kept)")


@dataclass
class StrategyResult:
    strategy: str
    metrics: RunMetrics

    def summary_rows(self) -> list[dict]:
        m = self.metrics
        n = len(m.runs)
        ddof = 1 if n > 1 else 0
        rows = []
        for t in range(m.found.shape[1]):
            rows.append({
                "strategy": self.strategy,
                "t": t,
                "runs": n,
                "found_mean": m.found[:, t].mean(),
                "found_std": m.found[:, t].std(ddof=ddof),
                "true_mean": m.true[:, t].mean(),
                "false_mean": m.false[:, t].mean(),
                "uncertainty_mean": m.uncertainty[:, t].mean(),
                "uncertainty_std": m.uncertainty[:, t].std(ddof=ddof),
                "alive_mean": m.alive[:, t].mean(),
            })
            if m.local_uncertainty is not None:  # networked: the mean over runs with UAVs
                lu = m.local_uncertainty[:, t]
                rows[-1]["local_uncertainty_mean"] = lu[~np.isnan(lu)].mean() if (
                    ~np.isnan(lu)).any() else math.nan
        return rows

    def run_rows(self) -> list[dict]:
        f = self.metrics.final()
        return [
            {"strategy": self.strategy, "run": int(r), **{k: f[k][i] for k in METRICS}}
            for i, r in enumerate(self.metrics.runs)
        ]


def with_ablation(strategies: Sequence[str]) -> tuple[str, ...]:
    """The strategies plus cooperative without rivaling force and with T = 1, 2, 4; and
    with coordinated among them, coordinated without each of its ingredients."""
    out = list(strategies)
    if "cooperative" not in out:
        out.append("cooperative")
    out += [a for a in ABLATION if a not in out]
    if "coordinated" in out:
        out += [a for a in COORDINATED_ABLATION if a not in out]
    return tuple(out)


def progress_steps(scenario: Scenario, batch: int = BATCH) -> int:
    """How many steps :func:`run_strategy` reports for all the strategies of an experiment."""
    runs = range(scenario.experiment.runs)
    return scenario.search.T_f * sum(
        len(chunks(scenario, st, runs[lo:lo + batch]))
        for st in scenario.experiment.strategies for lo in range(0, len(runs), batch))


def run_strategy(
    scenario: Scenario,
    strategy: str,
    on_step: Callable[[int], None] | None = None,
    batch: int = BATCH,
) -> StrategyResult:
    """All runs of one strategy, in batches of ``batch`` runs (fewer stepped together
    under a radio, :func:`~.batch.chunks`)."""
    parts = []
    for lo in range(0, scenario.experiment.runs, batch):
        runs = range(lo, min(lo + batch, scenario.experiment.runs))
        parts.append(run_batch(scenario, strategy, runs, on_step=on_step))
    return StrategyResult(strategy, RunMetrics.concat(parts))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _csv_text(columns: Sequence[str], rows: list[dict]) -> str:
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(columns)
    for row in rows:
        w.writerow([_fmt(row.get(c, "")) for c in columns])
    return buf.getvalue()


def summary_columns(rows: Sequence[dict]) -> tuple[str, ...]:
    """summary.csv's columns: the networked model's too if any row has them."""
    return SUMMARY_COLUMNS + (NET_SUMMARY_COLUMNS if any(
        NET_SUMMARY_COLUMNS[0] in r for r in rows) else ())


def summary_csv(rows: list[dict]) -> str:
    """The text of summary.csv for these :meth:`StrategyResult.summary_rows`."""
    return _csv_text(summary_columns(rows), rows)


def runs_csv(rows: list[dict]) -> str:
    """The text of runs.csv for these :meth:`StrategyResult.run_rows`."""
    return _csv_text(RUNS_COLUMNS, rows)


class ExperimentWriter:
    """Writes an experiment folder as strategies finish, so an interruption keeps what is
    done; every file is whole at every moment, and ``status.json`` says how far it got."""

    def __init__(self, out: Path, scenario: Scenario) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.strategies = list(scenario.experiment.strategies)
        set_status(self.out, "experiment", "running", strategies=self.strategies,
                   strategies_done=[])
        write_text_atomic(self.out / "config.toml", scenario.to_toml())
        self.summary_rows: list[dict] = []
        self.run_rows: list[dict] = []
        self.done: list[str] = []

    def add(self, result: StrategyResult) -> None:
        self.summary_rows += result.summary_rows()
        self.run_rows += result.run_rows()
        write_text_atomic(self.out / "summary.csv", summary_csv(self.summary_rows))
        write_text_atomic(self.out / "runs.csv", runs_csv(self.run_rows))
        self.done.append(result.strategy)
        set_status(self.out, strategies_done=self.done)

    def finish(self, results: Sequence[StrategyResult], title: str) -> None:
        try:
            plot(results, self.out / "figures.png", title=title)
        except Exception as e:  # a figure must never cost the experiment its results
            record_plot_error(self.out, "figures.png", e)
        set_status(self.out, status="complete")


def final_table(results: Sequence[StrategyResult]) -> str:
    """Plain-text table of the final-step values, mean and 95% half-width per strategy."""
    head = f"{'strategy':<22} {'found':>13} {'true':>6} {'false':>6} {'uncertainty':>16} {'alive':>6}"
    lines = [head, "-" * len(head)]
    for r in results:
        m = r.metrics
        f, u = m.found[:, -1], m.uncertainty[:, -1]
        lines.append(
            f"{r.strategy:<22} {f.mean():6.2f} ±{half_width(f):5.2f} {m.true[:, -1].mean():6.2f} "
            f"{m.false[:, -1].mean():6.2f} {u.mean():7.4f} ±{half_width(u):6.4f} "
            f"{m.alive[:, -1].mean():6.2f}"
        )
    return "\n".join(lines)


def paired_comparison(a: StrategyResult, b: StrategyResult, metric: str) -> dict:
    """Paired difference a - b of a final metric over the same runs (same environments).

    The convention of every t-statistic here: first minus second. ``mean`` is the mean of
    d = a - b, ``t`` = mean(d) / se(d) has the sign of ``mean`` (positive: ``a`` ends
    higher), ``wins`` counts runs where d > 0 and ``losses`` where d < 0."""
    assert np.array_equal(a.metrics.runs, b.metrics.runs)
    d = getattr(a.metrics, metric)[:, -1] - getattr(b.metrics, metric)[:, -1]
    n = len(d)
    mean = float(d.mean())
    se = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0
    if se > 0:
        t = mean / se
    else:  # every difference equal: as far from zero as can be, on the side of the mean
        t = math.copysign(math.inf, mean) if mean else 0.0
    return {
        "mean": mean,
        "se": se,
        "t": t,
        "wins": int((d > 0).sum()),
        "losses": int((d < 0).sum()),
        "n": n,
    }


def plot(results: Sequence[StrategyResult], path: Path, title: str = "") -> None:
    """figures.png: found (fig. 2), residual uncertainty (fig. 3) and UAVs alive vs time,
    each mean with its 95% confidence band (Student's t). Drawn on the Agg canvas with
    fixed margins: no pyplot, no layout engine (which would draw the figure twice)."""
    fig = new_figure((16, 4.8))
    axes = fig.subplots(1, 3)
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.115, top=0.865, wspace=0.22)
    panels = (
        ("found", "targets found (cells with ζ = 1)", "Fig. 2 analogue"),
        ("uncertainty", "residual uncertainty U(t), eq. 28", "Fig. 3 analogue"),
        ("alive", "UAVs alive", "losses"),
    )
    for ax, (metric, ylabel, name) in zip(axes, panels):
        for i, r in enumerate(results):
            a = getattr(r.metrics, metric)
            t = np.arange(a.shape[1])
            mean = a.mean(axis=0)
            half = half_width(a, axis=0)
            color = f"C{i}"
            ax.plot(t, mean, color=color, label=r.strategy)
            ax.fill_between(t, mean - half, mean + half, color=color, alpha=0.2, linewidth=0)
            if metric == "found":
                ax.plot(t, r.metrics.true.mean(axis=0), color=color, linestyle=":", linewidth=1)
        ax.set_xlabel("time step t")
        ax.set_ylabel(ylabel)
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[0].plot([], [], color="gray", linestyle=":", label="true confirmations only")
    axes[0].legend(fontsize=8)
    n = results[0].metrics.found.shape[0] if results else 0
    fig.suptitle(f"{title}: mean of {n} runs, bands = 95% confidence interval of the mean "
                 "(Student's t)")
    save_figure(fig, path, dpi=100)


def run_experiment(
    scenario: Scenario,
    out: Path | None = None,
    on_step: Callable[[str, int], None] | None = None,
) -> list[StrategyResult]:
    """Run every strategy of the scenario; write the folder ``out`` if given."""
    scenario = validate(scenario)
    check_size(scenario)
    writer = ExperimentWriter(out, scenario) if out is not None else None
    results = []
    for strategy in scenario.experiment.strategies:
        step = (lambda t, s=strategy: on_step(s, t)) if on_step else None
        result = run_strategy(scenario, strategy, on_step=step)
        results.append(result)
        if writer is not None:
            writer.add(result)
    if writer is not None:
        writer.finish(results, scenario.name)
    return results


def ablation_scenario(scenario: Scenario) -> Scenario:
    return scenario.with_values(strategies=with_ablation(scenario.experiment.strategies))


def report(scenario: Scenario, results: Sequence[StrategyResult], elapsed: float) -> str:
    """What the experiment command prints: the final table and the paired differences."""
    e, T_f = scenario.experiment, scenario.search.T_f
    lines = [f"\n{scenario.name}: {e.runs} runs x {T_f} steps, seed {e.seed}, {elapsed:.2f} s",
             f"values at t = {T_f} (mean ± 95% half-width):", final_table(results)]
    by_name = {r.strategy: r for r in results}
    wanted = [("coordinated", "cooperative"), ("cooperative", "greedy"), ("greedy", "random")]
    wanted += [(v, base) for base in ("cooperative", "coordinated") for v in by_name
               if v.startswith(base + ":")]
    pairs = [(a, b) for a, b in wanted if a in by_name and b in by_name]
    if pairs and e.runs > 1:
        lines.append("\npaired differences first - second on the same environments (found; "
                     "uncertainty; true; alive), t of the difference:")
        for a, b in pairs:
            f, u, tr, al = (paired_comparison(by_name[a], by_name[b], m)
                            for m in ("found", "uncertainty", "true", "alive"))
            lines.append(
                f"  {a} - {b}: found {f['mean']:+.2f} (t = {f['t']:+.1f}, "
                f"{f['wins']} wins / {f['losses']} losses); uncertainty "
                f"{u['mean']:+.4f} (t = {u['t']:+.1f}); true {tr['mean']:+.2f} "
                f"(t = {tr['t']:+.1f}); alive {al['mean']:+.2f} (t = {al['t']:+.1f})"
            )
    return "\n".join(lines)


def comparisons(results: Sequence[StrategyResult]) -> list[dict]:
    """Each pair of strategies (in their order: first, second) paired on every final
    metric: records of :func:`paired_comparison`, first minus second, with their names."""
    return [{"first": a.strategy, "second": b.strategy, "metric": metric,
             **paired_comparison(a, b, metric)}
            for i, a in enumerate(results) for b in results[i + 1:] for metric in METRICS]
