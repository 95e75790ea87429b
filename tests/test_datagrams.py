"""The one UDP read loop and datagram parse both sides use (coopsearch_dialect.datagrams):
every waiting datagram is read with its sender, an error ends the read and is told, and
each datagram is parsed alone: garbage comes out to be counted, a truncated frame is
flagged and never joined to the next datagram, a parser that raises loses only that one.
Then the ground's transport counts what it drops, datagram by datagram."""

from __future__ import annotations

import select
import socket

import pytest

from coopsearch_dialect import mavlink
from coopsearch_dialect.datagrams import parse_datagram, read_datagrams
from mission_ctrl.link.transport import Transport


@pytest.fixture
def pair():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    yield rx, tx
    rx.close()
    tx.close()


def heartbeat(sysid: int = 3) -> bytes:
    enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(enc)


def wait_readable(sock: socket.socket) -> None:
    assert select.select([sock], [], [], 2.0)[0], "nothing arrived"


def test_every_waiting_datagram_is_read_in_order_with_its_sender(pair):
    rx, tx = pair
    assert read_datagrams(rx) == []  # none waiting: no wait, nothing
    for data in (b"one", b"two", b"three"):
        tx.sendto(data, rx.getsockname())
    wait_readable(rx)
    got: list = []
    for _ in range(50):  # loopback delivers at once; the loop reads what has arrived
        got += read_datagrams(rx)
        if len(got) == 3:
            break
    assert got == [(tx.getsockname(), b"one"), (tx.getsockname(), b"two"), (tx.getsockname(), b"three")]
    assert read_datagrams(rx) == []


def test_a_socket_error_ends_the_read_and_is_told(pair):
    rx, tx = pair
    tx.setblocking(False)
    tx.connect(rx.getsockname())
    rx.close()  # nothing listens there now: the kernel answers port unreachable
    tx.send(b"lost")
    errors: list[OSError] = []
    for _ in range(100):
        if read_datagrams(tx, errors.append) or errors:
            break
        wait_readable(tx)
    assert len(errors) == 1 and isinstance(errors[0], ConnectionRefusedError)
    closed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    closed.close()
    assert read_datagrams(closed, errors.append) == [] and len(errors) == 2


def test_a_datagram_of_whole_frames_parses_whole():
    p = mavlink.MAVLink(None)
    p.robust_parsing = True
    msgs, truncated = parse_datagram(p, heartbeat(3) + heartbeat(4))
    assert [m.get_srcSystem() for m in msgs] == [3, 4] and not truncated


def test_garbage_comes_out_as_bad_data_and_a_truncated_frame_is_not_joined_to_the_next():
    p = mavlink.MAVLink(None)
    p.robust_parsing = True
    msgs, truncated = parse_datagram(p, b"\x00garbage" + heartbeat())
    assert [m.get_type() for m in msgs] == ["BAD_DATA", "HEARTBEAT"] and not truncated
    frame = heartbeat()
    msgs, truncated = parse_datagram(p, frame[:-4])
    assert msgs == [] and truncated
    msgs, truncated = parse_datagram(p, frame[-4:] + heartbeat(5))  # the rest, then a frame
    assert [m.get_srcSystem() for m in msgs if m.get_type() == "HEARTBEAT"] == [5]
    assert not truncated and p.buf_len() == 0


def test_a_parser_that_raises_loses_that_datagram_only():
    class Choking:
        def __init__(self):
            self.buf, self.buf_index = bytearray(b"partial"), 0

        def parse_buffer(self, data):
            raise ValueError("malformed payload")

    p = Choking()
    assert parse_datagram(p, b"anything") == (None, True)
    assert p.buf == bytearray() and p.buf_index == 0  # left empty for the next one


def test_the_ground_drops_and_counts_garbage_and_truncated_datagrams(pair):
    _, tx = pair
    t = Transport(["udpin:127.0.0.1:0"])
    try:
        port = t.endpoints[0].local_port
        for data in (b"\x00\x01garbage", heartbeat()[:-3], heartbeat(6)):
            tx.sendto(data, ("127.0.0.1", port))
        got: list = []
        for _ in range(50):
            got += t.receive(0.1)
            if got:
                break
        assert [m.get_srcSystem() for m in got] == [6]
        assert t.counters.bad_data == 2 and t.counters.received == 1
    finally:
        t.close()
