"""What each UAV knows under the networked model: its own maps, its last-heard records.

UAV i keeps its own P^i, chi^i, zeta^i and, for every other UAV j, the last record it
heard: j's committed next state, the step it was sent, and whether j said it was
terminated. It decides as the paper's planner does, from its own knowledge: its maps,
the rivaling force of the UAVs it believes alive (from their recorded states), n-bar over
those UAVs and itself. Observations reach it as the radio delivers them and are applied
in (step, observer) order, each exactly once.

Arrays carry a run axis and a knower axis: ``(R, N, ...)``. The planner sees R x N
*virtual runs*, one per (run, UAV), each deciding for its own UAV only; so a whole team's
knowledge is one vectorised decision, as the shared map's is.
"""

from __future__ import annotations

import numpy as np

from .grid import Grid
from .maps import SearchMaps, uncertainty
from .planner import StrategyParams, decide


class TeamKnowledge:
    """Per-UAV maps and records of R runs of N UAVs."""

    def __init__(self, grid: Grid, params: StrategyParams, threat: np.ndarray, N: int,
                 committed: np.ndarray, p0: float = 0.5, confirm: str = "sticky",
                 steps: int = 0, relay: bool = False, delay: int = 0,
                 window: int | None = None) -> None:
        threat = np.atleast_2d(np.asarray(threat, float))
        R = threat.shape[0]
        self.grid, self.params, self.confirm, self.R, self.N = grid, params, confirm, R, N
        self.maps = SearchMaps.initial(np.repeat(threat, N, axis=0), p0, 0.0, params.theta)
        # the team launches together: every UAV knows every other's first committed state
        self.rec_state = np.repeat(np.asarray(committed)[:, None, :], N, axis=1)  # (R, i, j)
        self.rec_step = np.zeros((R, N, N), dtype=np.int64)
        self.rec_term = np.zeros((R, N, N), dtype=bool)
        self.rec_learned = np.full((R, N, N), -1, dtype=np.int64)  # when i got its record of j
        self.relay = relay
        # Observations are kept for the last W steps only, in rings indexed by step % W:
        # no older one can still arrive. Without relay one arrives `delay` steps after it
        # was made; with relay each hop takes delay + 1 steps and a chain of first
        # learners has at most N - 1 hops, so the last copy arrives N (delay + 1) steps
        # after (a free-running team, whose hops are not in steps, keeps them all).
        bound = N * (delay + 1) + 1 if relay else delay + 2
        self.window = W = min(steps + 1, bound) if window is None else window
        self.obs_cell = np.zeros((W, R, N), dtype=np.int64)  # where each UAV scanned
        self.obs_read = np.zeros((W, R, N), dtype=bool)  # what it read
        self.obs_made = np.zeros((W, R, N), dtype=bool)  # that it scanned
        self.known = np.zeros((W, R, N, N), dtype=bool)  # [s % W, r, i, j]: i holds (s, j)
        # what each UAV first learned, by the step it learned it (relay: for one step more)
        self.news: dict[int, list[tuple[np.ndarray, ...]]] = {}
        self.pending: dict[int, list[tuple]] = {}  # step to apply at -> delivered news

    def knows(self, step: int, run: int, i: int, j: int) -> bool:
        """UAV ``i`` holds UAV ``j``'s observation of step ``step`` (within the window)."""
        return bool(self.known[step % self.window, run, i, j])

    # -- deciding --------------------------------------------------------------------------
    def views(self, committed: np.ndarray, alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each UAV's view of the team, as virtual runs ``(R * N, N)``: committed states
        (its own true one, the others' recorded) and who it believes alive (itself as it
        is, the others unless they said they were terminated)."""
        R, N = self.R, self.N
        eye = np.eye(N, dtype=bool)[None]
        states = np.where(eye, committed[:, None, :], self.rec_state)
        believed = np.where(eye, alive[:, None, :], ~self.rec_term)
        return states.reshape(R * N, N), believed.reshape(R * N, N)

    def decide(self, committed: np.ndarray, alive: np.ndarray, t: int,
               keys: np.ndarray, params: StrategyParams | None = None) -> np.ndarray:
        """Next committed states ``(R, N)``: each live UAV from its own knowledge (tie keys
        ``(R, N, 3)``; ``params``: another strategy's than the team's); dead ones keep theirs."""
        R, N = self.R, self.N
        states, believed = self.views(committed, alive)
        who = np.tile(np.arange(N), R)[:, None]  # virtual run (r, i) decides for UAV i
        d = decide(self.grid, params or self.params, self.maps, states, believed, t,
                   keys.reshape(R * N, 1, 3), who=who)
        return d.reshape(R, N)

    def decide_one(self, i: int, committed: np.ndarray, alive: np.ndarray, t: int,
                   keys: np.ndarray, run: int = 0) -> int:
        """UAV ``i``'s next committed state from its own knowledge, decided now, at its own
        step ``t`` (a free-running team; tie keys ``(3,)``)."""
        N, k = self.N, run * self.N + i
        mine = np.arange(N) == i
        states = np.where(mine, committed[run], self.rec_state[run, i])[None]
        believed = np.where(mine, alive[run], ~self.rec_term[run, i])[None]
        m = self.maps
        own = SearchMaps(m.target_probability[k:k + 1], m.certainty[k:k + 1],
                         m.confirmed[k:k + 1], m.threat[k:k + 1])
        d = decide(self.grid, self.params, own, states, believed, t,
                   np.asarray(keys)[None, None], who=np.array([i]))
        return int(d[0, 0])

    # -- learning --------------------------------------------------------------------------
    def observe(self, step: int, cells: np.ndarray, readings: np.ndarray, made: np.ndarray) -> None:
        """The observations of step ``step`` (``(R, N)``; ``made``: who scanned)."""
        w = step % self.window
        self.obs_cell[w], self.obs_read[w], self.obs_made[w] = cells, readings, made
        self.known[w] = False  # the slot's old step can no longer arrive

    def observe_one(self, step: int, i: int, cell: int, reading: bool, run: int = 0) -> None:
        """UAV ``i``'s observation of its step ``step`` (a free-running team), learned by
        itself at once."""
        w = step % self.window
        self.obs_cell[w, run, i], self.obs_read[w, run, i] = cell, reading
        self.obs_made[w, run, i] = True
        one = np.array([step]), np.array([run]), np.array([i]), np.array([i])
        none = (np.zeros(0, np.int64),) * 5 + (np.zeros(0, bool),)
        self.learn(one, none, step)

    def apply(self, step: int, obs: tuple[np.ndarray, ...], recs: tuple[np.ndarray, ...]) -> None:
        """At the end of step ``step``, what each UAV learns now: its own observation of
        this step and the observations delivered to it, ``obs = (s, r, i, j)`` index arrays
        (UAV i of run r gets observation (s, j)), applied in (step, observer) order, each
        once; and records ``recs = (r, i, j, sent, state, terminated)``, kept where newer
        than the one UAV i holds of UAV j."""
        r0, i0 = np.nonzero(self.obs_made[step % self.window])
        own = (np.full(r0.size, step), r0, i0, i0)
        self.learn(tuple(np.concatenate([a, b]) for a, b in zip(own, obs)), recs, step)

    def learn(self, obs: tuple[np.ndarray, ...], recs: tuple[np.ndarray, ...],
              when: int | np.ndarray) -> None:
        """Observations ``(s, r, i, j)`` and records, as :meth:`apply`, learned at step
        ``when`` of each knower (one step, or ``(R, N)``: a free-running team's own)."""
        R, N = self.R, self.N
        when = np.broadcast_to(np.asarray(when, np.int64), (R, N))
        s, r, i, j = (np.asarray(a, np.int64) for a in obs)
        flat = ((s * R + r) * N + i) * N + j
        flat, first = np.unique(flat, return_index=True)  # one copy of each
        s, r, i, j = s[first], r[first], i[first], j[first]
        w = s % self.window
        fresh = ~self.known[w, r, i, j]
        s, w, r, i, j = s[fresh], w[fresh], r[fresh], i[fresh], j[fresh]
        order = np.lexsort((j, s, i, r))  # per knower: by (step, observer)
        s, w, r, i, j = s[order], w[order], r[order], i[order], j[order]
        p = self.params
        self.maps.apply_scans_in_order(r * N + i, self.obs_cell[w, r, j], self.obs_read[w, r, j],
                                       p.pc, p.pf, p.theta, self.confirm)
        self.known[w, r, i, j] = True
        if self.relay:
            self._remember(s, r, i, j, when)
        self._keep_records(recs, when)

    def _remember(self, s: np.ndarray, r: np.ndarray, i: np.ndarray, j: np.ndarray,
                  when: np.ndarray) -> None:
        """File what was first learned by the learner's step, for the relay of the step
        after; forget what no sender can relay any more."""
        at = when[r, i]
        for step in np.unique(at):
            sel = at == step
            self.news.setdefault(int(step), []).append((s[sel], r[sel], i[sel], j[sel]))
        oldest = int(when.min()) - 1
        for step in [k for k in self.news if k < oldest]:
            del self.news[step]

    def _keep_records(self, recs: tuple[np.ndarray, ...], when: np.ndarray) -> None:
        """The newest candidate of each (r, i, j), if newer than the one held (or the same
        step's, now saying the sender was terminated: a free-running team hears that after
        the scan)."""
        N = self.N
        rr, ii, jj, sent, state, term = recs
        if not rr.size:
            return
        key = (rr * N + ii) * N + jj
        order = np.lexsort((term, sent, key))
        last = np.r_[np.flatnonzero(np.diff(key[order])), key.size - 1]
        pick = order[last]
        rr, ii, jj = rr[pick], ii[pick], jj[pick]
        sent, state, term = sent[pick], state[pick], term[pick]
        held, held_term = self.rec_step[rr, ii, jj], self.rec_term[rr, ii, jj]
        newer = (sent > held) | ((sent == held) & term & ~held_term)
        rr, ii, jj = rr[newer], ii[newer], jj[newer]
        self.rec_state[rr, ii, jj] = state[newer]
        self.rec_term[rr, ii, jj] = term[newer]
        self.rec_step[rr, ii, jj] = sent[newer]
        self.rec_learned[rr, ii, jj] = when[rr, ii]

    def relayed(self, step: int) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """What each UAV's message of step ``step`` carries beyond its own news, with relay:
        the observations ``(s, r, k, j)`` and the records ``(r, k, j, sent, state,
        terminated)`` that sender k first learned in the previous step."""
        empty = np.zeros(0, dtype=np.int64)
        if not self.relay or step < 1:
            return (empty,) * 4, (empty, empty, empty, empty, empty, np.zeros(0, bool))
        got = self.news.get(step - 1, [])
        s, r, k, j = (np.concatenate([g[n] for g in got]) if got else empty for n in range(4))
        rr, kk, jj = np.nonzero(self.rec_learned == step - 1)
        recs = (rr, kk, jj, self.rec_step[rr, kk, jj], self.rec_state[rr, kk, jj],
                self.rec_term[rr, kk, jj])
        return (s, r, k, j), recs

    # -- the messages of a step --------------------------------------------------------------
    def exchange(self, k: int, cells: np.ndarray, readings: np.ndarray, scanned: np.ndarray,
                 shot: np.ndarray, committed: np.ndarray, delivered: np.ndarray,
                 delay: int = 0) -> np.ndarray:
        """Step ``k``'s news, all ``(R, N)`` (``delivered``: ``(R, sender, receiver)``, as
        the radio decided): every UAV that scanned sends its observation, its committed
        next state and whether it was shot down (with relay, also what it first learned
        the step before); what reaches a receiver is applied ``delay`` steps later, its own
        observation at once. Returns how many observations each sender relayed."""
        self.observe(k, cells, readings, scanned)
        obs, recs, relayed = self.messages(k, delivered, scanned, shot, committed)
        self.pending.setdefault(k + delay, []).append((obs, recs))
        msgs = self.pending.pop(k, [])
        none = (np.zeros(0, np.int64),) * 5 + (np.zeros(0, bool),)
        self.apply(k, tuple(np.concatenate([m[0][n] for m in msgs]) for n in range(4))
                   if msgs else none[:4],
                   tuple(np.concatenate([m[1][n] for m in msgs]) for n in range(6))
                   if msgs else none)
        return relayed

    def messages(self, k: int, delivered: np.ndarray, scanned: np.ndarray, shot: np.ndarray,
                 committed: np.ndarray) -> tuple:
        """Observations ``(s, r, i, j)`` and records ``(r, i, j, sent, state, terminated)``
        that step ``k``'s messages bring to their receivers, and the relayed counts."""
        (rs, rr, rk, rj), (qr, qk, qj, qsent, qstate, qterm) = self.relayed(k)
        relayed = np.zeros(scanned.shape, dtype=np.int64)
        carried = scanned[rr, rk]  # what a sender of this step relays
        np.add.at(relayed, (rr[carried], rk[carried]), 1)
        sr, sk = np.nonzero(scanned)  # senders: every UAV that scanned, shot down or not
        os_ = np.concatenate([np.full(sr.size, k), rs])  # each sender's own, then relayed
        or_, ok_, oj = np.concatenate([sr, rr]), np.concatenate([sk, rk]), np.concatenate([sk, rj])
        e, i = np.nonzero(delivered[or_, ok_])
        obs = (os_[e], or_[e], i, oj[e])
        cr, ck, cj = np.concatenate([sr, qr]), np.concatenate([sk, qk]), np.concatenate([sk, qj])
        csent = np.concatenate([np.full(sr.size, k), qsent])
        cstate = np.concatenate([committed[sr, sk], qstate])
        cterm = np.concatenate([shot[sr, sk], qterm])
        e, i = np.nonzero(delivered[cr, ck])
        return obs, (cr[e], i, cj[e], csent[e], cstate[e], cterm[e]), relayed

    # -- reading ---------------------------------------------------------------------------
    def local_uncertainty(self, alive: np.ndarray) -> np.ndarray:
        """Mean over live UAVs of U on their own maps, per run (NaN with none alive)."""
        u = uncertainty(self.maps.certainty).reshape(self.R, self.N)
        n = alive.sum(axis=1)
        return np.where(n > 0, (u * alive).sum(axis=1) / np.maximum(n, 1), np.nan)

    def maps_of(self, run: int, uav: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """UAV ``uav``'s own P, chi, zeta in run ``run``."""
        k = run * self.N + uav
        m = self.maps
        return m.target_probability[k], m.certainty[k], m.confirmed[k]
