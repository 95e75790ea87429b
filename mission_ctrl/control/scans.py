"""Waiting for the scans of a step, as a lockstep search does, in one place: the ground's
strict scheduler, the ground watching onboard planners and each onboard planner (for its
own vehicle) all wait this way.

A vehicle that has not reported its scan of the step is waited for until it does, or
until it is lost for a lockstep search (:meth:`.LivenessPolicy.gone`: it said it is
terminated, or its silence outlasted the grace); when the step has taken longer than the
progress timeout, every vehicle still missing is given up as making no progress.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

from ..link import GroundLink
from ..link.liveness import LivenessPolicy, Loss

PUMP_S = 0.005  # s the link is pumped between two looks


@dataclass
class ScanWait:
    """What a wait for the scans of a step ended with."""

    missing: list[int]  # the vehicles (indices) with no scan of the step, in the given order
    gone: dict[int, Loss]  # of those, the ones lost for a lockstep search
    stalled: Loss | None  # the loss of the others: no scan within the progress timeout

    def loss(self, i: int) -> Loss:
        """Why missing vehicle ``i`` is out of the step."""
        loss = self.gone.get(i) or self.stalled
        assert loss is not None, f"vehicle {i} is not missing"
        return loss


def wait_for_scans(link: GroundLink, liveness: LivenessPolicy, sysids: Sequence[int], step: int,
                   collect: Callable[[], object], missing: Callable[[], Sequence[int]],
                   pump: Callable[[], object] | None = None) -> ScanWait:
    """Until every vehicle ``missing()`` names has reported its scan of ``step`` or is lost.

    ``collect()`` takes in what arrived, then ``missing()`` says which vehicles (indices
    into ``sysids``, their system ids on ``link``) still have no scan of the
    step; between two looks ``pump()`` waits (default: the link pumped for 5 ms)."""
    start = link.clock()
    while True:
        collect()
        waiting = list(missing())
        now = link.clock()
        gone = {i: why for i in waiting
                if (why := liveness.gone(link.vehicles[sysids[i]].loss, now)) is not None}
        if len(gone) == len(waiting):
            return ScanWait(waiting, gone, None)
        stalled = liveness.no_progress(start, now, f"no scan of step {step}")
        if stalled is not None:
            return ScanWait(waiting, gone, stalled)
        if pump is None:
            link.pump(PUMP_S)
        else:
            pump()
