"""The folder a single run writes: what a user keeps of a mission.

``run.csv`` gets one row per step, appended and flushed at once, so a crash or an
interruption leaves valid data; ``config.toml`` is written first; ``summary.json``,
``map.png`` and the flown paths at the end (and ``summary.json`` also on failure, with
the error).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mission_ctrl.link.flavours import flavour_named
from mission_ctrl.plans.formats import format_names, mission_formats
from mission_ctrl.search.grid import Grid
from mission_ctrl.search.maps import attack_region

from .scenario import Scenario

RUN_COLUMNS = ("t", "found", "true", "false", "uncertainty", "alive")


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.10g}"
    return str(int(v)) if isinstance(v, (np.integer, np.bool_)) else str(v)


@dataclass
class RunWriter:
    """Writes a run folder incrementally."""

    out: Path
    scenario: Scenario
    rows: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "config.toml").write_text(self.scenario.to_toml(), encoding="utf-8")
        self._f = (self.out / "run.csv").open("w", newline="")
        self._w = csv.writer(self._f)
        self._w.writerow(RUN_COLUMNS)
        self._f.flush()

    def row(self, t: int, metrics: dict[str, Any]) -> None:
        """One step's metrics (run 0 of the session's arrays)."""
        r = {"t": t, **{k: np.asarray(metrics[k]).reshape(-1)[0] for k in RUN_COLUMNS[1:]}}
        self.rows.append(r)
        self._w.writerow([_fmt(r[c]) for c in RUN_COLUMNS])
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def summary(self, data: dict[str, Any]) -> dict[str, Any]:
        final = self.rows[-1] if self.rows else {}
        doc = {
            "scenario": self.scenario.name,
            "steps_done": int(final.get("t", 0)),
            "final": {k: (float(v) if k == "uncertainty" else int(v))
                      for k, v in final.items() if k != "t"},
            **data,
        }
        (self.out / "summary.json").write_text(json.dumps(doc, indent=2, default=_json), encoding="utf-8")
        return doc


def _json(o: Any) -> Any:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def plot_map(
    path: Path,
    grid: Grid,
    scenario: Scenario,
    P: np.ndarray,
    confirmed: np.ndarray,
    is_target: np.ndarray,
    threats: Sequence[int],
    paths: Sequence[Sequence[int]],
    lost: Sequence[bool],
    title: str,
) -> None:
    """map.png: final target probability, threat regions, flown paths, confirmations.

    ``paths`` holds, per vehicle, the cells it was in at t = 0, 1, ...
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Lx, Ly = grid.Lx, grid.Ly
    fig, ax = plt.subplots(figsize=(8.5, 8.5 * Ly / Lx + 1.2), constrained_layout=True)
    im = ax.imshow(P.reshape(Ly, Lx), origin="lower", cmap="viridis", vmin=0, vmax=1,
                   extent=(-0.5, Lx - 0.5, -0.5, Ly - 0.5))
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="target probability p at the end")
    _plot_threats(ax, Lx, Ly, scenario, threats)
    ty_, tx_ = np.divmod(np.flatnonzero(is_target), Lx)
    ax.plot(tx_, ty_, "o", mfc="none", mec="white", ms=11, label="true target")
    conf = np.flatnonzero(confirmed)
    good = conf[is_target[conf]]
    bad = conf[~is_target[conf]]
    gy, gx = np.divmod(good, Lx)
    by, bx = np.divmod(bad, Lx)
    ax.plot(gx, gy, "P", color="lime", mec="k", ms=9, label="confirmed (true)")
    ax.plot(bx, by, "X", color="orange", mec="k", ms=9, label="confirmed (false)")
    for i, cells in enumerate(paths):
        yy, xx = np.divmod(np.asarray(cells, dtype=int), Lx)
        ax.plot(xx, yy, "-", color=f"C{i % 10}", lw=1.3, alpha=0.9, label=f"UAV {i}")
        ax.plot(xx[-1], yy[-1], "x" if lost[i] else "s", color=f"C{i % 10}", ms=10, mec="k",
                mew=2 if lost[i] else 1)
    ax.plot([], [], "x", color="gray", mew=2, label="lost")
    ax.plot([], [], "s", color="gray", mec="k", label="survived")
    ax.set_xlim(-0.5, Lx - 0.5)
    ax.set_ylim(-0.5, Ly - 0.5)
    ax.set_xlabel("x (cells, east)")
    ax.set_ylabel("y (cells, north)")
    ax.set_title(title)
    handles, labels = ax.get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    ax.legend(seen.values(), seen.keys(), loc="upper center", bbox_to_anchor=(0.5, -0.07),
              ncol=5, fontsize=8, frameon=False)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_threats(ax, Lx: int, Ly: int, scenario: Scenario, threats: Sequence[int]) -> None:
    """Each threat and the outline of its attack region."""
    for j, c in enumerate(threats):
        ty, tx = divmod(int(c), Lx)
        region = attack_region(Lx, Ly, tx, ty, scenario.world.phi, scenario.world.attack_metric)
        for (x0, y0), (x1, y1) in _outline(region.reshape(Ly, Lx)):
            ax.plot([x0, x1], [y0, y1], color="red", lw=1.6, ls="--",
                    label="attack region" if j == 0 else None)
        ax.plot(tx, ty, marker="^", color="red", markersize=10, markeredgecolor="k",
                ls="none", label="threat" if j == 0 else None)


