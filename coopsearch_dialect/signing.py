"""MAVLink 2 signing as both sides of the project use it: the key file, signing what is
sent, and checking what is received, so a keyed vehicle and a keyed ground agree by
construction.

The key file (``--signing-key FILE`` of every tool) holds 64 hex digits, the raw 32-byte
key, or anything else, a passphrase hashed with SHA-256 (what MAVProxy's ``signing setup
PASSPHRASE`` does). Outgoing frames carry timestamps in 10 us since 2015-01-01 taken
from the wall clock, never going back.

A received frame is checked the signature first (a frame that fails it changes nothing,
so a forged frame cannot poison a stream's timestamp), then the timestamp of its stream
(link id, system, component): one that does not move forward is a replay, and a stream
first seen with a timestamp more than a minute old is one too. :class:`SignedParser`
does this for either side and tells each refused frame (unsigned, wrongly signed,
replayed) to a callback, so each side counts it in its own counters.
"""

from __future__ import annotations

import hashlib
import struct
import time
from typing import Any, Callable

from . import coopsearch as mavlink

SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing timestamps count 10 us from here
NEW_STREAM_SLACK = 6_000_000  # 60 s in signing units: how old a new stream may start
REFUSALS = ("unsigned", "bad_signature", "replayed")  # why a keyed parser drops a frame
_TIMESTAMP = struct.Struct("<IH")

Refused = Callable[[str], None]  # told why a frame was dropped (one of REFUSALS)


class SigningKeyError(ValueError):
    """A signing key file that cannot be used (the message names the file and why)."""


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


def load_signing_key(path: str) -> bytes:
    """The 32-byte key in file ``path`` (:func:`key_from_file_bytes`). Raises
    :class:`SigningKeyError` (one line) for a file that is missing, unreadable or empty."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise SigningKeyError(f"signing key file {path}: {e.strerror or e}") from None
    if not data.strip():
        raise SigningKeyError(f"signing key file {path} is empty")
    return key_from_file_bytes(data)


# -- sending -----------------------------------------------------------------------------------
def sign_outgoing(encoder: Any, key: bytes | None, link_id: int = 0) -> None:
    """Make a pymavlink encoder sign every frame it packs with ``key`` on ``link_id``
    (``None``: sign no more); its timestamp catches up with the wall clock."""
    s = encoder.signing
    s.secret_key = key
    s.sign_outgoing = key is not None
    s.link_id = link_id
    s.timestamp = max(s.timestamp, signing_now())


def stamp(encoder: Any) -> None:
    """Before packing: a signing encoder's timestamp catches up with the wall clock (it
    never goes back; pymavlink adds one per frame)."""
    if encoder.signing.sign_outgoing:
        encoder.signing.timestamp = max(encoder.signing.timestamp, signing_now())


# -- receiving ---------------------------------------------------------------------------------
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


def new_signing_state(key: bytes) -> Any:
    """A receiving signing state (key, stream timestamps) that accepts only good signed
    frames: one for all the parsers of a port, so a frame replayed from another address
    is still a replay."""
    state = mavlink.MAVLinkSigning()
    state.secret_key = key
    state.allow_unsigned_callback = _refuse
    return state


class SignedParser(mavlink.MAVLink):
    """A robust receiving parser whose signature check is :func:`signature_verdict`; each
    frame it refuses is told to ``refused`` (``"unsigned"``, ``"bad_signature"`` or
    ``"replayed"``) and comes out as BAD_DATA (:func:`rejected_for_signature`).

    ``state``: a shared :func:`new_signing_state`; without one the parser has its own,
    keyless (it accepts every frame) until :meth:`set_key`."""

    def __init__(self, refused: Refused, state: Any = None) -> None:
        super().__init__(None, 0, 0)
        self.robust_parsing = True
        self.refused = refused
        self._failed = False  # the frame being decoded failed its check (told already)
        if state is not None:
            self.signing = state

    def set_key(self, key: bytes | None) -> None:
        """Accept only frames signed with ``key`` from now on (``None``: every frame)."""
        self.signing.secret_key = key
        self.signing.allow_unsigned_callback = None if key is None else _refuse

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        verdict = signature_verdict(self.signing, msgbuf, srcSystem, srcComponent)
        if verdict is None:
            return True
        self.refused(verdict)
        self._failed = True
        return False


def _refuse(parser: Any, _msgid: int) -> bool:
    """pymavlink's ``allow_unsigned_callback``: refuse, and tell an unsigned frame (a
    signed one that failed its check was told by :meth:`SignedParser.check_signature`)."""
    if parser._failed:
        parser._failed = False
    else:
        parser.refused("unsigned")
    return False


def rejected_for_signature(m: Any) -> bool:
    """Whether a BAD_DATA message is a frame a :class:`SignedParser` refused."""
    return "signature" in str(getattr(m, "reason", ""))
