"""``coopsearch``: the one command for users, composed where the parts meet.

Subcommands:
  experiment  Monte Carlo of the paper's strategies (direct runner), with figures
  run         one mission, in memory or over MAVLink, with its folder of results
  demo        the paper's search flown by 5 built-in fake autopilots over MAVLink
  sweep       the experiment over a grid of parameter values (local cores or Dask)
  plan        an open-loop plan as mission files, with its expected coverage
  upload      send a .plan or .waypoints mission to a vehicle, and check it reads back
  download    fetch a vehicle's mission into a .plan or .waypoints file
  scenario    print a resolved scenario as TOML (a starting point for --scenario FILE)
  onboard     one vehicle's companion planner (no central planner)

The ground side's own commands (upload, download) come from :mod:`mission_ctrl.cli`.
Bad input (a scenario that breaks a rule, a misspelt key, an unreadable file, an option
out of its bounds, an ``--out`` folder that cannot be written or already holds a run) ends
with one line on stderr and exit status 2; nothing runs before every input is checked.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

from mission_ctrl.cli import CliError, Parser, add_ground_commands, path_arg, run_command

from mission_ctrl.link.flavours import cli_names
from mission_ctrl.plans.formats import format_names

from . import scenario as sc
from .cli_mavlink import add_mavlink_args, check_transport, loop_options
from .onboard_cli import add_onboard
from .sweep_plot import plot_against
from .output import out_folder, plot_warning
from .single_run import guarded, run_mission


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--preset", metavar="NAME", help="built-in scenario (default: paper)")
    src.add_argument("--scenario", metavar="FILE", type=path_arg, help="scenario TOML file")
    p.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set T=4 --set pkill=0.1 (repeatable)",
    )


def _resolve(args: argparse.Namespace, extra: dict | None = None) -> sc.Scenario:
    if args.scenario is not None:
        base = sc.load(args.scenario)
    else:
        base = sc.preset(args.preset or "paper")
    s = sc.apply_sets(base, args.sets)
    if extra:
        s = sc.from_dict({k: v for k, v in extra.items() if v is not None}, s)
    return s


def _out_folder(args: argparse.Namespace, kind: str, reuse: bool = False) -> Path:
    return out_folder(args.out, kind, force=getattr(args, "force", False), reuse=reuse)


def cmd_scenario(args: argparse.Namespace) -> int:
    s = _resolve(args)
    sys.stdout.write(s.to_toml())
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from . import experiment as ex

    s = _resolve(args, {"runs": args.runs, "seed": args.seed,
                        "strategies": sc.strategy_list(args.strategies)})
    if args.ablation:
        s = sc.validate(ex.ablation_scenario(s))
    ex.check_size(s)
    out = _out_folder(args, "experiment")
    bar = _progress_bar(ex.progress_steps(s), args.quiet, "experiment")
    current = {"name": None}

    def on_step(strategy: str, t: int) -> None:
        if current["name"] != strategy:
            current["name"] = strategy
            bar.set_postfix_str(strategy)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        results = guarded(out, lambda: ex.run_experiment(s, out, on_step=on_step))
    finally:
        bar.close()
    print(ex.report(s, results, time.perf_counter() - t0))
    print(f"\nwrote {out}/: summary.csv runs.csv config.toml figures.png status.json")
    return plot_warning(out)


def cmd_demo(args: argparse.Namespace) -> int:
    args.kind = "demo"
    return cmd_run(args)


def _progress_bar(total: int, quiet: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, unit="step", disable=quiet or None, desc=desc, dynamic_ncols=True)


def cmd_run(args: argparse.Namespace) -> int:
    s = _resolve(args, {"T_f": args.steps, "seed": args.seed})
    sc.parse_strategy(args.strategy)  # refuse an unknown strategy before anything runs
    check_transport(args)
    out = _out_folder(args, getattr(args, "kind", "run"))
    T_f, seed = s.search.T_f, s.experiment.seed
    bar = _progress_bar(T_f, args.quiet, f"{args.strategy} ({args.transport})")

    def progress(t: int, m: dict, extra: str = "") -> None:
        bar.n = t
        post = f"found {int(m['found'][0])} alive {int(m['alive'][0])} U {float(m['uncertainty'][0]):.3f}"
        bar.set_postfix_str(f"{post} {extra}".strip(), refresh=True)
        if bar.disable and not args.quiet and (t % 25 == 0 or t == T_f):
            print(f"step {t}/{T_f}  {post}  {extra}".rstrip(), flush=True)

    try:
        summary = run_mission(s, args.strategy, seed, out, progress, loop_options(args),
                              log=None if args.quiet else (lambda m: bar.write(f"  {m}")))
    finally:
        bar.close()
    f = summary["final"]
    print(
        f"{s.name}, {args.strategy}, seed {seed}, {summary['transport']}: t = {summary['steps_done']}"
        f"  found {f['found']} ({f['true']} true, {f['false']} false)  uncertainty "
        f"{f['uncertainty']:.4f}  alive {f['alive']}/{s.search.N}"
    )
    print(f"wrote {out}/: run.csv summary.json config.toml map.png status.json, vehicle-N.plan "
          f"/ .waypoints (flown paths) and search.geojson")
    if summary.get("error"):
        print(f"coopsearch: error: {summary['error']}", file=sys.stderr)
        return 1
    return plot_warning(out)


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import sweep as sw

    s = _resolve(args, {"runs": args.runs, "seed": args.seed,
                        "strategies": sc.strategy_list(args.strategies)})
    vary = sw.parse_vary(args.vary)
    if [k for k in args.plot if k not in dict(vary)]:
        raise CliError(f"--plot {args.plot}: each key must be one of --vary {[k for k, _ in vary]}")
    if args.scheduler:
        ex = sw.Executor("dask", args.workers, args.scheduler)
    else:
        ex = sw.Executor("serial" if args.workers == 1 else "pool", args.workers)
    tasks = sw.plan_tasks(s, vary)
    out = _out_folder(args, "sweep", reuse=True)  # a sweep resumes in its own folder
    n_set = len(sw.settings(vary))
    print(f"sweep: {n_set} settings x {len(s.experiment.strategies)} strategies x "
          f"{s.experiment.runs} runs ({len(tasks)} tasks) into {out}/")
    bar = _progress_bar(len(tasks), args.quiet, "sweep")
    bar.unit = "task"

    def on_task(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    t0 = time.perf_counter()
    try:
        path = sw.run_sweep(s, vary, out, ex, on_task=on_task)
    finally:
        bar.close()
    for key, png in [(None, "sweep.png")] + [(k, f"sweep-{k}.png") for k in args.plot]:
        try:  # the sweep's data are complete without its figures
            sw.plot_sweep(path, out / png) if key is None else plot_against(path, key, out / png)
        except Exception as e:
            print(f"coopsearch: warning: {png} not drawn ({type(e).__name__}: {e})", file=sys.stderr)
    print(f"{time.perf_counter() - t0:.1f} s; wrote {path} and {out / 'sweep.png'}")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from .output import FORMATS
    from .single_run import write_open_loop_plan

    s = _resolve(args, {"seed": args.seed, "T_f": args.steps})
    sc.parse_strategy(args.strategy)
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise CliError(f"--format: unknown {', '.join(bad) or 'empty'} (known: {', '.join(FORMATS)})")
    out = _out_folder(args, "plan")
    q, seed = s.search, s.experiment.seed
    plan, files = guarded(out, lambda: write_open_loop_plan(
        s, args.strategy, args.autopilot, formats, out))
    C = q.cells
    print(f"open-loop plan, {s.name}, {args.strategy}, seed {seed}: {q.N} vehicles x {q.T_f} steps")
    print(f"  expected coverage: {plan.expected_coverage:.1f} of {C} cells "
          f"({100 * plan.expected_coverage / C:.1f}%) scanned at least once")
    print(f"  expected residual uncertainty U({q.T_f}): {plan.expected_uncertainty:.4f}")
    print(f"  expected survivors: {plan.expected_survivors:.2f} of {q.N}")
    print(f"wrote {len(files)} files to {out}/")
    return 0


def _add_out(p: argparse.ArgumentParser, required: bool = False, force: bool = True) -> None:
    p.add_argument("--out", type=path_arg, required=required,
                   help="output folder" + ("" if required else " (default: a new one here)"))
    if force:
        p.add_argument("--force", action="store_true",
                       help="--out may hold a previous run: its files are removed first")


def _add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment", help="Monte Carlo of the strategies; writes CSVs and figures",
        description="Run every strategy on the same random environments (direct runner, "
        "no MAVLink) and write summary.csv, runs.csv, config.toml and figures.png.",
    )
    _add_scenario_args(p)
    p.add_argument("--runs", type=int, help=f"Monte Carlo runs, 1..{sc.MAX_RUNS:,} (key runs)")
    p.add_argument("--seed", type=int, help="base seed; run r uses (seed, r) (key seed)")
    p.add_argument(
        "--strategies", metavar="LIST",
        help="comma-separated: cooperative, greedy, random, or variants such as "
        "cooperative:T=2:w_c=0",
    )
    p.add_argument(
        "--ablation", action="store_true",
        help="also run cooperative with w_c=0 and with T=1, 2, 4",
    )
    _add_out(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_experiment)


def _add_run_and_demo(sub) -> None:
    p = sub.add_parser(
        "run", help="fly one search mission and write its folder",
        description="Fly one mission of one strategy: in memory (--transport direct) or over "
        "MAVLink. Writes run.csv (flushed every step), summary.json, config.toml, map.png.",
    )
    _add_scenario_args(p)
    p.add_argument("--strategy", default="cooperative", help="cooperative, greedy, random or a variant")
    p.add_argument("--seed", type=int, help="seed; the same as run 0 of an experiment with this seed")
    p.add_argument("--steps", type=int, help=f"mission length T_f, 1..{sc.MAX_T_F:,} steps")
    p.add_argument("--transport", choices=("direct", "mavlink"), default="direct")
    add_mavlink_args(p)
    _add_out(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "demo", help="the paper's search flown by 5 built-in fake autopilots over MAVLink",
        description="The paper scenario, cooperative strategy, 5 fake autopilots over "
        "MAVLink/UDP on loopback, in lockstep (results equal to the direct run). Writes a "
        "new folder under the current directory (or --out) and says where.",
    )
    _add_scenario_args(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, help=f"mission length T_f, 1..{sc.MAX_T_F:,} steps")
    add_mavlink_args(p)
    _add_out(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_demo, strategy="cooperative", transport="mavlink")


def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep", help="run the experiment over a grid of parameter values",
        description="The Cartesian product of --vary values, each setting on the same paired "
        "runs, in parallel on all local cores (or a Dask cluster). Writes a tidy sweep.csv "
        "(one row per setting, strategy and run) and sweep.png; started again on the same "
        "folder it resumes, skipping finished work.",
    )
    _add_scenario_args(p)
    p.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="values of one scenario key (repeatable), e.g. --vary w_c=0,0.5,1")
    p.add_argument("--plot", action="append", default=[], metavar="KEY",
                   help="also draw sweep-KEY.png: the measures against this varied key")
    p.add_argument("--runs", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--strategies", metavar="LIST")
    p.add_argument("--workers", type=int,
                   help="worker processes, 1..1024 (default: all cores; 1: none)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler (tcp://HOST:PORT), or 'local' for a LocalCluster")
    _add_out(p, required=True, force=False)
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)


def _add_plan(sub) -> None:
    p = sub.add_parser(
        "plan", help="plan the search in advance, for vehicles that fly without a link",
        description="The planner run with no sensing (exploration and threat avoidance from "
        "the prior maps): each vehicle gets a mission (takeoff, its cells, RTL) as .plan, "
        ".waypoints and GeoJSON; prints the plan's expected coverage and residual uncertainty.",
    )
    _add_scenario_args(p)
    p.add_argument("--seed", type=int, help="seed of the threats' placement (and tie-breaks)")
    p.add_argument("--steps", type=int, help=f"mission length T_f, 1..{sc.MAX_T_F:,} steps")
    p.add_argument("--strategy", default="cooperative")
    p.add_argument("--format", default=",".join(format_names()),
                   help=f"comma-separated: {', '.join(format_names())} (default: all)")
    p.add_argument("--autopilot", choices=cli_names(), default="ardupilot",
                   help="firmware the .plan files are written for")
    _add_out(p, required=True)
    p.set_defaults(func=cmd_plan)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="coopsearch",
        description="Decentralized cooperative UAV search (Yang, Minai, Polycarpou): "
        "planner, Monte Carlo experiments, MAVLink mission control.",
    )
    parser.set_defaults(prog_name=parser.prog)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_experiment(sub)
    _add_run_and_demo(sub)
    _add_sweep(sub)
    _add_plan(sub)
    add_ground_commands(sub)
    add_onboard(sub, _add_scenario_args)
    p = sub.add_parser(
        "scenario", help="print the resolved scenario as TOML",
        description="Print a preset or file with --set overrides applied, as TOML.",
    )
    _add_scenario_args(p)
    p.set_defaults(func=cmd_scenario)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command(args.func, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
