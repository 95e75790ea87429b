"""Connection strings of both sides, and the byte streams behind the stream kinds.

One parser for the ground and the simulated vehicles alike, so that both accept the same
forms and refuse the same mistakes with the same words:

* pymavlink's: ``udpin:HOST:PORT`` (listen), ``udpout:HOST:PORT`` (send first),
  ``udp:HOST:PORT`` (listen, as pymavlink means), ``tcp:HOST:PORT`` (connect to a server),
  ``tcpin:HOST:PORT`` (be the server, as ArduPilot SITL is), and a serial device as
  ``DEVICE:BAUD`` or ``DEVICE,BAUD`` (``/dev/ttyUSB0:57600``, ``COM3,115200``);
* MAVSDK's URLs: ``udp://[HOST]:PORT`` and ``udpin://[HOST]:PORT`` (listen; no host: every
  interface), ``udpout://HOST:PORT``, ``tcp://HOST:PORT`` (or ``tcpout://``, a client),
  ``tcpin://[HOST]:PORT`` and ``serial://DEVICE:BAUD`` (``serial:///dev/ttyUSB0:57600``).

A listening kind may leave the host out (``udpin::14550``: every interface) and take port
0 (any free port); a sending kind needs both. Every refusal is an :class:`EndpointError`
of one line naming the string and the rule it breaks.

:class:`StreamPort` holds the byte streams of a stream kind (a TCP client's connection,
a TCP server's accepted connections, a serial device) and cuts what arrives into whole
MAVLink frames, keeping a partial frame until the rest arrives, so that either side can
treat each frame as it treats a UDP datagram.
"""

from __future__ import annotations

import os
import re
import selectors
import socket
import time
from dataclasses import dataclass, replace

Addr = tuple[str, int]  # a peer: (host, port), or (device, baud) for a serial device

LISTENING = ("udpin", "tcpin")
STREAMS = ("tcp", "tcpin", "serial")
CONNECT_TIMEOUT = 5.0  # s a TCP client waits for the server at open
RECONNECT_S = 1.0  # a lost client stream is opened again at most this often ...
RECONNECT_TIMEOUT = 0.2  # ... waiting this long (the loop it serves waits meanwhile)
MAX_PENDING = 1 << 20  # bytes queued for a stream that does not drain; more are dropped
FORMS = ("udpin:, udpout:, udp:, tcp:, tcpin:, DEVICE:BAUD, DEVICE,BAUD, udp://, udpin://, "
         "udpout://, tcp://, tcpin://, serial://")
_PYMAVLINK = {"udpin": "udpin", "udpout": "udpout", "udp": "udpin", "tcp": "tcp", "tcpin": "tcpin"}
_URL = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "tcp": "tcp", "tcpout": "tcp",
        "tcpin": "tcpin", "serial": "serial"}
_HOST = re.compile(r"[A-Za-z0-9_.-]+")
_DEVICE = re.compile(r"/.+|(\\\\\.\\)?COM[0-9]+", re.IGNORECASE)
_MAGIC_V1, _MAGIC_V2 = 0xFE, 0xFD


class EndpointError(ValueError):
    """A connection string that cannot be opened (one line: the string and why)."""


@dataclass(frozen=True)
class EndpointSpec:
    """A parsed connection string: ``kind`` is udpin, udpout, tcp, tcpin or serial; host
    and port for the network kinds, device and baud for serial."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def listens(self) -> bool:
        return self.kind in LISTENING

    @property
    def stream(self) -> bool:
        return self.kind in STREAMS

    def with_port(self, port: int) -> EndpointSpec:
        return replace(self, port=port)

    def __str__(self) -> str:
        """The pymavlink form (what both sides print and pymavlink opens)."""
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str) -> EndpointSpec:
    """Any accepted form (module docstring) -> its spec; EndpointError otherwise."""
    scheme, sep, rest = text.partition("://")
    if sep:
        kind = _URL.get(scheme)
        if kind is None:
            raise _error(text, f"unknown scheme {scheme + '://'!r} (expected one of {FORMS})")
        if kind == "serial":
            return _serial(text, rest)
        return _host_port(text, kind, rest, f"{scheme}://{'[HOST]' if kind in LISTENING else 'HOST'}:PORT")
    scheme, sep, rest = text.partition(":")
    if scheme in _PYMAVLINK:
        kind = _PYMAVLINK[scheme]
        return _host_port(text, kind, rest, f"{scheme}:HOST:PORT")
    device = re.split(r"[:,]", text, maxsplit=1)[0]
    if _DEVICE.fullmatch(device):
        return _serial(text, text)
    what = f"unknown scheme {scheme + ':'!r}" if sep and scheme else "unknown form"
    raise _error(text, f"{what} (expected one of {FORMS})")


def _error(text: str, rule: str) -> EndpointError:
    return EndpointError(f"endpoint {text!r}: {rule}")


def _host_port(text: str, kind: str, rest: str, form: str) -> EndpointSpec:
    host, sep, port = rest.rpartition(":")
    if not sep:
        raise _error(text, f"expected {form}")
    if not host and kind in LISTENING:
        host = "0.0.0.0"  # every interface, as pymavlink and MAVSDK mean
    if not host:
        raise _error(text, f"HOST missing (expected {form})")
    if not _HOST.fullmatch(host):
        raise _error(text, f"bad host {host!r} (expected {form})")
    lo = 0 if kind in LISTENING else 1
    if not re.fullmatch(r"[0-9]{1,5}", port) or not lo <= int(port) <= 65535:
        raise _error(text, f"port must be an integer in {lo}..65535, got {port!r}")
    return EndpointSpec(kind, host=host, port=int(port))


def _serial(text: str, rest: str) -> EndpointSpec:
    sep = "," if "," in rest else ":"
    device, found, baud = rest.rpartition(sep)
    if not found or not baud or not _DEVICE.fullmatch(device):
        raise _error(text, "a serial device needs a baud rate (DEVICE:BAUD or DEVICE,BAUD)")
    if not re.fullmatch(r"[0-9]{1,8}", baud) or int(baud) == 0:
        raise _error(text, f"baud rate must be a positive integer, got {baud!r}")
    return EndpointSpec("serial", device=device, baud=int(baud))


# -- opening ------------------------------------------------------------------------------------
def tcp_connect(host: str, port: int, timeout: float = CONNECT_TIMEOUT) -> socket.socket:
    """A non-blocking TCP connection to a server (OSError if none answers in ``timeout``)."""
    sock = socket.create_connection((host, port), timeout=timeout)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.setblocking(False)
    return sock


def tcp_listen(host: str, port: int) -> socket.socket:
    """A non-blocking listening TCP socket."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(8)
    except OSError:
        sock.close()
        raise
    sock.setblocking(False)
    return sock


