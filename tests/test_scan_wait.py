"""The one wait for the scans of a step (mission_ctrl.control.scans) that the strict
scheduler, the watcher of onboard planners and each onboard planner use: it ends when
every awaited vehicle reported or is lost, waits out a short silence, gives up the rest
after the progress timeout, and keeps each lost vehicle's own reason."""

from __future__ import annotations

from types import SimpleNamespace

from mission_ctrl.control.scans import ScanWait, wait_for_scans
from mission_ctrl.link.liveness import LivenessPolicy, LossReason

POLICY = LivenessPolicy(heartbeat_timeout=3.0, progress_timeout=10.0, silence_grace=6.0)
SYSIDS = [11, 12, 13]


class StubLink:
    """What the wait reads of a GroundLink: a clock that moves only when pumped, and each
    vehicle's loss; ``at`` runs what happens at a time."""

    def __init__(self) -> None:
        self.t = 0.0
        self.vehicles = {s: SimpleNamespace(loss=None) for s in SYSIDS}
        self.at: list[tuple[float, object]] = []
        self.pumps = 0

    def clock(self) -> float:
        return self.t

    def pump(self, dt: float) -> None:
        self.pumps += 1
        self.t += dt
        for when, what in [e for e in self.at if e[0] <= self.t]:
            self.at.remove((when, what))
            what()


def wait(link: StubLink, reported: set[int], step: int = 3) -> ScanWait:
    return wait_for_scans(link, POLICY, SYSIDS, step, lambda: None,
                          lambda: [i for i in range(len(SYSIDS)) if i not in reported])


def test_nothing_missing_ends_it_at_once():
    link = StubLink()
    assert wait(link, {0, 1, 2}) == ScanWait([], {}, None) and link.pumps == 0


def test_it_pumps_until_the_last_scan_is_in():
    link, reported = StubLink(), {0}
    link.at += [(0.5, lambda: reported.add(2)), (1.0, lambda: reported.add(1))]
    assert wait(link, reported) == ScanWait([], {}, None)
    assert 0.99 < link.t < 1.1 and link.pumps > 100


def test_a_terminated_vehicle_is_lost_at_once_with_its_own_reason():
    link, reported = StubLink(), {0, 2}
    link.vehicles[12].loss = POLICY.terminated(0.0)
    w = wait(link, reported)
    assert w.missing == [1] and w.stalled is None and link.pumps == 0
    assert w.loss(1).reason is LossReason.TERMINATED


def test_a_short_silence_is_waited_out_a_long_one_is_lost():
    link, reported = StubLink(), {0, 2}
    link.vehicles[12].loss = POLICY.silence(-3.5, 0.0)  # declared silent at 0: an outage, so far
    w = wait(link, reported)
    assert w.missing == [1] and w.loss(1).reason is LossReason.SILENT
    assert 3.0 < link.t < 3.1  # lost once silent for longer than the 6 s grace


def test_no_scan_within_the_progress_timeout_gives_up_the_rest_and_keeps_the_lost_reasons():
    link, reported = StubLink(), {0}
    link.at.append((5.0, lambda: setattr(link.vehicles[13], "loss", POLICY.terminated(5.0))))
    link.vehicles[12].loss = None  # heard, but no scan
    w = wait(link, reported, step=7)
    assert w.missing == [1, 2] and 10.0 < link.t < 10.1
    assert w.loss(2).reason is LossReason.TERMINATED
    assert w.loss(1).reason is LossReason.NO_PROGRESS and "no scan of step 7 within 10 s" in str(w.loss(1))
