"""The sending half of reliable scan delivery, beside :class:`ScanReceiver`.

:class:`ScanSender` numbers a sensor's scans (one session, consecutive sequence numbers)
and repeats each with back-off until the ground answers COOPSEARCH_SCAN_ACK. It holds the
protocol's state and no socket or clock: the caller sends the messages it returns and
says what time it is, so the vehicle's sensor component and the bridge that plays the
world for external autopilots repeat scans the same way.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Any

from . import coopsearch as mavlink


@dataclass
class _Pending:
    msg: Any
    due: float
    attempts: int


class ScanSender:
    """Vehicle side of reliable scan delivery: number, remember, repeat until acked."""

    def __init__(self, retry_s: float = 0.2, max_retry_s: float = 0.5, session: int | None = None,
                 window: int = 64, max_pending: int = 100_000) -> None:
        if not retry_s > 0 or not max_retry_s >= retry_s:
            raise ValueError(f"retry_s = {retry_s}, max_retry_s = {max_retry_s}: "
                             "need 0 < retry_s <= max_retry_s")
        self.retry_s, self.max_retry_s = retry_s, max_retry_s
        self.session = session if session is not None else random.SystemRandom().randrange(1, 2**32)
        self.window = window  # only the oldest unacknowledged scans are repeated
        self.max_pending = max_pending
        self.seq = 0  # the next scan's sequence number
        self.pending: dict[int, _Pending] = {}
        self.abandoned = 0  # forgotten unacknowledged, to bound memory

    @property
    def unacked(self) -> int:
        """Scans sent but not yet acknowledged."""
        return len(self.pending)

    def scan(self, now: float, time_usec: int, step: int, cell_x: int, cell_y: int, lat: int,
             lon: int, alt: float, detection: bool | int, value: float = math.nan) -> Any:
        """A new COOPSEARCH_SCAN to send now (``lat``/``lon`` in 1e-7 degrees)."""
        msg = mavlink.MAVLink_coopsearch_scan_message(
            self.session, self.seq, int(time_usec), int(step), int(cell_x), int(cell_y),
            int(lat), int(lon), float(alt), float(value), 1 if detection else 0)
        if len(self.pending) >= self.max_pending:
            del self.pending[min(self.pending)]
            self.abandoned += 1
        self.pending[self.seq] = _Pending(msg, now + self.retry_s, 1)
        self.seq += 1
        return msg

    def on_ack(self, msg: Any) -> str:
        """Take a COOPSEARCH_SCAN_ACK: ``acked``, ``duplicate`` or ``stale`` (another session)."""
        if msg.session != self.session:
            return "stale"
        return "acked" if self.pending.pop(msg.seq, None) is not None else "duplicate"

    def due(self, now: float) -> list[Any]:
        """The scans to send again now, oldest first, each then waiting twice as long (up to
        ``max_retry_s``); only the ``window`` oldest unacknowledged ones are considered."""
        out = []
        for _, p in zip(range(self.window), self.pending.values()):
            if now >= p.due:
                out.append(p.msg)
                p.attempts += 1
                p.due = now + min(self.max_retry_s, self.retry_s * (2 ** min(p.attempts - 1, 4)))
        return out
