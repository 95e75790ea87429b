"""The runner table: which runner flies a mission, by its transport and its planners.

A runner is one small class, named in :data:`RUNNERS` under its
``(transport, planners)``: ``direct`` (world and planner in memory), ``mavlink`` with
``ground`` planners (the ground plans for every vehicle), ``mavlink`` with ``onboard``
ones (a companion process per vehicle). A new transport (a ROS 2 bridge, say) is a new
runner file and one line of the table. :class:`Runner` is the one skeleton they share:
open the world and the record, fly, close what was opened whatever happened, and finish
the record with what the runner says of the run.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path
from typing import Any, Callable, ClassVar

from mission_ctrl.config import ConfigError

from ..scenario import Scenario
from .options import LoopOptions
from .mission_record import error_of, finish_status, guarded

Progress = Callable[..., None]


class Runner:
    """One mission of one strategy; subclasses fill in the steps of :meth:`fly`."""

    transport: ClassVar[str]
    planners: ClassVar[str] = "ground"

    def __init__(self, scenario: Scenario, strategy: str, seed: int, out: Path | None,
                 opts: LoopOptions | None = None, progress: Progress | None = None,
                 log: Callable[[str], None] | None = None, view: Any = None) -> None:
        self.scenario, self.strategy, self.seed, self.out = scenario, strategy, seed, out
        self.opts, self.progress, self.log, self.view = opts, progress, log, view
        self.error: str | None = None

    def fly(self) -> dict[str, Any]:
        """Open, search, close, finish: the summary (written to ``out`` if given). The
        summary is written whatever stopped the search, with the error it recorded."""
        self.open()
        t0 = time.perf_counter()
        try:
            self.search()
        except BaseException as e:
            self.error = error_of(e)
            raise
        finally:
            self.close()
            summary = self.finish(time.perf_counter() - t0)
        self.after(summary)
        return summary

    def open(self) -> None:
        """The world, the vehicles, the session and the record; nothing flown yet."""
        raise NotImplementedError

    def search(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Stop what :meth:`open` started (processes, sockets, files)."""
        raise NotImplementedError

    def finish(self, elapsed: float) -> dict[str, Any]:
        raise NotImplementedError

    def after(self, summary: dict[str, Any]) -> None:
        """A last word on a run that ended without an error (onboard: raise if no
        planner searched at all)."""


# (transport, planners) -> the module and class of its runner, imported when first asked
# for (the direct runner needs none of the MAVLink side's imports)
RUNNERS: dict[tuple[str, str], str] = {
    ("direct", "ground"): "sim_bridge.runs.direct:DirectRunner",
    ("mavlink", "ground"): "sim_bridge.runs.mavlink_ground:GroundRunner",
    ("mavlink", "onboard"): "sim_bridge.runs.mavlink_onboard:OnboardRunner",
}
TRANSPORTS = tuple(dict.fromkeys(t for t, _ in RUNNERS))  # --transport's choices, in order


def runner_for(opts: LoopOptions | None) -> type[Runner]:
    """The runner of these options (None: the direct transport, which has none): the
    table's entry under the options' ``transport`` and ``planners``."""
    key = ("direct", "ground") if opts is None else (opts.transport, opts.planners)
    if key not in RUNNERS:
        known = ", ".join(f"{t}/{p}" for t, p in sorted(RUNNERS))
        raise ConfigError(f"no runner for transport {key[0]} with {key[1]} planners "
                          f"(known: {known})")
    module, _, name = RUNNERS[key].partition(":")
    return getattr(importlib.import_module(module), name)


def run_mission(scenario: Scenario, strategy: str, seed: int, out: Path | None,
                progress: Progress | None = None, opts: LoopOptions | None = None,
                log: Callable[[str], None] | None = None, view: Any = None) -> dict:
    """One mission by the runner of ``opts`` (None: direct); its folder's status.json says
    at the end whether it completed. ``view``: a started
    :class:`~sim_bridge.view.server.ViewServer` that shows it live."""
    runner = runner_for(opts)(scenario, strategy, seed, out, opts, progress, log, view)
    if out is None:
        return runner.fly()
    summary = guarded(out, runner.fly)  # a stop is in the summary already (error_of)
    finish_status(out, summary.get("error"))
    return summary
