"""The options of ``coopsearch``: one parser per subcommand, each option with its help
and its default shown (:mod:`.help`). The commands themselves are in :mod:`.main`."""

from __future__ import annotations

import argparse
from typing import Callable, Mapping

from mission_ctrl.cli import Parser, add_ground_commands, path_arg
from mission_ctrl.link.flavours import cli_names
from mission_ctrl.plans.formats import format_names
from mission_ctrl.search.strategies import STRATEGIES

from .. import scenario as sc
from ..runs.table import TRANSPORTS
from .help import DefaultsFormatter, show_defaults, version

Command = Callable[[argparse.Namespace], int]

STRATEGY_HELP = ", ".join(STRATEGIES) + " or a variant such as cooperative:T=2"


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--preset", metavar="NAME",
                     help="built-in scenario (default: paper; coopsearch scenario --list "
                     "lists them)")
    src.add_argument("--scenario", metavar="FILE", type=path_arg,
                     help="scenario TOML file, instead of a preset")
    p.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set T=4 --set pkill=0.1 (repeatable; "
        "default: none)",
    )


def _add_out(p: argparse.ArgumentParser, required: bool = False, force: bool = True) -> None:
    p.add_argument("--out", type=path_arg, required=required,
                   help="output folder" + ("" if required else
                                           " (default: a new coopsearch-COMMAND-TIME folder here)"))
    if force:
        p.add_argument("--force", action="store_true",
                       help="--out may hold a previous run: its files are removed first")


def _add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")


def _strategies(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--strategies", metavar="LIST",
        help="comma-separated: cooperative, greedy, random, or variants such as "
        "cooperative:T=2:w_c=0 (default: the scenario's strategies key)",
    )


def _runs_and_seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, help=f"Monte Carlo runs, 1..{sc.MAX_RUNS:,} "
                   "(default: the scenario's runs key)")
    p.add_argument("--seed", type=int, help="base seed; run r uses (seed, r) "
                   "(default: the scenario's seed key)")


def _steps(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=int, help=f"mission length T_f, 1..{sc.MAX_T_F:,} steps "
                   "(default: the scenario's T_f key)")


def _add_experiment(sub, run: Command) -> None:
    p = sub.add_parser(
        "experiment", help="Monte Carlo of the strategies; writes CSVs and figures",
        description="Run every strategy on the same random environments (direct runner, "
        "no MAVLink) and write summary.csv, runs.csv, config.toml and figures.png.",
    )
    add_scenario_args(p)
    _runs_and_seed(p)
    _strategies(p)
    p.add_argument("--ablation", action="store_true",
                   help="also run cooperative with w_c=0 and with T=1, 2, 4")
    _add_out(p)
    _add_quiet(p)
    p.set_defaults(func=run)


def _add_view(p: argparse.ArgumentParser) -> None:
    from ..view.command import view_address

    p.add_argument("--view", type=view_address, metavar="[HOST:]PORT",
                   help="watch the run live in a browser: serve the page at this port (host "
                   "127.0.0.1 unless given; port 0: any free one) and say its URL (default: "
                   "none; every run records view.jsonl.gz for coopsearch view DIR)")


def _add_run_and_demo(sub, run: Command, demo: Command) -> None:
    p = sub.add_parser(
        "run", help="fly one search mission and write its folder",
        description="Fly one mission of one strategy: in memory (--transport direct) or over "
        "MAVLink. Writes run.csv (flushed every step), summary.json, config.toml, map.png.",
    )
    from .mavlink import add_mavlink_args

    add_scenario_args(p)
    p.add_argument("--strategy", default="cooperative", help=STRATEGY_HELP)
    p.add_argument("--seed", type=int, help="seed; the same as run 0 of an experiment with "
                   "this seed (default: the scenario's seed key)")
    _steps(p)
    p.add_argument("--transport", choices=TRANSPORTS, default="direct",
                   help="direct: world and planner in memory; mavlink: fly autopilots over "
                   "MAVLink (the built-in fake ones, or --connect)")
    add_mavlink_args(p)
    _add_view(p)
    _add_out(p)
    _add_quiet(p)
    p.set_defaults(func=run)

    p = sub.add_parser(
        "demo", help="the paper's search flown by 5 built-in fake autopilots over MAVLink",
        description="The paper scenario, cooperative strategy, 5 fake autopilots over "
        "MAVLink/UDP on loopback, in lockstep (results equal to the direct run). Writes a "
        "new folder under the current directory (or --out) and says where.",
    )
    add_scenario_args(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the mission")
    _steps(p)
    add_mavlink_args(p)
    _add_view(p)
    _add_out(p)
    _add_quiet(p)
    p.set_defaults(func=demo, strategy="cooperative", transport="mavlink")


def _add_sweep(sub, run: Command) -> None:
    p = sub.add_parser(
        "sweep", help="run the experiment over a grid of parameter values",
        description="The Cartesian product of --vary values, each setting on the same paired "
        "runs, in parallel on all local cores (or a Dask cluster). Writes a tidy sweep.csv "
        "(one row per setting, strategy and run) and sweep.png; started again on the same "
        "folder it resumes, skipping finished work.",
    )
    add_scenario_args(p)
    p.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="values of one scenario key (repeatable), e.g. --vary w_c=0,0.5,1")
    p.add_argument("--plot", action="append", default=[], metavar="KEY",
                   help="also draw sweep-KEY.png: the measures against this varied key "
                   "(repeatable; default: none)")
    _runs_and_seed(p)
    _strategies(p)
    p.add_argument("--workers", type=int,
                   help="worker processes, 1..1024 (default: all cores; 1: none)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler (tcp://HOST:PORT), or 'local' for a LocalCluster "
                   "(default: none, local processes)")
    _add_out(p, required=True, force=False)
    _add_quiet(p)
    p.set_defaults(func=run)


