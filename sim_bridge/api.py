"""The Python API: experiments, single runs, sweeps and plans, with results as arrays and
records; ``coopsearch`` is a thin layer over these functions.

    from sim_bridge import api
    s = api.scenario("paper", T_f=100)
    res = api.experiment(s, runs=20, seed=0)
    res["cooperative"].found          # (20, 101): targets found, per run and step
    api.run(s, "greedy", seed=4).metrics["uncertainty"]

Nothing is written unless ``out`` is given; then the folder is the command's, file for
file (``coopsearch experiment --out DIR`` and ``api.experiment(..., out=DIR)`` write the
same bytes). Every input is checked before anything runs or any folder is made, and bad
input raises a one-line error: :class:`ScenarioError` (a value, key, file or option) or
:class:`UsageError` (an ``out`` folder that cannot be used, an unknown format; its words
are Python's, ``out`` and ``force=True``, where the command says ``--out`` and ``--force``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from mission_ctrl.config import UsageError
from mission_ctrl.plans.formats import format_names

from . import experiment as ex
from . import scenario as sc
from .folders import discard_unstarted, prepare_out
from .results import ExperimentResult, PlanResult, RunResult, SweepResult
from .scenario import Scenario, ScenarioError

CliError = UsageError  # its former name, kept for callers that catch it

__all__ = ["CliError", "ExperimentResult", "PlanResult", "Preset", "RunResult", "Scenario",
           "ScenarioError", "SweepJob", "SweepResult", "UsageError", "experiment",
           "experiment_scenario", "plan", "presets", "run", "scenario", "sweep", "sweep_job"]

ScenarioLike = Scenario | str | None  # a scenario, a preset's name, or None: paper


@dataclass(frozen=True)
class Preset:
    name: str
    description: str  # the first line of the preset file's opening comment


def presets() -> list[Preset]:
    """The built-in scenarios, with one line each saying what they are."""
    out = []
    for name in sc.presets():
        text = (resources.files("sim_bridge") / "presets" / f"{name}.toml").read_text("utf-8")
        first = next((ln for ln in text.splitlines() if ln.strip()), "")
        out.append(Preset(name, first.lstrip("#").strip() if first.startswith("#") else ""))
    return out


def scenario(preset: ScenarioLike = None, *, file: str | Path | None = None,
             sets: Sequence[str] = (), **keys: Any) -> Scenario:
    """A validated scenario: a preset (by name, default ``paper``), a scenario file or a
    Scenario, then ``sets`` (``"T=4"`` strings, as ``--set``), then ``keys`` (file keys
    with Python values: ``T_f=40, w_c=0.5``)."""
    if file is not None and preset is not None:
        raise ScenarioError("preset, file: give one of them (--preset or --scenario)")
    if isinstance(preset, Scenario):
        base = sc.validate(preset)
    else:
        base = sc.load(file) if file is not None else sc.preset(preset or "paper")
    s = sc.apply_sets(base, list(sets))
    return sc.from_dict(keys, s) if keys else s


def _given(**values: Any) -> dict[str, Any]:
    return {k: v for k, v in values.items() if v is not None}


def _with(s: ScenarioLike, **values: Any) -> Scenario:
    """``s`` (a scenario or preset) with the keys that are not None set."""
    base = s if isinstance(s, Scenario) else scenario(s)
    changes = _given(**values)
    return sc.from_dict(changes, base) if changes else sc.validate(base)


def experiment_scenario(scenario: ScenarioLike = None, *, strategies: Sequence[str] | str | None = None,
                        runs: int | None = None, seed: int | None = None,
                        ablation: bool = False) -> Scenario:
    """The scenario an experiment runs, checked (keys, and that its results fit in memory)."""
    if isinstance(strategies, str):
        strategies = sc.strategy_list(strategies)
    s = _with(scenario, runs=runs, seed=seed,
              strategies=list(strategies) if strategies is not None else None)
    if ablation:
        s = sc.validate(ex.ablation_scenario(s))
    ex.check_size(s)
    return s


def experiment(scenario: ScenarioLike = None, *, strategies: Sequence[str] | str | None = None,
               runs: int | None = None, seed: int | None = None, ablation: bool = False,
               out: str | Path | None = None, force: bool = False,
               on_step: Callable[[str, int], None] | None = None) -> ExperimentResult:
    """Every strategy on the same ``runs`` random environments (run r: seed (seed, r)).

    With ``out``, the folder of ``coopsearch experiment`` (summary.csv, runs.csv,
    config.toml, figures.png, status.json); ``force`` clears a previous run's files there.
    ``on_step(strategy, t)`` is told of every step of every batch of runs."""
    s = experiment_scenario(scenario, strategies=strategies, runs=runs, seed=seed,
                            ablation=ablation)
    folder = prepare_out(Path(out), force=force) if out is not None else None
    t0 = time.perf_counter()
    if folder is None:
        results = ex.run_experiment(s, None, on_step=on_step)
    else:
        from .runs.mission_record import guarded

        results = guarded(folder, lambda: ex.run_experiment(s, folder, on_step=on_step))
    return ExperimentResult(s, results, time.perf_counter() - t0, folder)


def _loop_options(transport: str, options: Any, loop: dict[str, Any]) -> Any:
    """The MAVLink transport's options (None for the direct one), checked."""
    from .runs.table import TRANSPORTS

    if transport not in TRANSPORTS:
        raise ScenarioError(f"transport {transport!r}: must be "
                            + " or ".join(repr(t) for t in TRANSPORTS))
    if transport == "direct":
        if options is not None or loop:
            raise ScenarioError(f"{', '.join(loop) or 'options'}: only with transport='mavlink' "
                                "(the direct transport has no link or clock to act on)")
        return None
    from .runs.options import LoopOptions

    if options is not None and loop:
        raise ScenarioError(f"{', '.join(loop)}: give them in options, or options=None")
    if options is None:
        known = set(LoopOptions.__dataclass_fields__)
        unknown = [k for k in loop if k not in known]
        if unknown:
            raise ScenarioError(f"{', '.join(unknown)}: not an option of the MAVLink transport "
                                f"(known: {', '.join(sorted(known))})")
        options = LoopOptions(**loop)
    return options.check()


