"""What every benchmark that measures on one core does: numpy's thread pools at one
thread (this module is imported before numpy) and, with :func:`pin`, the process held on
the first CPU it may use, so that ratios measured in one run compare like with like."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def pin() -> None:
    """Hold this process on one CPU (where the platform can)."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
