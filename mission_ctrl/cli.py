"""``coopsearch-ground``: the ground side alone, for real vehicles and no simulator.

Subcommands:
  upload         send a mission file to a vehicle, and check it reads back
  download       fetch a vehicle's mission into a mission file
  setup-signing  give a vehicle a MAVLink 2 signing key, and check it signs with it

The simulator's ``coopsearch`` command offers these too, beside its own. Bad input ends
with one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from . import config as rules
from .config import ConfigError, UsageError, ValueRule
from .plans.files import check_writable_folder
from .link.base import LinkError
from .link.flavours import FlavourError
from .link.transport import EndpointError

EXIT_USAGE = 2


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (``PROG: error: ...``) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        prog = self.prog.split()[0]  # "coopsearch run" -> "coopsearch"
        self.exit(EXIT_USAGE, f"{prog}: error: {message}\n")


def argparse_type(parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """A :mod:`.config` rule as an argparse type (its message, argparse's exception)."""
    def typed(text: str) -> Any:
        try:
            return parse(text)
        except ValueRule as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    return typed


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False, why: str = "") -> Callable[[str], float]:
    """An argparse type: a finite number in the interval [lo, hi] (:func:`.config.number`)."""
    return argparse_type(rules.number(lo, hi, lo_open=lo_open, hi_open=hi_open, why=why))


def integer(lo: int, hi: int, why: str = "") -> Callable[[str], int]:
    """An argparse type: an integer in lo..hi (:func:`.config.integer`)."""
    return argparse_type(rules.integer(lo, hi, why))


probability = number(0.0, 1.0, hi_open=True)
nonnegative = number(0.0)
positive = number(0.0, lo_open=True)
MAX_TIMEOUT_S = 3600.0
sysid = integer(1, 255, "a MAVLink system id")


def path_arg(text: str) -> Path:
    """An argparse type: a path, not empty (``''`` would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path (give a folder or file name; '.' for here)")
    return Path(text)


def endpoint(text: str) -> str:
    """An argparse type: a connection string of any form (``udpin:``, ``udpout:``, ``udp:``,
    ``tcp:``, ``tcpin:``, ``DEVICE:BAUD``, MAVSDK URLs), checked before anything starts or
    is written: a TCP server must answer (the connection is closed again) and a serial
    device must exist."""
    from .link.endpoints import check_endpoint

    try:
        check_endpoint(text)
    except EndpointError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


class TransferFailed(Exception):
    """A mission transfer that did not complete: one line, exit status 1."""


def signing_key_file(text: str) -> bytes:
    """``--signing-key FILE``: the MAVLink 2 signing key it holds (as the fake autopilot's)."""
    from .link.signing import SigningKeyError, load_signing_key

    try:
        return load_signing_key(text)
    except SigningKeyError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_signing_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--signing-key", type=signing_key_file, metavar="FILE",
                   help="sign every frame with MAVLink 2 signing and drop unsigned or badly "
                   "signed ones; FILE holds 64 hex digits or a passphrase (its SHA-256)")


def _vehicle_link(args: argparse.Namespace):
    from .link import GroundLink

    link = GroundLink([args.connect], team=[args.sysid], signing_key=args.signing_key)
    try:
        link.wait_heartbeats(args.timeout)
        link.wait_booted(max(args.timeout, 30.0))
    except LinkError:
        link.close()
        raise
    return link


def _fence_words(sysid: int, plan, fence: bool) -> str:
    """What became of the plan's geofence and rally points, in one line."""
    n_fence, n_rally = len(plan.fence_items()), len(plan.rally_points)
    if fence:
        return f"vehicle {sysid}: {n_fence} geofence items and {n_rally} rally points accepted"
    if n_fence or n_rally:
        return (f"vehicle {sysid}: the plan's geofence ({n_fence} items) and {n_rally} rally "
                "points were not sent (--fence sends them; a real autopilot enforces a fence)")
    return f"vehicle {sysid}: the plan has no geofence or rally points"


def cmd_upload(args: argparse.Namespace) -> int:
    from .plans import PlanFormatError, read_mission_file
    from .plans.transfer import differences, download, upload

    try:
        plan = read_mission_file(args.file)
    except PlanFormatError as e:
        raise CliError(str(e)) from None
    except OSError as e:
        raise CliError(f"{args.file}: {e.strerror or e}") from None
    if not plan.items:  # an empty upload is how the protocol clears a mission
        raise CliError(f"{args.file}: the mission has no items; uploading it would clear the "
                       "vehicle's mission (refused)")
    try:
        with _vehicle_link(args) as link:
            sent = upload(link, args.sysid, plan, fence=args.fence)
            print(f"vehicle {args.sysid}: {len(sent)} items accepted")
            print(_fence_words(args.sysid, plan, args.fence))
            with_home = link.vehicles[args.sysid].flavour.item0_is_home
            back = download(link, args.sysid).vehicle_items(with_home)
            diff = differences(sent, back, with_home)
    except LinkError as e:
        raise TransferFailed(f"upload to vehicle {args.sysid} failed: {e}; nothing was "
                             "flown, check the vehicle's mission before flying") from None
    if diff:
        print(f"{getattr(args, 'prog_name', 'coopsearch')}: error: vehicle {args.sysid} holds a different mission: "
              f"{diff[0]}", file=sys.stderr)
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
    check_writable_folder(args.out.parent, "out")
    try:
        with _vehicle_link(args) as link:
            plan = download(link, args.sysid, fence=args.fence)
    except LinkError as e:
        raise TransferFailed(f"download from vehicle {args.sysid} failed: {e}; nothing was "
                             f"flown and {args.out} was not written") from None
    write_mission_file(plan, args.out)
    extra = (f", {len(plan.fence_items())} geofence items and {len(plan.rally_points)} rally "
             "points" if args.fence else " (no geofence: --fence fetches it)")
    print(f"vehicle {args.sysid}: {len(plan.items)} items{extra} written to {args.out}")
    return 0


