"""One mission's record: what every runner writes, written once.

A :class:`MissionRecord` is the run folder of one mission as it flies: ``run.csv`` a row
per step (:class:`~sim_bridge.output.RunWriter`), the view's tap (``view.jsonl.gz`` and a
live page), and what each vehicle flew: the cell it was over at every row, up to and
including the one it was lost over, and the row it was lost at. At the end it writes one
summary schema for every runner (each vehicle: ``index``, ``sysid``, ``alive``, ``lost``,
``lost_at_step``, ``cells``, and what the runner adds), ``map.png`` and the flown paths as
mission files. The truth it is scored against is the world's (``truth``), asked for at
each step, never kept apart from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mission_ctrl.link import LinkError

from ..output import RunWriter, plot_map, set_status, write_flown_paths
from ..scenario import Scenario
from ..stopping import stop_reason
from ..view.tap import ViewTap

KILLED = "flight termination"  # what a vehicle shot down says (its last heartbeat)


def error_of(e: BaseException) -> str:
    """The ``error`` a run stopped by ``e`` records: a stop (``interrupted`` or
    ``terminated``), a link's own one line, or the exception's type and words."""
    if isinstance(e, KeyboardInterrupt):
        return stop_reason(e)
    if isinstance(e, LinkError):
        return str(e)
    return f"{type(e).__name__}: {e}"


def guarded(out: Path, run: Callable[[], Any]) -> Any:
    """Run ``run()``; status.json says interrupted (Ctrl-C, or SIGTERM: ``terminated``) or
    failed if it raises."""
    try:
        return run()
    except KeyboardInterrupt as e:
        set_status(out, status="interrupted", error=stop_reason(e))
        raise
    except BaseException as e:
        set_status(out, status="failed", error=" ".join(f"{type(e).__name__}: {e}".split()))
        raise


def finish_status(out: Path, error: str | None) -> None:
    """status.json at the end of a run: complete, or why not."""
    status = ("complete" if not error else
              "interrupted" if error in ("interrupted", "terminated") else "failed")
    set_status(out, status=status, error=error)


@dataclass(frozen=True)
class Ending:
    """How a mission ended, for its summary: what the runner says of the whole run
    (``fields``, after the common ones), of each vehicle (``vehicles[i]``, after the common
    ones), and the map's words."""

    fields: dict[str, Any]
    vehicles: Sequence[dict[str, Any]]
    lost: Sequence[str | None]  # why each vehicle was lost (None: it was not)
    title: str  # the map's title, after "scenario, strategy, seed, "
    autopilot: str = "ardupilot"  # the firmware the flown paths' mission files are for


class MissionRecord:
    """The folder of one mission (``out`` None: the rows and the summary, no file)."""

    def __init__(self, out: Path | None, scenario: Scenario, strategy: str, seed: int,
                 columns: Sequence[str], start_cells: Sequence[int], sysids: Sequence[int],
                 scene: dict[str, Any], truth: np.ndarray, view: Any = None,
                 record_view: bool = True) -> None:
        self.scenario, self.strategy, self.seed = scenario, strategy, seed
        self.sysids = list(sysids)
        self.writer = RunWriter(out, scenario, columns=tuple(columns))
        try:
            self.tap = ViewTap(out, scene, truth, view, record_view)
        except BaseException:
            self.writer.close()
            raise
        self.cells: list[list[int]] = [[int(c)] for c in start_cells]
        self.lost_at: list[int | None] = [None] * len(self.cells)

    @property
    def out(self) -> Path | None:
        return self.writer.out

    def step(self, t: int, ses: Any, metrics: dict[str, Any], **tap: Any) -> None:
        """Row ``t``: its metrics in run.csv, the cell of every vehicle that was alive at
        the row before (the one a vehicle lost meanwhile was lost over), and the view."""
        self.writer.row(t, metrics)
        if t > 0:
            alive, cells = ses.alive[0], ses.cells()[0]
            for i, lost in enumerate(self.lost_at):
                if lost is None:  # alive at the row before
                    self.cells[i].append(int(cells[i]))
                    if not alive[i]:
                        self.lost_at[i] = t
        self.tap.step(t, ses, metrics, **tap)

    def close(self) -> None:
        self.writer.close()
        self.tap.close()

    def finish(self, ses: Any, sim: Any, ending: Ending, cells: Sequence[Sequence[int]] | None = None,
               maps: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
        """summary.json, map.png and the flown paths, from the session ``ses`` and the world
        ``sim`` (:class:`~sim_bridge.world.SimWorld`, run 0). ``cells``: what each vehicle
        flew, if the runner knows it better than the rows did (onboard: from the scans);
        ``maps``: the (probability, confirmed) maps drawn, default the session's."""
        cells = [list(c) for c in (cells if cells is not None else self.cells)]
        world = sim.worlds[0]
        alive = ses.alive[0]
        s = self.scenario
        summary = self.writer.summary({
            "strategy": self.strategy, "seed": self.seed, "steps": s.search.T_f,
            **ending.fields,
            "targets": world.targets.tolist(), "threats": world.threats.tolist(),
            "vehicles": [{"index": i, "sysid": self.sysids[i], "alive": bool(alive[i]),
                          "lost": ending.lost[i], "lost_at_step": self.lost_at[i],
                          "cells": cells[i], **ending.vehicles[i]}
                         for i in range(len(cells))],
        })
        if self.out is None:
            return summary
        P, confirmed = maps if maps is not None else (ses.maps.target_probability[0],
                                                      ses.maps.confirmed[0])
        plot_map(self.out / "map.png", ses.grid, s, P, confirmed, sim.targets_at(ses.t)[0],
                 world.threats, cells, [not a for a in alive],
                 f"{s.name}, {self.strategy}, seed {self.seed}, {ending.title}t = {ses.t}")
        write_flown_paths(self.out, s, cells, confirmed, world.threats, ending.autopilot)
        return summary
