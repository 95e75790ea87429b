"""An onboard planner's mesh endpoint: its news out as one datagram, its peers' in.

``udpout:HOST:PORT`` sends to one address and hears whatever answers (a simulated mesh,
or a router); ``udpbcast:ADDR:PORT`` is a broadcast mesh radio's IP network: it listens
on PORT and sends to the broadcast address ADDR (its own datagrams, which come back, are
dropped). Frames are signed (MAVLink 2) with a key, and only signed ones are taken.

Everything that is not a team member's well-formed news is dropped and counted: bytes
that do not parse, a datagram with a refused signature, strangers, repeats (by system,
session and seq: relay and resends make them), malformed news.
"""

from __future__ import annotations

import random
import select
import socket
import time
from dataclasses import dataclass
from typing import Any, Sequence

from coopsearch_dialect import mavlink
from coopsearch_dialect.datagrams import parse_datagram, read_datagrams

from ..link.signing import SignedParser, counting, new_signing_state, rejected_for_signature, sign_outgoing, stamp
from ..link.transport import EndpointError, LinkCounters

COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
PLANNER_LINK_ID = 1  # the signing link id of the planner's own frames


@dataclass
class MeshCounters(LinkCounters):
    """What the mesh endpoint dropped, beyond a link's counters."""

    duplicates: int = 0  # datagrams seen before (system, session, seq)
    malformed: int = 0  # well-formed frames that are not well-formed news


def _open(spec: str) -> tuple[socket.socket, tuple[str, int] | None, bool]:
    kind, _, rest = spec.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in ("udpout", "udpin", "udpbcast") or not host or not port.isdigit():
        raise EndpointError(f"mesh endpoint {spec!r}: expected udpout:HOST:PORT, "
                            "udpin:HOST:PORT or udpbcast:ADDR:PORT")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    try:
        if kind == "udpin":
            sock.bind((host, int(port)))
            return sock, None, False
        if kind == "udpbcast":
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            sock.bind(("", int(port)))
            return sock, (host, int(port)), True
        addr = socket.getaddrinfo(host, int(port), socket.AF_INET, socket.SOCK_DGRAM)[0][4]
        sock.bind(("127.0.0.1" if addr[0].startswith("127.") else "0.0.0.0", 0))
        return sock, (addr[0], addr[1]), False
    except OSError as e:
        sock.close()
        raise EndpointError(f"mesh endpoint {spec!r}: {e.strerror or e}") from None


class DatagramParser:
    """Whole datagrams of frames, one parser per sending address (signed-only with a key)."""

    def __init__(self, signing_state: Any, counters: LinkCounters) -> None:
        self.signing_state, self.counters = signing_state, counters
        self._parsers: dict[tuple[str, int], Any] = {}

    def frames(self, data: bytes, addr: tuple[str, int]) -> list[Any] | None:
        """The frames of one datagram; None, counted, if it holds anything else (garbage,
        a truncated frame) or a frame the key refused (counted by the parser)."""
        p = self._parsers.get(addr)
        if p is None:
            p = (SignedParser(counting(self.counters), self.signing_state) if self.signing_state
                 else mavlink.MAVLink(None))
            p.robust_parsing = True
            self._parsers[addr] = p
        frames, truncated = parse_datagram(p, data)
        if not frames or truncated or any(f.get_type() == "BAD_DATA" for f in frames):
            if not frames or not any(rejected_for_signature(f) for f in frames):
                self.counters.bad_data += 1
            self._parsers.pop(addr, None)
            return None
        return frames


class MeshLink:
    """Vehicle ``sysid``'s planner on the mesh of a team (system ids ``team``)."""

    def __init__(self, spec: str, sysid: int, team: Sequence[int],
                 signing_key: bytes | None = None) -> None:
        self.sock, self.peer, self.broadcast = _open(spec)
        self.sysid, self.team = sysid, set(team)
        self.encoder = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT)
        self.key = signing_key
        self._rx = None
        if signing_key is not None:
            # its own signing stream: the vehicle's sensor signs as (system, 191) on link 0,
            # and a receiver of both would take one stream's timestamps for replays
            sign_outgoing(self.encoder, signing_key, PLANNER_LINK_ID)
            self._rx = new_signing_state(signing_key)
        self.session = random.SystemRandom().randrange(1, 2**32)
        self.seq = 0
        self.seen: dict[tuple[int, int], set[int]] = {}  # (system, session) -> seqs
        self.counters = MeshCounters()
        self.parser = DatagramParser(self._rx, self.counters)
        self.heard: dict[int, float] = {}  # system -> monotonic time last heard

    def close(self) -> None:
        self.sock.close()

    def pack(self, frames: Sequence[Any]) -> bytes:
        """One datagram of ``frames``, signed with the key if any."""
        out = bytearray()
        for f in frames:
            stamp(self.encoder)
            out += f.pack(self.encoder)
            self.encoder.seq = (self.encoder.seq + 1) % 256
        return bytes(out)

    def send(self, data: bytes) -> bool:
        if self.peer is None:
            return False
        try:
            self.sock.sendto(data, self.peer)
            self.counters.sent += 1
            return True
        except OSError:
            self.counters.send_errors += 1
            return False

    def next_seq(self) -> int:
        seq, self.seq = self.seq, (self.seq + 1) % 2**32
        return seq

    def heartbeat(self) -> None:
        self.send(self.pack([mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
            mavlink.MAV_STATE_ACTIVE, 3)]))

    def receive(self, timeout: float) -> list[list[Any]]:
        """The datagrams (lists of frames) from team members that arrive within
        ``timeout`` s; ticks and heartbeats included, repeats of news not."""
        out: list[list[Any]] = []
        ready, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        for addr, data in read_datagrams(self.sock) if ready else ():
            frames = self.parser.frames(data, addr)
            if frames is None:
                continue
            src = frames[0].get_srcSystem()
            if src == self.sysid and frames[0].get_srcComponent() == COMPONENT:
                continue  # our own broadcast
            if frames[0].get_type() == "COOPSEARCH_MESH_TICK":
                out.append(frames)
                continue
            if src not in self.team:
                self.counters.unknown_system += 1
                continue
            self.heard[src] = time.monotonic()
            head = frames[0]
            if head.get_type() == "COOPSEARCH_MESH_STATE":
                seen = self.seen.setdefault((src, head.session), set())
                if head.seq in seen:
                    self.counters.duplicates += 1
                    continue
                seen.add(head.seq)
            self.counters.received += 1
            out.append(frames)
        return out
