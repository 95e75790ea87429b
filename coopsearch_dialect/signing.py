"""MAVLink 2 signing as both sides of the project use it: the key file's format, the
signing clock and the check of a received frame, so a keyed vehicle and a keyed ground
agree by construction."""

from __future__ import annotations

import hashlib
import struct
import time
from typing import Any

SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing timestamps count 10 us from here


def signing_now() -> int:
    """Current MAVLink 2 signing timestamp (units of 10 microseconds since 2015)."""
    return int((time.time() - SIGNING_EPOCH) * 100_000)


def key_from_file_bytes(data: bytes) -> bytes:
    """The 32-byte key a key file holds: 64 hex digits as they are, anything else a
    passphrase hashed with SHA-256 (what MAVProxy's ``signing setup PASSPHRASE`` does);
    leading and trailing white space ignored. The caller refuses an empty file."""
    data = data.strip()
    try:
        text = data.decode("ascii")
        if len(text) == 64:
            return bytes.fromhex(text)
    except (UnicodeDecodeError, ValueError):
        pass
    return hashlib.sha256(data).digest()


NEW_STREAM_SLACK = 6_000_000  # 60 s in signing units: how old a new stream may start
_TIMESTAMP = struct.Struct("<IH")


def signature_verdict(signing: Any, msgbuf: bytes, src_system: int, src_component: int) -> str | None:
    """Why a signed frame is refused (``"bad_signature"``, ``"replayed"``), or None when it
    is good, whose timestamp then becomes its stream's. The signature is checked first, so
    a forged frame changes nothing; then the stream's (link id, system, component)
    timestamp must move forward, and a new stream may not start more than a minute old.
    ``signing``: a pymavlink ``MAVLinkSigning`` with the key and the stream timestamps."""
    h = hashlib.sha256()
    h.update(signing.secret_key)
    h.update(msgbuf[:-6])
    if h.digest()[:6] != bytes(msgbuf[-6:]):
        return "bad_signature"
    tlow, thigh = _TIMESTAMP.unpack(msgbuf[-12:-6])
    ts = tlow + (thigh << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if (ts <= last) if last is not None else (ts + NEW_STREAM_SLACK < signing_now()):
        return "replayed"
    signing.stream_timestamps[stream] = ts
    return None
