"""Who is lost, and why: the one liveness policy of the ground side.

A vehicle is lost when it says so (a HEARTBEAT in MAV_STATE_FLIGHT_TERMINATION: a
shot-down vehicle's last word), when it has been silent for longer than the heartbeat
timeout (MAVSDK also uses 3 s), or, for the search, when it is heard but makes no
progress (no scan of its next cell within the progress timeout). A silent vehicle that is
heard again is back; a terminated one or one that stopped searching is not.

A lockstep search holds the world's clock while it waits, so a vehicle that falls silent
may be in a short outage: there it leaves the search only when it says it is terminated,
when its silence outlasts the grace (:meth:`LivenessPolicy.silent_too_long`), or when it
makes no progress. The lockstep world applies the same grace to the links it simulates,
so both sides let the same vehicles go.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

HEARTBEAT_TIMEOUT = 3.0  # s of silence after which a vehicle is lost
PROGRESS_TIMEOUT = 60.0  # s without the next scan after which a vehicle leaves the search
SILENCE_GRACE = 2 * HEARTBEAT_TIMEOUT  # s of silence a lockstep search waits out


class LossReason(Enum):
    TERMINATED = "flight termination"
    SILENT = "silent"
    NO_PROGRESS = "no progress"


@dataclass(frozen=True)
class Loss:
    """A vehicle's loss: why, when (link clock), and the words a user reads."""

    reason: LossReason
    at: float
    detail: str

    def __str__(self) -> str:
        return self.detail


@dataclass(frozen=True)
class LivenessPolicy:
    heartbeat_timeout: float = HEARTBEAT_TIMEOUT
    progress_timeout: float = PROGRESS_TIMEOUT
    silence_grace: float = SILENCE_GRACE

    def terminated(self, now: float) -> Loss:
        return Loss(LossReason.TERMINATED, now, "flight termination")

    def silence(self, last_seen: float, now: float) -> Loss | None:
        """The loss of a vehicle last heard at ``last_seen``, if it has been too long."""
        if now - last_seen > self.heartbeat_timeout:
            return Loss(LossReason.SILENT, now, f"silent for {self.heartbeat_timeout:g} s")
        return None

    def recovers(self, loss: Loss) -> bool:
        """Whether hearing from a lost vehicle brings it back (only after a silence)."""
        return loss.reason is LossReason.SILENT

    def silent_too_long(self, loss: Loss | None, now: float) -> Loss | None:
        """A silence (declared at ``loss.at``, after the heartbeat timeout) that has lasted
        longer than the grace: lost for a lockstep search too."""
        if loss is None or loss.reason is not LossReason.SILENT:
            return None
        silent_for = now - loss.at + self.heartbeat_timeout
        if silent_for > self.silence_grace:
            return Loss(LossReason.SILENT, now, f"silent for {self.silence_grace:g} s")
        return None

    def gone(self, loss: Loss | None, now: float) -> Loss | None:
        """Whether a link's loss is final for a lockstep search: a termination at once, a
        silence once it outlasted the grace (a shorter one is an outage to wait out)."""
        if loss is None:
            return None
        if not self.recovers(loss):
            return loss
        return self.silent_too_long(loss, now)

    def no_progress(self, since: float, now: float, what: str) -> Loss | None:
        """The loss of a vehicle whose last progress was at ``since``, if too long ago;
        ``what`` names the progress awaited (``no scan of step 7``)."""
        if now - since > self.progress_timeout:
            return Loss(LossReason.NO_PROGRESS, now, f"{what} within {self.progress_timeout:g} s")
        return None
