"""The one MAVLink 2 signature check both sides use (coopsearch_dialect.signing): a good
frame passes and moves its stream on; a wrong key, a replay, a timestamp that goes back
and a new stream that starts too old are refused, each told by name; a forged frame
changes no stream."""

from __future__ import annotations

import hashlib

import pytest

from coopsearch_dialect import mavlink
from coopsearch_dialect.signing import (NEW_STREAM_SLACK, SignedParser, new_signing_state,
                                        rejected_for_signature, sign_outgoing, signature_verdict,
                                        signing_now, stamp)

KEY = hashlib.sha256(b"coopsearch team key").digest()
WRONG = hashlib.sha256(b"not the team key").digest()


def packer(key: bytes | None = KEY, link_id: int = 0, sysid: int = 3) -> mavlink.MAVLink:
    enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    sign_outgoing(enc, key, link_id)
    return enc


def frame(enc: mavlink.MAVLink) -> bytes:
    buf = mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(enc)
    enc.seq = (enc.seq + 1) % 256
    return buf


def test_a_good_frame_passes_and_its_timestamp_becomes_its_streams():
    state = new_signing_state(KEY)
    enc = packer(link_id=5)
    assert signature_verdict(state, frame(enc), 3, 1) is None
    assert set(state.stream_timestamps) == {(5, 3, 1)}


def test_a_frame_seen_before_or_going_back_in_time_is_a_replay():
    state = new_signing_state(KEY)
    enc = packer()
    first, second = frame(enc), frame(enc)
    assert signature_verdict(state, second, 3, 1) is None
    assert signature_verdict(state, second, 3, 1) == "replayed"
    assert signature_verdict(state, first, 3, 1) == "replayed"  # older than the stream's


def test_a_new_stream_may_start_at_most_a_minute_old():
    state = new_signing_state(KEY)
    old = packer()
    old.signing.timestamp = signing_now() - NEW_STREAM_SLACK - 100_000
    assert signature_verdict(state, frame(old), 3, 1) == "replayed"
    recent = packer(link_id=1)
    recent.signing.timestamp = signing_now() - NEW_STREAM_SLACK // 2
    assert signature_verdict(state, frame(recent), 3, 1) is None


def test_a_wrong_key_is_a_bad_signature_and_changes_no_stream():
    state = new_signing_state(KEY)
    assert signature_verdict(state, frame(packer(WRONG)), 3, 1) == "bad_signature"
    assert state.stream_timestamps == {}


def test_the_parser_tells_each_refusal_by_name_and_passes_good_frames():
    told: list[str] = []
    p = SignedParser(told.append, new_signing_state(KEY))
    enc = packer()
    good = frame(enc)
    data = good + frame(packer(None)) + frame(packer(WRONG)) + good
    msgs = p.parse_buffer(data)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] + ["BAD_DATA"] * 3
    assert all(rejected_for_signature(m) for m in msgs[1:])
    assert told == ["unsigned", "bad_signature", "replayed"]


def test_a_parser_of_its_own_takes_a_key_and_lets_it_go():
    told: list[str] = []
    p = SignedParser(told.append)
    unsigned = packer(None)
    assert p.parse_buffer(frame(unsigned))[0].get_type() == "HEARTBEAT"  # no key: all pass
    p.set_key(KEY)
    assert p.parse_buffer(frame(unsigned))[0].get_type() == "BAD_DATA" and told == ["unsigned"]
    p.set_key(None)
    assert p.parse_buffer(frame(unsigned))[0].get_type() == "HEARTBEAT"


@pytest.mark.parametrize("key", [KEY, None])
def test_signing_is_switched_and_its_clock_never_goes_back(key):
    enc = packer()
    ahead = signing_now() + 10_000_000
    enc.signing.timestamp = ahead
    sign_outgoing(enc, key, 2)
    assert enc.signing.sign_outgoing is (key is not None) and enc.signing.link_id == 2
    stamp(enc)
    assert enc.signing.timestamp == ahead
