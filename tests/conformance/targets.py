"""The two sides of a comparison: a fake vehicle (in-process, free-running) and a real
SITL vehicle (:mod:`fake_autopilot.sitl`), each behind a :class:`ProbeLink`.

Both run at the same speedup and start at the same home, so rates and timings measured in
heartbeats (1 Hz of simulated time on every stack) compare directly.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from fake_autopilot.sitl import HOME, STACKS, start_sitl, stop_all
from fake_autopilot.testing import FakeFleet

from .link import ProbeLink

SPEEDUP = 5.0  # as the SITL tests fly
BOOT_TIMEOUT = 60.0  # wall s until the first heartbeat


@dataclass(frozen=True)
class Target:
    """One vehicle under test: ``kind`` is ``fake`` or ``real``, ``flavour`` ``px4`` or
    ``ardupilot``; ``alive()`` whether its process still runs; ``output()`` what it printed."""

    kind: str
    flavour: str
    link: ProbeLink
    home: tuple[float, float, float]
    speedup: float
    alive: Callable[[], bool]
    output: Callable[[], str]


def missing_sitl(flavour: str) -> str | None:
    """The variable a real SITL of this flavour needs and lacks (None: it can run)."""
    return STACKS[flavour].missing()


@contextlib.contextmanager
def fake_target(flavour: str, speedup: float = SPEEDUP) -> Iterator[Target]:
    """A free-running fake vehicle of ``flavour`` (sysid 1, at the SITL home), stopped on exit."""
    fleet = FakeFleet(flavour, speedup=speedup, lockstep=False, home=HOME)
    v = fleet.add(1)
    link = ProbeLink(v.pymavlink_url, v.sysid)
    fleet.start()
    try:
        yield Target("fake", flavour, link, HOME, speedup, lambda: fleet.swarm.error is None, lambda: "")
    finally:
        link.close()
        fleet.stop()


@contextlib.contextmanager
def real_target(flavour: str, workdir: Path | None = None, speedup: float = SPEEDUP) -> Iterator[Target]:
    """One real SITL instance of the stack matching ``flavour``, stopped (SIGTERM, then
    SIGKILL) on exit."""
    base = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="coopsearch-conformance-"))
    vs = start_sitl(flavour, 1, home=HOME, speedup=speedup, workdir=base)
    v = vs[0]
    try:
        link = ProbeLink(v.connect, v.sysid, lambda: v.alive)
        try:
            yield Target("real", flavour, link, HOME, speedup, lambda: v.alive, v.output)
        finally:
            link.close()
    finally:
        stop_all(vs)


def wait_boot(t: Target, timeout: float = BOOT_TIMEOUT) -> float:
    """Wall seconds until the first heartbeat; AssertionError if none within ``timeout``."""
    start = time.monotonic()
    hb = t.link.heartbeat(timeout=timeout)
    assert hb is not None, f"{t.kind} {t.flavour}: no heartbeat within {timeout:g} s\n{t.output()}"
    return time.monotonic() - start
