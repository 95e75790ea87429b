"""``coopsearch``: the one command for users, a thin layer over :mod:`sim_bridge.api`.

Subcommands:
  experiment  Monte Carlo of the paper's strategies (direct runner), with figures
  run         one mission, in memory or over MAVLink, with its folder of results
  demo        the paper's search flown by 5 built-in fake autopilots over MAVLink
  sweep       the experiment over a grid of parameter values (local cores or Dask)
  plan        an open-loop plan as mission files, with its expected coverage
  upload      send a .plan or .waypoints mission to a vehicle, and check it reads back
  download    fetch a vehicle's mission into a .plan or .waypoints file
  scenario    print a resolved scenario as TOML (a starting point for --scenario FILE),
              or list the presets (--list)
  onboard     one vehicle's companion planner (no central planner)
  view        replay a finished run in the browser (a live run: run --view PORT)

The options are defined in :mod:`.parser`; the ground side's own commands (upload,
download) come from :mod:`mission_ctrl.cli`. Bad input (a scenario that breaks a rule, a
misspelt key, an unreadable file, an option out of its bounds, an ``--out`` folder that
cannot be written or already holds a run) ends with one line on stderr and exit status 2;
nothing runs, and no folder is made, before every input is checked. A run or an
experiment stopped by SIGTERM ends as on Ctrl-C, its folder saying ``terminated``
(exit status 143).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from mission_ctrl.cli import CliError, run_command

from .. import api
from .. import scenario as sc
from .parser import SUBCOMMANDS
from .parser import build_parser as _build
from ..folders import new_folder_name
from ..output import plot_warning
from ..stopping import EXIT_TERMINATED, Terminated, sigterm_raises
from ..view.command import after_run, cmd_view, start_view


def _resolve(args: argparse.Namespace, **extra: Any) -> sc.Scenario:
    """The scenario of --preset or --scenario, --set and the command's own options."""
    return api.scenario(args.preset, file=args.scenario, sets=args.sets,
                        **{k: v for k, v in extra.items() if v is not None})


def _out(args: argparse.Namespace, kind: str) -> Path:
    """--out, or a new folder here named for the command (made once the input is checked)."""
    return args.out if args.out is not None else new_folder_name(kind)


