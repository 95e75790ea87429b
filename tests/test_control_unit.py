"""The search loop (SearchController with its strict and free-running schedulers) against a
real SearchSession and a fake link whose vehicles fly each waypoint on a fake clock."""

import numpy as np
import pytest
from ground_fakes import FakeTeamLink, FakeVehicle

from coopsearch_dialect import mavlink
from mission_ctrl.control import ControlConfig, SearchController
from mission_ctrl.geo import GeoGrid
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.planner import PlannerParams
from mission_ctrl.search.session import SearchSession

GEO = GeoGrid(47.0, 8.0, 40.0, 20, 20, altitude=30.0)
START = 100.0  # the fake clock's reading when a flight begins
CHECKERBOARD = {(x, y) for x in range(20) for y in range(20) if (x + y) % 2 == 0}


class SpySession(SearchSession):
    """A SearchSession that records its decisions (and, with ``decide_cost``, lets each
    free-running decision take that long on the link's clock)."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.link = None
        self.decisions = []  # (waypoints sent before it, decided (1, N))
        self.one = {}  # vehicle -> states decided by decide_one, in order
        self.decide_cost = 0.0

    def decide(self, keys):
        d = super().decide(keys)
        self.decisions.append((len(self.link.waypoints), d.copy()))
        return d

    def decide_one(self, vehicle, step, keys, run=0):
        s = super().decide_one(vehicle, step, keys, run)
        self.one.setdefault(vehicle, []).append(s)
        self.link.clock.advance(self.decide_cost)
        return s


class Flight:
    def __init__(self, vehicles, T_f, strict=True, step_timeout=60.0, seed=3, targets=()):
        self.sysids = [v.sysid for v in vehicles]
        N = len(vehicles)
        self.link = FakeTeamLink(GEO, vehicles, targets=targets)
        assert self.link.clock() == START
        self.session = SpySession(make_grid(20, 20), PlannerParams(), np.zeros(400), N)
        self.session.link = self.link
        self.initial = [self.session.committed_state(i) for i in range(N)]
        keys = np.random.default_rng(seed).random((T_f, N, 3))
        self.cfg = ControlConfig(strict=strict, slow_search_telemetry=False,
                                 step_timeout=step_timeout)
        self.ctl = SearchController(self.link, GEO, self.session, self.sysids, keys, T_f, self.cfg)
        self.T_f = T_f
        self.steps = []  # (t, alive, lost sysids, clock)

    def on_step(self, t, session, report):
        assert session is self.session and report.t == t
        self.steps.append((t, report.alive, list(report.lost), self.link.clock()))

    def run(self):
        self.ctl.run(self.on_step)
        return self


def cell_of_state(state):
    x, y, _ = make_grid(20, 20).decode(state)
    return x, y


def assert_goes_to(wp, sysid, state):
    """``wp`` is a DO_REPOSITION for ``sysid`` to the centre of the cell of ``state``."""
    tx = wp.tx
    assert tx.sysid == wp.sysid == sysid
    assert tx.command == mavlink.MAV_CMD_DO_REPOSITION
    assert tx.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    x, y = cell_of_state(state)
    lat, lon = GEO.cell_center(x, y)
    assert tx.params[4] == pytest.approx(float(lat), abs=1e-12)
    assert tx.params[5] == pytest.approx(float(lon), abs=1e-12)
    assert tx.params[6] == GEO.altitude
    assert wp.cell == (x, y)


def applied_scans(f, last_step, ignored=()):
    """cell index -> (number of scans, detections) of the team's scans of steps 1..last_step
    that the link delivered, less the ``ignored`` ones (by seq)."""
    out = {}
    for _, s in f.link.delivered:
        if s.system in f.sysids and s.step <= last_step and s.seq not in ignored:
            c = s.cell_y * 20 + s.cell_x
            n, d = out.get(c, (0, 0))
            out[c] = (n + 1, d + s.detection)
    return out


def assert_maps_hold(f, scans):
    chi = f.session.maps.certainty[0]
    P = f.session.maps.target_probability[0]
    assert set(np.flatnonzero(chi > 0)) == set(scans)
    for c, (n, d) in scans.items():
        assert chi[c] == pytest.approx(1 - 0.5 ** n)
        assert (P[c] > 0.5) == (d > 0) and (P[c] < 0.5) == (d == 0)
    assert np.all(P[chi == 0] == 0.5)


# -- strict (lockstep) ----------------------------------------------------------------------
def test_strict_sends_every_live_vehicle_exactly_one_reposition_per_step_to_the_decided_cell():
    f = Flight([FakeVehicle(11), FakeVehicle(12), FakeVehicle(13)], T_f=8).run()
    N, T_f = 3, 8
    assert len(f.session.decisions) == T_f
    assert len(f.link.waypoints) == N * (T_f + 1)
    assert all(tx.done for tx in f.link.started)
    # u(0) first, to every vehicle, then one waypoint per vehicle per decision, in order
    for i, wp in enumerate(f.link.waypoints[:N]):
        assert_goes_to(wp, f.sysids[i], f.initial[i])
    for t, (sent_before, decided) in enumerate(f.session.decisions):
        assert sent_before == N * (t + 1)  # each step's waypoints all out before deciding
        for i in range(N):
            wp = f.link.waypoints[sent_before + i]
            assert wp.n == t + 2
            assert_goes_to(wp, f.sysids[i], int(decided[0, i]))
    for s in f.sysids:
        assert [w.n for w in f.link.waypoints_of(s)] == list(range(1, T_f + 2))


def test_strict_scans_become_the_sessions_maps():
    f = Flight([FakeVehicle(11), FakeVehicle(12, travel=1.5)], T_f=10,
               targets=CHECKERBOARD).run()
    scans = applied_scans(f, last_step=10)  # the scan of step T_f + 1 is a liveness check only
    assert sum(n for n, _ in scans.values()) == 2 * 10
    assert any(d for _, d in scans.values()) and any(not d for _, d in scans.values())
    assert_maps_hold(f, scans)
    assert f.session.t == 10
    last = {w.sysid: w.cell for w in f.link.waypoints if w.n == 10}
    cells = f.session.cells()[0]
    assert [(int(c) % 20, int(c) // 20) for c in cells] == [last[11], last[12]]


def test_strict_reports_every_step_once_with_everyone_alive():
    f = Flight([FakeVehicle(11), FakeVehicle(12)], T_f=6).run()
    assert [(t, alive, lost) for t, alive, lost, _ in f.steps] == [(t, 2, []) for t in range(7)]
    assert f.ctl.lost_reasons == {} and f.ctl.late == 0 and f.ctl.ignored_scans == 0
    # a step lasts one flight of a cell (1 s) and a pump, on the fake clock
    gaps = np.diff([c for *_, c in f.steps[1:]])
    assert np.all((gaps >= 1.0) & (gaps < 1.02))


def test_strict_removes_a_silent_vehicle_with_its_links_reason():
    silent = FakeVehicle(12, scans_until=3, heartbeats=False)
    f = Flight([FakeVehicle(11), silent, FakeVehicle(13)], T_f=7).run()
    # the link calls it silent after 3 s; a lockstep search waits out the grace (6 s): a
    # shorter silence may be an outage that the world waits out too
    assert f.ctl.lost_reasons == {1: "silent for 6 s"}
    assert f.link.vehicles[12].lost == "silent for 3 s"
    assert list(f.session.alive[0]) == [True, False, True]
    # it reported steps 1..3, so it died in step 3: no scan of step 4
    assert [(t, alive, lost) for t, alive, lost, _ in f.steps] == (
        [(t, 3, []) for t in range(3)] + [(3, 2, [12])] + [(t, 2, []) for t in range(4, 8)])
    # the step waited out the silence grace: 6 s
    wait = f.steps[3][3] - f.steps[2][3]
    assert 6.0 < wait < 6.02
    # no waypoint after its death; the others got one every step
    assert [w.n for w in f.link.waypoints_of(12)] == [1, 2, 3, 4]
    assert len(f.link.waypoints_of(11)) == len(f.link.waypoints_of(13)) == 8
    marks = [m for m, _ in f.session.decisions] + [len(f.link.waypoints)]
    for t in range(7):
        sent = [w.sysid for w in f.link.waypoints[marks[t]:marks[t + 1]]]
        assert sent == ([11, 12, 13] if t < 3 else [11, 13])
    # its scans up to its death count, the others' throughout
    scans = applied_scans(f, last_step=7)
    assert_maps_hold(f, scans)


def test_strict_removes_a_terminated_vehicle_with_the_termination_as_reason():
    shot = FakeVehicle(11, scans_until=2)
    f = Flight([shot, FakeVehicle(12)], T_f=5)

    def shoot(link):
        v = link.vehicles[11]
        if len(shot.waypoints) > 2 and v.loss is None:
            v.loss = link.liveness.terminated(link.clock())

    f.link.on_pump = shoot
    f.run()
    assert f.ctl.lost_reasons == {0: "flight termination"}
    assert [alive for _, alive, _, _ in f.steps] == [2, 2, 1, 1, 1, 1]
    assert f.steps[2][2] == [11]


def test_strict_removes_a_vehicle_heard_but_without_scan_after_the_step_timeout():
    stalled = FakeVehicle(12, scans_until=3, heartbeats=True)
    f = Flight([FakeVehicle(11), stalled], T_f=6, step_timeout=5.0).run()
    assert f.link.vehicles[12].alive  # the link still hears it
    assert f.ctl.lost_reasons == {1: "no scan of step 4 within 5 s"}
    assert list(f.session.alive[0]) == [True, False]
    assert [(t, alive, lost) for t, alive, lost, _ in f.steps] == (
        [(t, 2, []) for t in range(3)] + [(3, 1, [12])] + [(t, 1, []) for t in range(4, 7)])
    wait = f.steps[3][3] - f.steps[2][3]  # on the fake clock, just past the timeout
    assert 5.0 < wait < 5.02


def test_strict_last_step_deaths_are_those_without_a_final_scan():
    f = Flight([FakeVehicle(11), FakeVehicle(12, scans_until=4, heartbeats=False)], T_f=4).run()
    assert [(t, alive, lost) for t, alive, lost, _ in f.steps] == (
        [(t, 2, []) for t in range(4)] + [(4, 1, [12])])
    assert f.ctl.lost_reasons == {1: "silent for 6 s"}


def test_strict_ignores_scans_from_systems_outside_the_team():
    f = Flight([FakeVehicle(11), FakeVehicle(12)], T_f=3)
    f.link.extra.append(f.link.scan(99, 1, (5, 5)))
    f.run()
    assert f.ctl.ignored_scans == 1
    assert f.session.maps.certainty[0, 5 * 20 + 5] == 0.0


# -- free-running ---------------------------------------------------------------------------
def test_free_running_sends_the_next_waypoint_the_moment_the_scan_arrives():
    fast, slow = FakeVehicle(11, travel=0.5), FakeVehicle(12, travel=2.0)
    f = Flight([fast, slow], T_f=6, strict=False).run()
    arrivals = {(s.system, s.step): t for t, s in f.link.delivered}
    for v in (fast, slow):
        wps = v.waypoints
        assert [w.n for w in wps] == list(range(1, 7))
        for w in wps[1:]:
            assert w.at == arrivals[(v.sysid, w.n - 1)]  # sent in the pump that heard it
    # the fast one flew on without waiting: it had its 4th waypoint before the slow one's
    # first scan arrived
    assert fast.waypoints[3].at < arrivals[(12, 1)]
    assert f.ctl.late == 0 and f.ctl.ignored_scans == 0
    # every waypoint is the cell the session decided for that vehicle
    for i, v in enumerate((fast, slow)):
        assert_goes_to(v.waypoints[0], v.sysid, f.initial[i])
        for w, state in zip(v.waypoints[1:], f.session.one[i]):
            assert_goes_to(w, v.sysid, state)
    assert_maps_hold(f, applied_scans(f, last_step=6))
    assert [(t, alive) for t, alive, _, _ in f.steps] == [(t, 2) for t in range(7)]
    assert f.session.t == 6


def test_free_running_ignores_a_scan_with_a_wrong_step_and_counts_it():
    f = Flight([FakeVehicle(11), FakeVehicle(12)], T_f=4, strict=False)
    wrong = f.link.scan(11, 3, (10, 19))  # vehicle 11 is at step 0: expects 1
    f.link.extra += [wrong, f.link.scan(99, 1, (11, 19))]  # and one not in the team
    f.run()
    assert f.ctl.ignored_scans == 2
    chi = f.session.maps.certainty[0]
    assert chi[19 * 20 + 10] == 0.0 and chi[19 * 20 + 11] == 0.0
    assert [w.n for w in f.link.waypoints_of(11)] == [1, 2, 3, 4]
    assert_maps_hold(f, applied_scans(f, last_step=4, ignored={wrong.seq}))


def test_free_running_ignores_a_repeated_step():
    v = FakeVehicle(11)
    f = Flight([v, FakeVehicle(12)], T_f=4, strict=False)

    sent = []

    def repeat(link):  # once, with its second waypoint: the scan of step 1 again
        if len(v.waypoints) == 2 and not sent:
            sent.append(True)
            link.extra.append(link.scan(11, 1, v.waypoints[0].cell))

    f.link.on_pump = repeat
    f.run()
    assert f.ctl.ignored_scans == 1
    assert [w.n for w in v.waypoints] == [1, 2, 3, 4]


def test_free_running_counts_a_decision_not_ready_when_its_vehicle_arrived_as_late():
    bunched = FakeVehicle(11, scans_until=0)  # its first two scans come in one receive
    f = Flight([bunched, FakeVehicle(12)], T_f=5, strict=False)

    def deliver_two(link):
        if link.clock() >= START + 1.0 and bunched.scans_until == 0:
            cell = bunched.waypoints[0].cell
            link.extra += [link.scan(11, 1, cell), link.scan(11, 2, cell)]
            bunched.scans_until = None  # from the next waypoint on, it reports as usual

    f.link.on_pump = deliver_two
    f.run()
    # step 2 arrived with step 1, before the decision its waypoint 3 needed was made
    assert f.ctl.late == 1
    # its waypoint 2 became due only after it had reported step 2: that scan is a repeat
    assert f.ctl.ignored_scans == 1
    assert f.steps[-1][0] == 5


def test_free_running_counts_a_decision_slower_than_the_flight_as_late():
    f = Flight([FakeVehicle(11, travel=0.5), FakeVehicle(12, travel=0.5)], T_f=4, strict=False)
    f.session.decide_cost = 2.0  # every decision takes 2 s, a cell 0.5 s
    f.run()
    # each scan arrives while its vehicle's next decision is still being made, and is read
    # only after it. The scans of steps 2 and 3 are checked against decisions made in
    # flight: all late; step 1's against the one made before take-off; step 4 needs none
    assert f.ctl.late == 2 * 2


def test_free_running_counts_no_decision_late_that_was_made_within_the_flight():
    f = Flight([FakeVehicle(11, travel=0.5), FakeVehicle(12, travel=0.5)], T_f=4, strict=False)
    f.session.decide_cost = 0.4  # a decision takes 0.4 s of a cell's 0.5 s
    f.run()
    assert f.ctl.late == 0 and f.steps[-1][0] == 4


def test_free_running_removes_a_vehicle_its_link_says_lost():
    f = Flight([FakeVehicle(11), FakeVehicle(12, scans_until=2, heartbeats=False)], T_f=6,
               strict=False).run()
    assert f.ctl.lost_reasons == {1: "silent for 3 s"}
    assert list(f.session.alive[0]) == [True, False]
    assert [w.n for w in f.link.waypoints_of(12)] == [1, 2, 3]
    assert [w.n for w in f.link.waypoints_of(11)] == list(range(1, 7))
    assert [t for t, *_ in f.steps] == list(range(7))
    assert f.steps[-1][1] == 1


def test_free_running_removes_a_vehicle_heard_but_without_progress():
    f = Flight([FakeVehicle(11), FakeVehicle(12, scans_until=2)], T_f=12, strict=False,
               step_timeout=4.0).run()
    assert f.link.vehicles[12].alive
    assert f.ctl.lost_reasons == {1: "no scan after step 2 within 4 s"}
    last_progress = max(t for t, s in f.link.delivered if s.system == 12)
    # the team level waited for it up to the timeout, then went on without it
    t3 = next(c for t, _, _, c in f.steps if t == 3)
    assert last_progress + 3.99 < t3 < last_progress + 4.02
    assert [t for t, *_ in f.steps] == list(range(13))


def test_strict_ignores_a_second_scan_of_a_step_and_scans_of_steps_already_applied():
    f = Flight([FakeVehicle(11), FakeVehicle(12)], T_f=4)
    sent = []

    def on_pump(link):
        # once step 2 is applied, vehicle 11 repeats a scan of step 1 and of step 2 (say, a
        # sensor restarted with a new session), each of a cell nobody flies over
        if f.ctl.session.t == 2 and not sent:
            sent.append(True)
            link.extra += [link.scan(11, 1, (7, 7)), link.scan(11, 2, (7, 8))]

    f.link.on_pump = on_pump
    f.run()
    assert sent and f.ctl.ignored_scans == 2
    assert f.session.maps.certainty[0, 7 * 20 + 7] == 0.0
    assert f.session.maps.certainty[0, 8 * 20 + 7] == 0.0


def test_free_running_step_reports_name_the_vehicle_lost():
    f = Flight([FakeVehicle(11), FakeVehicle(12, scans_until=2, heartbeats=False)], T_f=6,
               strict=False).run()
    named = [(t, lost) for t, _, lost, _ in f.steps if lost]
    assert len(named) == 1 and named[0][1] == [12]


def test_strict_waits_out_a_silence_shorter_than_the_grace_and_the_vehicle_carries_on():
    """An outage of 4.5 s (longer than the 3 s heartbeat timeout, shorter than the 6 s
    grace): the link calls the vehicle silent, then hears it again; the search keeps it."""
    out = FakeVehicle(12, outage=(START + 2.5, START + 7.0))
    f = Flight([FakeVehicle(11), out], T_f=6).run()
    assert f.ctl.lost_reasons == {}
    assert list(f.session.alive[0]) == [True, True]
    assert [w.n for w in out.waypoints] == list(range(1, 8))
    assert [(t, alive) for t, alive, _, _ in f.steps] == [(t, 2) for t in range(7)]


def test_strict_sends_home_a_vehicle_heard_but_making_no_progress():
    f = Flight([FakeVehicle(11), FakeVehicle(12, scans_until=2)], T_f=4, step_timeout=5.0).run()
    rtl = [tx for tx in f.link.started
           if getattr(tx, "command", None) == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert [tx.sysid for tx in rtl] == [12]
    assert f.ctl.lost_reasons == {1: "no scan of step 3 within 5 s"}
