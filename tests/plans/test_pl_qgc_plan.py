"""QGroundControl .plan files: round trips, QGroundControl's layout, the schema, malformed input."""

from __future__ import annotations

import copy
import json
import math

import jsonschema
import pytest
from pl_samples import PLANS, assert_same_plan
from pymavlink import mavutil

from mission_ctrl.plans import (PlanFormatError, dumps_plan, loads_plan, plan_schema, plan_to_json,
                                read_plan, write_plan)

ml = mavutil.mavlink


def validator() -> jsonschema.Draft202012Validator:
    schema = plan_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_plan_file_round_trip_keeps_items_home_fence_and_rally(plan, tmp_path):
    path = write_plan(plan, tmp_path / "v.plan")
    back = read_plan(path)
    assert_same_plan(plan, back)


def test_nan_params_are_written_as_null_and_read_back_as_nan(tmp_path):
    plan = PLANS["rich_hand_made"]
    obj = json.loads(write_plan(plan, tmp_path / "r.plan").read_text())
    speed = next(i for i in obj["mission"]["items"] if i["command"] == ml.MAV_CMD_DO_CHANGE_SPEED)
    assert speed["params"][3] is None
    takeoff = obj["mission"]["items"][0]
    assert takeoff["command"] == ml.MAV_CMD_NAV_TAKEOFF and takeoff["params"][3] is None
    back = read_plan(tmp_path / "r.plan")
    assert math.isnan(back.items[2].param4) and math.isnan(back.items[0].param4)
    assert back.items[2].param2 == 7.5


