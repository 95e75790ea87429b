"""The ground side's endpoints together: receive from any, send where each system is.

Endpoints (:mod:`.endpoints`) take every connection string form: UDP (``udpin:HOST:PORT``
listens, and one port may serve many vehicles, told apart by system id and answered at
their own address; ``udpout:HOST:PORT`` sends first to a vehicle that listens), TCP
(``tcp:`` connects to a server such as ArduPilot SITL, ``tcpin:`` is the server), serial
devices and MAVSDK URLs. One endpoint, even one TCP connection, may carry several systems
(behind MAVProxy or mavlink-router). Each peer address gets its own MAVLink parser, so
interleaved streams never corrupt one another; a byte stream keeps a partial frame until
the rest arrives. Bytes that do not parse are counted, never fatal.

Who may speak for a system:

- **With a signing key** every frame sent is signed (MAVLink 2 signing, :mod:`.signing`)
  and every frame received on a vehicle endpoint must carry a good signature with a
  timestamp that moves forward; unsigned, wrongly signed and replayed frames are dropped
  and counted (``unsigned``, ``bad_signature``, ``replayed``). A signed frame is the
  system's whatever address it comes from: the route follows it.
- **Without a key** a system's route (``routes[sysid]``: the endpoint and address it was
  first heard at) is its identity. A frame claiming that system from any other address
  is dropped and counted (``spoofed``) while the route is alive; only after the route has
  been silent for longer than ``route_timeout`` (the heartbeat timeout: the vehicle is
  lost by then anyway), or once the TCP connection it was heard on has closed, is the
  system re-learned at the new address. A forged frame cannot win while the real vehicle
  keeps talking; what first speaks for a system id holds it, so a forger who speaks first
  or outlasts a silence does win: only a key closes that.

A watching ground station (``forward``) is not a vehicle and the ground does not check
it: it is the operator's, reached as configured. The vehicles' frames that passed these
checks go up to it as they came (still signed by the vehicles); its frames go down to the
vehicles unchanged and are never re-signed with the ground's key, so a keyed vehicle obeys
a ground station only if that signs with the same key itself (one without the key can
watch, not command).
"""

from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from coopsearch_dialect import mavlink
from coopsearch_dialect.datagrams import parse_datagram
from coopsearch_dialect.endpoints import frame_header, split_frames

from .endpoints import Addr, Endpoint, EndpointError, parse_endpoint
from .liveness import HEARTBEAT_TIMEOUT
from .signing import SignedParser, counting, new_signing_state, rejected_for_signature, sign_outgoing, stamp

GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

__all__ = ["GCS_COMPID", "GCS_SYSID", "Endpoint", "EndpointError", "LinkCounters", "Transport",
           "parse_endpoint"]


@dataclass
class LinkCounters:
    """What the ground dropped, for the operator's link-health display."""

    received: int = 0
    bad_data: int = 0  # bytes that did not parse (garbage, bad CRC, truncated)
    unknown_system: int = 0  # parsed messages from systems not in the team
    sent: int = 0
    send_errors: int = 0
    forwarded_down: int = 0  # frames from a watching ground station passed to vehicles
    unsigned: int = 0  # with a key: frames without a signature, dropped
    bad_signature: int = 0  # with a key: frames not signed with the key, dropped
    replayed: int = 0  # with a key: signed frames seen before (or a minute old), dropped
    spoofed: int = 0  # without a key: frames claiming a system from another address, dropped
    unread: int = 0  # frames of messages the ground never reads (``skip``), dropped undecoded
    unknown_message: int = 0  # frames of messages outside the dialect (PX4 sends some), not read


