"""One comparison per flavour: the probes against a fake vehicle, then against the real SITL
(booted once, stopped before the call returns)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .probes import Record, run_probes
from .report import Row, compare
from .targets import SPEEDUP, fake_target, real_target, wait_boot

FLAVOURS = ("px4", "ardupilot")


@dataclass(frozen=True)
class Observation:
    flavour: str
    fake: Record
    real: Record
    rows: list[Row]
    durations: dict[str, dict[str, float]]  # side -> probe -> wall s
    real_output: str  # the SITL's last output, for a failing test's message


def observe_fake(flavour: str, speedup: float = SPEEDUP) -> Record:
    """The probes against a fresh fake vehicle."""
    with fake_target(flavour, speedup) as t:
        wait_boot(t)
        return run_probes(t)


FAKE_SPEEDUP = 20.0  # the fake's answers do not depend on its speedup (rates are per heartbeat)


def observe(flavour: str, workdir: Path | None = None) -> Observation:
    """Fake and real, compared."""
    fake = observe_fake(flavour, FAKE_SPEEDUP)
    with real_target(flavour, workdir) as t:
        start = time.monotonic()
        boot = wait_boot(t)
        real = run_probes(t)
        real.durations["(boot)"] = boot
        real.durations["(total)"] = time.monotonic() - start
        out = t.output()
    return Observation(flavour, fake, real, compare(flavour, fake, real),
                       {"fake": dict(fake.durations), "real": dict(real.durations)}, out)