def _add_plan(sub, run: Command) -> None:
    p = sub.add_parser(
        "plan", help="plan the search in advance, for vehicles that fly without a link",
        description="The planner run with no sensing (exploration and threat avoidance from "
        "the prior maps): each vehicle gets a mission (takeoff, its cells, RTL) as .plan, "
        ".waypoints and GeoJSON; prints the plan's expected coverage and residual uncertainty.",
    )
    add_scenario_args(p)
    p.add_argument("--seed", type=int, help="seed of the threats' placement (and tie-breaks) "
                   "(default: the scenario's seed key)")
    _steps(p)
    p.add_argument("--strategy", default="cooperative", help=STRATEGY_HELP)
    p.add_argument("--format", default=",".join(format_names()),
                   help=f"comma-separated: {', '.join(format_names())} (default: all)")
    p.add_argument("--autopilot", choices=cli_names(), default="ardupilot",
                   help="firmware the .plan files are written for")
    _add_out(p, required=True)
    p.set_defaults(func=run)


def _add_scenario(sub, run: Command) -> None:
    p = sub.add_parser(
        "scenario", help="print the resolved scenario as TOML, or list the presets",
        description="Print a preset or file with --set overrides applied, as TOML; "
        "--list: the built-in presets, one line each.",
    )
    add_scenario_args(p)
    p.add_argument("--list", action="store_true", help="list the built-in presets and exit")
    p.set_defaults(func=run)


def _explain(parser: argparse.ArgumentParser, option: str, text: str) -> None:
    """Add what the default of an option defined elsewhere means to its help."""
    for action in parser._actions:
        if option in action.option_strings:
            action.help = f"{action.help} ({text})"


SUBCOMMANDS = ("experiment", "run", "demo", "sweep", "plan", "upload", "download", "onboard",
               "scenario", "view")


def build_parser(commands: Mapping[str, Command], only: str | None = None) -> argparse.ArgumentParser:
    """``coopsearch``'s parser; ``commands`` maps each subcommand to its function. With
    ``only``, just that subcommand's parser is built (what parsing its command line needs;
    the others' options import the MAVLink and onboard machinery)."""
    parser = Parser(
        prog="coopsearch", formatter_class=DefaultsFormatter,
        description="Decentralized cooperative UAV search (Yang, Minai, Polycarpou): "
        "planner, Monte Carlo experiments, MAVLink mission control.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}",
                        help="print the version and exit")
    parser.set_defaults(prog_name=parser.prog)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    wanted = set(SUBCOMMANDS) if only is None else {only}
    if "experiment" in wanted:
        _add_experiment(sub, commands["experiment"])
    if wanted & {"run", "demo"}:
        _add_run_and_demo(sub, commands["run"], commands["demo"])
    if "sweep" in wanted:
        _add_sweep(sub, commands["sweep"])
    if "plan" in wanted:
        _add_plan(sub, commands["plan"])
    if wanted & {"upload", "download"}:
        add_ground_commands(sub)
    if "onboard" in wanted:
        from .onboard import add_onboard

        add_onboard(sub, add_scenario_args)
        _explain(sub.choices["onboard"], "--seed", "default: the scenario's seed key")
    if "scenario" in wanted:
        _add_scenario(sub, commands["scenario"])
    if "view" in wanted:
        from ..view.command import add_view_command

        add_view_command(sub, commands["view"])
    show_defaults(parser)
    return parser