def test_layout_is_what_qgroundcontrol_writes():
    obj = plan_to_json(PLANS["paper_chebyshev"])
    assert (obj["fileType"], obj["version"], obj["groundStation"]) == ("Plan", 1, "QGroundControl")
    m = obj["mission"]
    assert m["version"] == 2 and m["firmwareType"] == ml.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert m["vehicleType"] == ml.MAV_TYPE_QUADROTOR and m["globalPlanAltitudeMode"] == 1
    assert len(m["plannedHomePosition"]) == 3
    items = m["items"]
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))  # home is 0
    assert all(i["type"] == "SimpleItem" and len(i["params"]) == 7 for i in items)
    wp = items[1]
    assert wp["frame"] == ml.MAV_FRAME_GLOBAL_RELATIVE_ALT and wp["AltitudeMode"] == 1
    assert wp["Altitude"] == wp["params"][6] and wp["AMSLAltAboveTerrain"] is None
    rtl = items[-1]
    assert rtl["command"] == ml.MAV_CMD_NAV_RETURN_TO_LAUNCH and rtl["frame"] == ml.MAV_FRAME_MISSION
    assert "Altitude" not in rtl and "AltitudeMode" not in rtl  # QGroundControl: no altitude, no keys
    fence = obj["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    assert [p["inclusion"] for p in fence["polygons"]] == [True, False, False, False]
    assert all(p["version"] == 1 and len(p["polygon"][0]) == 2 for p in fence["polygons"])
    assert obj["rallyPoints"] == {"version": 2, "points": []}
    # QGroundControl saves keys sorted, indented by 4
    text = dumps_plan(PLANS["paper_chebyshev"])
    assert text.startswith('{\n    "fileType": "Plan",')


def test_every_plan_written_validates_against_the_schema(plan):
    v = validator()
    errors = list(v.iter_errors(json.loads(dumps_plan(plan))))
    assert not errors, errors[0].message


@pytest.mark.parametrize("breakage", [
    lambda o: o.pop("groundStation"),
    lambda o: o["mission"]["items"][0]["params"].pop(),
    lambda o: o["mission"]["items"][1].__setitem__("params", [0, 0, 0, None, 91.0, 8.5, 50]),
    lambda o: o["mission"]["items"][1].pop("AltitudeMode"),
    lambda o: o["geoFence"]["polygons"][0]["polygon"].__setitem__(slice(1, None), []),
    lambda o: o["rallyPoints"].__setitem__("version", 1),
])
def test_schema_rejects_files_that_break_the_format(breakage):
    obj = plan_to_json(PLANS["paper_chebyshev"])
    breakage(obj)
    assert not validator().is_valid(obj)


def _broken(edit) -> str:
    obj = copy.deepcopy(plan_to_json(PLANS["paper_chebyshev"]))
    edit(obj)
    return json.dumps(obj, indent=4)


def _set(path, value):
    def edit(obj):
        *head, last = path
        for k in head:
            obj = obj[k]
        obj[last] = value
    return edit


def _drop(path):
    def edit(obj):
        *head, last = path
        for k in head:
            obj = obj[k]
        del obj[last]
    return edit


MALFORMED = {
    "bad_json": (None, "line 3", "invalid JSON"),
    "wrong_file_type": (_set(["fileType"], "Mission"), "top level", "fileType 'Mission'"),
    "wrong_file_version": (_set(["version"], 2), "top level", "version 2 is not supported"),
    "missing_ground_station": (_drop(["groundStation"]), "top level", "missing field 'groundStation'"),
    "wrong_mission_version": (_set(["mission", "version"], 1), "mission", "version 1 is not supported"),
    "wrong_fence_version": (_set(["geoFence", "version"], 3), "geoFence", "version 3"),
    "missing_firmware_type": (_drop(["mission", "firmwareType"]), "mission", "missing field 'firmwareType'"),
    "missing_items": (_drop(["mission", "items"]), "mission", "missing field 'items'"),
    "missing_command": (_drop(["mission", "items", 2, "command"]), "mission.items[2]", "missing field 'command'"),
    "missing_home": (_drop(["mission", "plannedHomePosition"]), "mission", "plannedHomePosition"),
    "six_params": (_set(["mission", "items", 1, "params"], [0, 0, 0, None, 47.3, 8.5]), "mission.items[1]",
                   "7 values"),
    "latitude_out_of_range": (_set(["mission", "items", 3, "params", 4], 123.0), "mission.items[3]",
                              "latitude 123.0 out of range"),
    "longitude_out_of_range": (_set(["mission", "items", 3, "params", 5], -181.0), "mission.items[3]",
                               "longitude -181.0 out of range"),
    "home_latitude_out_of_range": (_set(["mission", "plannedHomePosition", 0], -90.5),
                                   "mission.plannedHomePosition", "latitude -90.5"),
    "fence_vertex_out_of_range": (_set(["geoFence", "polygons", 1, "polygon", 2, 0], 95.0),
                                  "geoFence.polygons[1].polygon[2]", "latitude 95.0"),
    "unknown_frame": (_set(["mission", "items", 2, "frame"], 77), "mission.items[2]", "unknown frame 77"),
    "unknown_command": (_set(["mission", "items", 2, "command"], 54321), "mission.items[2]",
                        "unknown command 54321"),
    "command_as_string": (_set(["mission", "items", 2, "command"], "16"), "mission.items[2]",
                          "'command' must be an integer"),
    "waypoint_in_mission_frame": (_set(["mission", "items", 2, "frame"], 2), "mission.items[2]",
                                  "MAV_CMD_NAV_WAYPOINT needs a global frame"),
    "null_latitude": (_set(["mission", "items", 2, "params", 4], None), "mission.items[2]", "needs a latitude"),
    "param_as_string": (_set(["mission", "items", 2, "params", 0], "0"), "mission.items[2]",
                        "params[0] must be a number or null"),
    "complex_item": (_set(["mission", "items", 1, "type"], "ComplexItem"), "mission.items[1]",
                     "'ComplexItem' is not supported"),
    "altitude_mode_disagrees": (_set(["mission", "items", 1, "AltitudeMode"], 2), "mission.items[1]",
                                "AltitudeMode 2 does not agree with frame 3"),
    "altitude_disagrees": (_set(["mission", "items", 1, "Altitude"], 99.0), "mission.items[1]",
                           "Altitude 99.0 does not agree"),
    "auto_continue_as_int": (_set(["mission", "items", 1, "autoContinue"], 1), "mission.items[1]",
                             "'autoContinue' must be true or false"),
    "polygon_of_two": (_set(["geoFence", "polygons", 0, "polygon"], [[47.0, 8.0], [47.1, 8.1]]),
                       "geoFence.polygons[0]", "at least 3"),
    "nan_literal": (None, "", "NaN is not valid JSON"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_plan_raises_one_error_naming_file_place_and_problem(case, tmp_path):
    edit, where, problem = MALFORMED[case]
    if case == "bad_json":
        text = dumps_plan(PLANS["paper_chebyshev"]).replace('"fileType": "Plan",', '"fileType": "Plan"', 1)
    elif case == "nan_literal":
        text = _broken(lambda o: None).replace('"cruiseSpeed": 15', '"cruiseSpeed": NaN', 1)
    else:
        text = _broken(edit)
    path = tmp_path / f"{case}.plan"
    path.write_text(text)
    with pytest.raises(PlanFormatError) as err:
        read_plan(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(str(path) + ": ")
    assert where in msg and problem in msg, msg


def test_truncated_plan_is_a_value_error_pointing_at_the_end_of_the_text(tmp_path):
    path = tmp_path / "half.plan"
    text = dumps_plan(PLANS["paper_chebyshev"])[:-40]
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"half.plan: line {text.count(chr(10)) + 1} column \d+: invalid JSON"):
        read_plan(path)


def test_non_utf8_file_is_a_format_error_naming_the_file(tmp_path):
    path = tmp_path / "latin1.plan"
    path.write_bytes(dumps_plan(PLANS["paper_chebyshev"]).replace("QGroundControl", "QGr\u00f6und").encode("latin-1"))
    with pytest.raises(PlanFormatError, match="latin1.plan: byte .*: not UTF-8"):
        read_plan(path)


def test_file_without_fence_or_rally_reads_as_qgroundcontrol_does():
    obj = plan_to_json(PLANS["no_threats_flat_cells"])
    del obj["geoFence"], obj["rallyPoints"], obj["mission"]["vehicleType"]
    back = loads_plan(json.dumps(obj), "bare.plan")
    assert back.polygons == [] and back.rally_points == [] and len(back.items) == 5


def test_writing_an_invalid_plan_is_refused_and_leaves_no_file(tmp_path):
    from dataclasses import replace
    plan = copy.deepcopy(PLANS["paper_chebyshev"])
    plan.items[1] = replace(plan.items[1], latitude=100.0)
    with pytest.raises(ValueError, match="item 2: latitude 100.0"):
        write_plan(plan, tmp_path / "bad.plan")
    assert list(tmp_path.iterdir()) == []


# A plan laid out as QGroundControl 4.x saves one (hand-written for this test): a takeoff, a
# waypoint with terrain-calculated altitude (frame 0, AltitudeMode 3, so Altitude is above
# terrain and params[6] AMSL), a speed change in MAV_FRAME_MISSION, RTL, fences and a rally point.
QGC_SAVED = """{
    "fileType": "Plan",
    "geoFence": {
        "circles": [
            {"circle": {"center": [-35.3628, 149.1652], "radius": 150.5}, "inclusion": false, "version": 1}
        ],
        "polygons": [
            {"inclusion": true, "polygon": [[-35.3641, 149.1639], [-35.3641, 149.1668],
                                            [-35.3620, 149.1668], [-35.3620, 149.1639]], "version": 1}
        ],
        "version": 2
    },
    "groundStation": "QGroundControl",
    "mission": {
        "cruiseSpeed": 15,
        "firmwareType": 3,
        "globalPlanAltitudeMode": 0,
        "hoverSpeed": 5,
        "items": [
            {"AMSLAltAboveTerrain": null, "Altitude": 20, "AltitudeMode": 1, "autoContinue": true,
             "command": 22, "doJumpId": 1, "frame": 3, "params": [0, 0, 0, null, -35.3632621, 149.1652374, 20],
             "type": "SimpleItem"},
            {"AMSLAltAboveTerrain": 612.5, "Altitude": 25, "AltitudeMode": 3, "autoContinue": true,
             "command": 16, "doJumpId": 2, "frame": 0, "params": [0, 0, 0, null, -35.3625, 149.1660, 612.5],
             "type": "SimpleItem"},
            {"autoContinue": true, "command": 178, "doJumpId": 3, "frame": 2, "params": [1, 8, -1, 0, 0, 0, 0],
             "type": "SimpleItem"},
            {"autoContinue": true, "command": 20, "doJumpId": 4, "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0],
             "type": "SimpleItem"}
        ],
        "plannedHomePosition": [-35.3632621, 149.1652374, 584.09],
        "vehicleType": 2,
        "version": 2
    },
    "rallyPoints": {"points": [[-35.3630, 149.1655, 30]], "version": 2},
    "version": 1
}
"""


def test_reads_a_plan_as_qgroundcontrol_saves_it():
    plan = loads_plan(QGC_SAVED, "qgc.plan")
    assert [it.command for it in plan.items] == [ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_NAV_WAYPOINT,
                                                 ml.MAV_CMD_DO_CHANGE_SPEED, ml.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert [it.seq for it in plan.items] == [1, 2, 3, 4]
    wp = plan.items[1]
    assert (wp.frame, wp.latitude, wp.longitude, wp.altitude) == (ml.MAV_FRAME_GLOBAL, -35.3625, 149.166, 612.5)
    assert plan.items[2].param2 == 8.0
    assert (plan.firmware_type, plan.vehicle_type) == (ml.MAV_AUTOPILOT_ARDUPILOTMEGA, ml.MAV_TYPE_QUADROTOR)
    assert plan.home.altitude == 584.09
    assert plan.polygons[0].inclusion and len(plan.polygons[0].vertices) == 4
    assert plan.circles[0].radius == 150.5 and not plan.circles[0].inclusion
    assert plan.rally_points[0].altitude == 30.0
    # and written back, it reads the same
    assert_same_plan(plan, loads_plan(dumps_plan(plan), "again.plan"))
