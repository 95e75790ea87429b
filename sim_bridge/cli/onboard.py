"""``coopsearch onboard``: one vehicle's companion planner (:mod:`mission_ctrl.onboard`).

Run one per vehicle, next to its autopilot (PX4 or ArduPilot, real, SITL or fake)::

    coopsearch onboard --connect udpin:127.0.0.1:14540 --sysid 1 \\
        --mesh udpout:127.0.0.1:15000 [--scenario FILE | --preset paper] [--seed S]

The scenario says the search (grid, team size, strategy's parameters, the radio's
relay); the seed draws the threat map that every vehicle knows a priori and the
planner's tie-breaks, so every companion of one mission must get the same scenario and
seed. SIGTERM or Ctrl-C sends the vehicle home and exits.
"""

from __future__ import annotations

import argparse
import signal
from pathlib import Path

from mission_ctrl.cli import CliError, add_signing_arg, endpoint, sysid
from mission_ctrl.onboard.companion import Onboard, OnboardConfig, Plan
from mission_ctrl.control.team import return_team
from mission_ctrl.plans.files import write_text_atomic
from mission_ctrl.search.seeding import tie_keys

from .. import scenario as sc
from ..radio import comm_of, read_variant
from ..world import World


def team_arg(text: str) -> list[int]:
    try:
        ids = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: system ids separated by commas") from None
    if not ids or any(not 1 <= x <= 254 for x in ids) or len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"{text!r}: distinct system ids in 1..254")
    return ids


def add_onboard(sub, add_scenario_args) -> None:
    p = sub.add_parser(
        "onboard", help="one vehicle's companion planner: no central planner",
        description="Fly one vehicle through the search from its own companion process: "
        "its own maps, its news to its peers over a mesh, one DO_REPOSITION per step.")
    p.add_argument("--connect", type=endpoint, required=True, metavar="ENDPOINT",
                   help="its autopilot, e.g. udpin:127.0.0.1:14540 (PX4 SITL) or "
                   "udpin:127.0.0.1:14550 (ArduPilot SITL's --out)")
    p.add_argument("--sysid", type=sysid, required=True, help="its vehicle's system id")
    p.add_argument("--mesh", required=True, metavar="ENDPOINT",
                   help="the mesh: udpout:HOST:PORT (a simulated mesh or a router) or "
                   "udpbcast:ADDR:PORT (a broadcast mesh radio's network)")
    p.add_argument("--team", type=team_arg, metavar="IDS",
                   help="every vehicle's system id in team order (default 1..N)")
    p.add_argument("--report", type=endpoint, metavar="ENDPOINT",
                   help="a ground station watching: its vehicle's frames and the planner's status")
    p.add_argument("--strategy", default="cooperative", help="strategy (variants allowed)")
    p.add_argument("--seed", type=int, help="the mission's seed (threat map, tie-breaks)")
    p.add_argument("--lockstep", action="store_true",
                   help="the mesh closes every step (a simulated mesh in lockstep)")
    p.add_argument("--port-file", type=Path, help=argparse.SUPPRESS)
    add_signing_arg(p)
    add_scenario_args(p)
    p.set_defaults(func=cmd_onboard)


def _on_sigterm(*_: object) -> None:
    raise KeyboardInterrupt


def cmd_onboard(args: argparse.Namespace) -> int:
    s = sc.validate(sc.apply_sets(sc.load(args.scenario) if args.scenario
                                  else sc.preset(args.preset or "paper"), args.sets))
    sc.parse_strategy(args.strategy)
    seed = s.experiment.seed if args.seed is None else args.seed
    q = s.search
    team = args.team or list(range(1, q.N + 1))
    if len(team) != q.N:
        raise CliError(f"--team: {len(team)} system ids for a team of N = {q.N}")
    if args.sysid not in team:
        raise CliError(f"--sysid {args.sysid} is not in the team {team}")
    s = s.for_run(args.strategy, seed)
    plan = Plan(q.grid(), read_variant(args.strategy).params(q),
                World.draw(s, seed, 0).threat, s.geo(), q.T_f, tie_keys(seed, 0, q.T_f, q.N),
                q.p0, q.confirm, relay=comm_of(s.comm, args.strategy).comm_relay)
    cfg = OnboardConfig(args.sysid, team, args.connect, args.mesh, args.report,
                        args.lockstep, args.signing_key)
    say = lambda m: print(f"onboard {args.sysid}: {m}", flush=True)  # noqa: E731
    signal.signal(signal.SIGTERM, _on_sigterm)
    planner = Onboard(cfg, plan, say)
    try:
        if args.port_file:
            write_text_atomic(args.port_file, str(planner.vehicle_port))
        say(f"autopilot link on port {planner.vehicle_port}, mesh {args.mesh}")
        planner.prepare()
        planner.run()
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # done: nothing left to stop
        say("search over" if planner.stopped is None else f"stopped: {planner.stopped}")
        return 0 if planner.stopped is None else 1
    except KeyboardInterrupt:
        say("told to stop: sending the vehicle home")
        return_team(planner.link, [args.sysid], timeout=5.0)
        return 130
    finally:
        c = planner.mesh.counters
        say(f"mesh: {c.received} received, dropped {c.bad_data} unparsable, {c.duplicates} "
            f"repeated, {c.malformed} malformed, {c.unknown_system} from strangers, "
            f"{c.unsigned + c.bad_signature + c.replayed} refused by the key")
        planner.close()
