"""Deliberate mission-protocol misbehaviour (:class:`MissionFaults`), by name.

Every failure mode of QGroundControl's MockLink mission handler
(``MockLinkMissionItemHandler::FailureMode_t``), on the upload (the ground writes a
plan) and the download side (the ground reads it). Each fires a number of times (``1``:
once, the first time the situation arises) or for good (:data:`ALWAYS`), so that a
ground station can be shown to recover from one fault and to give up cleanly on a
persistent one. On the command line a fault is ``NAME`` (once), ``NAME:N`` or
``NAME:always``; names take ``-`` or ``_``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Iterable

ALWAYS = -1  # a counter that never runs out
# what may happen where (``{}``: the item's number), checked in this order
UPLOAD_REQUEST = ("nack_request_item{}", "no_request_item{}", "wrong_request_item{}")
DOWNLOAD_REQUEST = ("no_answer_item{}", "nack_item{}", "wrong_item{}")

# name -> what the vehicle does (MockLink's mode in brackets); the help text and README list
DESCRIPTIONS = {
    # upload
    "no_request_item0": "ignore MISSION_COUNT: no request for item 0 (FailWriteMissionCountNoResponse)",
    "no_request_item1": "do not request item 1 after item 0 (FailWriteRequest1NoResponse)",
    "wrong_request_item0": "request item 1 when item 0 is due (FailWriteRequest0IncorrectSequence)",
    "wrong_request_item1": "request item 2 when item 1 is due (FailWriteRequest1IncorrectSequence)",
    "nack_request_item0": "MISSION_ACK error instead of requesting item 0 (FailWriteRequest0ErrorAck)",
    "nack_request_item1": "MISSION_ACK error instead of requesting item 1 (FailWriteRequest1ErrorAck)",
    "drop_final_ack": "store the plan but send no final MISSION_ACK (FailWriteFinalAckNoResponse)",
    "nack_final_resend": "no final MISSION_ACK, a re-sent last item answered with an error, "
                         "as ArduPilot does (FailWriteFinalAckErrorOnResend)",
    "nack_upload": "end the upload with MISSION_ACK error, nothing stored (FailWriteFinalAckErrorAck)",
    "early_ack": "MISSION_ACK accepted instead of requesting the last item (FailWriteFinalAckMissingRequests)",
    # download
    "no_count": "ignore MISSION_REQUEST_LIST: no MISSION_COUNT (FailReadRequestListNoResponse)",
    "no_answer_item0": "ignore the request for item 0 (FailReadRequest0NoResponse)",
    "no_answer_item1": "ignore the request for item 1 (FailReadRequest1NoResponse)",
    "wrong_item0": "answer the request for item 0 with item 1 (FailReadRequest0IncorrectSequence)",
    "wrong_item1": "answer the request for item 1 with item 2 (FailReadRequest1IncorrectSequence)",
    "nack_item0": "MISSION_ACK error instead of item 0 (FailReadRequest0ErrorAck)",
    "nack_item1": "MISSION_ACK error instead of item 1 (FailReadRequest1ErrorAck)",
}


@dataclass
class MissionFaults:
    """How often each fault fires: 0 never, N the next N times, :data:`ALWAYS` for good.

    ``MissionFaults(drop_final_ack=1)`` drops one final MISSION_ACK (the ack to the
    re-sent last item goes out); ``MissionFaults(drop_final_ack=ALWAYS)`` never
    acknowledges; ``MissionFaults.parse(["drop-final-ack:always", "no-count"])`` the same
    from the command line's words. What each name does: :data:`DESCRIPTIONS`.
    """

    no_request_item0: int = 0
    no_request_item1: int = 0
    wrong_request_item0: int = 0
    wrong_request_item1: int = 0
    nack_request_item0: int = 0
    nack_request_item1: int = 0
    drop_final_ack: int = 0
    nack_final_resend: int = 0
    nack_upload: int = 0
    early_ack: int = 0
    no_count: int = 0
    no_answer_item0: int = 0
    no_answer_item1: int = 0
    wrong_item0: int = 0
    wrong_item1: int = 0
    nack_item0: int = 0
    nack_item1: int = 0

    ALWAYS = ALWAYS

    def take(self, name: str) -> bool:
        """Whether fault ``name`` fires now (a counted fault is used up by firing)."""
        n = getattr(self, name)
        if n == ALWAYS:
            return True
        if n > 0:
            setattr(self, name, n - 1)
            return True
        return False

    def add(self, spec: str) -> None:
        """Add ``NAME``, ``NAME:N`` or ``NAME:always`` (ValueError naming the problem)."""
        name, times = parse_spec(spec)
        now = getattr(self, name)
        setattr(self, name, ALWAYS if ALWAYS in (times, now) else now + times)

    @classmethod
    def parse(cls, specs: Iterable[str]) -> MissionFaults:
        faults = cls()
        for s in specs:
            faults.add(s)
        return faults

    def copy(self) -> MissionFaults:
        return replace(self)

    def validate(self) -> None:
        for name in MissionFaults.NAMES:
            n = getattr(self, name)
            if not isinstance(n, int) or (n < 0 and n != ALWAYS):
                raise ValueError(f"mission fault {name} must be a count >= 0 or ALWAYS, got {n!r}")

    def fire(self, seq: int, kinds: tuple[str, ...]) -> str | None:
        """The first fault of ``kinds`` (``{}`` stands for ``seq``) that fires now, if any."""
        for kind in kinds:
            name = kind.format(seq)
            if name in DESCRIPTIONS and self.take(name):
                return name
        return None

    def active(self) -> list[str]:
        """Names of the faults still to fire."""
        return [n for n in MissionFaults.NAMES if getattr(self, n)]


MissionFaults.NAMES = tuple(f.name for f in fields(MissionFaults))
assert set(MissionFaults.NAMES) == set(DESCRIPTIONS)


def cli_names() -> list[str]:
    return [n.replace("_", "-") for n in MissionFaults.NAMES]


def parse_spec(spec: str) -> tuple[str, int]:
    """``NAME[:N|:always]`` -> (attribute name, count or ALWAYS); ValueError if not."""
    word, _, times = spec.strip().partition(":")
    name = word.replace("-", "_")
    if name not in MissionFaults.NAMES:
        raise ValueError(f"unknown mission fault {word!r} (choose from {', '.join(cli_names())})")
    if not times:
        return name, 1
    if times == "always":
        return name, ALWAYS
    if times.isdigit() and int(times) >= 1:
        return name, int(times)
    raise ValueError(f"mission fault {spec!r}: after ':' give a count >= 1 or 'always'")
