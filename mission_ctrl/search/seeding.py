"""Random streams of a run, derived from (seed, run) alone.

Run ``r`` of an experiment with seed ``S`` uses ``SeedSequence(S, spawn_key=(r,))``; a
single run with seed ``S`` is run 0. Each purpose draws from its own child stream, so the
world, the sensor, the threats and the planner's tie-breaks never disturb one another and
every transport (direct or MAVLink) sees the same numbers. PCG64 doubles are the same on
every platform, which makes results identical across machines.
"""

from __future__ import annotations

import numpy as np

STREAMS = ("world", "sensor", "threat", "planner", "comm")  # append only: indices are seeds


def stream(seed: int, run: int, name: str) -> np.random.Generator:
    """The generator of stream ``name`` for run ``run`` of seed ``seed``."""
    child = np.random.SeedSequence(int(seed), spawn_key=(int(run), STREAMS.index(name)))
    return np.random.Generator(np.random.PCG64(child))


def tie_keys(seed: int, run: int, steps: int, N: int) -> np.ndarray:
    """The planner's tie-break keys of one run, ``(steps, N, 3)`` in [0, 1).

    Drawing them all at once gives the same numbers as drawing ``(N, 3)`` per step.
    """
    return stream(seed, run, "planner").random((steps, N, 3))
