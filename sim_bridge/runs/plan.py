"""``coopsearch plan``: the open-loop plan of a scenario, and its folder of mission files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mission_ctrl.plans.files import write_text_atomic

from ..output import set_status, write_flown_paths
from ..scenario import Scenario


def open_loop_plan(scenario: Scenario, strategy: str) -> tuple[Any, Any]:
    """The open-loop plan of a scenario (the planner with no sensing, from the prior maps
    and the threats, known a priori) and the world whose threats it avoids."""
    from mission_ctrl.search.open_loop import plan_open_loop
    from mission_ctrl.search.seeding import tie_keys

    from ..world import World

    q, seed = scenario.search, scenario.experiment.seed
    world = World.draw(scenario, seed, 0)  # the threats are known a priori; targets are not used
    plan = plan_open_loop(q.grid(), q.strategy_params(strategy), world.threat,
                          q.N, q.T_f, tie_keys(seed, 0, q.T_f, q.N), q.p0)
    return plan, world


def write_plan_files(scenario: Scenario, plan: Any, world: Any, autopilot: str,
                     formats: list[str], out: Path) -> list[Path]:
    """``coopsearch plan``'s folder: the open-loop ``plan`` as mission files in ``out``
    (and config.toml, status.json); returns the mission files written."""
    import numpy as np

    q = scenario.search
    set_status(out, "plan", "running")
    write_text_atomic(out / "config.toml", scenario.to_toml())
    files = write_flown_paths(out, scenario, [list(plan.cells[:, i]) for i in range(q.N)],
                              np.zeros(q.cells, dtype=bool), world.threats, autopilot,
                              formats)
    set_status(out, status="complete")
    return files