def run(scenario: ScenarioLike = None, strategy: str = "cooperative", seed: int | None = None,
        *, steps: int | None = None, transport: str = "direct", options: Any = None,
        out: str | Path | None = None, force: bool = False,
        progress: Callable[..., None] | None = None, log: Callable[[str], None] | None = None,
        view: Any = None, **loop: Any) -> RunResult:
    """One mission of ``strategy``: in memory (``transport="direct"``; the same as run 0
    of an experiment with this seed) or over MAVLink (``"mavlink"``, with
    :class:`~sim_bridge.runs.LoopOptions` as ``options`` or as keywords:
    ``loss=0.1``, ``connect=("udpin:0.0.0.0:14550",)``...).

    With ``out``, the folder of ``coopsearch run``; without, nothing is kept (over
    MAVLink the loop writes as it flies, into a temporary folder removed at the end).
    ``progress(t, metrics, ...)`` is told of every step. ``view``: a started
    :class:`~sim_bridge.view.server.ViewServer` that shows the run live in a browser
    (every run with ``out`` also records ``view.jsonl.gz`` for ``coopsearch view``)."""
    s = _with(scenario, T_f=steps, seed=seed)
    sc.parse_strategy(strategy)
    opts = _loop_options(transport, options, loop)
    seed = s.experiment.seed
    rows: list[dict] = []

    def record(t: int, m: dict, *extra: Any) -> None:
        rows.append({"t": t, **{k: _scalar(v) for k, v in m.items()}})
        if progress:
            progress(t, m, *extra)

    if out is None and opts is not None:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="coopsearch-run-") as tmp:
            summary = _fly(s, strategy, seed, Path(tmp) / "run", True, opts, record, log, view)
        folder = None
    else:
        folder = None if out is None else Path(out)
        created = folder is not None and not folder.exists()
        if folder is not None:
            prepare_out(folder, force=force)
        summary = _fly(s, strategy, seed, folder, created, opts, record, log, view)
    from .output import RUN_COLUMNS
    from .networked_run import NET_METRICS

    columns = ("t",) + tuple(c for c in RUN_COLUMNS[1:] + NET_METRICS if rows and c in rows[0])
    rows = [{c: r[c] for c in columns} for r in rows]
    flown = s.for_run(strategy, seed)
    if opts is not None and opts.connect:  # the external autopilots heard
        flown = flown.with_values(N=len(summary["vehicles"]))
    return RunResult(flown, strategy, seed, transport, columns, rows, summary, folder)


def _scalar(v: Any) -> Any:
    import numpy as np

    return np.asarray(v).reshape(-1)[0]


def _fly(s: Scenario, strategy: str, seed: int, folder: Path | None, created: bool, opts: Any,
         record: Callable[..., None], log: Callable[[str], None] | None,
         view: Any = None) -> dict:
    """The mission, in ``folder``; if the link could not be opened (nothing was flown),
    the files it wrote are removed again, and the folder if it was made for it."""
    from mission_ctrl.link.base import LinkError
    from mission_ctrl.link.transport import EndpointError

    from .runs import run_direct, run_mission

    if folder is None:
        return run_direct(s, strategy, seed, None, record, view=view)
    try:
        return run_mission(s, strategy, seed, folder, record, opts, log=log, view=view)
    except (EndpointError, LinkError):
        discard_unstarted(folder, created)
        raise


