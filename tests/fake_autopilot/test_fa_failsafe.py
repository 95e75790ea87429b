"""GCS failsafe: a vehicle in guided flight whose controller falls silent leaves on its own.

The controller is the ``ground`` fixture (system 255, component 190) sending HEARTBEATs
of type MAV_TYPE_GCS by hand. Most tests count the silence in simulated time only
(``failsafe_wall_clock=False``: this ground beats between lockstep steps), so a timeout
of simulated seconds passes in a fraction of a wall second; the last ones keep the wall
clock's count on, as every vehicle has it by default.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time

import pytest

import coopsearch_dialect as cd
from coopsearch_dialect import mavlink as M
from fake_autopilot import FaultConfig, VehicleConfig
from fake_autopilot.testing import NAN, fly_up, free_udp_port

GUIDED_MODE = {"ardupilot": "GUIDED", "px4": "AUTO.LOITER"}
RTL_MODE = {"ardupilot": "RTL", "px4": "AUTO.RTL"}
FAILSAFE_TEXT = {"ardupilot": ("GCS Failsafe", M.MAV_SEVERITY_WARNING),
                 "px4": ("Failsafe activated: no datalink", M.MAV_SEVERITY_CRITICAL)}
CLI = [sys.executable, "-m", "fake_autopilot.cli"]


# -- helpers ---------------------------------------------------------------------------------
def wait_for(cond, timeout: float = 5.0, what: str = "a condition") -> None:
    """Until ``cond()`` (wall-clock deadline)."""
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.005)


def step_until(ground, cond, sim_s: float, dt: float = 0.1) -> float | None:
    """Step the ground's lockstep clock by ``dt`` until ``cond()``; the simulated time it
    first held (None if not within ``sim_s`` simulated seconds). The ground reads what
    arrives after every step, so a fast clock's telemetry cannot overflow its socket."""
    swarm = ground.swarm
    end = swarm.sim_time + sim_s
    while not cond():
        if swarm.sim_time >= end - 1e-9:
            return None
        swarm.step(dt)
        ground.drain()
    return swarm.sim_time


def fly_for(ground, sim_s: float) -> None:
    step_until(ground, lambda: False, sim_s, dt=0.5)


