"""The MAVLink transport's options, and their rules in one place.

:class:`LoopOptions` is what ``coopsearch run --transport mavlink`` and
:func:`sim_bridge.api.run` give the runners; :meth:`LoopOptions.check` is the one check
of its values, for the CLI and the Python API alike. A bad value raises a one-line
:class:`~mission_ctrl.config.ConfigError` that names the option by its Python name; the
CLI words it with its own flags.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar

from mission_ctrl.config import ConfigError, ValueRule, number, probability

from ..vehicles import FreeRunning, Lockstep

MAX_SPEEDUP = 1000.0  # the built-in vehicles keep pace to about 800x (README, Performance)
MAX_LATENCY_MS = 10_000.0  # beyond a few seconds every vehicle is declared lost anyway
speedup_rule = number(0, MAX_SPEEDUP, lo_open=True)
latency_rule = number(0, MAX_LATENCY_MS)
VEHICLE_KINDS = ("copter",)  # the search flies copters
PLANNERS = ("ground", "onboard")


@dataclass
class LoopOptions:
    """How a mission is flown over MAVLink (the runner table's ``mavlink`` transport)."""

    transport: ClassVar[str] = "mavlink"  # the runner table's key, with ``planners``
    lockstep: bool = True
    speedup: float = 10.0
    loss: float = 0.0  # per datagram, each way
    latency_ms: float = 0.0
    autopilot: str = "ardupilot"
    vehicle: str = "copter"
    wait_timeout: float = 90.0  # s of wall time without any answer after which the lockstep
    # world takes the ground for gone (it never gives up on one vehicle on its own)
    silence: dict[int, float] = field(default_factory=dict)  # vehicle index -> sim time its link dies
    outages: dict[int, tuple[tuple[float, float], ...]] = field(default_factory=dict)  # vehicle
    # index -> (start, end) intervals of simulated time with its link down
    on_ports: Callable[[list[int]], None] | None = None  # told the ground's UDP ports (tests)
    step_timeout: float = 60.0  # s the ground waits for a vehicle's next scan
    retry_s: float | None = None  # resend unanswered commands and scans after this (wall s);
    # default: 0.3 s, or 4 x the injected latency plus 50 ms when that is shorter
    gcs: str | None = None  # a ground station endpoint that watches the team (udpout:HOST:PORT)
    connect: tuple[str, ...] = ()  # external autopilots instead of built-in ones
    vehicles: int | None = None  # how many to wait for at connect (default: every one heard)
    signing_key: bytes | None = None  # MAVLink 2 signing on every link (and built-in vehicle)
    planners: str = "ground"  # or "onboard": a companion process per vehicle

    def clock(self) -> Lockstep | FreeRunning:
        return Lockstep() if self.lockstep else FreeRunning(self.speedup)

    def check(self) -> LoopOptions:
        """Every value by its rule (a ConfigError names the option); ``self`` if all hold.
        Endpoints are checked for their form only (an unreachable one fails when the run
        opens it, before anything is flown)."""
        from fake_autopilot.flavours import flavour_names
        from mission_ctrl.link.transport import EndpointError, parse_endpoint

        checks: list[tuple[str, Callable, object]] = [
            ("loss", probability, self.loss), ("latency_ms", latency_rule, self.latency_ms)]
        if not self.lockstep:
            checks.append(("speedup", speedup_rule, self.speedup))
        checks += [("gcs", parse_endpoint, self.gcs)] if self.gcs is not None else []
        checks += [("connect", parse_endpoint, c) for c in self.connect]
        for name, parse, value in checks:
            try:
                parse(str(value))
            except (ValueRule, EndpointError) as e:
                raise ConfigError(f"{name}: {e}") from None
        for name, value, known in (("autopilot", self.autopilot, sorted(flavour_names())),
                                   ("vehicle", self.vehicle, list(VEHICLE_KINDS)),
                                   ("planners", self.planners, list(PLANNERS))):
            if value not in known:
                raise ConfigError(f"{name}: {value!r}: must be one of {', '.join(known)}")
        if self.vehicles is not None and (not self.connect or isinstance(self.vehicles, bool)
                                          or not isinstance(self.vehicles, int)
                                          or self.vehicles < 1):
            raise ConfigError(f"vehicles: {self.vehicles!r}: a count >= 1, with connect")
        if self.connect and (self.loss or self.latency_ms):
            raise ConfigError("loss, latency_ms: act on the built-in vehicles, not on external "
                              "ones (connect)")
        if self.planners == "onboard" and self.gcs:
            raise ConfigError("planners='onboard': without gcs (the ground only watches)")
        return self
