"""The options of ``coopsearch run`` and ``demo`` that act on the MAVLink transport."""

from __future__ import annotations

import argparse
from typing import Any

from fake_autopilot.flavours import flavour_names
from mission_ctrl.cli import CliError, add_signing_arg, endpoint, integer, number, probability
from mission_ctrl.config import ConfigError

MAX_SPEEDUP = 1000.0  # the built-in vehicles keep pace to about 800x (README, Performance)
MAX_LATENCY_MS = 10_000.0  # beyond a few seconds every vehicle is declared lost anyway
_speedup = number(0, MAX_SPEEDUP, lo_open=True)
_latency = number(0, MAX_LATENCY_MS)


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
    g.add_argument("--vehicle", choices=("copter",), default="copter",  # the search flies copters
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
    g.add_argument("--planners", choices=("ground", "onboard"), default="ground",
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


def check_loop_options(opts: Any) -> None:
    """Check LoopOptions given in Python (:func:`sim_bridge.api.run`) by the rules of
    these options; a ConfigError names the option. Endpoints are checked for their form
    only (an unreachable one fails when the run opens it, before anything is flown)."""
    from mission_ctrl.link.transport import EndpointError, parse_endpoint

    checks = [("loss", probability, opts.loss), ("latency_ms", _latency, opts.latency_ms)]
    if not opts.lockstep:
        checks.append(("speedup", _speedup, opts.speedup))
    checks += [("gcs", parse_endpoint, opts.gcs)] if opts.gcs is not None else []
    checks += [("connect", parse_endpoint, c) for c in opts.connect]
    for name, parse, value in checks:
        try:
            parse(str(value))
        except (argparse.ArgumentTypeError, EndpointError) as e:
            raise ConfigError(f"{name}: {e}") from None
    for name, value, known in (("autopilot", opts.autopilot, sorted(flavour_names())),
                               ("vehicle", opts.vehicle, ["copter"]),
                               ("planners", opts.planners, ["ground", "onboard"])):
        if value not in known:
            raise ConfigError(f"{name}: {value!r}: must be one of {', '.join(known)}")
    if opts.vehicles is not None and (not opts.connect or isinstance(opts.vehicles, bool)
                                      or not isinstance(opts.vehicles, int) or opts.vehicles < 1):
        raise ConfigError(f"vehicles: {opts.vehicles!r}: a count >= 1, with connect")
    if opts.connect and (opts.loss or opts.latency_ms):
        raise ConfigError("loss, latency_ms: act on the built-in vehicles, not on external "
                          "ones (connect)")
    if opts.planners == "onboard" and opts.gcs:
        raise ConfigError("planners='onboard': without gcs (the ground only watches)")


def loop_options(args: argparse.Namespace):
    if args.transport == "direct":
        return None
    from .closed_loop import LoopOptions

    return LoopOptions(lockstep=args.speedup is None, speedup=args.speedup or 10.0,
                       loss=args.loss, latency_ms=args.latency_ms, autopilot=args.autopilot,
                       vehicle=args.vehicle, gcs=args.gcs, connect=tuple(args.connect),
                       vehicles=args.vehicles,
                       signing_key=args.signing_key, planners=args.planners)


