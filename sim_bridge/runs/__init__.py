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

from . import direct, ground, onboard  # noqa: F401 (each registers its runner)
from .direct import run_direct
from .ground import run_mavlink
from .onboard import run_onboard
from .options import LoopOptions
from .record import MissionRecord, finish_status, guarded
from .table import RUNNERS, Runner, register_runner, run_mission, runner_for

__all__ = ["LoopOptions", "MissionRecord", "RUNNERS", "Runner", "finish_status", "guarded",
           "register_runner", "run_direct", "run_mavlink", "run_mission", "run_onboard",
           "runner_for"]
