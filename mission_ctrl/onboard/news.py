"""One vehicle's own planner under the networked model, and its news over the mesh.

:class:`OwnPlanner` is what one companion computer knows: its own maps and its records
of the others (one knower of :class:`~mission_ctrl.search.knowledge.TeamKnowledge`), the
news it sends after each step (its observation, its committed next state, whether it
was terminated; with relay, what it first learned the step before) and what it makes of
the news it receives. Pure: arrays and dataclasses in, decisions out.

:func:`to_frames` and :func:`from_frames` turn one step's news into the dialect's frames
of one mesh datagram (COOPSEARCH_MESH_STATE, then its relayed COOPSEARCH_MESH_OBSERVATION
and COOPSEARCH_MESH_RECORD frames) and back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from coopsearch_dialect import mavlink

from ..search.fleet import Fleet
from ..search.grid import Grid
from ..search.knowledge import TeamKnowledge
from ..search.maps import uncertainty
from ..search.strategies import StrategyParams

MAX_RELAYED = 255  # frames of one kind a datagram's header can count


@dataclass
class StepNews:
    """One vehicle's message of one step, with vehicles as team indices."""

    sender: int
    step: int
    cell: int
    reading: bool
    next_state: int
    terminated: bool
    observations: list[tuple[int, int, int, bool]] = field(default_factory=list)
    # (observer, step, cell, reading), relayed
    records: list[tuple[int, int, int, bool]] = field(default_factory=list)
    # (about, sent step, next state, terminated), relayed


class NewsError(ValueError):
    """A datagram that is not one vehicle's news of one step (the reason, one line)."""


class OwnPlanner:
    """Vehicle ``me`` of a team of N: its knowledge, its decisions, its news."""

    def __init__(self, grid: Grid, params: StrategyParams, threat: np.ndarray, N: int, me: int,
                 steps: int, p0: float = 0.5, confirm: str = "sticky",
                 relay: bool = False) -> None:
        self.grid, self.N, self.me = grid, N, me
        fleet = Fleet.start(grid, N)
        self.committed = fleet.committed.copy()  # (1, N): its own is true, the rest unused
        self.alive = np.ones((1, N), dtype=bool)
        self.kn = TeamKnowledge(grid, params, threat, N, fleet.committed, p0, confirm, steps,
                                relay=relay, window=steps + 1)
        self.inbox: list[StepNews] = []  # received, not applied yet

    @property
    def state(self) -> int:
        """Its committed next state."""
        return int(self.committed[0, self.me])

    @property
    def local_uncertainty(self) -> float:
        """U of its own certainty map (eq. 28)."""
        return float(uncertainty(self.kn.maps.certainty[self.me]))

    def decide(self, t: int, keys: np.ndarray) -> int:
        """u(t+1) from its own knowledge (tie keys ``(3,)``); it is committed at once."""
        nxt = self.kn.decide_one(self.me, self.committed, self.alive, t, keys)
        self.committed[0, self.me] = nxt
        return nxt

    def observed(self, step: int, cell: int, reading: bool, terminated: bool) -> StepNews:
        """Its own observation of ``step`` (learned with what arrives, at :meth:`apply`);
        the news it sends of it."""
        me, kn = self.me, self.kn
        self.inbox.append(StepNews(me, step, cell, reading, self.state, terminated))
        if terminated:
            self.alive[0, me] = False
        obs, recs = [], []
        if kn.relay and step >= 1:
            for g in kn.news.get(step - 1, []):
                s, r, i, j = g
                sel = i == me
                w = s[sel] % kn.window
                obs += [(int(jj), int(ss), int(kn.obs_cell[ww, 0, jj]), bool(kn.obs_read[ww, 0, jj]))
                        for ss, jj, ww in zip(s[sel], j[sel], w)]
            for j in np.flatnonzero(kn.rec_learned[0, me] == step - 1):
                recs.append((int(j), int(kn.rec_step[0, me, j]), int(kn.rec_state[0, me, j]),
                             bool(kn.rec_term[0, me, j])))
        return StepNews(me, step, cell, reading, self.state, terminated, obs, recs)

    def receive(self, news: StepNews) -> None:
        """A peer's news, learned at the next :meth:`apply`."""
        self.inbox.append(news)

    def apply(self, step: int) -> None:
        """Its own observation and what arrived are learned now, at its step ``step``:
        every observation (each once, in (step, observer) order) and the newer records
        (its own record is not kept)."""
        kn, me = self.kn, self.me
        obs: list[tuple[int, int]] = []
        recs: list[tuple[int, int, int, bool]] = []
        for n in self.inbox:
            for j, s, cell, reading in [(n.sender, n.step, n.cell, n.reading), *n.observations]:
                w = s % kn.window
                kn.obs_cell[w, 0, j], kn.obs_read[w, 0, j] = cell, reading
                obs.append((s, j))
            if n.sender != me:
                recs.append((n.sender, n.step, n.next_state, n.terminated))
            recs += n.records
        self.inbox = []
        o = np.array(obs, dtype=np.int64).reshape(-1, 2)
        z = np.zeros(len(o), np.int64)
        rr = np.array([(j, s, x) for j, s, x, _ in recs], dtype=np.int64).reshape(-1, 3)
        rz = np.zeros(len(rr), np.int64)
        kn.learn((o[:, 0], z, z + me, o[:, 1]),
                 (rz, rz + me, rr[:, 0], rr[:, 1], rr[:, 2],
                  np.array([t for *_, t in recs], dtype=bool)), step)