def beat(ground, v, mav_type: int = M.MAV_TYPE_GCS) -> float | None:
    """One heartbeat from the ground, once the vehicle has taken it in; returns the
    simulated time the failsafe last heard its controller."""
    n = v.stats["rx_msgs"]
    ground.mav.heartbeat_send(mav_type, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
    wait_for(lambda: v.stats["rx_msgs"] > n, what="the vehicle to hear the heartbeat")
    return v.failsafe.heard_sim


def fired(v) -> bool:
    return v.stats["gcs_failsafe"] > 0


def texts(ground) -> list[tuple[str, int]]:
    ground.drain()
    return [(m.text, m.severity) for m in ground.seen if m.get_type() == "STATUSTEXT"]


def param_set(ground, v, name: str, value: float) -> None:
    """PARAM_SET in the flavour's encoding; returns once the vehicle answered with the value."""
    d = v.params.defs[v.params.index[name]]
    ground.mav.param_set_send(v.sysid, 1, name.encode(), v.flavour.encode_param(value, d.type), d.type)
    assert ground.wait("PARAM_VALUE", lambda m: m.param_id == name, dt=0.0) is not None
    assert v.params.get(name) == value


def in_guided_flight(make_vehicle, ground, swarm, autopilot: str, **kw):
    """A vehicle hovering at 10 m in its guided mode, no controller heard yet."""
    kw.setdefault("failsafe_wall_clock", False)
    v = make_vehicle(autopilot=autopilot, arm_settle_s=0.0, **kw)
    fly_up(ground, v, 10)
    assert step_until(ground, lambda: v.mode_name == GUIDED_MODE[autopilot], 10.0) is not None
    return v


# -- the failsafe acts -----------------------------------------------------------------------
@pytest.mark.parametrize("autopilot, params, timeout", [
    ("ardupilot", {}, 10.0),
    ("px4", {}, 10.0),
    ("ardupilot", {"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": 4.0}, 4.0),
    ("px4", {"NAV_DLL_ACT": 2, "COM_DL_LOS_T": 15}, 15.0),
], ids=["ardupilot-default", "px4-default", "ardupilot-4s", "px4-15s"])
def test_silence_for_the_timeout_in_guided_flight_returns_home(ground, make_vehicle, swarm, autopilot, params,
                                                                timeout):
    v = in_guided_flight(make_vehicle, ground, swarm, autopilot, params=params)
    lat, lon = v.geo.to_latlon(60.0, 0.0)
    assert ground.command(v.sysid, M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, v.geo.alt0 + 10).result == 0
    t0 = beat(ground, v)
    t = step_until(ground, lambda: fired(v), timeout + 5.0)
    assert t is not None, "no failsafe"
    assert timeout <= t - t0 <= timeout + 0.25  # not a moment before the timeout
    assert v.mode_name == RTL_MODE[autopilot]
    wait_for(lambda: FAILSAFE_TEXT[autopilot] in texts(ground), what="the failsafe's STATUSTEXT")
    assert step_until(ground, lambda: not v.armed, 200.0, dt=0.5) is not None  # home, landed, disarmed
    assert math.hypot(v.state.north, v.state.east) < 1.5


@pytest.mark.parametrize("autopilot, name, value, mode", [
    ("ardupilot", "FS_GCS_ENABLE", 5, "LAND"),
    ("ardupilot", "FS_GCS_ENABLE", 3, "RTL"),  # SmartRTL is not simulated: RTL, ArduCopter's fallback
    ("px4", "NAV_DLL_ACT", 3, "AUTO.LAND"),
    ("px4", "NAV_DLL_ACT", 5, "AUTO.RTL"),  # termination is not simulated: return
])
def test_the_action_parameter_set_in_flight_chooses_the_mode(ground, make_vehicle, swarm, autopilot, name, value,
                                                              mode):
    v = in_guided_flight(make_vehicle, ground, swarm, autopilot)
    param_set(ground, v, name, value)
    beat(ground, v)
    assert step_until(ground, lambda: fired(v), 11.0) is not None
    assert v.mode_name == mode
    if mode.endswith("LAND"):
        assert step_until(ground, lambda: not v.armed, 60.0, dt=0.5) is not None
        assert math.hypot(v.state.north, v.state.east) < 1.0  # landed where it was


def test_px4_hold_stops_where_the_silence_caught_it(ground, make_vehicle, swarm):
    v = in_guided_flight(make_vehicle, ground, swarm, "px4", params={"NAV_DLL_ACT": 1})
    lat, lon = v.geo.to_latlon(400.0, 0.0)
    assert ground.command(v.sysid, M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, v.geo.alt0 + 10).result == 0
    beat(ground, v)
    assert step_until(ground, lambda: fired(v), 11.0) is not None
    caught = (v.state.north, v.state.east)
    assert v.mode_name == "AUTO.LOITER" and 30.0 < caught[0] < 200.0  # on its way, far from the target
    fly_for(ground, 30.0)
    assert v.mode_name == "AUTO.LOITER" and v.airborne
    assert math.hypot(v.state.north - caught[0], v.state.east - caught[1]) < 1.0
    wait_for(lambda: FAILSAFE_TEXT["px4"] in texts(ground), what="the failsafe's STATUSTEXT")


def test_it_stays_in_its_mode_when_heartbeats_resume_until_the_controller_commands(ground, make_vehicle, swarm):
    v = in_guided_flight(make_vehicle, ground, swarm, "ardupilot")
    beat(ground, v)
    assert step_until(ground, lambda: fired(v), 11.0) is not None and v.mode_name == "RTL"
    beat(ground, v)  # the controller is back: the failsafe clears, the mode stays
    wait_for(lambda: ("GCS Failsafe Cleared", M.MAV_SEVERITY_WARNING) in texts(ground), what="the cleared text")
    for _ in range(5):
        fly_for(ground, 1.0)
        beat(ground, v)
        assert v.mode_name == "RTL"
    assert ground.command(v.sysid, M.MAV_CMD_DO_SET_MODE, 1, 4).result == M.MAV_RESULT_ACCEPTED  # GUIDED
    assert v.mode_name == "GUIDED" and v.airborne
    t0 = beat(ground, v)  # and a second silence is a second failsafe
    t = step_until(ground, lambda: v.stats["gcs_failsafe"] == 2, 11.0)
    assert t is not None and t - t0 >= 10.0 and v.mode_name == "RTL"


# -- the failsafe keeps still ----------------------------------------------------------------
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_no_failsafe_before_a_controller_was_heard(ground, make_vehicle, swarm, autopilot):
    v = in_guided_flight(make_vehicle, ground, swarm, autopilot)
    assert step_until(ground, lambda: fired(v), 60.0, dt=0.5) is None
    assert v.mode_name == GUIDED_MODE[autopilot] and v.failsafe.heard_sim is None


@pytest.mark.parametrize("autopilot, name", [("ardupilot", "FS_GCS_ENABLE"), ("px4", "NAV_DLL_ACT")])
def test_no_failsafe_when_disabled_by_its_parameter(ground, make_vehicle, swarm, autopilot, name):
    v = in_guided_flight(make_vehicle, ground, swarm, autopilot)
    param_set(ground, v, name, 0)
    beat(ground, v)
    assert step_until(ground, lambda: fired(v), 40.0, dt=0.5) is None
    assert v.mode_name == GUIDED_MODE[autopilot]
    assert FAILSAFE_TEXT[autopilot] not in texts(ground)


@pytest.mark.parametrize("autopilot, stay_armed", [("ardupilot", {"DISARM_DELAY": 0}),
                                                   ("px4", {"COM_DISARM_PRFLT": -1})])
@pytest.mark.parametrize("armed", [False, True], ids=["disarmed", "armed"])
def test_no_failsafe_on_the_ground(ground, make_vehicle, swarm, autopilot, stay_armed, armed):
    v = make_vehicle(autopilot=autopilot, arm_settle_s=0.0, failsafe_wall_clock=False, params=stay_armed)
    if autopilot == "ardupilot":
        assert ground.command(v.sysid, M.MAV_CMD_DO_SET_MODE, 1, 4).result == 0  # GUIDED
    if armed:
        assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    beat(ground, v)
    assert step_until(ground, lambda: fired(v), 40.0, dt=0.5) is None
    assert v.mode_name == GUIDED_MODE[autopilot] and v.armed == armed and not v.airborne


@pytest.mark.parametrize("command, mode", [(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, "RTL"), (M.MAV_CMD_NAV_LAND, "LAND")])
def test_no_failsafe_in_rtl_or_land(ground, make_vehicle, swarm, command, mode):
    v = in_guided_flight(make_vehicle, ground, swarm, "ardupilot")
    beat(ground, v)
    assert ground.command(v.sysid, command).result == 0
    assert step_until(ground, lambda: fired(v) or not v.armed, 120.0, dt=0.5) is not None
    assert not fired(v) and not v.armed  # flown down in the mode it was given, no failsafe on the way
    assert ("GCS Failsafe", M.MAV_SEVERITY_WARNING) not in texts(ground)


@pytest.mark.parametrize("autopilot, params, mav_type, counts", [
    ("ardupilot", {"SYSID_MYGCS": 250}, M.MAV_TYPE_GCS, False),  # ArduPilot hears SYSID_MYGCS only ...
    ("ardupilot", {}, M.MAV_TYPE_ONBOARD_CONTROLLER, True),  # ... whatever the type
    ("px4", {}, M.MAV_TYPE_ONBOARD_CONTROLLER, False),  # PX4 hears MAV_TYPE_GCS only
], ids=["ardupilot-other-gcs-sysid", "ardupilot-any-type", "px4-not-a-gcs"])
def test_which_heartbeats_count_as_the_controller(ground, make_vehicle, swarm, autopilot, params, mav_type, counts):
    v = in_guided_flight(make_vehicle, ground, swarm, autopilot, params=params)
    beat(ground, v, mav_type)
    assert (v.failsafe.heard_sim is not None) == counts
    assert (step_until(ground, lambda: fired(v), 15.0) is not None) == counts


def test_an_outage_shorter_than_the_timeout_is_waited_out_a_longer_one_is_not(ground, make_vehicle, swarm):
    """The controller beats every simulated second; the link drops everything for 7 s, then
    for 12 s (simulated time, both directions)."""
    v = in_guided_flight(make_vehicle, ground, swarm, "ardupilot",
                         faults=FaultConfig(outages=((30.0, 37.0), (60.0, 72.0))))
    assert swarm.sim_time < 29.0
    fired_at = None
    while swarm.sim_time < 80.0 and fired_at is None:
        n = v.stats["rx_datagrams"]  # counted whether the outage swallows it or not
        ground.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        wait_for(lambda: v.stats["rx_datagrams"] > n, what="the heartbeat to reach the vehicle's socket")
        fired_at = step_until(ground, lambda: fired(v), 1.0)
    assert v.link.stats["rx_dropped_outage"] >= 12  # the beats the outages swallowed
    assert fired_at is not None and 69.0 <= fired_at <= 71.5  # 10 s after the last beat before 60 s
    assert v.mode_name == "RTL"


# -- the wall clock's count (the default) ----------------------------------------------------
@pytest.mark.parametrize("wall_clock", [True, False], ids=["wall-clock", "simulated-only"])
def test_a_fast_clock_does_not_outrun_a_controller_beating_in_wall_time(ground, make_vehicle, swarm, wall_clock):
    """A controller beats once per wall second; a fast clock flies 25 s between two beats.
    Counting the silence in simulated time alone would call that controller gone."""
    v = in_guided_flight(make_vehicle, ground, swarm, "ardupilot", failsafe_wall_clock=wall_clock)
    for _ in range(4):
        beat(ground, v)
        w0 = time.monotonic()
        swarm.run_for(25.0)
        assert time.monotonic() - w0 < 5.0  # far less wall time than the timeout
    assert fired(v) == (not wall_clock)
    assert v.mode_name == ("GUIDED" if wall_clock else "RTL")


def test_with_the_wall_clock_count_the_silence_must_last_in_wall_time_too(ground, make_vehicle, swarm):
    v = in_guided_flight(make_vehicle, ground, swarm, "ardupilot", failsafe_wall_clock=True,
                         params={"FS_GCS_TIMEOUT": 2.0})
    beat(ground, v)
    w0 = v.failsafe.heard_wall
    swarm.run_for(20.0)  # ten timeouts of simulated time ...
    assert time.monotonic() - w0 < 2.0 and not fired(v)  # ... in less than one of wall time
    end = time.monotonic() + 6.0
    while not fired(v):  # the clock at about real time until the failsafe acts
        assert time.monotonic() < end, "no failsafe after the timeout of wall time"
        swarm.step(0.05)
        time.sleep(0.02)
    assert time.monotonic() - w0 >= 2.0 and v.mode_name == "RTL"


# -- parameters ------------------------------------------------------------------------------
@pytest.mark.parametrize("autopilot, defaults", [
    ("ardupilot", {"FS_GCS_ENABLE": 1.0, "FS_GCS_TIMEOUT": 10.0}),
    ("px4", {"NAV_DLL_ACT": 2.0, "COM_DL_LOS_T": 10.0}),
])
def test_defaults_rtl_after_ten_seconds_read_through_the_param_protocol(ground, make_vehicle, autopilot, defaults):
    v = make_vehicle(autopilot=autopilot)
    for name, value in defaults.items():
        ground.mav.param_request_read_send(v.sysid, 1, name.encode(), -1)
        pv = ground.wait("PARAM_VALUE", lambda m: m.param_id == name, dt=0.0)
        assert pv is not None and v.flavour.decode_param(pv.param_value, pv.param_type) == value


def test_initial_parameter_values_are_checked(swarm):
    endpoint = f"udpout:127.0.0.1:{free_udp_port()}"
    for bad in ({"NO_SUCH_PARAM": 1}, {"NAV_DLL_ACT": 9}, {"NAV_DLL_ACT": 1.5}, {"COM_DL_LOS_T": math.nan},
                {"MAV_SYS_ID": 3}):
        with pytest.raises(ValueError):
            swarm.add(VehicleConfig(autopilot="px4", endpoint=endpoint, params=bad))
    assert len(swarm) == 0


def test_initial_parameter_values_act_as_a_param_set_would(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", params={"WPNAV_SPEED": 750.0, "SR0_POSITION": 2})
    assert v.limits.cruise_speed == 7.5  # the simulation uses it
    assert ground.wait("GLOBAL_POSITION_INT", timeout=3.0, dt=0.1) is not None  # the stream it asks for


@pytest.mark.parametrize("args, needle", [
    (["--param", "NO_SUCH_PARAM=1"], "unknown parameter"),
    (["--autopilot", "ardupilot", "--param", "FS_GCS_ENABLE=often"], "not a number"),
    (["--autopilot", "px4", "--param", "COM_DL_LOS_T=1"], "COM_DL_LOS_T must be in [5, 300]"),
    (["--autopilot", "px4", "--param", "NAV_DLL_ACT=1.5"], "integer"),
    (["--autopilot", "px4", "--param", "NAV_DLL_ACT"], "NAME=VALUE"),
    (["--autopilot", "px4", "--param", "FS_GCS_ENABLE=0"], "unknown parameter"),  # ArduPilot's
])
def test_cli_bad_param_exits_2_with_one_line(args, needle):
    r = subprocess.run(CLI + args, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fake-autopilot: error:") and needle in lines[0]


def test_cli_param_sets_initial_values():
    port = free_udp_port()
    g = cd.connect(f"udpin:127.0.0.1:{port}")
    proc = subprocess.Popen(CLI + ["--autopilot", "ardupilot", "--connect", f"udpout:127.0.0.1:{port}", "--quiet",
                                   "--param", "FS_GCS_TIMEOUT=25", "--param", "FS_GCS_ENABLE=5"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert g.recv_match(type="HEARTBEAT", blocking=True, timeout=10) is not None
        got = {}
        for name in ("FS_GCS_TIMEOUT", "FS_GCS_ENABLE"):
            g.mav.param_request_read_send(1, 1, name.encode(), -1)
            pv = g.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
            assert pv is not None
            got[pv.param_id] = pv.param_value
        assert got == {"FS_GCS_TIMEOUT": 25.0, "FS_GCS_ENABLE": 5.0}
    finally:
        proc.terminate()
        proc.communicate(timeout=10)
        g.close()
    assert proc.returncode == 0
