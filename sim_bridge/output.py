"""The folder a single run writes: what a user keeps of a mission.

Every file is written whole or not at all: to a temporary name beside it, then renamed, so
a kill at any moment leaves the previous complete file or the new one. ``run.csv`` is the
exception: one row per step, appended with one write and flushed at once, so a crash or an
interruption leaves valid rows. ``status.json`` says whether the folder is complete
(:func:`set_status`); ``config.toml`` is written first; ``summary.json``, ``map.png`` and
the flown paths at the end (``summary.json`` also on failure, with the error). A map that
cannot be drawn is recorded (``plot_error``) and never fails the run.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mission_ctrl.link.flavours import flavour_named
from mission_ctrl.plans.files import write_bytes_atomic, write_text_atomic
from mission_ctrl.plans.formats import format_names, mission_formats
from mission_ctrl.search.grid import Grid
from mission_ctrl.search.maps import attack_region

from .folders import OUTPUT_FILES, out_folder, output_files, prepare_out  # noqa: F401 (kept here too)
from .scenario import Scenario

RUN_COLUMNS = ("t", "found", "true", "false", "uncertainty", "alive")
STATUS = "status.json"


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.10g}"
    return str(int(v)) if isinstance(v, (np.integer, np.bool_)) else str(v)


def new_figure(size: tuple[float, float], layout: str | None = None) -> Any:
    """A matplotlib figure on the Agg canvas, without pyplot: no backend to choose and no
    global figure registry to import, fill or close (faster, and safe in threads)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Any, path: Path, dpi: int) -> None:
    """``fig.savefig`` whole or not at all."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_bytes_atomic(path, buf.getvalue())


def csv_line(values: Sequence[Any]) -> str:
    """One CSV row as ``csv.writer`` writes numbers and plain names (no quoting needed)."""
    return ",".join(values) + "\r\n"


def read_status(out: Path) -> dict[str, Any]:
    try:
        doc = json.loads((Path(out) / STATUS).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def set_status(out: Path, command: str | None = None, status: str | None = None,
               **fields: Any) -> dict[str, Any]:
    """Update ``status.json``: ``status`` is ``running`` until the command ends
    (``complete``, or ``failed``/``interrupted``); a folder is complete only if it says so."""
    doc = read_status(out)
    doc.update({k: v for k, v in (("command", command), ("status", status)) if v is not None})
    doc.update(fields)
    write_text_atomic(Path(out) / STATUS, json.dumps(doc, indent=2, default=_json) + "\n")
    return doc


def record_plot_error(out: Path, name: str, error: BaseException) -> str:
    """Note a figure that could not be drawn in status.json (and summary.json if present)."""
    msg = f"{name}: {type(error).__name__}: {' '.join(str(error).split())}"[:500]
    set_status(out, plot_error=msg)
    summary = Path(out) / "summary.json"
    if summary.exists():
        try:
            doc = json.loads(summary.read_text(encoding="utf-8"))
            doc["plot_error"] = msg
            write_text_atomic(summary, json.dumps(doc, indent=2, default=_json))
        except (OSError, ValueError):
            pass
    return msg


def plot_warning(out: Path) -> int:
    """Warn (stderr) of a figure the folder's status.json says was not drawn; status 0."""
    err = read_status(out).get("plot_error")
    if err:
        import sys

        print(f"coopsearch: warning: figure not drawn ({err}); the data files are complete",
              file=sys.stderr)
    return 0


@dataclass
class RunWriter:
    """Writes a run folder incrementally (``out`` None: keeps the rows, writes nothing)."""

    out: Path | None
    scenario: Scenario
    rows: list[dict] = field(default_factory=list)
    columns: tuple[str, ...] = RUN_COLUMNS  # and the networked model's, when it runs

    def __post_init__(self) -> None:
        self._f = None
        if self.out is None:
            return
        self.out = Path(self.out)
        self.out.mkdir(parents=True, exist_ok=True)
        set_status(self.out, "run", "running")
        write_text_atomic(self.out / "config.toml", self.scenario.to_toml())
        path = self.out / "run.csv"
        write_text_atomic(path, csv_line(self.columns))  # the header, never a half-made file
        self._f = open(path, "ab", buffering=0)  # unbuffered: one write per row

    def row(self, t: int, metrics: dict[str, Any]) -> None:
        """One step's metrics (run 0 of the session's arrays)."""
        r = {"t": t, **{k: np.asarray(metrics[k]).reshape(-1)[0] for k in self.columns[1:]}}
        self.rows.append(r)
        if self._f is not None:
            self._f.write(run_csv_line(r, self.columns).encode())

    def close(self) -> None:
        if self._f is not None and not self._f.closed:
            self._f.close()

    def summary(self, data: dict[str, Any]) -> dict[str, Any]:
        final = self.rows[-1] if self.rows else {}
        doc = {
            "scenario": self.scenario.name,
            "steps_done": int(final.get("t", 0)),
            "final": {k: (float(v) if "uncertainty" in k else int(v))
                      for k, v in final.items() if k != "t"},
            **data,
        }
        if self.out is not None:
            write_text_atomic(self.out / "summary.json", json.dumps(doc, indent=2, default=_json))
        return doc


