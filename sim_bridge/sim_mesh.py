"""The mesh radio between onboard planners, played in lockstep with the world or free.

Every planner sends its news of a step to this one UDP port as one datagram. In
lockstep the mesh
waits until it has the step's news of every planner still in the search (a planner whose
vehicle was terminated is out after its last news; one silent for longer than the grace
is gone), then plays the radio of the networked model from the cells the news reports:
each datagram reaches the live planners within ``comm_range`` of its sender unless the
loss draw says otherwise (the same seeded draws as the direct run), ``comm_delay`` steps
later. It relays nothing itself. Then it tells every planner the step is closed
(COOPSEARCH_MESH_TICK), repeated until the next one.

Free-running (``lockstep=False``) there is no common step: each datagram is played the
moment it arrives, from the cell its news reports and the cells the receivers last
reported, with the loss draws of (sender, receiver, the sender's step), and delivered
``comm_delay`` step periods later in wall time (the period: the median of the team's
recent intervals between news); no ticks.

What is not a team member's well-formed news is dropped and counted; without a signing
key the first address a system is heard from holds its identity, with one only signed
frames count.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from coopsearch_dialect import mavlink
from coopsearch_dialect.datagrams import read_datagrams
from coopsearch_dialect.signing import new_signing_state, sign_outgoing, stamp
from mission_ctrl.control.networked import StepPeriod
from mission_ctrl.link.liveness import SILENCE_GRACE
from mission_ctrl.onboard.mesh import DatagramParser, MeshCounters
from mission_ctrl.onboard.news import NewsError, from_frames
from mission_ctrl.search.grid import Grid

from .radio import CommConfig, Radio

MESH_SYSID = 250  # the simulated mesh's own frames (ticks)
TICK_REPEAT_S = 0.5
FIRST_WORD_S = 120.0  # how long a planner may take to be heard at all (start-up)


@dataclass
class MeshState:
    """What went over the mesh, per step, and what it dropped."""

    sent_at: dict[int, int] = field(default_factory=dict)
    delivered_at: dict[int, int] = field(default_factory=dict)
    closed: int = 0  # the last step closed
    gone: dict[int, int] = field(default_factory=dict)  # planner index -> step it went silent at
    counters: MeshCounters = field(default_factory=MeshCounters)


class SimMesh:
    """The lockstep mesh of a team (system ids ``sysids``) on ``grid`` (its own thread)."""

    def __init__(self, comm: CommConfig, seed: int, sysids: Sequence[int], grid: Grid,
                 T_f: int, signing_key: bytes | None = None, grace: float = SILENCE_GRACE,
                 lockstep: bool = True) -> None:
        self.comm, self.grid, self.T_f, self.grace = comm, grid, T_f, grace
        self.lockstep = lockstep
        self.sysids = list(sysids)
        self.index = {s: i for i, s in enumerate(self.sysids)}
        N = len(self.sysids)
        self.radio = Radio(comm, seed, [0], N, grid.Lx, keep=not lockstep)
        self.cells = np.zeros((1, N), np.int64)  # where each planner last said it was
        self.period = StepPeriod(N, time.monotonic())
        self.due: list[tuple[float, int, bytes]] = []  # free: (when, receiver, datagram)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.encoder = mavlink.MAVLink(None, srcSystem=MESH_SYSID,
                                       srcComponent=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
        self._rx = None
        if signing_key is not None:
            sign_outgoing(self.encoder, signing_key)
            self._rx = new_signing_state(signing_key)
        self.state = MeshState()
        self.addr: dict[int, tuple[str, int]] = {}
        self.heard: dict[int, float] = {}
        self.out: set[int] = set()  # terminated: their last news is in
        self.news: dict[int, dict[int, tuple[bytes, int, bool]]] = {}  # step -> i -> (data, cell, term)
        self.queue: dict[int, list[tuple[int, bytes]]] = {}  # step -> (receiver, datagram)
        self.parser = DatagramParser(self._rx, self.state.counters)
        self.started = time.monotonic()
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._main, name="mesh", daemon=True)

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def start(self) -> SimMesh:
        self.thread.start()
        return self

    def close(self) -> None:
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join(5.0)
        self.sock.close()

    def counts(self, step: int) -> tuple[int, int] | None:
        """Messages sent and delivered at ``step``, once the mesh closed it (None before;
        free-running: what went over it so far)."""
        with self.lock:
            if self.lockstep and self.state.closed < step:
                return None
            return self.state.sent_at.get(step, 0), self.state.delivered_at.get(step, 0)

    # -- receiving -------------------------------------------------------------------------
    def _take(self, data: bytes, addr: tuple[str, int], now: float) -> None:
        c = self.state.counters
        frames = self.parser.frames(data, addr)
        if frames is None:
            return
        i = self.index.get(frames[0].get_srcSystem())
        if i is None:
            c.unknown_system += 1
            return
        if self._rx is None and self.addr.get(i, addr) != addr \
                and now - self.heard.get(i, -1e9) <= self.grace:
            c.spoofed += 1
            return
        self.addr[i], self.heard[i] = addr, now
        if frames[0].get_type() != "COOPSEARCH_MESH_STATE":
            return  # heartbeats: alive, nothing to carry
        try:
            n = from_frames(frames, self.index, self.grid, self.T_f + 1)
        except NewsError:
            c.malformed += 1
            return
        step = self.news.setdefault(n.step, {})
        if n.step <= self.state.closed or (i in step and not (n.terminated and not step[i][2])):
            c.duplicates += 1  # a repeat (the planner resends until the step closes)
            return
        c.received += 1
        first = i not in step
        step[i] = (data, n.cell, n.terminated)
        if not self.lockstep:
            self._play(i, n.step, n.cell, n.terminated, data, now, first)

    # -- closing a step ----------------------------------------------------------------------
    def _awaited(self, k: int, now: float) -> list[int]:
        """Planners whose news of step ``k`` may still come."""
        have = self.news.get(k, {})
        waiting = []
        for i in range(len(self.sysids)):
            if i in have or i in self.out or i in self.state.gone:
                continue
            silent = now - self.heard[i] if i in self.heard else now - self.started
            if silent > (self.grace if i in self.heard else FIRST_WORD_S):
                self.state.gone[i] = k
                continue
            waiting.append(i)
        return waiting

    def _close(self, k: int) -> None:
        N = len(self.sysids)
        have = self.news.pop(k, {})
        cells = np.zeros((1, N), np.int64)
        senders = np.zeros((1, N), bool)
        for i, (_, cell, term) in have.items():
            cells[0, i], senders[0, i] = cell, True
            if term:
                self.out.add(i)
        receivers = senders.copy()
        receivers[0, list(self.out)] = False
        delivered = self.radio.deliveries(k, cells, senders, receivers)[0]
        for s, r in zip(*np.nonzero(delivered)):
            self.queue.setdefault(k + self.comm.comm_delay, []).append((int(r), have[int(s)][0]))
        for r, data in self.queue.pop(k, []):
            if r in self.addr:
                self.sock.sendto(data, self.addr[r])
        with self.lock:
            self.state.sent_at[k] = int(senders.sum())
            self.state.delivered_at[k] = int(delivered.sum())
            self.state.closed = k
        self._tick()

    def _play(self, i: int, k: int, cell: int, terminated: bool, data: bytes, now: float,
              first: bool) -> None:
        """Free-running: one datagram through the radio, at once."""
        N = len(self.sysids)
        self.cells[0, i] = cell
        if first:
            self.period.scanned(i, now)
        if terminated:
            self.out.add(i)
        sender = (np.arange(N) == i)[None]
        receivers = np.ones((1, N), bool)
        receivers[0, list(self.out | set(self.state.gone))] = False
        delivered = self.radio.deliveries(k, self.cells, sender, receivers)[0, i]
        when = now + self.comm.comm_delay * self.period.seconds
        for r in np.flatnonzero(delivered):
            self.due.append((when, int(r), data))
        with self.lock:
            if first:
                self.state.sent_at[k] = self.state.sent_at.get(k, 0) + 1
                self.state.delivered_at[k] = self.state.delivered_at.get(k, 0) + int(delivered.sum())

    def _deliver_due(self, now: float) -> None:
        keep = []
        for when, r, data in self.due:
            if when > now:
                keep.append((when, r, data))
            elif r in self.addr:
                try:
                    self.sock.sendto(data, self.addr[r])
                except OSError:
                    self.state.counters.send_errors += 1
        self.due = keep

    def _tick(self) -> None:
        stamp(self.encoder)
        data = mavlink.MAVLink_coopsearch_mesh_tick_message(self.state.closed).pack(self.encoder)
        self.encoder.seq = (self.encoder.seq + 1) % 256
        for i, addr in self.addr.items():
            if i not in self.state.gone:
                try:
                    self.sock.sendto(data, addr)
                except OSError:
                    self.state.counters.send_errors += 1

    def _main(self) -> None:
        ticked = 0.0
        while not self.stop.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.02)
            now = time.monotonic()
            for addr, data in read_datagrams(self.sock) if ready else ():
                self._take(data, addr, now)
            if not self.lockstep:
                self._deliver_due(now)
                continue
            k = self.state.closed + 1
            if k <= self.T_f and not self._awaited(k, now):
                self._close(k)
                ticked = now
            elif self.state.closed and now - ticked >= TICK_REPEAT_S:
                self._tick()
                ticked = now