def open_serial(device: str, baud: int) -> int:
    """A serial device opened raw, non-blocking, at ``baud`` (POSIX termios; no pyserial)."""
    try:
        import termios
    except ImportError:
        raise OSError("serial devices need a POSIX system (termios) here") from None

    speed = getattr(termios, f"B{baud}", None)
    if speed is None:
        raise OSError(f"baud rate {baud} is not supported here")
    fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        attrs = termios.tcgetattr(fd)
        cflag = (attrs[2] & ~(termios.CSIZE | termios.PARENB | termios.CSTOPB)) \
            | termios.CS8 | termios.CREAD | termios.CLOCAL
        cc = attrs[6]
        cc[termios.VMIN], cc[termios.VTIME] = 0, 0
        # raw: no input, output or line processing; 8N1 at the baud rate
        termios.tcsetattr(fd, termios.TCSANOW, [0, 0, cflag, 0, speed, speed, cc])
    except (termios.error, OSError) as e:
        os.close(fd)
        raise OSError(f"{device} is not a serial device ({e})") from None
    return fd


# -- streams ------------------------------------------------------------------------------------
def split_frames(buf: bytearray) -> list[bytes]:
    """Cut the whole MAVLink frames off the front of ``buf`` (a partial one stays); bytes
    that start no frame come out as a chunk of their own, for the parser to count."""
    out: list[bytes] = []
    while buf:
        if buf[0] not in (_MAGIC_V1, _MAGIC_V2):
            starts = [i for i in (buf.find(_MAGIC_V1), buf.find(_MAGIC_V2)) if i >= 0]
            n = min(starts) if starts else len(buf)
        elif len(buf) < 3:
            break
        elif buf[0] == _MAGIC_V2:
            n = 12 + buf[1] + (13 if buf[2] & 0x01 else 0)  # header 10, CRC 2, signature 13
        else:
            n = 8 + buf[1]  # header 6, CRC 2
        if len(buf) < n:
            break
        out.append(bytes(buf[:n]))
        del buf[:n]
    return out


def frame_header(frame: bytes) -> tuple[int, int] | None:
    """(system id, message id) read off a MAVLink 1 or 2 frame's header, without decoding
    or checking it; None for bytes that are no frame. For routing and filtering frames at
    hundreds a second, where a full decode in Python costs too much."""
    if len(frame) >= 12 and frame[0] == _MAGIC_V2:
        return frame[5], frame[7] | frame[8] << 8 | frame[9] << 16
    if len(frame) >= 8 and frame[0] == _MAGIC_V1:
        return frame[3], frame[5]
    return None


class _Stream:
    """One byte stream (a socket or a serial fd): what arrived and what waits to be sent."""

    def __init__(self, addr: Addr, sock: socket.socket | None = None, fd: int = -1) -> None:
        self.addr, self.sock = addr, sock
        self.fd = sock.fileno() if sock is not None else fd
        self.rx, self.tx = bytearray(), bytearray()

    def recv(self) -> bytes:
        return self.sock.recv(65536) if self.sock is not None else os.read(self.fd, 65536)

    def write(self, data: bytes) -> bool:
        """Queue ``data`` whole and send what the stream takes (False: dropped, it is full)."""
        if len(self.tx) + len(data) > MAX_PENDING:
            return False
        self.tx += data
        try:
            n = self.sock.send(self.tx) if self.sock is not None else os.write(self.fd, self.tx)
        except (BlockingIOError, InterruptedError):
            n = 0
        del self.tx[:n]
        return True

    def close(self) -> None:
        try:
            self.sock.close() if self.sock is not None else os.close(self.fd)
        except OSError:
            pass


