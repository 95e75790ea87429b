"""Reliable scan delivery, sending half: numbering, back-off, acks, bounds."""

from __future__ import annotations

import pytest

from coopsearch_dialect import ScanReceiver, ScanSender, mavlink


def _scan(sender: ScanSender, now: float, step: int = 1):
    return sender.scan(now, step * 1_000_000, step, 3, 4, 473977420, 85455940, 30.0, step % 2)


def _ack(sender: ScanSender, seq: int, session: int | None = None):
    return mavlink.MAVLink_coopsearch_scan_ack_message(
        1, 191, sender.session if session is None else session, seq)


def _wire(msg, system: int = 1, component: int = 191):
    """The message as the ground receives it (packed by the vehicle, parsed back)."""
    frame = msg.pack(mavlink.MAVLink(None, srcSystem=system, srcComponent=component))
    return mavlink.MAVLink(None).parse_buffer(frame)[0]


def test_scans_are_numbered_consecutively_in_one_session():
    s = ScanSender(session=77)
    msgs = [_scan(s, 0.0, k) for k in range(1, 6)]
    assert [m.seq for m in msgs] == [0, 1, 2, 3, 4]
    assert {m.session for m in msgs} == {77} and s.seq == 5 and s.unacked == 5


def test_an_unacknowledged_scan_is_repeated_with_back_off_up_to_the_cap():
    s = ScanSender(retry_s=0.25, max_retry_s=0.5)
    _scan(s, 0.0)
    sent_at = [t / 64 for t in range(0, 192) if s.due(t / 64)]  # exact binary fractions
    # first repeat after 0.25 s, then 0.5 s later, then every 0.5 s (the cap)
    assert sent_at == [0.25, 0.75, 1.25, 1.75, 2.25, 2.75]


def test_an_acknowledged_scan_is_not_repeated_and_a_second_ack_is_a_duplicate():
    s = ScanSender()
    _scan(s, 0.0)
    _scan(s, 0.0, 2)
    assert s.on_ack(_ack(s, 0)) == "acked"
    assert [m.seq for m in s.due(10.0)] == [1]
    assert s.on_ack(_ack(s, 0)) == "duplicate"
    assert s.on_ack(_ack(s, 1, session=s.session + 1)) == "stale" and s.unacked == 1


def test_only_the_oldest_window_of_unacknowledged_scans_is_repeated():
    s = ScanSender(window=3)
    for k in range(10):
        _scan(s, 0.0, k + 1)
    assert [m.seq for m in s.due(1.0)] == [0, 1, 2]


def test_memory_is_bounded_by_forgetting_the_oldest_unacknowledged_scan():
    s = ScanSender(max_pending=4)
    for k in range(6):
        _scan(s, 0.0, k + 1)
    assert s.unacked == 4 and s.abandoned == 2
    assert [m.seq for m in s.due(1.0)] == [2, 3, 4, 5]


def test_bad_retry_periods_are_refused():
    with pytest.raises(ValueError, match="retry_s"):
        ScanSender(retry_s=0.0)
    with pytest.raises(ValueError, match="max_retry_s"):
        ScanSender(retry_s=0.5, max_retry_s=0.2)


def test_every_scan_reaches_the_receiver_exactly_once_whatever_is_repeated():
    s, r = ScanSender(retry_s=0.1, max_retry_s=0.1), ScanReceiver()
    delivered = []
    for k in range(1, 21):
        _scan(s, 0.0, k)
    # the first 10 reach the ground, each twice; the rest are lost on the way
    for m in [m for m in s.due(0.1)][:10] * 2:
        got = r.accept(_wire(m))
        if got is not None:
            delivered.append(got.step)
            s.on_ack(_ack(s, got.seq))
    for _ in range(3):  # the repeats bring the rest
        for m in s.due(10.0 + _):
            got = r.accept(_wire(m))
            if got is not None:
                delivered.append(got.step)
            s.on_ack(_ack(s, m.seq))
    assert sorted(delivered) == list(range(1, 21)) and r.duplicates >= 10 and s.unacked == 0
