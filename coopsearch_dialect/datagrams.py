"""UDP datagrams of MAVLink frames as both sides read them: every datagram waiting on a
socket, and each one parsed alone.

A sender packs whole frames into a datagram, so a frame never spans two: what is left in
a parser after a datagram is a truncated frame, to be counted and forgotten before the
next datagram, never joined to it. The frames cut from a byte stream
(:class:`~.endpoints.StreamPort`) are parsed the same way. What each side counts (and
under which names) stays its own: these functions say what went wrong, the caller counts.
"""

from __future__ import annotations

import socket
from typing import Any, Callable

from . import coopsearch as mavlink
from .endpoints import Addr

MAX_DATAGRAM = 65535  # bytes: the largest UDP payload


def read_datagrams(sock: socket.socket,
                   on_error: Callable[[OSError], object] | None = None) -> list[tuple[Addr, bytes]]:
    """Every datagram waiting on the non-blocking socket ``sock``, as (sender, data) in the
    order they arrived, until none is left. A socket error (an ICMP port unreachable
    reported on a sending socket, a closed socket) ends the read: it is told to
    ``on_error`` and what was read before it is returned."""
    out: list[tuple[Addr, bytes]] = []
    while True:
        try:
            data, addr = sock.recvfrom(MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            return out
        except OSError as e:
            if on_error is not None:
                on_error(e)
            return out
        out.append((addr, data))


def reset_parser(parser: Any) -> None:
    """Forget a partial frame (pymavlink's parser state as its constructor sets it)."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


def parse_datagram(parser: Any, data: bytes) -> tuple[list[Any] | None, bool]:
    """The messages of one datagram (or one frame cut from a stream) and whether it ended in
    a truncated frame; the messages are None when the parser raised on it (pymavlink does
    on some malformed payloads even when robust). Either way the parser is left empty for
    the next datagram. Bytes that are no frame come out as BAD_DATA messages."""
    try:
        msgs: list[Any] | None = parser.parse_buffer(data) or []
    except Exception:  # a parser that chokes on garbage: the datagram is lost, not the link
        msgs = None
    truncated = parser.buf_index < len(parser.buf)
    reset_parser(parser)
    return msgs, truncated
