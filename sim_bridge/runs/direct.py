"""The direct runner: world and planner stepped in memory (``coopsearch run``, the default
transport). Run ``0`` of seed ``S`` is the same as run 0 of an experiment with seed ``S``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from ..run_batch import make_run
from ..networked_run import NET_METRICS, NetworkedRun
from ..output import RUN_COLUMNS, plot_map
from ..view.frame import scene
from .mission_record import KILLED, Ending, MissionRecord, finish_status
from .table import Runner


class DirectRunner(Runner):
    transport = "direct"
    record_view = True  # write view.jsonl.gz (off only to measure what it costs)

    def open(self) -> None:
        s = self.scenario.for_run(self.strategy, self.seed)
        self.s, self.run = s, make_run(s, self.strategy, [0], self.seed)
        self.networked = isinstance(self.run, NetworkedRun)
        run, N = self.run, s.search.N
        if self.networked:
            run.inspect = True
        world, truth = run.worlds[0], run.world.targets_at(0)[0]
        sc = scene(run.grid, s, world.threats, truth, strategy=self.strategy,
                   seed=self.seed, transport="direct",
                   folder=None if self.out is None else str(self.out), own_maps=self.networked)
        self.record = MissionRecord(self.out, s, self.strategy, self.seed,
                                    RUN_COLUMNS + (NET_METRICS if self.networked else ()),
                                    run.session.cells()[0], range(1, N + 1), sc,
                                    truth, self.view, self.record_view)
        self.own = (lambda i: run.knowledge.maps_of(0, i)) if self.networked else None

    def _row(self, t: int) -> None:
        m = self.run.metrics()
        self.record.step(t, self.run.session, m, own=self.own)
        if self.progress:
            self.progress(t, m)

    def search(self) -> None:
        self._row(0)
        for t in range(self.s.search.T_f):
            self.run.step()
            self._row(t + 1)

    def close(self) -> None:
        self.record.close()

    def finish(self, elapsed: float) -> dict[str, Any]:
        run, rec, N = self.run, self.record, self.s.search.N
        fields: dict[str, Any] = {"transport": "direct", "elapsed_s": elapsed, "error": self.error}
        vehicles: list[dict[str, Any]] = [{} for _ in range(N)]
        if self.networked:  # each UAV's radio and how far its map strayed
            nets = run.network_summary()
            vehicles = [{"network": net} for net in nets]
            self.worst = max(range(N), key=lambda i: nets[i]["mean_map_disagreement"])
            fields["own_map"] = {"file": "map-own.png", "vehicle": self.worst, "sysid": self.worst + 1}
        lost = [None if a is None else KILLED for a in rec.lost_at]
        summary = rec.finish(run.session, run.world, Ending(fields, vehicles, lost, ""))
        if self.networked and rec.out is not None:
            self._plot_own_map()
        return summary

    def _plot_own_map(self) -> None:
        """map-own.png: the map of the UAV whose own map strayed furthest from the fused one."""
        run, rec, worst, world = self.run, self.record, self.worst, self.run.worlds[0]
        truth = run.world.targets_at(run.session.t)[0]
        P, _, zeta = run.knowledge.maps_of(0, worst)
        plot_map(rec.out / "map-own.png", run.grid, self.s, P, zeta, truth,
                 world.threats, [rec.cells[worst]], [rec.lost_at[worst] is not None],
                 f"UAV {worst + 1}'s own map (the one furthest from the fused map), "
                 f"t = {run.session.t}")


def run_direct(scenario: Any, strategy: str, seed: int, out: Path | None,
               progress: Callable[[int, dict], None] | None = None, view: Any = None,
               record: bool = True) -> dict:
    """Fly one direct run; returns the summary written to ``summary.json`` (``out`` None:
    the same summary, and no file written). ``view``: a live view server; ``record``:
    write ``view.jsonl.gz`` (off only to measure what it costs)."""
    runner = DirectRunner(scenario, strategy, seed, out, None, progress, view=view)
    runner.record_view = record
    try:
        summary = runner.fly()
    finally:
        if out is not None:
            finish_status(out, runner.error)
    return summary