class StreamPort:
    """The byte streams of one stream endpoint, read as whole frames, written frame by frame
    without blocking. A TCP server (``tcpin``) serves every client that connects; a TCP
    client or a serial device has one stream, opened again on a write after it was lost.

    :meth:`read` returns ``(addr, frame)`` pairs, and ``(addr, b"")`` when that stream ended
    (its partial frame is gone: a parser of it should be dropped). Selectors given to
    :meth:`watch` are kept waiting on :meth:`fds` as streams come and go."""

    def __init__(self, spec: EndpointSpec, timeout: float = CONNECT_TIMEOUT) -> None:
        self.spec = spec
        self.listener: socket.socket | None = None
        self.streams: dict[int, _Stream] = {}  # by fd
        self.watchers: list[selectors.BaseSelector] = []
        self._retry_at = 0.0
        self.home: Addr = (spec.device, spec.baud)  # the one peer of a client or device
        if spec.kind == "tcpin":
            self.listener = tcp_listen(spec.host, spec.port)
        else:
            self._add(self._open(timeout))
            if spec.kind == "tcp":
                self.home = next(iter(self.streams.values())).addr

    def _open(self, timeout: float) -> _Stream:
        s = self.spec
        if s.kind == "serial":
            return _Stream(self.home, fd=open_serial(s.device, s.baud))
        sock = tcp_connect(s.host, s.port, timeout)
        return _Stream(sock.getpeername()[:2], sock)

    def _add(self, stream: _Stream) -> None:
        self.streams[stream.fd] = stream
        for sel in self.watchers:
            sel.register(stream.fd, selectors.EVENT_READ)

    def _drop(self, stream: _Stream) -> None:
        for sel in self.watchers:  # before the fd is closed (and its number reused)
            sel.unregister(stream.fd)
        stream.close()
        self.streams.pop(stream.fd, None)

    def watch(self, sel: selectors.BaseSelector) -> None:
        """Keep ``sel`` waiting on every fd of this port (until :meth:`unwatch`)."""
        for fd in self.fds():
            sel.register(fd, selectors.EVENT_READ)
        self.watchers.append(sel)

    def unwatch(self, sel: selectors.BaseSelector) -> None:
        if sel in self.watchers:
            self.watchers.remove(sel)
            for fd in self.fds():
                sel.unregister(fd)

    def fds(self) -> list[int]:
        return ([self.listener.fileno()] if self.listener is not None else []) + list(self.streams)

    def addresses(self) -> list[Addr]:
        """Where a frame for anyone goes: every client of a server; the one peer otherwise."""
        if self.listener is not None:
            return [st.addr for st in self.streams.values()]
        return [self.home]

    def connected(self, addr: Addr) -> bool:
        return any(st.addr == addr for st in self.streams.values())

    @property
    def local_address(self) -> Addr:
        if self.listener is not None:
            return self.listener.getsockname()[:2]
        st = next(iter(self.streams.values()), None)
        return st.sock.getsockname()[:2] if st is not None and st.sock is not None else self.home

    def read(self, fd: int) -> list[tuple[Addr, bytes]]:
        """Accept waiting clients (the listener's fd), or the frames waiting on a stream."""
        if self.listener is not None and fd == self.listener.fileno():
            self._accept()
            return []
        st = self.streams.get(fd)
        if st is None:
            return []
        out: list[tuple[Addr, bytes]] = []
        while True:
            try:
                data = st.recv()
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # reset by the peer, or the device went away
                data = None
            if data == b"" and st.sock is None:
                return out  # a serial device with nothing waiting reads as empty
            if not data:  # the peer closed
                self._drop(st)
                return out + [(st.addr, b"")]
            st.rx += data
            out += [(st.addr, f) for f in split_frames(st.rx)]

    def _accept(self) -> None:
        while True:
            try:
                sock, addr = self.listener.accept()  # type: ignore[union-attr]
            except OSError:  # none waiting (or one that gave up meanwhile)
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setblocking(False)
            self._add(_Stream(addr[:2], sock))

    def write(self, data: bytes, addr: Addr | None = None) -> bool:
        """``data`` (whole frames) to the stream of ``addr`` (None: every stream); False if
        it went nowhere."""
        if not self.streams and self.listener is None and time.monotonic() >= self._retry_at:
            self._retry_at = time.monotonic() + RECONNECT_S
            try:
                self._add(self._open(RECONNECT_TIMEOUT))
            except OSError:
                return False
        ok = False
        for st in list(self.streams.values()):
            if addr is not None and st.addr != addr:
                continue
            try:
                ok = st.write(data) or ok
            except OSError:  # reset by the peer: it is gone
                self._drop(st)
        return ok

    def close(self) -> None:
        for sel in list(self.watchers):
            self.unwatch(sel)
        for st in list(self.streams.values()):
            st.close()
        self.streams.clear()
        if self.listener is not None:
            self.listener.close()
