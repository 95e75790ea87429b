"""MAVSDK's QGroundControl importer (MissionRaw) accepts every .plan the project writes.

MAVSDK needs a System for its MissionRaw plugin, and a System needs a heartbeat. No vehicle
and no socket are needed: a ``raw://`` connection takes bytes from the test, so one
HEARTBEAT packed by pymavlink makes the System appear. Its autopilot type matters: MAVSDK
prepends the planned home as item 0 only for ArduPilot, as QGroundControl does.
"""

from __future__ import annotations

import json
import math

import pytest
from pl_samples import PLANS
from pymavlink.dialects.v20 import common as v20

from mission_ctrl.plans import plan_to_json, write_plan

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw, MissionRawError  # noqa: E402

pytestmark = pytest.mark.timeout(60)

AUTOPILOTS = {"px4": (v20.MAV_AUTOPILOT_PX4, mavsdk.Autopilot.PX4),
              "ardupilot": (v20.MAV_AUTOPILOT_ARDUPILOTMEGA, mavsdk.Autopilot.ARDUPILOT)}


@pytest.fixture(scope="module", params=sorted(AUTOPILOTS))
def importer(request):
    """(MissionRaw plugin, autopilot name) of a System made of one heartbeat over raw://."""
    mav_autopilot, expected = AUTOPILOTS[request.param]
    mavsdk.log_subscribe(lambda level, msg, file, line: True)  # keep MAVSDK's console quiet
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert sdk.add_any_connection("raw://") == mavsdk.ConnectionResult.SUCCESS
        sdk.subscribe_raw_bytes_to_be_sent(lambda data: None)  # nowhere to send: drop
        enc = v20.MAVLink(None, srcSystem=1, srcComponent=1)
        hb = enc.heartbeat_encode(v20.MAV_TYPE_QUADROTOR, mav_autopilot, 0, 0, v20.MAV_STATE_STANDBY)
        sdk.pass_received_raw_bytes(hb.pack(enc))
        system = sdk.first_autopilot(5.0)
        assert system is not None, "MAVSDK did not see the heartbeat"
        assert system.autopilot_type() == expected
        yield MissionRaw(system), request.param
    finally:
        sdk.destroy()
        mavsdk.log_unsubscribe()


@pytest.mark.parametrize("name", sorted(PLANS))
def test_mavsdk_imports_every_plan_with_its_items_fence_and_rally(importer, name, tmp_path):
    mission_raw, autopilot = importer
    plan = PLANS[name]
    data = mission_raw.import_qgroundcontrol_mission(str(write_plan(plan, tmp_path / f"{name}.plan")))

    expected = plan.vehicle_items(with_home=autopilot == "ardupilot")
    got = data.mission_items
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        assert (g.seq, g.command, g.autocontinue, g.mission_type) == (e.seq, e.command, e.autocontinue,
                                                                      e.mission_type)
        # MAVSDK writes the home item in MAV_FRAME_GLOBAL_INT, ours is its plain twin
        assert g.frame == (e.frame if e.seq or autopilot == "px4" else v20.MAV_FRAME_GLOBAL_INT)
        if e.is_global:
            assert abs(g.x / 1e7 - e.latitude) <= 1e-7 and abs(g.y / 1e7 - e.longitude) <= 1e-7
        assert g.z == pytest.approx(e.altitude, abs=1e-4)
        for gp, ep in zip((g.param1, g.param2, g.param3, g.param4), e.params[:4]):
            assert (math.isnan(gp) and math.isnan(ep)) or gp == pytest.approx(ep, abs=1e-6)

    fence = [it for it in plan.fence_items() if it.command != v20.MAV_CMD_NAV_FENCE_RETURN_POINT]
    assert len(data.geofence_items) == len(fence)
    for g, e in zip(data.geofence_items, fence):
        assert (g.seq, g.command, g.frame, g.mission_type) == (e.seq, e.command, e.frame, e.mission_type)
        assert (g.x, g.y) == (e.x_int(), e.y_int())
        assert g.param1 == pytest.approx(e.param1)
    rally = plan.rally_items()
    assert [(g.x, g.y, g.command, g.frame) for g in data.rally_items] == \
        [(e.x_int(), e.y_int(), e.command, e.frame) for e in rally]
    assert [g.z for g in data.rally_items] == pytest.approx([e.altitude for e in rally])


def test_mavsdk_refuses_a_plan_without_geofence_so_the_project_always_writes_one(importer):
    mission_raw, _ = importer
    obj = plan_to_json(PLANS["paper_chebyshev"])
    mission_raw.import_qgroundcontrol_mission_from_string(json.dumps(obj))  # as written: accepted
    del obj["geoFence"]
    with pytest.raises(MissionRawError):
        mission_raw.import_qgroundcontrol_mission_from_string(json.dumps(obj))
