"""What the view shows of a run, as plain data: the scene (fixed for the run) and one
step's state, quantised; the frame the page draws and the ``/api/state`` snapshot are
built from them.

Everything here is pure: it reads a session and returns new objects, so a run, its
recording and its replay all build the same frames from the same states.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from mission_ctrl.search.grid import N_ORIENT, ORIENTATION_NAMES, Grid
from mission_ctrl.search.maps import attack_region

FORMAT = "coopsearch-view"
VERSION = 1
PATH_STEPS = 30  # a vehicle's recent path: the cells of its last 30 steps
LEVELS = 255  # maps are quantised to uint8: round(value * 255)
INT_METRICS = ("found", "true", "false", "alive", "messages_sent", "messages_delivered")

OwnMaps = Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]]  # uav -> P, chi, zeta


def scene(grid: Grid, scenario: Any, threats: Sequence[int], is_target: np.ndarray,
          **meta: Any) -> dict[str, Any]:
    """The fixed part of a run's view: grid, threats and their attack regions, the true
    targets (the simulator knows them), and ``meta`` (strategy, seed, transport...)."""
    Lx, Ly, w = grid.Lx, grid.Ly, scenario.world
    attack = np.zeros(Lx * Ly, dtype=bool)
    for c in threats:
        y, x = divmod(int(c), Lx)
        attack |= attack_region(Lx, Ly, x, y, w.phi, w.attack_metric)
    q = scenario.search
    return {"format": FORMAT, "version": VERSION, "name": scenario.name, "Lx": Lx, "Ly": Ly,
            "N": q.N, "T_f": q.T_f, "threats": [int(c) for c in threats],
            "attack": [int(c) for c in np.flatnonzero(attack)],
            "targets": [int(c) for c in np.flatnonzero(is_target)], **meta}


def quantise(values: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] as uint8 levels, rounded half up."""
    return (np.asarray(values, dtype=float) * LEVELS + 0.5).astype(np.uint8)


def plain_metrics(m: dict[str, Any]) -> dict[str, float | int]:
    """Run 0's metrics as Python numbers (counts as ints)."""
    return {k: (int if k in INT_METRICS else float)(np.asarray(v).flat[0]) for k, v in m.items()}


@dataclass
class StepState:
    """One step of a run as the view keeps it: vehicles' states (grid state numbers, so
    cell and heading), committed next states, who is alive, the metrics, the link's
    counters, and the maps quantised (``P``, ``chi``, ``Z`` confirmed 0/1; each UAV's own
    as ``P.i``, ``chi.i``, ``Z.i``) as the rows of ``layers``, named by ``names``."""

    t: int
    states: list[int]
    committed: list[int]
    alive: list[bool]
    metrics: dict[str, float | int]
    link: dict[str, int] = field(default_factory=dict)
    names: tuple[str, ...] = ()
    layers: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.uint8))
    by_name: dict[str, np.ndarray] | None = None  # the maps, when read back (rows shared)

    @property
    def maps(self) -> dict[str, np.ndarray]:
        return self.by_name if self.by_name is not None else dict(zip(self.names, self.layers))


def layer_names(N: int, own: bool) -> tuple[str, ...]:
    """The maps of a step, in the order of its layers: probabilities and certainties,
    then the confirmed cells."""
    ids = [""] + ([f".{i}" for i in range(N)] if own else [])
    return tuple(f"{k}{i}" for i in ids for k in ("P", "chi")) + tuple(f"Z{i}" for i in ids)


def snapshot(t: int, ses: Any, metrics: dict[str, Any], link: dict[str, int] | None = None,
             own: OwnMaps | None = None) -> StepState:
    """Run 0 of a search session at step ``t`` (``own(i)``: UAV i's own maps, if any)."""
    m = ses.maps
    values, zetas = [m.target_probability[0], m.certainty[0]], [m.confirmed[0]]
    if own is not None:
        for i in range(ses.N):
            P, chi, zeta = own(i)
            values += [P, chi]
            zetas.append(zeta)
    layers = np.concatenate([quantise(np.stack(values)), np.stack(zetas).astype(np.uint8)])
    f = ses.fleet
    return StepState(int(t), f.current[0].tolist(), f.committed[0].tolist(),
                     f.alive[0].tolist(), plain_metrics(metrics), dict(link or {}),
                     layer_names(ses.N, own is not None), layers)


