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

The ground side's own commands (upload, download) come from :mod:`mission_ctrl.cli`.
Bad input (a scenario that breaks a rule, a misspelt key, an unreadable file) ends with
one line on stderr and exit status 2; nothing runs before the scenario is valid.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from fake_autopilot.flavours import flavour_names
from mission_ctrl.cli import CliError, add_ground_commands, nonnegative, positive, probability, run_command

from mission_ctrl.link.flavours import cli_names
from mission_ctrl.plans.formats import format_names

from . import scenario as sc


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--preset", metavar="NAME", help="built-in scenario (default: paper)")
    src.add_argument("--scenario", metavar="FILE", type=Path, help="scenario TOML file")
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


def _out_folder(out: Path | None, kind: str) -> Path:
    """``--out``, or a new folder here named for the command and the time."""
    out = out or Path(f"coopsearch-{kind}-{time.strftime('%Y%m%d-%H%M%S')}")
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out}: exists and is not a folder")
    return out


def cmd_scenario(args: argparse.Namespace) -> int:
    s = _resolve(args)
    sys.stdout.write(s.to_toml())
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from . import experiment as ex

    strategies = args.strategies.split(",") if args.strategies else None
    s = _resolve(args, {"runs": args.runs, "seed": args.seed, "strategies": strategies})
    if args.ablation:
        s = sc.validate(ex.ablation_scenario(s))
    out = _out_folder(args.out, "experiment")

    from tqdm import tqdm

    e, T_f = s.experiment, s.search.T_f
    batches = -(-e.runs // ex.BATCH)
    bar = tqdm(
        total=len(e.strategies) * batches * T_f, unit="step", disable=args.quiet or None,
        desc="experiment", dynamic_ncols=True,
    )
    current = {"name": None}

    def on_step(strategy: str, t: int) -> None:
        if current["name"] != strategy:
            current["name"] = strategy
            bar.set_postfix_str(strategy)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        results = ex.run_experiment(s, out, on_step=on_step)
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    print(f"\n{s.name}: {e.runs} runs x {T_f} steps, seed {e.seed}, {elapsed:.2f} s")
    print(f"values at t = {T_f} (mean ± 95% half-width):")
    print(ex.final_table(results))
    by_name = {r.strategy: r for r in results}
    wanted = [("cooperative", "greedy"), ("greedy", "random")]
    wanted += [(v, "cooperative") for v in by_name if v.startswith("cooperative:")]
    pairs = [(a, b) for a, b in wanted if a in by_name and b in by_name]
    if pairs and e.runs > 1:
        print("\npaired differences on the same environments (found; uncertainty):")
        for a, b in pairs:
            f = ex.paired_comparison(by_name[a], by_name[b], "found")
            u = ex.paired_comparison(by_name[b], by_name[a], "uncertainty")
            print(
                f"  {a} - {b}: found {f['mean']:+.2f} (t = {f['t']:.1f}, "
                f"{f['wins']} wins / {f['losses']} losses); uncertainty "
                f"{-u['mean']:+.4f} (t = {u['t']:.1f})"
            )
    print(f"\nwrote {out}/: summary.csv runs.csv config.toml figures.png")
    return 0


def _add_mavlink_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("MAVLink transport")
    clock = g.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true",
                       help="the world waits for the planner at every step (the default; "
                       "deterministic, equal to --transport direct)")
    clock.add_argument("--speedup", type=positive, metavar="X",
                       help="free-running clock at X times real time")
    g.add_argument("--loss", type=probability, default=0.0, metavar="P",
                   help="packet loss each way injected in the built-in vehicles")
    g.add_argument("--latency-ms", type=nonnegative, default=0.0, metavar="MS",
                   help="latency injected in the built-in vehicles")
    g.add_argument("--autopilot", choices=sorted(flavour_names()), default="ardupilot",
                   help="flavour of the built-in vehicles")
    g.add_argument("--vehicle", choices=("copter",), default="copter",  # the search flies copters
                   help="kind of the built-in vehicles")
    g.add_argument("--gcs", metavar="ENDPOINT",
                   help="also show the team to a ground station, e.g. udpout:127.0.0.1:14550 "
                   "(QGroundControl) or udpout:127.0.0.1:14551 (MAVProxy --master=udpin:...)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="fly external autopilots at these endpoints instead (repeatable)")


def cmd_demo(args: argparse.Namespace) -> int:
    args.out = _out_folder(args.out, "demo")
    return cmd_run(args)


def _progress_bar(total: int, quiet: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, unit="step", disable=quiet or None, desc=desc, dynamic_ncols=True)


def cmd_run(args: argparse.Namespace) -> int:
    s = _resolve(args, {"T_f": args.steps, "seed": args.seed})
    sc.parse_strategy(args.strategy)  # refuse an unknown strategy before anything runs
    out = _out_folder(args.out, "run")
    T_f, seed = s.search.T_f, s.experiment.seed
    bar = _progress_bar(T_f, args.quiet, f"{args.strategy} ({args.transport})")

    def progress(t: int, m: dict, extra: str = "") -> None:
        bar.n = t
        post = f"found {int(m['found'][0])} alive {int(m['alive'][0])} U {float(m['uncertainty'][0]):.3f}"
        bar.set_postfix_str(f"{post} {extra}".strip(), refresh=True)
        if bar.disable and not args.quiet and (t % 25 == 0 or t == T_f):
            print(f"step {t}/{T_f}  {post}  {extra}".rstrip(), flush=True)

    try:
        if args.transport == "direct":
            from .single_run import run_direct

            summary = run_direct(s, args.strategy, seed, out, progress)
        else:
            from .closed_loop import LoopOptions, run_mavlink

            if args.connect and (args.loss or args.latency_ms):
                raise CliError("--loss and --latency-ms act on the built-in vehicles, "
                               "not on external ones (--connect)")
            opts = LoopOptions(
                lockstep=args.speedup is None, speedup=args.speedup or 10.0, loss=args.loss,
                latency_ms=args.latency_ms, autopilot=args.autopilot, vehicle=args.vehicle,
                gcs=args.gcs, connect=tuple(args.connect),
            )
            summary = run_mavlink(s, args.strategy, seed, out, opts, progress,
                                  log=None if args.quiet else (lambda m: bar.write(f"  {m}")))
    finally:
        bar.close()
    f = summary["final"]
    print(
        f"{s.name}, {args.strategy}, seed {seed}, {summary['transport']}: t = {summary['steps_done']}"
        f"  found {f['found']} ({f['true']} true, {f['false']} false)  uncertainty "
        f"{f['uncertainty']:.4f}  alive {f['alive']}/{s.search.N}"
    )
    print(f"wrote {out}/: run.csv summary.json config.toml map.png, vehicle-N.plan / "
          f".waypoints (flown paths) and search.geojson")
    if summary.get("error"):
        print(f"coopsearch: error: {summary['error']}", file=sys.stderr)
        return 1
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import sweep as sw

    strategies = args.strategies.split(",") if args.strategies else None
    s = _resolve(args, {"runs": args.runs, "seed": args.seed, "strategies": strategies})
    vary = sw.parse_vary(args.vary)
    if args.scheduler:
        ex = sw.Executor("dask", args.workers, args.scheduler)
    else:
        ex = sw.Executor("serial" if args.workers == 1 else "pool", args.workers)
    tasks = sw.plan_tasks(s, vary)
    n_set = len(sw.settings(vary))
    print(f"sweep: {n_set} settings x {len(s.experiment.strategies)} strategies x "
          f"{s.experiment.runs} runs "
          f"({len(tasks)} tasks) into {args.out}/")
    bar = _progress_bar(len(tasks), args.quiet, "sweep")
    bar.unit = "task"

    def on_task(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    t0 = time.perf_counter()
    try:
        path = sw.run_sweep(s, vary, args.out, ex, on_task=on_task)
    finally:
        bar.close()
    sw.plot_sweep(path, args.out / "sweep.png")
    print(f"{time.perf_counter() - t0:.1f} s; wrote {path} and {args.out / 'sweep.png'}")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from mission_ctrl.search.open_loop import plan_open_loop
    from mission_ctrl.search.seeding import tie_keys

    from .output import FORMATS, write_flown_paths
    from .world import World

    s = _resolve(args, {"seed": args.seed, "T_f": args.steps})
    sc.parse_strategy(args.strategy)
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise CliError(f"--format: unknown {', '.join(bad) or 'empty'} (known: {', '.join(FORMATS)})")
    q, seed = s.search, s.experiment.seed
    world = World.draw(s, seed, 0)  # the threats are known a priori; targets are not used
    plan = plan_open_loop(q.grid(), q.strategy_params(args.strategy), world.threat,
                          q.N, q.T_f, tie_keys(seed, 0, q.T_f, q.N), q.p0)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "config.toml").write_text(s.to_toml(), encoding="utf-8")
    files = write_flown_paths(args.out, s, [list(plan.cells[:, i]) for i in range(q.N)],
                              np.zeros(q.cells, dtype=bool), world.threats, args.autopilot,
                              formats)
    C = q.cells
    print(f"open-loop plan, {s.name}, {args.strategy}, seed {seed}: {q.N} vehicles x {q.T_f} steps")
    print(f"  expected coverage: {plan.expected_coverage:.1f} of {C} cells "
          f"({100 * plan.expected_coverage / C:.1f}%) scanned at least once")
    print(f"  expected residual uncertainty U({q.T_f}): {plan.expected_uncertainty:.4f}")
    print(f"  expected survivors: {plan.expected_survivors:.2f} of {q.N}")
    print(f"wrote {len(files)} files to {args.out}/")
    return 0


def _add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment", help="Monte Carlo of the strategies; writes CSVs and figures",
        description="Run every strategy on the same random environments (direct runner, "
        "no MAVLink) and write summary.csv, runs.csv, config.toml and figures.png.",
    )
    _add_scenario_args(p)
    p.add_argument("--runs", type=int, help="Monte Carlo runs (scenario key runs)")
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
    p.add_argument("--out", type=Path, help="output folder (default: a new one here)")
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
    p.add_argument("--steps", type=int, help="mission length T_f in steps")
    p.add_argument("--transport", choices=("direct", "mavlink"), default="direct")
    _add_mavlink_args(p)
    p.add_argument("--out", type=Path, help="output folder (default: a new one here)")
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
    p.add_argument("--steps", type=int, help="mission length T_f in steps")
    _add_mavlink_args(p)
    p.add_argument("--out", type=Path, help="output folder (default: a new one here)")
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
    p.add_argument("--runs", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--strategies", metavar="LIST")
    p.add_argument("--workers", type=int, help="worker processes (default: all cores; 1: none)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler (tcp://HOST:PORT), or 'local' for a LocalCluster")
    p.add_argument("--out", type=Path, required=True)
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
    p.add_argument("--steps", type=int, help="mission length T_f in steps")
    p.add_argument("--strategy", default="cooperative")
    p.add_argument("--format", default=",".join(format_names()),
                   help=f"comma-separated: {', '.join(format_names())} (default: all)")
    p.add_argument("--autopilot", choices=cli_names(), default="ardupilot",
                   help="firmware the .plan files are written for")
    p.add_argument("--out", type=Path, required=True)
    p.set_defaults(func=cmd_plan)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopsearch",
        description="Decentralized cooperative UAV search (Yang, Minai, Polycarpou): "
        "planner, Monte Carlo experiments, MAVLink mission control.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_experiment(sub)
    _add_run_and_demo(sub)
    _add_sweep(sub)
    _add_plan(sub)
    add_ground_commands(sub)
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