# -- frames ------------------------------------------------------------------------------
def _state_fields(grid: Grid, state: int) -> tuple[int, int, int]:
    return grid.decode(int(state))


def to_frames(news: StepNews, sysids: Sequence[int], grid: Grid, session: int,
              seq: int) -> list[Any]:
    """The dialect's frames of one datagram carrying ``news``."""
    obs, recs = news.observations[:MAX_RELAYED], news.records[:MAX_RELAYED]
    x, y = grid.cell_xy(news.cell)
    nx, ny, no = _state_fields(grid, news.next_state)
    frames = [mavlink.MAVLink_coopsearch_mesh_state_message(
        session, seq, news.step, x, y, int(news.reading), nx, ny, no, int(news.terminated),
        len(obs), len(recs))]
    for j, s, cell, reading in obs:
        cx, cy = grid.cell_xy(cell)
        frames.append(mavlink.MAVLink_coopsearch_mesh_observation_message(
            seq, sysids[j], s, cx, cy, int(reading)))
    for j, s, state, term in recs:
        rx, ry, ro = _state_fields(grid, state)
        frames.append(mavlink.MAVLink_coopsearch_mesh_record_message(
            seq, sysids[j], s, rx, ry, ro, int(term)))
    return frames


def _cell(grid: Grid, x: int, y: int, what: str) -> int:
    if not (0 <= x < grid.Lx and 0 <= y < grid.Ly):
        raise NewsError(f"{what} cell ({x}, {y}) is outside the {grid.Lx}x{grid.Ly} grid")
    return grid.cell(x, y)


def _state(grid: Grid, x: int, y: int, o: int, what: str) -> int:
    _cell(grid, x, y, what)
    if not 0 <= o < 8:
        raise NewsError(f"{what} heading {o} is not 0..7")
    return grid.state(x, y, o)


def from_frames(frames: Sequence[Any], index: dict[int, int], grid: Grid,
                steps: int) -> StepNews:
    """The news one datagram carries (``index``: system id -> team index); NewsError
    if it is not exactly one sender's well-formed news of a step within ``steps``."""
    if not frames or frames[0].get_type() != "COOPSEARCH_MESH_STATE":
        raise NewsError("a datagram must start with COOPSEARCH_MESH_STATE")
    head = frames[0]
    sender = index.get(head.get_srcSystem())
    if sender is None:
        raise NewsError(f"system {head.get_srcSystem()} is not in the team")
    if not 1 <= head.step <= steps:
        raise NewsError(f"step {head.step} is outside 1..{steps}")
    rest = frames[1:]
    kinds = [f.get_type() for f in rest]
    want = ["COOPSEARCH_MESH_OBSERVATION"] * head.observations + \
        ["COOPSEARCH_MESH_RECORD"] * head.records
    if kinds != want or any(f.seq != head.seq or f.get_srcSystem() != head.get_srcSystem()
                            for f in rest):
        raise NewsError("the relayed frames do not match the header's counts and seq")
    news = StepNews(sender, int(head.step), _cell(grid, head.cell_x, head.cell_y, "scanned"),
                    bool(head.detection),
                    _state(grid, head.next_x, head.next_y, head.next_heading, "next"),
                    bool(head.terminated))
    for f in rest:
        who = index.get(f.observer if f.get_type() == "COOPSEARCH_MESH_OBSERVATION"
                        else f.about)
        if who is None:
            raise NewsError("a relayed frame names a system not in the team")
        if f.get_type() == "COOPSEARCH_MESH_OBSERVATION":
            if not 1 <= f.step <= steps:
                raise NewsError(f"relayed step {f.step} is outside 1..{steps}")
            news.observations.append((who, int(f.step),
                                      _cell(grid, f.cell_x, f.cell_y, "relayed"),
                                      bool(f.detection)))
        else:
            news.records.append((who, int(f.sent_step),
                                 _state(grid, f.next_x, f.next_y, f.next_heading, "relayed"),
                                 bool(f.terminated)))
    return news