@dataclass
class SweepJob:
    """A sweep, checked and cut into tasks, not run yet (:meth:`run`)."""

    scenario: Scenario
    vary: list[tuple[str, list]]
    tasks: list[Any]  # sweep.Task
    executor: Any  # sweep.Executor
    plots: tuple[str, ...] = ()

    @property
    def settings(self) -> int:
        from .sweep import settings

        return len(settings(self.vary))

    def run(self, out: str | Path | None = None,
            on_task: Callable[[int, int], None] | None = None) -> SweepResult:
        """Run the tasks; with ``out``, in that folder as ``coopsearch sweep`` does
        (resuming the work saved there) and with its figures."""
        from . import sweep as sw

        folder = prepare_out(Path(out), reuse=True) if out is not None else None
        if folder is None:
            results = sw.run_tasks(self.scenario, self.tasks, self.executor, None, on_task)
        else:
            results = sw.sweep_into(self.scenario, self.vary, self.tasks, folder,
                                    self.executor, on_task)
        columns, rows = sw.sweep_table(self.scenario, self.vary, self.tasks, results)
        res = SweepResult(self.scenario, self.vary, columns, rows, folder)
        if folder is not None:
            res.plot_errors = _sweep_figures(folder, self.plots)
        return res


def _sweep_figures(folder: Path, plots: Sequence[str]) -> list[str]:
    """sweep.png and one sweep-KEY.png per key; what could not be drawn, as messages."""
    from .sweep import plot_sweep
    from .sweep_plot import plot_against

    errors = []
    for key, png in [(None, "sweep.png")] + [(k, f"sweep-{k}.png") for k in plots]:
        try:  # the sweep's data are complete without its figures
            if key is None:
                plot_sweep(folder / "sweep.csv", folder / png)
            else:
                plot_against(folder / "sweep.csv", key, folder / png)
        except Exception as e:
            errors.append(f"{png} not drawn ({type(e).__name__}: {e})")
    return errors


def sweep_job(scenario: ScenarioLike = None, vary: Mapping[str, Any] | Sequence[str] = (), *,
              strategies: Sequence[str] | str | None = None, runs: int | None = None,
              seed: int | None = None, workers: int | None = None,
              scheduler: str | None = None, block: int | None = None,
              plots: Sequence[str] = ()) -> SweepJob:
    """A sweep checked up front: ``vary`` as ``{"w_c": [0, 1]}`` or ``["w_c=0,1"]``;
    ``workers`` local processes (None: all cores, 1: none) or a Dask ``scheduler``;
    ``plots``: varied keys to draw the measures against (with ``out``); ``block``: runs
    per task (default :data:`sweep.BLOCK`)."""
    from . import sweep as sw

    if isinstance(strategies, str):
        strategies = sc.strategy_list(strategies)
    s = _with(scenario, runs=runs, seed=seed,
              strategies=list(strategies) if strategies is not None else None)
    vary = sw.vary_from(vary)
    if [k for k in plots if k not in dict(vary)]:
        raise UsageError("{plots} {given}: each key must be one of {vary} {keys}",
                         given=list(plots), keys=[k for k, _ in vary])
    if scheduler:
        executor = sw.Executor("dask", workers, scheduler)
    else:
        executor = sw.Executor("serial" if workers == 1 else "pool", workers)
    return SweepJob(s, vary, sw.plan_tasks(s, vary, block or sw.BLOCK), executor, tuple(plots))


def sweep(scenario: ScenarioLike = None, vary: Mapping[str, Any] | Sequence[str] = (), *,
          out: str | Path | None = None, on_task: Callable[[int, int], None] | None = None,
          **options: Any) -> SweepResult:
    """The experiment over the product of ``vary``'s values, every setting on the same
    paired runs: one record per setting, strategy and run (:func:`sweep_job`'s options)."""
    return sweep_job(scenario, vary, **options).run(out, on_task)


def plan(scenario: ScenarioLike = None, strategy: str = "cooperative", seed: int | None = None,
         *, steps: int | None = None, autopilot: str = "ardupilot",
         formats: Sequence[str] | None = None, out: str | Path | None = None,
         force: bool = False) -> PlanResult:
    """The open-loop plan (the planner with no sensing, for vehicles that fly without a
    link): each vehicle's cells and its mission; with ``out``, the mission files of
    ``coopsearch plan`` (``formats``: plan, waypoints, geojson; default all)."""
    from mission_ctrl.link.flavours import flavour_named

    from .runs.plan import open_loop_plan, write_plan_files
    from .runs.mission_record import guarded

    s = _with(scenario, seed=seed, T_f=steps)
    sc.parse_strategy(strategy)
    formats = list(format_names()) if formats is None else list(formats)
    bad = [f for f in formats if f not in format_names()]
    if bad or not formats:
        raise UsageError("{formats}: unknown {bad} (known: {known})",
                         bad=", ".join(bad) or "empty", known=", ".join(format_names()))
    flavour_named(autopilot)  # an unknown firmware is refused before anything is made
    folder = prepare_out(Path(out), force=force) if out is not None else None
    p, world = open_loop_plan(s, strategy)
    threats = [int(c) for c in world.threats]
    if folder is None:
        return PlanResult(s, strategy, p, threats, autopilot)
    files = guarded(folder, lambda: write_plan_files(s, p, world, autopilot, formats, folder))
    return PlanResult(s, strategy, p, threats, autopilot, files, folder)