class Transport:
    """All ground endpoints; receives from any, sends to the address a system uses.

    ``signing_key``: sign everything sent and accept only frames signed with it;
    ``clock`` and ``route_timeout``: how long a silent route keeps its system's identity
    (without a key). See the module's docstring for the rules.
    """

    def __init__(self, specs: Iterable[str], forward: str | None = None,
                 signing_key: bytes | None = None, clock: Callable[[], float] = time.monotonic,
                 route_timeout: float = HEARTBEAT_TIMEOUT) -> None:
        self.endpoints: list[Endpoint] = []
        self.forward: Endpoint | None = None
        try:
            for spec in specs:
                self.endpoints.append(Endpoint.open(spec))
            if forward:
                self.forward = Endpoint.open(forward)
        except EndpointError:
            self.close()
            raise
        self.encoder = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.signing_key = signing_key
        self._rx_signing = None
        if signing_key is not None:
            sign_outgoing(self.encoder, signing_key)
            self._rx_signing = new_signing_state(signing_key)
        self.clock = clock
        self.route_timeout = route_timeout
        self.routes: dict[int, tuple[Endpoint, Addr]] = {}
        self.route_heard: dict[int, float] = {}  # clock of the last frame accepted per system
        self.counters = LinkCounters()
        # frames of the watching ground station this side consumes itself (not passed down)
        self.down_filter: Callable[[Any], bool] | None = None
        # message ids of vehicle frames dropped before decoding: what the ground never reads
        # and has asked the vehicles not to send (not passed up to a watching station either)
        self.skip: frozenset[int] = frozenset()

    def close(self) -> None:
        for ep in self.endpoints + ([self.forward] if self.forward else []):
            ep.close()

    def fileno_map(self) -> dict[int, Endpoint]:
        eps = self.endpoints + ([self.forward] if self.forward else [])
        return {fd: ep for ep in eps for fd in ep.fds()}

    def _forward_up(self, m: Any) -> None:
        """A vehicle's frame, unchanged, to the ground station watching (if any)."""
        self.send_up(bytes(m.get_msgbuf()))

    def send_up(self, data: bytes) -> bool:
        """Frames of our own (already packed) to the ground station watching, if any."""
        fw = self.forward
        addrs = [] if fw is None else fw.default_peers() or list(fw.parsers)[:1]
        ok = False
        for addr in addrs:  # the station configured, or the first heard at a listening one
            try:
                fw.send_to(data, addr)  # type: ignore[union-attr]
                ok = True
            except OSError:
                self.counters.send_errors += 1
        return ok

    def _forward_down(self, m: Any) -> None:
        """A ground station's frame to the vehicle it addresses (or to all)."""
        buf = bytes(m.get_msgbuf())
        target = getattr(m, "target_system", 0)
        routes = [self.routes[target]] if target in self.routes else (
            list(self.routes.values()) if target == 0 else [])
        for ep, addr in routes:
            try:
                ep.send_to(buf, addr)
            except OSError:
                self.counters.send_errors += 1

    def _make_parser(self, ep: Endpoint) -> Callable[[], Any] | None:
        """How to parse a new peer of ``ep``: signed only on vehicle endpoints with a key
        (a watching ground station's frames are the vehicles' to check)."""
        if self._rx_signing is None or ep is self.forward:
            return None
        return lambda: SignedParser(counting(self.counters), self._rx_signing)

    def _datagrams(self, ep: Endpoint, fd: int) -> Iterator[tuple[Addr, list[Any]]]:
        """(address, messages) of every datagram (or stream frame) waiting on ``fd``."""
        make = self._make_parser(ep)
        skip = self.skip if ep is not self.forward else frozenset()
        for addr, data in ep.read(fd):
            if not data:  # a stream that ended: its partial frame goes with it
                ep.parsers.pop(addr, None)
                continue
            if skip:
                data = self._unskipped(data, ep.stream, skip)
                if not data:
                    continue
            # a frame never spans datagrams (nor the frames cut from a stream)
            msgs, truncated = parse_datagram(ep.parser(addr, make), data)
            if msgs is None:  # a parser that choked on garbage: drop, count, go on
                self.counters.bad_data += 1
                ep.parsers.pop(addr, None)
                continue
            if truncated:
                self.counters.bad_data += 1
            yield addr, msgs

    def _unskipped(self, data: bytes, stream: bool, skip: frozenset[int]) -> bytes:
        """``data`` without the frames of skipped messages (read off their headers; they
        change nothing here: not a vehicle's liveness, not a signing stream)."""
        buf = bytearray(data)
        frames = [data] if stream else split_frames(buf)
        kept = [f for f in frames if (h := frame_header(f)) is None or h[1] not in skip]
        if len(kept) == len(frames):
            return data
        self.counters.unread += len(frames) - len(kept)
        return b"".join(kept) + (b"" if stream else bytes(buf))  # a truncated tail stays, to be counted

    def receive(self, timeout: float) -> list[Any]:
        """Messages that arrive within ``timeout`` s (at least one wait, then all ready)."""
        fds = self.fileno_map()
        out: list[Any] = []
        ready, _, _ = select.select(list(fds), [], [], max(timeout, 0.0))
        now = self.clock() if ready else 0.0
        for fd in ready:
            ep = fds[fd]
            for addr, msgs in self._datagrams(ep, fd):
                out += [m for m in msgs if self._accept(ep, addr, m, now)]
        return out

    def _accept(self, ep: Endpoint, addr: Addr, m: Any, now: float) -> bool:
        """Whether a parsed message is handed on (counting, forwarding what is not)."""
        if m.get_type() == "BAD_DATA":
            if not rejected_for_signature(m):  # a refused signature is counted already
                self.counters.bad_data += 1
            return False
        if ep is self.forward:  # from the watching ground station
            if self.down_filter is None or not self.down_filter(m):
                self.counters.forwarded_down += 1
                self._forward_down(m)
            return False
        if isinstance(m, mavlink.MAVLink_unknown):
            # a message the dialect lacks (real PX4 sends development.xml ones: EVENT,
            # CURRENT_MODE...): pymavlink gives it no header, so it speaks for no system
            self.counters.unknown_message += 1
            self._forward_up(m)
            return False
        if not self._route_holds(m.get_srcSystem(), ep, addr, now):
            self.counters.spoofed += 1
            return False
        self.counters.received += 1
        self._forward_up(m)
        return True

    def _route_holds(self, sysid: int, ep: Endpoint, addr: Addr, now: float) -> bool:
        """Whether a frame of ``sysid`` from (``ep``, ``addr``) may speak for it; if so, that
        is its route from now on."""
        route = self.routes.get(sysid)
        if route is not None and not (route[0] is ep and route[1] == addr) \
                and self.signing_key is None and route[0].reaches(route[1]) \
                and now - self.route_heard.get(sysid, -math.inf) <= self.route_timeout:
            return False  # another address while the route is alive: not that system
        self.routes[sysid] = (ep, addr)
        self.route_heard[sysid] = now
        return True

    def send(self, msg: Any, sysid: int | None = None) -> bool:
        """Send to system ``sysid`` where it was last heard (or every endpoint's default peers:
        a udpout peer, a TCP server, a serial device, a TCP server's clients)."""
        stamp(self.encoder)
        buf = msg.pack(self.encoder)
        self.encoder.seq = (self.encoder.seq + 1) % 256
        targets: list[tuple[Endpoint, Addr]] = []
        if sysid is not None and sysid in self.routes:
            targets.append(self.routes[sysid])
        else:
            targets += [(ep, a) for ep in self.endpoints for a in ep.default_peers()]
            if sysid is None:  # broadcast: also every peer ever heard
                targets += [r for r in self.routes.values() if r not in targets]
        ok = False
        for ep, addr in targets:
            try:
                ep.send_to(buf, addr)
                self.counters.sent += 1
                ok = True
            except OSError:
                self.counters.send_errors += 1
        return ok