SETUP_SIGNING_SENDS = 3  # SETUP_SIGNING has no answer: sent a few times, then checked


def cmd_setup_signing(args: argparse.Namespace) -> int:
    """Send the key unsigned (the vehicle has none yet), then listen with it: success is a
    heartbeat signed with the key."""
    from .link import GroundLink
    from .link.signing import setup_signing_message

    key = args.signing_key
    args.signing_key = None
    try:
        with _vehicle_link(args) as link:
            if link.vehicles[args.sysid].armed:
                raise CliError(f"vehicle {args.sysid} is armed: autopilots take a signing key "
                               "only while disarmed")
            for _ in range(SETUP_SIGNING_SENDS):
                link.send(setup_signing_message(args.sysid, key), args.sysid)
                link.pump(0.1)
        with GroundLink([args.connect], team=[args.sysid], signing_key=key) as link:
            link.wait_heartbeats(args.timeout)
    except LinkError as e:
        raise TransferFailed(f"vehicle {args.sysid} does not sign with the key: {e} (does it "
                             "take SETUP_SIGNING? ArduPilot does; PX4 only with MAV_SIGN_CFG)") from None
    print(f"vehicle {args.sysid} signs with the key: give --signing-key to every tool that "
          "talks to it")
    return 0


def add_ground_commands(sub: argparse._SubParsersAction) -> None:
    """The mission transfer commands, for this CLI and the simulator's."""
    for name, helptext in (("upload", "send a mission file to a vehicle and read it back"),
                           ("download", "fetch a vehicle's mission into a file")):
        p = sub.add_parser(name, help=helptext, description=helptext[0].upper() + helptext[1:]
                           + " over the MAVLink mission protocol (the spec's timeouts and retries).")
        p.add_argument("--connect", type=endpoint, required=True, metavar="ENDPOINT",
                       help="udpin:HOST:PORT (the vehicle sends there), udpout:HOST:PORT, "
                       "tcp:HOST:PORT (a TCP server, e.g. SITL's tcp:127.0.0.1:5760), "
                       "tcpin:HOST:PORT, DEVICE:BAUD (serial) or a MAVSDK URL (udp://:14540)")
        p.add_argument("--sysid", type=sysid, required=True, help="the vehicle's system id, 1..255")
        p.add_argument("--timeout", type=number(0.0, MAX_TIMEOUT_S, lo_open=True), default=10.0,
                       help=f"seconds to wait for the vehicle's heartbeat (at most {MAX_TIMEOUT_S:g})")
        add_signing_arg(p)
        if name == "upload":
            p.add_argument("file", type=path_arg, help=".plan or .waypoints file")
            p.add_argument("--fence", action="store_true",
                           help="also upload the plan's geofence and rally points")
            p.set_defaults(func=cmd_upload)
        else:
            p.add_argument("--out", type=path_arg, required=True, help=".plan or .waypoints file")
            p.add_argument("--fence", action="store_true",
                           help="also fetch the vehicle's geofence and rally points (into a "
                           ".plan file; a .waypoints file holds the mission only)")
            p.set_defaults(func=cmd_download)
    p = sub.add_parser("setup-signing", help="give a vehicle a MAVLink 2 signing key",
                       description="Send a vehicle SETUP_SIGNING with the key (as MAVProxy's "
                       "'signing setup' does) and check that it then signs its frames with it.")
    p.add_argument("--connect", type=endpoint, required=True, metavar="ENDPOINT",
                   help="the vehicle's endpoint, as for upload")
    p.add_argument("--sysid", type=sysid, required=True, help="the vehicle's system id, 1..255")
    p.add_argument("--timeout", type=number(0.0, MAX_TIMEOUT_S, lo_open=True), default=10.0,
                   help=f"seconds to wait for the vehicle's heartbeat (at most {MAX_TIMEOUT_S:g}; default 10)")
    p.add_argument("--signing-key", type=signing_key_file, metavar="FILE", required=True,
                   help="64 hex digits or a passphrase (its SHA-256), as --signing-key reads it")
    p.set_defaults(func=cmd_setup_signing)


FLAG_NAMES = {"plots": "--plot", "formats": "--format"}  # parameters whose flag is not --NAME


def flag_of(name: str) -> str:
    """The command-line flag of a Python parameter: ``out`` -> ``--out``."""
    return FLAG_NAMES.get(name, "--" + name.replace("_", "-"))


def run_command(func: Callable[[argparse.Namespace], int], args: argparse.Namespace,
                usage_errors: tuple[type[BaseException], ...] = ()) -> int:
    """Run a subcommand; every error the user can cause becomes one line and a status."""
    prog = getattr(args, "prog_name", "coopsearch")
    try:
        return func(args)
    except UsageError as e:  # the API's words, in this command's flags
        print(f"{prog}: error: {' '.join(e.worded(flag_of).split())}", file=sys.stderr)
        return EXIT_USAGE
    except (ConfigError, CliError, EndpointError, FlavourError, *usage_errors) as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; files written so far are kept", file=sys.stderr)
        return 130
    except TransferFailed as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 1
    except LinkError as e:
        print(f"{prog}: error: {_one_line(e)}; what was flown is on disk", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 1


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="coopsearch-ground",
        description="The coopsearch ground side on its own: mission transfer with vehicles.",
    )
    parser.set_defaults(prog_name=parser.prog)
    add_ground_commands(parser.add_subparsers(dest="command", metavar="COMMAND", required=True))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command(args.func, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
