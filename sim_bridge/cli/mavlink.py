"""The options of ``coopsearch run`` and ``demo`` that act on the MAVLink transport."""

from __future__ import annotations

import argparse
from fake_autopilot.flavours import flavour_names
from mission_ctrl.cli import CliError, add_signing_arg, argparse_type, endpoint, integer, probability

from ..runs.options import (MAX_LATENCY_MS, MAX_SPEEDUP, PLANNERS, VEHICLE_KINDS, latency_rule,
                             speedup_rule)

_speedup = argparse_type(speedup_rule)  # the rules LoopOptions.check() holds
_latency = argparse_type(latency_rule)


_count = integer(1, 255, "the system ids there are")  # a number of vehicles


def add_mavlink_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("MAVLink transport")
    clock = g.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true",
                       help="the world waits for the planner at every step (the default; "
                       "deterministic, equal to --transport direct)")
    clock.add_argument("--speedup", type=_speedup, metavar="X",
                       help=f"free-running clock at X times real time, 0 < X <= {MAX_SPEEDUP:g} "
                       "(faster, the vehicles' physics and the ground's round trips fall "
                       "behind the clock and every vehicle is declared lost; default: "
                       "none, the lockstep clock)")
    g.add_argument("--loss", type=probability, default=0.0, metavar="P",
                   help="packet loss each way injected in the built-in vehicles, in [0, 1)")
    g.add_argument("--latency-ms", type=_latency, default=0.0, metavar="MS",
                   help=f"latency injected in the built-in vehicles, 0..{MAX_LATENCY_MS:g} ms")
    g.add_argument("--autopilot", choices=sorted(flavour_names()), default="ardupilot",
                   help="flavour of the built-in vehicles")
    g.add_argument("--vehicle", choices=VEHICLE_KINDS, default="copter",
                   help="kind of the built-in vehicles")
    g.add_argument("--gcs", type=endpoint, metavar="ENDPOINT",
                   help="also show the team to a ground station, e.g. udpout:127.0.0.1:14550 "
                   "(QGroundControl) or udpout:127.0.0.1:14551 (MAVProxy --master=udpin:...)")
    add_signing_arg(g)  # the built-in vehicles get the key too
    g.add_argument("--connect", type=endpoint, action="append", default=[], metavar="ENDPOINT",
                   help="fly external autopilots at these endpoints instead (repeatable; one "
                   "may carry several system ids; default: none, the built-in vehicles)")
    g.add_argument("--vehicles", type=_count, default=None, metavar="N",
                   help="with --connect: wait for N vehicles and fly the N lowest system ids "
                   "(default: every autopilot heard within 1.5 s of each endpoint's first)")
    g.add_argument("--planners", choices=PLANNERS, default="ground",
                   help="ground: one ground process plans for every vehicle (the default); "
                   "onboard: a companion process per vehicle plans for it alone, over a "
                   "simulated mesh, and the ground only watches")


def check_transport(args: argparse.Namespace) -> None:
    """Refuse options the chosen transport would silently ignore."""
    if args.transport == "direct":
        given = [o for o, v in (("--loss", args.loss), ("--latency-ms", args.latency_ms),
                                ("--speedup", args.speedup), ("--gcs", args.gcs),
                                ("--connect", args.connect),
                                ("--signing-key", args.signing_key)) if v]
        if given:
            raise CliError(f"{', '.join(given)}: only with --transport mavlink (the direct "
                           "transport has no link or clock to act on)")
    elif args.vehicles is not None and not args.connect:
        raise CliError("--vehicles: only with --connect (the built-in team is N of the scenario)")
    elif args.connect and (args.loss or args.latency_ms):
        raise CliError("--loss and --latency-ms act on the built-in vehicles, "
                       "not on external ones (--connect)")
    if args.planners == "onboard" and (args.transport == "direct" or args.gcs):
        raise CliError("--planners onboard: with --transport mavlink (and no --gcs: the "
                       "ground only watches; each companion can report to a station itself)")


def loop_options(args: argparse.Namespace):
    if args.transport == "direct":
        return None
    from ..runs.options import LoopOptions

    return LoopOptions(lockstep=args.speedup is None, speedup=args.speedup or 10.0,
                       loss=args.loss, latency_ms=args.latency_ms, autopilot=args.autopilot,
                       vehicle=args.vehicle, gcs=args.gcs, connect=tuple(args.connect),
                       vehicles=args.vehicles,
                       signing_key=args.signing_key, planners=args.planners)


