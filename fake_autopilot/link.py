"""One vehicle's MAVLink link: endpoint, framing, signing, fault injection, counters.

The endpoint is any form both tools take (:mod:`coopsearch_dialect.endpoints`): UDP, TCP
(``tcpin:`` listens as ArduPilot SITL does, ``tcp:`` connects), serial, MAVSDK URLs; the
vehicles given one stream endpoint share it (:class:`_Hub`), as one SITL port or MAVProxy
link carries several system ids. Every component of a vehicle (autopilot, payload) sends
through the same :class:`Link` with its own encoder (own sequence numbers and signing
stream). Inbound datagrams (or the whole frames cut from a stream) are parsed one by one
with a fresh parser state each, so a truncated frame costs that datagram only. Faults
(loss, latency, duplication, reordering, outages) are applied per direction on whole
datagrams or frames, the way a radio or network loses them.
"""

from __future__ import annotations

import heapq
import math
import random
import selectors
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav
from coopsearch_dialect.datagrams import parse_datagram, read_datagrams
from coopsearch_dialect.endpoints import EndpointSpec, StreamPort, parse_endpoint
from coopsearch_dialect.signing import (SignedParser, load_signing_key, rejected_for_signature,
                                        sign_outgoing, signing_now, stamp)

__all__ = ["FaultConfig", "Link", "load_signing_key", "parse_endpoint", "signing_now"]

# the counter of each refusal of the signature check
REFUSED = {"unsigned": "rx_rejected_unsigned", "bad_signature": "rx_rejected_bad_signature",
           "replayed": "rx_rejected_replay"}


@dataclass
class FaultConfig:
    """Link faults of one vehicle. Probabilities are per datagram; latency in wall ms;
    outages are ``(start_s, end_s)`` intervals of simulated time with the link dead."""

    loss_out: float = 0.0
    loss_in: float = 0.0
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()
    seed: int | None = None

    def validate(self) -> None:
        for name in ("loss_out", "loss_in", "duplicate", "reorder"):
            p = getattr(self, name)
            if not (0.0 <= p <= 1.0):
                raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
        if self.latency_ms < 0 or self.jitter_ms < 0:
            raise ValueError("latency and jitter must be >= 0")
        for a, b in self.outages:
            if not (0 <= a < b):
                raise ValueError(f"bad outage interval {a}:{b}")


class _Writer:
    """File-like sink that pymavlink encoders write finished frames into."""

    def __init__(self, link: "Link") -> None:
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link._outbound(bytes(buf))


_HUBS: dict[str, "_Hub"] = {}  # the stream endpoints open in this process, by pymavlink form
_HUBS_LOCK = threading.Lock()


class _Hub:
    """A stream endpoint the vehicles configured with it share: each gets every frame that
    arrives (and keeps what is for it), what each sends goes to every stream. The first reads
    for all (its swarm polls the rest after it; what comes later waits, ready, for a round)."""

    def __init__(self, spec: EndpointSpec) -> None:
        self.key = str(spec)
        self.port = StreamPort(spec)  # OSError if it cannot be opened
        self.links: list[Link] = []
        self.lock = threading.Lock()

    @classmethod
    def attach(cls, link: "Link") -> "_Hub":
        """Join (or open) the hub of ``link.spec``; ``link.sock`` waits on its streams."""
        with _HUBS_LOCK:
            hub = _HUBS.get(str(link.spec)) or cls(link.spec)
            _HUBS[hub.key] = hub
            with hub.lock:
                link.sock = selectors.DefaultSelector()
                hub.links.append(link)
                hub.port.watch(link.sock)
        return hub

    def detach(self, link: "Link") -> None:
        with _HUBS_LOCK, self.lock:
            self.links.remove(link)
            self.port.unwatch(link.sock)
            if not self.links and _HUBS.get(self.key) is self:
                self.port.close()
                del _HUBS[self.key]

    def take(self, link: "Link") -> list[bytes]:
        """The frames ``link`` has not taken yet (the first link reads every stream first:
        accepts clients, hands each frame to every vehicle)."""
        with self.lock:
            if link is self.links[0]:
                arrived = [f for fd in self.port.fds() for _, f in self.port.read(fd) if f]
                for other in self.links if arrived else ():
                    other._frames += arrived
            frames, link._frames = link._frames, []
        return frames