def _outline(mask: np.ndarray) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Cell edges between a masked cell and an unmasked one (or the border), in cell units."""
    Ly, Lx = mask.shape
    pad = np.pad(mask, 1)
    edges = []
    ys, xs = np.nonzero(mask)
    for x, y in zip(xs, ys):
        px, py = x + 1, y + 1
        if not pad[py, px - 1]:
            edges.append(((x - 0.5, y - 0.5), (x - 0.5, y + 0.5)))
        if not pad[py, px + 1]:
            edges.append(((x + 0.5, y - 0.5), (x + 0.5, y + 0.5)))
        if not pad[py - 1, px]:
            edges.append(((x - 0.5, y - 0.5), (x + 0.5, y - 0.5)))
        if not pad[py + 1, px]:
            edges.append(((x - 0.5, y + 0.5), (x + 0.5, y + 0.5)))
    return edges


def fmt_progress(t: int, T_f: int, m: dict[str, Any], extra: str = "") -> str:
    u = float(np.asarray(m["uncertainty"]).reshape(-1)[0])
    f = int(np.asarray(m["found"]).reshape(-1)[0])
    a = int(np.asarray(m["alive"]).reshape(-1)[0])
    s = f"step {t}/{T_f}  found {f}  alive {a}  uncertainty {u:.3f}"
    return f"{s}  {extra}" if extra else s



FORMATS = format_names()  # the mission file registry's: plan, waypoints, geojson


def write_flown_paths(
    out: Path,
    scenario: Scenario,
    paths: Sequence[Sequence[int]],
    confirmed: np.ndarray,
    threats: Sequence[int],
    autopilot: str = "ardupilot",
    formats: Sequence[str] = FORMATS,
) -> list[Path]:
    """Each vehicle's flown path as a QGroundControl ``.plan`` and a ``QGC WPL 110``
    ``.waypoints`` mission (takeoff, the cells flown, RTL; fence: search area and threat
    regions), plus ``search.geojson`` with area, threat regions, confirmed cells and paths."""
    from mission_ctrl.plans import grid_search_plan, search_features, write_geojson
    from mission_ctrl.plans.geometry import search_area_fence, threat_fences

    geo = scenario.geo()
    firmware = flavour_named(autopilot).firmware
    threats = [int(c) for c in threats]
    written = []
    # every vehicle's plan has the same fence: its polygons are computed once
    w = scenario.world
    fence = [search_area_fence(geo), *threat_fences(geo, threats, w.phi, w.attack_metric)]
    for i, cells in enumerate(paths):
        plan = grid_search_plan(geo, [int(c) for c in cells], threats=threats, phi=w.phi,
                                metric=w.attack_metric, firmware_type=firmware,
                                fence=False, polygons=list(fence))
        for fmt in mission_formats():
            if fmt.name in formats:
                written.append(fmt.write(plan, Path(out) / f"vehicle-{i + 1}{fmt.suffix}"))
    if "geojson" not in formats:
        return written
    features = search_features(
        geo, [[int(c) for c in cells] for cells in paths],
        confirmed=[int(c) for c in np.flatnonzero(confirmed)], threats=threats,
        phi=w.phi, metric=w.attack_metric, pkill=w.pkill,
    )
    written.append(write_geojson(features, Path(out) / "search.geojson"))
    return written
