"""UDP endpoints of the ground side, in pymavlink connection-string form.

``udpin:HOST:PORT`` listens (vehicles send to it; one port may serve many vehicles, which
are told apart by system id and answered at their own address); ``udpout:HOST:PORT``
sends first to a vehicle that listens. Each peer address gets its own MAVLink parser, so
interleaved streams never corrupt one another. Bytes that do not parse are counted, never
fatal.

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
  lost by then anyway) is the system re-learned at the new address. A forged frame
  cannot win while the real vehicle keeps talking; what first speaks for a system id
  holds it, so a forger who speaks first or outlasts a silence does win: only a key
  closes that.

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
import socket
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator

from coopsearch_dialect import mavlink

from .liveness import HEARTBEAT_TIMEOUT
from .signing import SignedParser, new_signing_state, rejected_for_signature, sign_outgoing, stamp

GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190


class EndpointError(ValueError):
    """A connection string that cannot be opened."""


def parse_endpoint(spec: str) -> tuple[str, str, int]:
    """``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` -> (kind, host, port)."""
    kind, _, rest = spec.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in ("udpin", "udpout") or not host or not port.isdigit():
        raise EndpointError(
            f"endpoint {spec!r}: expected udpin:HOST:PORT or udpout:HOST:PORT"
        )
    p = int(port)
    if not 0 <= p <= 65535:
        raise EndpointError(f"endpoint {spec!r}: port must be in 0..65535")
    return kind, host, p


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


@dataclass
class Endpoint:
    """One UDP socket with per-peer parsers."""

    spec: str
    sock: socket.socket
    peer: tuple[str, int] | None = None  # fixed peer for udpout
    parsers: dict[tuple[str, int], Any] = field(default_factory=dict)

    @classmethod
    def open(cls, spec: str) -> Endpoint:
        kind, host, port = parse_endpoint(spec)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setblocking(False)
        try:
            if kind == "udpin":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind((host, port))
                return cls(spec, sock)
            addr = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
            sock.bind(("127.0.0.1" if addr[0].startswith("127.") else "0.0.0.0", 0))
            return cls(spec, sock, peer=(addr[0], addr[1]))
        except OSError as e:
            sock.close()
            raise EndpointError(f"endpoint {spec!r}: {e.strerror or e}") from None

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def parser(self, addr: tuple[str, int], make: Callable[[], Any] | None = None) -> Any:
        """The parser of peer ``addr`` (made by ``make``, default: unsigned pymavlink)."""
        p = self.parsers.get(addr)
        if p is None:
            p = self.parsers[addr] = make() if make is not None else mavlink.MAVLink(None)
            p.robust_parsing = True
        return p

    def close(self) -> None:
        self.sock.close()


def _reset(parser: Any) -> None:
    """Forget a partial frame (pymavlink parser state as set in its constructor)."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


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
        self.routes: dict[int, tuple[Endpoint, tuple[str, int]]] = {}
        self.route_heard: dict[int, float] = {}  # clock of the last frame accepted per system
        self.counters = LinkCounters()
        # frames of the watching ground station this side consumes itself (not passed down)
        self.down_filter: Callable[[Any], bool] | None = None

    def close(self) -> None:
        for ep in self.endpoints + ([self.forward] if self.forward else []):
            ep.close()

    def fileno_map(self) -> dict[int, Endpoint]:
        eps = self.endpoints + ([self.forward] if self.forward else [])
        return {ep.sock.fileno(): ep for ep in eps}

    def _forward_up(self, m: Any) -> None:
        """A vehicle's frame, unchanged, to the ground station watching (if any)."""
        self.send_up(bytes(m.get_msgbuf()))

    def send_up(self, data: bytes) -> bool:
        """Frames of our own (already packed) to the ground station watching, if any."""
        fw = self.forward
        if fw is None or fw.peer is None and not fw.parsers:
            return False
        try:
            fw.sock.sendto(data, fw.peer or next(iter(fw.parsers)))
            return True
        except OSError:
            self.counters.send_errors += 1
            return False

    def _forward_down(self, m: Any) -> None:
        """A ground station's frame to the vehicle it addresses (or to all)."""
        buf = bytes(m.get_msgbuf())
        target = getattr(m, "target_system", 0)
        routes = [self.routes[target]] if target in self.routes else (
            list(self.routes.values()) if target == 0 else [])
        for ep, addr in routes:
            try:
                ep.sock.sendto(buf, addr)
            except OSError:
                self.counters.send_errors += 1

    def _make_parser(self, ep: Endpoint) -> Callable[[], Any] | None:
        """How to parse a new peer of ``ep``: signed only on vehicle endpoints with a key
        (a watching ground station's frames are the vehicles' to check)."""
        if self._rx_signing is None or ep is self.forward:
            return None
        return lambda: SignedParser(self._rx_signing, self.counters)

    def _datagrams(self, ep: Endpoint) -> Iterator[tuple[tuple[str, int], list[Any]]]:
        """(address, messages) of every datagram waiting on ``ep``."""
        make = self._make_parser(ep)
        while True:
            try:
                data, addr = ep.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP port unreachable reported on a udpout socket
                return
            try:
                msgs = ep.parser(addr, make).parse_buffer(data) or []
            except Exception:  # a parser that chokes on garbage: drop, count, go on
                self.counters.bad_data += 1
                ep.parsers.pop(addr, None)
                continue
            p = ep.parsers.get(addr)
            if p is not None and p.buf_index < len(p.buf):
                # a frame never spans datagrams: what is left is a truncated frame
                self.counters.bad_data += 1
                _reset(p)
            yield addr, msgs

    def receive(self, timeout: float) -> list[Any]:
        """Messages that arrive within ``timeout`` s (at least one wait, then all ready)."""
        fds = self.fileno_map()
        out: list[Any] = []
        ready, _, _ = select.select(list(fds), [], [], max(timeout, 0.0))
        now = self.clock() if ready else 0.0
        for fd in ready:
            ep = fds[fd]
            for addr, msgs in self._datagrams(ep):
                out += [m for m in msgs if self._accept(ep, addr, m, now)]
        return out

    def _accept(self, ep: Endpoint, addr: tuple[str, int], m: Any, now: float) -> bool:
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
        if not self._route_holds(m.get_srcSystem(), ep, addr, now):
            self.counters.spoofed += 1
            return False
        self.counters.received += 1
        self._forward_up(m)
        return True

    def _route_holds(self, sysid: int, ep: Endpoint, addr: tuple[str, int], now: float) -> bool:
        """Whether a frame of ``sysid`` from (``ep``, ``addr``) may speak for it; if so, that
        is its route from now on."""
        route = self.routes.get(sysid)
        if route is not None and not (route[0] is ep and route[1] == addr) \
                and self.signing_key is None \
                and now - self.route_heard.get(sysid, -math.inf) <= self.route_timeout:
            return False  # another address while the route is alive: not that system
        self.routes[sysid] = (ep, addr)
        self.route_heard[sysid] = now
        return True

    def send(self, msg: Any, sysid: int | None = None) -> bool:
        """Send to system ``sysid`` where it was last heard (or every udpout peer)."""
        stamp(self.encoder)
        buf = msg.pack(self.encoder)
        self.encoder.seq = (self.encoder.seq + 1) % 256
        targets: list[tuple[Endpoint, tuple[str, int]]] = []
        if sysid is not None and sysid in self.routes:
            targets.append(self.routes[sysid])
        else:
            targets += [(ep, ep.peer) for ep in self.endpoints if ep.peer is not None]
            if sysid is None:  # broadcast: also every peer ever heard
                targets += [r for r in self.routes.values() if r not in targets]
        ok = False
        for ep, addr in targets:
            try:
                ep.sock.sendto(buf, addr)
                self.counters.sent += 1
                ok = True
            except OSError:
                self.counters.send_errors += 1
        return ok
