"""``fake-autopilot``: run simulated MAVLink vehicles until interrupted.

Example::

    fake-autopilot --sysid 1 --autopilot px4 --vehicle copter \\
        --connect udpout:127.0.0.1:14540 --speedup 10 --count 3

Vehicle i (0-based) gets sysid S+i and port P+i. Exit status: 0 after SIGINT/SIGTERM,
2 on bad arguments (one line on stderr), 1 if the vehicles cannot start (e.g. port busy).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from typing import Sequence

from .config import check_params
from .flavours import flavour_names
from .link import FaultConfig, load_signing_key, parse_endpoint
from .models import model_names
from .services.mission import MissionFaults
from .services.mission_faults import cli_names as mission_fault_names, parse_spec as parse_mission_fault
from .swarm import Swarm
from .vehicle import DEFAULT_HOME, VehicleConfig


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"home must be LAT,LON,ALT, got {text!r}")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"home must be three numbers LAT,LON,ALT, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
        raise argparse.ArgumentTypeError(f"home out of range: {text!r}")
    return lat, lon, alt


def _prob(text: str) -> float:
    try:
        p = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= p <= 1.0:
        raise argparse.ArgumentTypeError(f"probability must be in [0, 1], got {text}")
    return p


def _nonneg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def _positive(text: str) -> float:
    v = _nonneg(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


MAX_SPEEDUP = 1000.0  # a process keeps pace to about 100x with 20 copters (README)


def _speedup(text: str) -> float:
    v = _positive(text)
    if v > MAX_SPEEDUP:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_SPEEDUP:g}, got {text}")
    return v


def _heading(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not -360.0 <= v <= 360.0:  # also refuses nan and inf
        raise argparse.ArgumentTypeError(f"must be in [-360, 360] degrees, got {text}")
    return v


def _outage(text: str) -> tuple[float, float]:
    try:
        start, dur = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"outage must be START:DURATION seconds, got {text!r}") from None
    if start < 0 or dur <= 0:
        raise argparse.ArgumentTypeError(f"outage must be START:DURATION with START>=0, DURATION>0: {text!r}")
    return (start, start + dur)


def _mission_fault(text: str) -> str:
    try:
        parse_mission_fault(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"must be NAME=VALUE, got {text!r}")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: not a number: {value!r}") from None


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fake-autopilot", description="Lightweight simulated MAVLink autopilot(s) (PX4 or ArduPilot flavour).")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id of the first vehicle (default 1)")
    p.add_argument("--autopilot", choices=flavour_names(), default="ardupilot",
                   help="autopilot flavour: its modes, parameters, mission rules (default "
                   "ardupilot, as coopsearch's)")
    p.add_argument("--vehicle", choices=model_names(), default="copter",
                   help="airframe (default copter)")
    p.add_argument("--connect", default="udpout:127.0.0.1:14540",
                   help="udpout:HOST:PORT (send to a ground station), udpin:HOST:PORT or udp:HOST:PORT "
                        "(listen), tcpin:HOST:PORT (listen for TCP, as SITL's tcp:5760), tcp:HOST:PORT "
                        "(connect to a ground that listens), DEVICE:BAUD (serial) or a MAVSDK URL "
                        "(udp://:14540, udpout://HOST:PORT, tcp://HOST:PORT, serial:///dev/ttyUSB0:57600)")
    p.add_argument("--speedup", type=_speedup, default=1.0,
                   help=f"simulated seconds per wall second, 0 < X <= {MAX_SPEEDUP:g}")
    p.add_argument("--home", type=_home, default=DEFAULT_HOME, help="LAT,LON,ALT of home (ALT AMSL, m)")
    p.add_argument("--heading", type=_heading, default=0.0, help="initial heading, degrees in [-360, 360]")
    p.add_argument("--count", type=int, default=1, help="number of vehicles (sysid S+i on port P+i)")
    p.add_argument("--port-step", type=int, default=1,
                   help="vehicle i uses port P+i*STEP (0: all on one port: udpout to one MAVSDK or QGC, or "
                        "one TCP port or connection carrying every vehicle; a serial device is always shared)")
    p.add_argument("--spacing", type=_nonneg, default=0.0, help="metres between the homes of consecutive vehicles (east)")
    p.add_argument("--arm-settle", type=_nonneg, default=None,
                   help="seconds of simulated time before arming is allowed (default: ardupilot 5, px4 0)")
    p.add_argument("--sensor-component", type=int, default=191, help="component id of the search sensor (default 191)")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="initial value of a parameter of the chosen flavour, e.g. FS_GCS_TIMEOUT=20 (repeatable)")
    f = p.add_argument_group("fault injection (per vehicle)")
    f.add_argument("--loss", type=_prob, default=0.0, help="packet loss probability, both directions")
    f.add_argument("--loss-out", type=_prob, default=None, help="loss of vehicle->ground datagrams (overrides --loss)")
    f.add_argument("--loss-in", type=_prob, default=None, help="loss of ground->vehicle datagrams (overrides --loss)")
    f.add_argument("--latency-ms", type=_nonneg, default=0.0, help="added one-way latency, ms")
    f.add_argument("--jitter-ms", type=_nonneg, default=0.0, help="uniform latency jitter, +- ms")
    f.add_argument("--duplicate", type=_prob, default=0.0, help="probability a datagram is sent twice")
    f.add_argument("--reorder", type=_prob, default=0.0, help="probability a datagram is held back behind the next")
    f.add_argument("--outage", type=_outage, action="append", default=[], metavar="START:DURATION",
                   help="link dead both ways for DURATION s from simulated time START (repeatable)")
    f.add_argument("--mission-fault", type=_mission_fault, action="append", default=[], metavar="NAME[:N|:always]",
                   help="misbehave in the mission protocol once (NAME), N times or for good (NAME:always); "
                        "repeatable; NAME one of " + ", ".join(mission_fault_names()))
    f.add_argument("--seed", type=int, default=None, help="random seed of the fault injection")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing key: 64 hex digits, or a passphrase (SHA-256 of it)")
    p.add_argument("--quiet", action="store_true", help="print nothing on start")
    return p


def configs_from_args(args: argparse.Namespace, parser: argparse.ArgumentParser) -> list[VehicleConfig]:
    """Validate cross-argument constraints and build one config per vehicle."""
    if args.count < 1:
        parser.error("--count must be >= 1")
    if not 1 <= args.sysid or args.sysid + args.count - 1 > 255:
        parser.error(f"--sysid {args.sysid} with --count {args.count} leaves 1..255")
    if not 2 <= args.sensor_component <= 255:
        parser.error("--sensor-component must be 2..255")
    try:
        spec = parse_endpoint(args.connect)
    except ValueError as e:
        parser.error(str(e))
    step, port = (0 if spec.kind == "serial" else args.port_step), spec.port
    if args.port_step < 0 or (step == 0 and spec.kind == "udpin" and args.count > 1):
        parser.error("--port-step must be >= 1 for udpin (vehicles cannot share a UDP listening port), >= 0 otherwise")
    last_port = port + (args.count - 1) * step
    if last_port > 65535 or (spec.listens and port == 0 and args.count > 1 and step):
        parser.error(f"ports {port}..{last_port} out of range")
    key = None
    if args.signing_key:
        try:
            key = load_signing_key(args.signing_key)
        except (OSError, ValueError) as e:
            parser.error(f"--signing-key: {e}")
    loss_out = args.loss if args.loss_out is None else args.loss_out
    loss_in = args.loss if args.loss_in is None else args.loss_in
    faults = MissionFaults.parse(args.mission_fault)
    params = dict(args.param)
    try:
        check_params(args.autopilot, args.vehicle, params)
    except ValueError as e:
        parser.error(f"--param: {e}")
    from .kinematics import Geo
    configs = []
    for i in range(args.count):
        lat, lon, alt = args.home
        if args.spacing:
            lat, lon = Geo(lat, lon, alt).to_latlon(0.0, args.spacing * i)
        configs.append(VehicleConfig(
            sysid=args.sysid + i, autopilot=args.autopilot, vehicle=args.vehicle,
            endpoint=str(spec.with_port(port + i * step)), home=(lat, lon, alt), heading_deg=args.heading,
            arm_settle_s=args.arm_settle, signing_key=key, sensor_component=args.sensor_component,
            faults=FaultConfig(loss_out=loss_out, loss_in=loss_in, latency_ms=args.latency_ms,
                               jitter_ms=args.jitter_ms, duplicate=args.duplicate, reorder=args.reorder,
                               outages=tuple(args.outage),
                               seed=None if args.seed is None else args.seed + i),
            mission_faults=faults.copy(), params=dict(params)))
    return configs


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configs = configs_from_args(args, parser)
    stop = threading.Event()

    def _signal(_signo: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, _signal)
    signal.signal(signal.SIGTERM, _signal)
    swarm = Swarm(lockstep=False, speedup=args.speedup)
    try:
        for cfg in configs:
            swarm.add(cfg)
    except OSError as e:
        print(f"fake-autopilot: error: cannot open {cfg.endpoint}: {e.strerror or e}", file=sys.stderr)
        swarm.stop()
        return 1
    swarm.start()
    if not args.quiet:
        first, last = configs[0], configs[-1]
        print(f"fake-autopilot: {len(configs)} {args.autopilot} {args.vehicle}(s), sysid "
              f"{first.sysid}..{last.sysid}, {first.endpoint}{' ..' + last.endpoint.rsplit(':', 1)[1] if len(configs) > 1 else ''}, "
              f"speedup {args.speedup:g}", flush=True)
    try:
        while not stop.wait(0.2):
            if swarm.error is not None:
                print(f"fake-autopilot: error: {swarm.error}", file=sys.stderr)
                return 1
    finally:
        swarm.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