class Link:
    """The link of one vehicle (``sock``, what the swarm waits on: the UDP socket, or a
    selector over the streams of its hub). Not thread-safe: the swarm serialises access."""

    MAX_PEERS = 8

    def __init__(self, endpoint: str, faults: FaultConfig | None = None,
                 signing_key: bytes | None = None, sim_time: Callable[[], float] = lambda: 0.0) -> None:
        self.endpoint = endpoint
        self.spec = parse_endpoint(endpoint)  # EndpointError (a ValueError) if malformed
        self.mode = self.spec.kind
        self.faults = faults or FaultConfig()
        self.faults.validate()
        self.rng = random.Random(self.faults.seed)
        f = self.faults
        self._clean = not (f.loss_out or f.latency_ms or f.jitter_ms or f.duplicate or f.reorder or f.outages)
        self.sim_time = sim_time
        self.stats: Counter = Counter()
        self.peers: list[tuple[str, int]] = []
        self._hub: _Hub | None = None
        self._frames: list[bytes] = []  # frames of the hub's streams not yet taken
        self._open()
        self.signing_key = signing_key
        self.parser = SignedParser(self._refused)
        self.parser.set_key(signing_key)
        self._encoders: dict[tuple[int, int], mav.MAVLink] = {}
        self._writer = _Writer(self)
        self._delayed: list[tuple[float, int, bytes, str]] = []  # (due wall, n, data, dir)
        self._n = 0
        self._held: bytes | None = None  # reordering: datagram waiting for the next one
        self._inbox: list[Any] = []
        self.silent = False
        self.closed = False

    def _open(self) -> None:
        """The UDP socket, or this vehicle's place at the stream endpoint (OSError if it
        cannot be opened: port busy, no server, no device)."""
        host, port = self.spec.host, self.spec.port
        if self.spec.stream:
            self._hub = _Hub.attach(self)  # sets self.sock
            self.local_address = self._hub.port.local_address
            return
        self.sock: Any = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        if self.mode == "udpin":
            self.sock.bind((host, port))
        else:
            self.sock.bind(("127.0.0.1" if host.startswith("127.") or host == "localhost" else "0.0.0.0", 0))
            self.peers = [(socket.gethostbyname(host), port)]
        self.sock.setblocking(False)
        self.local_address = self.sock.getsockname()

    # -- outbound -------------------------------------------------------------------------
    def encoder(self, sysid: int, compid: int) -> mav.MAVLink:
        """The MAVLink encoder of one component (own sequence and signing stream)."""
        key = (sysid, compid)
        enc = self._encoders.get(key)
        if enc is None:
            enc = mav.MAVLink(self._writer, srcSystem=sysid, srcComponent=compid)
            if self.signing_key is not None:
                sign_outgoing(enc, self.signing_key)
            self._encoders[key] = enc
        return enc

    def set_signing_key(self, key: bytes | None) -> None:
        """Sign with ``key`` from now on and accept only frames signed with it (None:
        signing off, everything accepted): what SETUP_SIGNING does."""
        self.signing_key = key
        self.parser.set_key(key)
        for enc in self._encoders.values():
            sign_outgoing(enc, key)

    def send(self, sysid: int, compid: int, msg: Any) -> None:
        """Encode and send one message from component ``compid``."""
        if self.silent or self.closed:
            return
        enc = self.encoder(sysid, compid)
        stamp(enc)
        enc.send(msg)
        self.stats["tx_msgs"] += 1

    def _in_outage(self) -> bool:
        if not self.faults.outages:
            return False
        t = self.sim_time()
        return any(a <= t < b for a, b in self.faults.outages)

    def _delay(self) -> float:
        f = self.faults
        if f.latency_ms <= 0 and f.jitter_ms <= 0:
            return 0.0
        return max(0.0, f.latency_ms + (self.rng.uniform(-f.jitter_ms, f.jitter_ms) if f.jitter_ms else 0.0)) / 1000.0

    def _outbound(self, data: bytes) -> None:
        if self._clean:  # no faults configured: straight out
            self._sendto(data)
            return
        f = self.faults
        if self._in_outage():
            self.stats["tx_dropped_outage"] += 1
            return
        if f.loss_out and self.rng.random() < f.loss_out:
            self.stats["tx_dropped_loss"] += 1
            return
        copies = 2 if (f.duplicate and self.rng.random() < f.duplicate) else 1
        if copies == 2:
            self.stats["tx_duplicated"] += 1
        for _ in range(copies):
            if f.reorder and self._held is None and self.rng.random() < f.reorder:
                self._held = data
                self.stats["tx_reordered"] += 1
                continue
            self._schedule(data, "out")
            if self._held is not None:
                held, self._held = self._held, None
                self._schedule(held, "out")

    def _schedule(self, data: bytes, direction: str) -> None:
        d = self._delay()
        if d <= 0.0:
            self._release(data, direction)
            return
        self._n += 1
        heapq.heappush(self._delayed, (time.monotonic() + d, self._n, data, direction))

    def _release(self, data: bytes, direction: str) -> None:
        """A datagram through, its faults applied: sent ("out") or parsed ("in")."""
        if direction == "out":
            self._sendto(data)
        else:
            self._inbound_parse(data)

    def _sendto(self, data: bytes) -> None:
        if self.closed:
            return
        if self._hub is not None:
            with self._hub.lock:
                sent = self._hub.port.write(data)
            self.stats["tx_datagrams" if sent else "tx_no_peer"] += 1
            return
        if not self.peers:
            self.stats["tx_no_peer"] += 1
            return
        for peer in self.peers:
            try:
                self.sock.sendto(data, peer)
                self.stats["tx_datagrams"] += 1
            except OSError:
                self.stats["tx_errors"] += 1

    # -- inbound --------------------------------------------------------------------------
    def _refused(self, why: str) -> None:
        """A frame the signature check dropped, counted by why."""
        self.stats[REFUSED[why]] += 1

    def fileno(self) -> int:
        return self.sock.fileno()

    def _datagrams(self) -> list[bytes]:
        """Every datagram waiting (a listening link answers its latest peers)."""
        out = []
        for addr, data in read_datagrams(self.sock, self._rx_error):
            if self.closed:
                continue
            if self.mode == "udpin" and addr not in self.peers:
                self.peers.append(addr)
                del self.peers[:-self.MAX_PEERS]
            out.append(data)
        return out

    def _rx_error(self, _e: OSError) -> None:
        self.stats["rx_errors"] += 1

    def receive(self) -> list[Any]:
        """Read every waiting datagram (or frame); return the messages that passed (in order)."""
        self._inbox: list[Any] = []
        arrived = self._hub.take(self) if self._hub is not None else self._datagrams()
        for data in arrived if not self.closed else ():
            self.stats["rx_datagrams"] += 1
            if self._in_outage():
                self.stats["rx_dropped_outage"] += 1
                continue
            if self.faults.loss_in and self.rng.random() < self.faults.loss_in:
                self.stats["rx_dropped_loss"] += 1
                continue
            self._schedule(data, "in")
        out, self._inbox = self._inbox, []
        return out

    def flush_delayed(self) -> list[Any]:
        """Release datagrams whose added latency has passed; return inbound messages."""
        self._inbox = []
        now = time.monotonic()
        while self._delayed and self._delayed[0][0] <= now:
            _, _, data, direction = heapq.heappop(self._delayed)
            self._release(data, direction)
        out, self._inbox = self._inbox, []
        return out

    def next_due(self) -> float:
        """Wall-clock (monotonic) time of the next delayed datagram, or +inf."""
        return self._delayed[0][0] if self._delayed else math.inf

    def _inbound_parse(self, data: bytes) -> None:
        msgs, truncated = parse_datagram(self.parser, data)
        if msgs is None:  # pymavlink raises on some malformed payloads even when robust
            self.stats["rx_bad_other"] += 1
            msgs = []
        if truncated:
            self.stats["rx_truncated"] += 1
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                if "CRC" in reason:
                    self.stats["rx_bad_crc"] += 1
                elif rejected_for_signature(m):
                    pass  # counted by the signing check
                elif "prefix" in reason:
                    self.stats["rx_garbage"] += 1
                elif "unknown MAVLink message ID" in reason:
                    self.stats["rx_unknown_msgid"] += 1
                else:
                    self.stats["rx_bad_other"] += 1
                continue
            self.stats["rx_msgs"] += 1
            self._inbox.append(m)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self._hub is not None:
                self._hub.detach(self)
            try:
                self.sock.close()
            except OSError:
                pass
