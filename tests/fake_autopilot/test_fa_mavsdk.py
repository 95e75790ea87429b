"""MAVSDK (the native ``mavsdk`` 4.x binding, in process) drives three vehicles of each flavour.

Discover, telemetry, mission_raw upload/download (and the mission plugin for PX4), arm,
start, watch the progress to the end, RTL until landed and disarmed.
"""

from __future__ import annotations

import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem as MItem, MissionPlan  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

from coopsearch_dialect import mavlink as mav  # noqa: E402
from fake_autopilot import Swarm, VehicleConfig  # noqa: E402
from fake_autopilot.testing import free_udp_port  # noqa: E402

NAN = math.nan
N = 3


def _raw_items(v, first_is_home: bool) -> list[MissionItem]:
    def it(seq, cmd, lat=0.0, lon=0.0, alt=0.0, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        return MissionItem(seq=seq, frame=frame, command=cmd, current=1 if seq == 0 else 0, autocontinue=1,
                           param1=NAN, param2=NAN, param3=NAN, param4=NAN,
                           x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=alt, mission_type=0)

    items = []
    if first_is_home:
        items.append(it(0, mav.MAV_CMD_NAV_WAYPOINT, v.geo.lat0, v.geo.lon0, 0.0, mav.MAV_FRAME_GLOBAL_INT))
    items.append(it(len(items), mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 10.0))
    for n, e in ((40.0, 0.0), (40.0, 40.0)):
        lat, lon = v.geo.to_latlon(n, e)
        items.append(it(len(items), mav.MAV_CMD_NAV_WAYPOINT, lat, lon, 12.0))
    return items


def _wait(pred, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what() if callable(what) else what}")


@pytest.fixture
def rig(request):
    """``N`` vehicles of one flavour free-running at 5x, and a MAVSDK instance on their ports."""
    flavour = request.param
    base = free_udp_port()
    swarm = Swarm(lockstep=False, speedup=5.0)
    m = None
    try:
        for i in range(N):
            swarm.add(VehicleConfig(sysid=i + 1, autopilot=flavour, endpoint=f"udpout:127.0.0.1:{base + i}",
                                    arm_settle_s=1.0, home=(47.397742, 8.545594 + 0.001 * i, 488.0)))
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        for i in range(N):
            m.add_any_connection(f"udpin://127.0.0.1:{base + i}")
        swarm.start()
        yield flavour, swarm, m
    finally:
        if m is not None:
            m.destroy()
        swarm.stop()


@pytest.mark.slow
@pytest.mark.parametrize("rig", ["px4", "ardupilot"], indirect=True)
def test_mavsdk_flies_three_vehicles(rig):
    flavour, swarm, m = rig
    _wait(lambda: len([s for s in m.get_systems() if s.is_connected() and s.has_autopilot()]) == N, 15,
          "three connected autopilots")
    systems = {s.get_system_id(): s for s in m.get_systems()}
    assert sorted(systems) == [1, 2, 3]
    # one plugin object per system for the whole test: MAVSDK keeps progress per plugin instance
    plugins = {i: (Telemetry(s), Action(s), MissionRaw(s)) for i, s in systems.items()}
    for sysid, system in systems.items():
        v = swarm.vehicle(sysid)
        tel, act, raw = plugins[sysid]
        if flavour == "ardupilot":
            tel.set_rate_position(5.0)  # ArduPilot streams nothing until asked
        _wait(lambda: abs(tel.position().longitude_deg - v.lon) < 1e-6, 10, "position telemetry")
        if sysid == 1:  # a fence through mission_raw (before the mission: MAVSDK's
            # progress total follows the last plan downloaded, of any type)
            fence = [MissionItem(seq=i, frame=mav.MAV_FRAME_GLOBAL_INT,
                                 command=mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, current=0,
                                 autocontinue=0, param1=4, param2=NAN, param3=NAN, param4=NAN,
                                 x=int(lat * 1e7), y=int(lon * 1e7), z=0.0, mission_type=mav.MAV_MISSION_TYPE_FENCE)
                     for i, (lat, lon) in enumerate(v.geo.to_latlon(n, e) for n, e in
                                                    ((-300, -300), (-300, 300), (300, 300), (300, -300)))]
            raw.upload_geofence(fence)
            assert len(v.mission.plan(mav.MAV_MISSION_TYPE_FENCE)) == 4
            assert len(raw.download_geofence()) == 4
        # mission_raw round trip
        items = _raw_items(v, first_is_home=flavour == "ardupilot")
        raw.upload_mission(items)
        got = raw.download_mission()
        assert [(g.command, g.x, g.y) for g in got[1:]] == [(i.command, i.x, i.y) for i in items[1:]]
        if flavour == "px4":
            # the mission plugin (PX4 only: it ignores ArduPilot's item-0-is-home)
            mission = Mission(system)
            plan = MissionPlan([MItem(latitude_deg=v.lat + 0.0003, longitude_deg=v.lon, relative_altitude_m=10.0,
                                      speed_m_s=5.0, is_fly_through=True, gimbal_pitch_deg=NAN, gimbal_yaw_deg=NAN,
                                      camera_action=MItem.CameraAction.NONE, loiter_time_s=NAN,
                                      camera_photo_interval_s=NAN, acceptance_radius_m=2.0, yaw_deg=NAN,
                                      camera_photo_distance_m=NAN, vehicle_action=MItem.VehicleAction.NONE)])
            mission.upload_mission(plan)
            down = mission.download_mission()
            assert len(down.mission_items) == 1
            assert abs(down.mission_items[0].latitude_deg - (v.lat + 0.0003)) < 1e-6
            raw.upload_mission(items)  # back to the raw mission for the flight
        _wait(lambda: v.sim_time > v.settle_s, 10, "settling")
        act.arm()
        raw.start_mission()
    for sysid in systems:
        v, raw = swarm.vehicle(sysid), plugins[sysid][2]
        _wait(lambda: raw.is_mission_finished(), 40,
              lambda: f"mission {sysid} finished: {v.snapshot()} {raw.mission_progress()} {dict(v.stats)}")
        assert v.airborne
        p = raw.mission_progress()
        assert p.current == p.total
    for sysid in systems:
        plugins[sysid][1].return_to_launch()
    for sysid in systems:
        v, tel = swarm.vehicle(sysid), plugins[sysid][0]
        _wait(lambda: not v.armed, 60, f"vehicle {sysid} landed and disarmed after RTL")
        assert math.hypot(v.state.north, v.state.east) < 2.0
        _wait(lambda: not tel.armed(), 10, "MAVSDK sees it disarmed")
    # a killed vehicle falls silent: MAVSDK reports the disconnect about 3 s later
    swarm.vehicle(3).kill("test")
    t0 = time.monotonic()
    _wait(lambda: not systems[3].is_connected(), 10, "MAVSDK to notice the dead vehicle")
    assert 2.0 <= time.monotonic() - t0 <= 6.0
    assert systems[1].is_connected() and systems[2].is_connected()
