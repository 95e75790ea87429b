"""MAVLink 2 signing on the ground side: what only the ground does with it (give a
vehicle the key), and how its parsers count what they refuse.

The key file, signing what is sent and checking what is received are the project's one
implementation, :mod:`coopsearch_dialect.signing`, which the simulated autopilot uses
too (names re-exported here). The ground signs on link id 0; every peer parser of a
transport shares one signing state, so a frame replayed from another address is still a
replay.
"""

from __future__ import annotations

from typing import Any

from coopsearch_dialect import mavlink
from coopsearch_dialect.signing import (Refused, SignedParser, SigningKeyError, load_signing_key,
                                        new_signing_state, rejected_for_signature, sign_outgoing,
                                        signing_now, stamp)

LINK_ID = 0  # the link id the ground signs with (as the simulated autopilot does)

__all__ = ["LINK_ID", "SigningKeyError", "SignedParser", "counting", "load_signing_key",
           "new_signing_state", "rejected_for_signature", "setup_signing_message", "sign_outgoing",
           "signing_now", "stamp"]


def setup_signing_message(sysid: int, key: bytes, compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1) -> Any:
    """SETUP_SIGNING: give vehicle ``sysid`` the key (and the wall clock's timestamp), as
    MAVProxy's ``signing setup`` does. Real ArduPilot takes it only when addressed to its
    own component (1, not 0) and while disarmed; it answers nothing, it starts signing."""
    return mavlink.MAVLink_setup_signing_message(sysid, compid, list(key), signing_now())


def counting(counters: Any) -> Refused:
    """A :class:`SignedParser`'s ``refused`` that counts each refusal in the link counter of
    its name (``unsigned``, ``bad_signature``, ``replayed``)."""
    def refused(why: str) -> None:
        setattr(counters, why, getattr(counters, why) + 1)
    return refused