def run_csv_line(row: dict[str, Any], columns: Sequence[str]) -> str:
    """One row of run.csv as written (numbers to 10 significant digits)."""
    return csv_line([_fmt(row[c]) for c in columns])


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
) -> str | None:
    """map.png: final target probability, threat regions, flown paths, confirmations.

    ``paths`` holds, per vehicle, the cells it was in at t = 0, 1, ... A map that cannot
    be drawn is recorded in the folder (:func:`record_plot_error`) and its message
    returned; the run's data files are kept either way.
    """
    try:
        fig = _draw_map(grid, scenario, P, confirmed, is_target, threats, paths, lost, title)
        save_figure(fig, Path(path), dpi=100)
    except Exception as e:  # a figure must never cost the run its results
        return record_plot_error(Path(path).parent, Path(path).name, e)
    return None


def _map_size(Lx: int, Ly: int) -> tuple[float, float]:
    """Figure inches: 8.5 wide, as tall as the grid's shape asks, within 3..26 inches."""
    return 8.5, min(max(8.5 * Ly / Lx + 1.2, 3.0), 26.0)


def _draw_map(grid: Grid, scenario: Scenario, P, confirmed, is_target, threats, paths,
              lost, title: str):
    Lx, Ly = grid.Lx, grid.Ly
    fig = new_figure(_map_size(Lx, Ly), layout="constrained")
    ax = fig.subplots()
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
        label = f"UAV {i + 1}" if len(paths) <= 20 else ("UAV paths" if i == 0 else None)
        ax.plot(xx, yy, "-", color=f"C{i % 10}", lw=1.3, alpha=0.9, label=label)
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
    return fig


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


def mission_plans(scenario: Scenario, paths: Sequence[Sequence[int]], threats: Sequence[int],
                  autopilot: str = "ardupilot") -> list[Any]:
    """Each vehicle's mission (:class:`mission_ctrl.plans.Plan`: takeoff, the cells of its
    path, RTL; fence: search area and threat regions) for the firmware ``autopilot``."""
    from mission_ctrl.plans import grid_search_plan
    from mission_ctrl.plans.geometry import search_area_fence, threat_fences

    geo = scenario.geo()
    firmware = flavour_named(autopilot).firmware
    threats = [int(c) for c in threats]
    # every vehicle's plan has the same fence: its polygons are computed once
    w = scenario.world
    fence = [search_area_fence(geo), *threat_fences(geo, threats, w.phi, w.attack_metric)]
    return [grid_search_plan(geo, [int(c) for c in cells], threats=threats, phi=w.phi,
                             metric=w.attack_metric, firmware_type=firmware, fence=False,
                             polygons=list(fence))
            for cells in paths]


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
    from mission_ctrl.plans import search_features, write_geojson

    threats = [int(c) for c in threats]
    written = []
    for i, plan in enumerate(mission_plans(scenario, paths, threats, autopilot)):
        for fmt in mission_formats():
            if fmt.name in formats:
                written.append(fmt.write(plan, Path(out) / f"vehicle-{i + 1}{fmt.suffix}"))
    w, geo = scenario.world, scenario.geo()
    if "geojson" not in formats:
        return written
    features = search_features(
        geo, [[int(c) for c in cells] for cells in paths],
        confirmed=[int(c) for c in np.flatnonzero(confirmed)], threats=threats,
        phi=w.phi, metric=w.attack_metric, pkill=w.pkill,
    )
    written.append(write_geojson(features, Path(out) / "search.geojson"))
    return written
