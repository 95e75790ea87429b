"""``coopsearch-ground``: the ground side alone, for real vehicles and no simulator.

Subcommands:
  upload      send a mission file to a vehicle, and check it reads back
  download    fetch a vehicle's mission into a mission file

The simulator's ``coopsearch`` command offers these too, beside its own. Bad input ends
with one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable, Sequence

from .config import ConfigError
from .link.base import LinkError
from .link.flavours import FlavourError
from .link.transport import EndpointError

EXIT_USAGE = 2


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


def probability(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1): {text}")
    return v


def nonnegative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not v >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text}")
    return v


def positive(text: str) -> float:
    v = nonnegative(text)
    if v == 0.0:
        raise argparse.ArgumentTypeError("must be > 0")
    return v


def _vehicle_link(args: argparse.Namespace):
    from .link import GroundLink

    link = GroundLink([args.connect], team=[args.sysid])
    try:
        link.wait_heartbeats(args.timeout)
    except LinkError:
        link.close()
        raise
    return link


def cmd_upload(args: argparse.Namespace) -> int:
    from .plans import PlanFormatError, read_mission_file
    from .plans.transfer import differences, download, upload

    try:
        plan = read_mission_file(args.file)
    except PlanFormatError as e:
        raise CliError(str(e)) from None
    except OSError as e:
        raise CliError(f"{args.file}: {e.strerror or e}") from None
    with _vehicle_link(args) as link:
        sent = upload(link, args.sysid, plan, fence=args.fence)
        print(f"vehicle {args.sysid}: {len(sent)} items accepted")
        with_home = link.vehicles[args.sysid].flavour.item0_is_home
        back = download(link, args.sysid).vehicle_items(with_home)
        diff = differences(sent, back, with_home)
    if diff:
        print(f"coopsearch: error: vehicle {args.sysid} holds a different mission: {diff[0]}",
              file=sys.stderr)
        return 1
    print(f"vehicle {args.sysid}: read back the same {len(back)} items")
    return 0


def cmd_download(args: argparse.Namespace) -> int:
    from .plans import PlanFormatError, format_for_path, write_mission_file
    from .plans.transfer import download

    try:
        format_for_path(args.out, mission=True)  # refuse a file name before connecting
    except PlanFormatError as e:
        raise CliError(f"--out {e}") from None
    with _vehicle_link(args) as link:
        plan = download(link, args.sysid)
    write_mission_file(plan, args.out)
    print(f"vehicle {args.sysid}: {len(plan.items)} items written to {args.out}")
    return 0


def add_ground_commands(sub: argparse._SubParsersAction) -> None:
    """The mission transfer commands, for this CLI and the simulator's."""
    for name, helptext in (("upload", "send a mission file to a vehicle and read it back"),
                           ("download", "fetch a vehicle's mission into a file")):
        p = sub.add_parser(name, help=helptext, description=helptext[0].upper() + helptext[1:]
                           + " over the MAVLink mission protocol (the spec's timeouts and retries).")
        p.add_argument("--connect", required=True, metavar="ENDPOINT",
                       help="udpin:HOST:PORT (the vehicle sends there) or udpout:HOST:PORT")
        p.add_argument("--sysid", type=int, required=True, help="the vehicle's system id")
        p.add_argument("--timeout", type=positive, default=10.0,
                       help="seconds to wait for the vehicle's heartbeat")
        if name == "upload":
            p.add_argument("file", type=Path, help=".plan or .waypoints file")
            p.add_argument("--fence", action="store_true",
                           help="also upload the plan's geofence and rally points")
            p.set_defaults(func=cmd_upload)
        else:
            p.add_argument("--out", type=Path, required=True, help=".plan or .waypoints file")
            p.set_defaults(func=cmd_download)


def run_command(func: Callable[[argparse.Namespace], int], args: argparse.Namespace,
                usage_errors: tuple[type[BaseException], ...] = ()) -> int:
    """Run a subcommand; every error the user can cause becomes one line and a status."""
    try:
        return func(args)
    except (ConfigError, CliError, EndpointError, FlavourError, *usage_errors) as e:
        print(f"coopsearch: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("coopsearch: interrupted; files written so far are kept", file=sys.stderr)
        return 130
    except LinkError as e:
        print(f"coopsearch: error: {e}; what was flown is on disk", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"coopsearch: error: {e}", file=sys.stderr)
        return 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopsearch-ground",
        description="The coopsearch ground side on its own: mission transfer with vehicles.",
    )
    add_ground_commands(parser.add_subparsers(dest="command", metavar="COMMAND", required=True))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command(args.func, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
