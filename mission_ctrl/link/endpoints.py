"""The ground's endpoints: every connection string form, opened as a UDP socket or a stream.

The strings are parsed once for both tools (:mod:`coopsearch_dialect.endpoints`: pymavlink
forms, serial ``DEVICE:BAUD`` and MAVSDK URLs). An :class:`Endpoint` is what the transport
reads and writes: UDP delivers datagrams, a stream (TCP client or server, serial device)
delivers whole frames cut from its bytes, each from a peer address; every peer gets its own
parser. Several systems may speak through one endpoint, even through one TCP connection.
"""

from __future__ import annotations

import os
import socket
from typing import Any, Callable

from coopsearch_dialect import mavlink
from coopsearch_dialect.datagrams import read_datagrams
from coopsearch_dialect.endpoints import (CONNECT_TIMEOUT, FORMS, Addr, EndpointError, EndpointSpec,
                                          StreamPort, parse_endpoint)

__all__ = ["FORMS", "Endpoint", "EndpointError", "EndpointSpec", "StreamEndpoint", "UdpEndpoint",
           "check_endpoint", "parse_endpoint"]


RCVBUF = 1 << 21  # bytes of a UDP endpoint's receive buffer (the kernel caps it)


class Endpoint:
    """One ground endpoint with per-peer parsers; :meth:`open` makes the right kind."""

    stream = False

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.parsers: dict[Addr, Any] = {}

    @staticmethod
    def open(spec: str, timeout: float = CONNECT_TIMEOUT) -> Endpoint:
        """Open ``spec`` (EndpointError, one line, if it is malformed or cannot be opened)."""
        s = parse_endpoint(spec)
        try:
            return StreamEndpoint(spec, s, timeout) if s.stream else UdpEndpoint(spec, s)
        except OSError as e:
            what = "cannot connect: " if s.kind == "tcp" else ""
            raise EndpointError(f"endpoint {spec!r}: {what}{e.strerror or e}") from None

    def parser(self, addr: Addr, make: Callable[[], Any] | None = None) -> Any:
        """The parser of peer ``addr`` (made by ``make``, default: unsigned pymavlink)."""
        p = self.parsers.get(addr)
        if p is None:
            p = self.parsers[addr] = make() if make is not None else mavlink.MAVLink(None)
            p.robust_parsing = True
        return p

    def fds(self) -> list[int]:
        """What to wait on for :meth:`read`."""
        raise NotImplementedError

    def read(self, fd: int) -> list[tuple[Addr, bytes]]:
        """(peer, datagram or frame) of everything waiting on ``fd``; ``(peer, b"")``: that
        peer's stream ended."""
        raise NotImplementedError

    def send_to(self, data: bytes, addr: Addr) -> None:
        """``data`` to peer ``addr`` (OSError if it cannot go)."""
        raise NotImplementedError

    def default_peers(self) -> list[Addr]:
        """Where a frame goes when no route says: a udpout peer, the TCP server or serial
        device, every client of a TCP server; none for udpin (it answers who was heard)."""
        raise NotImplementedError

    def reaches(self, addr: Addr) -> bool:
        """Whether ``addr`` is still there (a closed TCP connection is not)."""
        return True

    @property
    def local_port(self) -> int:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError


class UdpEndpoint(Endpoint):
    """One UDP socket: ``udpin`` listens (and answers each peer at its address),
    ``udpout`` sends first to a fixed peer."""

    def __init__(self, spec: str, s: EndpointSpec) -> None:
        super().__init__(spec)
        self.peer: Addr | None = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        # room for a burst: real PX4 sends hundreds of frames a second per vehicle
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
        try:
            if s.kind == "udpin":
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind((s.host, s.port))
                return
            addr = socket.getaddrinfo(s.host, s.port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
            self.sock.bind(("127.0.0.1" if addr[0].startswith("127.") else "0.0.0.0", 0))
            self.peer = (addr[0], addr[1])
        except OSError:
            self.sock.close()
            raise

    def fds(self) -> list[int]:
        return [self.sock.fileno()]

    def read(self, fd: int) -> list[tuple[Addr, bytes]]:
        return read_datagrams(self.sock)  # an error (ICMP port unreachable on udpout) ends it

    def send_to(self, data: bytes, addr: Addr) -> None:
        self.sock.sendto(data, addr)

    def default_peers(self) -> list[Addr]:
        return [self.peer] if self.peer is not None else []

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def close(self) -> None:
        self.sock.close()


class StreamEndpoint(Endpoint):
    """A TCP client (``tcp``), a TCP server (``tcpin``, every client that connects is a
    peer) or a serial device: frames cut from the bytes, a partial one kept across reads."""

    stream = True

    def __init__(self, spec: str, s: EndpointSpec, timeout: float = CONNECT_TIMEOUT) -> None:
        super().__init__(spec)
        self.port = StreamPort(s, timeout)

    def fds(self) -> list[int]:
        return self.port.fds()

    def read(self, fd: int) -> list[tuple[Addr, bytes]]:
        return self.port.read(fd)

    def send_to(self, data: bytes, addr: Addr) -> None:
        if not self.port.write(data, addr):
            raise OSError(f"{self.spec}: not connected to {addr[0]}:{addr[1]}")

    def default_peers(self) -> list[Addr]:
        return self.port.addresses()

    def reaches(self, addr: Addr) -> bool:
        return self.port.listener is None or self.port.connected(addr)

    @property
    def local_port(self) -> int:
        return self.port.local_address[1]

    def close(self) -> None:
        self.port.close()


def check_endpoint(text: str) -> EndpointSpec:
    """Parse ``text`` and check what can be checked before anything starts: a TCP server
    must accept a connection (then closed again) and a serial device must exist."""
    s = parse_endpoint(text)
    if s.kind == "tcp":
        Endpoint.open(text).close()
    elif s.kind == "serial" and not os.path.exists(s.device):
        raise EndpointError(f"endpoint {text!r}: no such device {s.device}")
    return s
