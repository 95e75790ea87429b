"""How a mission is run: one record, a runner table, the options of the MAVLink loop.

- :mod:`.record`: :class:`MissionRecord`, the folder of one mission, written the same way
  by every runner (run.csv, the view, one summary schema, the map, the flown paths);
- :mod:`.table`: the :class:`Runner` skeleton and the table of runners keyed by
  ``(transport, planners)``; :func:`run_mission` picks one;
- :mod:`.direct`, :mod:`.ground`, :mod:`.onboard`: the three runners, each only what
  differs (the world in memory; the ground planning over MAVLink; companions planning
  on board);
- :mod:`.options`: :class:`LoopOptions` and its one check;
- :mod:`.plan`: the open-loop plan's folder.
"""

from __future__ import annotations

from typing import Any

from .direct import run_direct
from .options import LoopOptions
from .mission_record import MissionRecord, finish_status, guarded
from .table import RUNNERS, Runner, run_mission, runner_for

__all__ = ["LoopOptions", "MissionRecord", "RUNNERS", "Runner", "finish_status", "guarded",
           "run_direct", "run_mavlink", "run_mission", "run_onboard", "runner_for"]


def __getattr__(name: str) -> Any:
    """The MAVLink runners' functions, imported when first used."""
    if name == "run_mavlink":
        from .mavlink_ground import run_mavlink

        return run_mavlink
    if name == "run_onboard":
        from .mavlink_onboard import run_onboard

        return run_onboard
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
