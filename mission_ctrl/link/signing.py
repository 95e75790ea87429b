"""MAVLink 2 signing on the ground side: the key file, signing what is sent, checking
what is received.

The key file is the one ``fake-autopilot --signing-key FILE`` reads: 64 hex digits are
the raw 32-byte key; anything else is a passphrase, hashed with SHA-256 (what MAVProxy's
``signing setup PASSPHRASE`` does). Outgoing frames are signed on link id 0 with
timestamps in 10 us since 2015-01-01 taken from the wall clock, never going back.

Incoming frames are checked the way the simulated autopilot checks them: the signature
first (a frame that fails it changes nothing, so a forged frame cannot poison a stream's
timestamp), then the timestamp of its stream (link id, system, component): one that does
not move forward is a replay, and a stream first seen with a timestamp more than a minute
old is one too. Every peer parser of a transport shares one signing state, so a frame
replayed from another address is still a replay.
"""

from __future__ import annotations

from typing import Any

from coopsearch_dialect import mavlink
from coopsearch_dialect.signing import key_from_file_bytes, signature_verdict, signing_now

LINK_ID = 0  # the link id the ground signs with (as the simulated autopilot does)

__all__ = ["LINK_ID", "SigningKeyError", "SignedParser", "load_signing_key", "new_signing_state",
           "rejected_for_signature", "setup_signing_message", "sign_outgoing", "signing_now", "stamp"]


class SigningKeyError(ValueError):
    """A signing key file that cannot be used (the message names the file and why)."""


def load_signing_key(path: str) -> bytes:
    """The 32-byte key in file ``path``: 64 hex digits as they are, anything else a
    passphrase hashed with SHA-256 (leading and trailing white space ignored). Raises
    :class:`SigningKeyError` for a file that is missing, unreadable or empty."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise SigningKeyError(f"signing key file {path}: {e.strerror or e}") from None
    if not data.strip():
        raise SigningKeyError(f"signing key file {path} is empty")
    return key_from_file_bytes(data)


def setup_signing_message(sysid: int, key: bytes, compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1) -> Any:
    """SETUP_SIGNING: give vehicle ``sysid`` the key (and the wall clock's timestamp), as
    MAVProxy's ``signing setup`` does. Real ArduPilot takes it only when addressed to its
    own component (1, not 0) and while disarmed; it answers nothing, it starts signing."""
    return mavlink.MAVLink_setup_signing_message(sysid, compid, list(key), signing_now())


def sign_outgoing(encoder: Any, key: bytes) -> None:
    """Make a pymavlink encoder sign every frame it packs with ``key``."""
    encoder.signing.secret_key = key
    encoder.signing.sign_outgoing = True
    encoder.signing.link_id = LINK_ID
    encoder.signing.timestamp = signing_now()


def stamp(encoder: Any) -> None:
    """Before packing: the encoder's timestamp catches up with the wall clock (it never goes
    back; pymavlink adds one per frame)."""
    if encoder.signing.sign_outgoing:
        encoder.signing.timestamp = max(encoder.signing.timestamp, signing_now())


def new_signing_state(key: bytes) -> Any:
    """One receive-side signing state (key, stream timestamps) for all of a transport's
    parsers."""
    state = mavlink.MAVLinkSigning()
    state.secret_key = key
    return state


class SignedParser(mavlink.MAVLink):
    """A peer's parser that accepts only frames signed with the key, counting what it
    rejects in ``counters`` (``unsigned``, ``bad_signature``, ``replayed``). Rejected frames
    come out as BAD_DATA whose reason names the signature."""

    def __init__(self, state: Any, counters: Any) -> None:
        super().__init__(None, 0, 0)
        self.robust_parsing = True
        self.signing = state
        self.counters = counters
        self._failed = False
        state.allow_unsigned_callback = _refuse

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        verdict = signature_verdict(self.signing, msgbuf, srcSystem, srcComponent)
        if verdict is None:
            return True
        setattr(self.counters, verdict, getattr(self.counters, verdict) + 1)
        self._failed = True
        return False


def _refuse(parser: Any, _msgid: int) -> bool:
    """pymavlink's ``allow_unsigned_callback``: refuse, and count an unsigned frame (a
    signed one that failed its check was counted by :meth:`SignedParser.check_signature`)."""
    if parser._failed:
        parser._failed = False
    else:
        parser.counters.unsigned += 1
    return False


def rejected_for_signature(m: Any) -> bool:
    """Whether a BAD_DATA message is a frame a :class:`SignedParser` refused."""
    return "signature" in str(getattr(m, "reason", ""))
