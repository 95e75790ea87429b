"""MAVLink 2 signing as both sides of the project use it: the key file's format and the
signing clock, so a keyed vehicle and a keyed ground agree by construction."""

from __future__ import annotations

import hashlib
import time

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