def recent_path(cells: Sequence[int]) -> list[int]:
    """The cells of the last steps with a cell repeated on consecutive steps (a lost
    vehicle stays where it fell) given once."""
    out: list[int] = []
    for c in cells:
        if not out or out[-1] != c:
            out.append(int(c))
    return out


def b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.uint8).tobytes()).decode("ascii")


def _maps_doc(st: StepState, suffix: str, is_target: np.ndarray) -> dict[str, Any] | None:
    if f"P{suffix}" not in st.maps:
        return None
    conf = np.flatnonzero(st.maps[f"Z{suffix}"])
    hit = is_target[conf]
    return {"P": b64(st.maps[f"P{suffix}"]), "chi": b64(st.maps[f"chi{suffix}"]),
            "confirmed_true": [int(c) for c in conf[hit]],
            "confirmed_false": [int(c) for c in conf[~hit]]}


def vehicles(sc: dict[str, Any], st: StepState,
             paths: Sequence[Sequence[int]] | None = None) -> list[dict[str, Any]]:
    """Each vehicle: cell, x, y, heading (0..7 from north, clockwise), alive, the cell it
    has committed to next, and (with ``paths``) its recent path."""
    Lx, out = sc["Lx"], []
    for i, (s, nxt, alive) in enumerate(zip(st.states, st.committed, st.alive)):
        cell, o = divmod(s, N_ORIENT)
        ncell = nxt // N_ORIENT
        v = {"index": i, "cell": cell, "x": cell % Lx, "y": cell // Lx, "heading": o,
             "heading_name": ORIENTATION_NAMES[o], "alive": alive, "next_cell": ncell,
             "next_x": ncell % Lx, "next_y": ncell // Lx}
        if paths is not None:
            v["path"] = list(paths[i])
        out.append(v)
    return out


def frame(sc: dict[str, Any], st: StepState, paths: Sequence[Sequence[int]],
          is_target: np.ndarray, done: bool = False) -> dict[str, Any]:
    """What the page draws of one step: the state, the fused maps and each UAV's own."""
    own = {}
    for i in range(len(st.states)):
        doc = _maps_doc(st, f".{i}", is_target)
        if doc is not None:
            own[str(i)] = doc
    return {"t": st.t, "done": done, "vehicles": vehicles(sc, st, paths),
            "metrics": st.metrics, "link": st.link, "maps": _maps_doc(st, "", is_target),
            "own": own}


def target_mask(sc: dict[str, Any]) -> np.ndarray:
    mask = np.zeros(sc["Lx"] * sc["Ly"], dtype=bool)
    mask[np.asarray(sc["targets"], dtype=np.int64)] = True
    return mask


def api_state(fr: dict[str, Any], mode: str) -> dict[str, Any]:
    """``GET /api/state``: the step, the vehicles (no paths), the metrics and the link."""
    return {"mode": mode, "step": fr["t"], "done": fr["done"],
            "vehicles": [{k: v for k, v in veh.items() if k != "path"}
                         for veh in fr["vehicles"]],
            "metrics": fr["metrics"], "link": fr["link"]}


def only_own(fr: dict[str, Any], uav: str | None) -> dict[str, Any]:
    """The frame with one UAV's own maps (``uav``) or none, as one page asked for."""
    own = fr.get("own") or {}
    if not own:
        return fr
    return {**fr, "own": {uav: own[uav]} if uav in own else {}, "own_uavs": sorted(own, key=int)}


def history_row(st: StepState) -> list[float | int]:
    """One point of the page's chart: t, found, true, U, alive."""
    m = st.metrics
    return [st.t, m.get("found", 0), m.get("true", 0), m.get("uncertainty", 0.0),
            m.get("alive", 0)]