class _Bar:
    """A tqdm progress bar made at its first use, so that nothing is drawn for a command
    refused before it runs."""

    def __init__(self, total: int, quiet: bool, desc: str, unit: str = "step") -> None:
        self.args = dict(total=total, unit=unit, disable=quiet or None, desc=desc,
                         dynamic_ncols=True)
        self._bar: Any = None

    @property
    def bar(self) -> Any:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(**self.args)
        return self._bar

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _stoppable(command: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Run ``command`` with SIGTERM raising :class:`Terminated` (stopped as on Ctrl-C)."""
    def run(args: argparse.Namespace) -> int:
        with sigterm_raises():
            try:
                return command(args)
            except Terminated:
                print(f"{args.prog_name}: terminated; files written so far are kept",
                      file=sys.stderr)
                return EXIT_TERMINATED
    return run


def cmd_scenario(args: argparse.Namespace) -> int:
    if args.list:
        if args.preset or args.scenario or args.sets:
            raise CliError("--list: takes no --preset, --scenario or --set")
        presets = api.presets()
        width = max(len(p.name) for p in presets)
        for p in presets:
            print(f"{p.name:<{width}}  {p.description}")
        return 0
    sys.stdout.write(_resolve(args).to_toml())
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from ..experiment import progress_steps

    strategies = sc.strategy_list(args.strategies)
    s = api.experiment_scenario(_resolve(args), strategies=strategies, runs=args.runs,
                                seed=args.seed, ablation=args.ablation)
    progress = _Bar(progress_steps(s), args.quiet, "experiment")
    current = {"name": None}

    def on_step(strategy: str, t: int) -> None:
        if current["name"] != strategy:
            current["name"] = strategy
            progress.bar.set_postfix_str(strategy)
        progress.bar.update(1)

    try:
        res = api.experiment(s, out=_out(args, "experiment"), force=args.force, on_step=on_step)
    finally:
        progress.close()
    print(res.report())
    print(f"\nwrote {res.out}/: summary.csv runs.csv config.toml figures.png status.json")
    return plot_warning(res.out)


def cmd_demo(args: argparse.Namespace) -> int:
    args.kind = "demo"
    return cmd_run(args)


def cmd_run(args: argparse.Namespace) -> int:
    from .mavlink import check_transport, loop_options

    s = _resolve(args, T_f=args.steps, seed=args.seed)
    sc.parse_strategy(args.strategy)  # refuse an unknown strategy before anything runs
    check_transport(args)
    T_f, seed = s.search.T_f, s.experiment.seed
    progress = _Bar(T_f, args.quiet, f"{args.strategy} ({args.transport})")

    def on_step(t: int, m: dict, extra: str = "") -> None:
        bar = progress.bar
        bar.n = t
        post = f"found {int(m['found'][0])} alive {int(m['alive'][0])} U {float(m['uncertainty'][0]):.3f}"
        bar.set_postfix_str(f"{post} {extra}".strip(), refresh=True)
        if bar.disable and not args.quiet and (t % 25 == 0 or t == T_f):
            print(f"step {t}/{T_f}  {post}  {extra}".rstrip(), flush=True)

    view = start_view(args.view)
    try:
        res = api.run(s, args.strategy, transport=args.transport, options=loop_options(args),
                      out=_out(args, getattr(args, "kind", "run")), force=args.force,
                      progress=on_step, view=view,
                      log=None if args.quiet else (lambda m: progress.bar.write(f"  {m}")))
    except BaseException:
        if view is not None:
            view.stop()
        raise
    finally:
        progress.close()
    summary, f = res.summary, res.final
    print(
        f"{s.name}, {args.strategy}, seed {seed}, {summary['transport']}: t = {summary['steps_done']}"
        f"  found {f['found']} ({f['true']} true, {f['false']} false)  uncertainty "
        f"{f['uncertainty']:.4f}  alive {f['alive']}/{res.scenario.search.N}"
    )
    print(f"wrote {res.out}/: run.csv summary.json config.toml map.png status.json, vehicle-N.plan "
          f"/ .waypoints (flown paths), search.geojson and view.jsonl.gz")
    after_run(view, res.out)
    if res.error:
        print(f"coopsearch: error: {res.error}", file=sys.stderr)
        return 1
    return plot_warning(res.out)


def cmd_sweep(args: argparse.Namespace) -> int:
    job = api.sweep_job(_resolve(args), args.vary, strategies=args.strategies, runs=args.runs,
                        seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                        plots=args.plot)
    e = job.scenario.experiment
    progress = _Bar(len(job.tasks), args.quiet, "sweep", unit="task")

    def on_task(done: int, total: int) -> None:
        if progress._bar is None:  # the folder is ready: the sweep starts
            print(f"sweep: {job.settings} settings x {len(e.strategies)} strategies x "
                  f"{e.runs} runs ({total} tasks) into {args.out}/")
        progress.bar.n = done
        progress.bar.refresh()

    import time

    t0 = time.perf_counter()
    try:
        res = job.run(args.out, on_task=on_task)
    finally:
        progress.close()
    for err in res.plot_errors:
        print(f"coopsearch: warning: {err}", file=sys.stderr)
    print(f"{time.perf_counter() - t0:.1f} s; wrote {res.path} and {res.out / 'sweep.png'}")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    s = _resolve(args, seed=args.seed, T_f=args.steps)
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    res = api.plan(s, args.strategy, autopilot=args.autopilot, formats=formats,
                   out=args.out, force=args.force)
    q, seed, plan, C = s.search, s.experiment.seed, res.plan, s.search.cells
    print(f"open-loop plan, {s.name}, {args.strategy}, seed {seed}: {q.N} vehicles x {q.T_f} steps")
    print(f"  expected coverage: {plan.expected_coverage:.1f} of {C} cells "
          f"({100 * plan.expected_coverage / C:.1f}%) scanned at least once")
    print(f"  expected residual uncertainty U({q.T_f}): {plan.expected_uncertainty:.4f}")
    print(f"  expected survivors: {plan.expected_survivors:.2f} of {q.N}")
    print(f"wrote {len(res.files)} files to {res.out}/")
    return 0


COMMANDS = {"experiment": _stoppable(cmd_experiment), "run": _stoppable(cmd_run),
            "demo": _stoppable(cmd_demo), "sweep": cmd_sweep, "plan": cmd_plan,
            "scenario": cmd_scenario, "view": cmd_view}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    return _build(COMMANDS, only)


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv[0] if argv and argv[0] in SUBCOMMANDS else None  # else: all, for --help
    args = build_parser(command).parse_args(argv)
    return run_command(args.func, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
