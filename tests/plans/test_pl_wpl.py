"""QGC WPL 110 .waypoints files: round trips, ArduPilot's layout, pymavlink's reader, malformed input."""

from __future__ import annotations

import math

import pytest
from pl_samples import PLANS, assert_same_plan
from pymavlink import mavutil, mavwp

from mission_ctrl.plans import PlanFormatError, dumps_waypoints, loads_waypoints, read_waypoints, write_waypoints

ml = mavutil.mavlink


def test_waypoints_round_trip_keeps_home_and_every_item(plan, tmp_path):
    path = write_waypoints(plan, tmp_path / "v.waypoints")
    back = read_waypoints(path, vehicle_type=plan.vehicle_type, firmware_type=plan.firmware_type)
    assert_same_plan(plan, back, mission_only=True)


def test_nan_params_survive_as_nan_and_are_written_nan():
    plan = PLANS["rich_hand_made"]
    text = dumps_waypoints(plan)
    speed_line = text.splitlines()[4].split("\t")
    assert speed_line[3] == str(ml.MAV_CMD_DO_CHANGE_SPEED) and speed_line[7] == "NaN"
    back = loads_waypoints(text, "r.waypoints")
    assert math.isnan(back.items[2].param4) and back.items[2].param2 == 7.5


def test_layout_is_ardupilots_home_first_latitude_before_longitude():
    plan = PLANS["paper_chebyshev"]
    lines = dumps_waypoints(plan).splitlines()
    assert lines[0] == "QGC WPL 110"
    assert len(lines) == 1 + 1 + len(plan.items)
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    assert [int(r[0]) for r in rows] == list(range(len(rows)))
    home = rows[0]
    assert (int(home[2]), int(home[3])) == (ml.MAV_FRAME_GLOBAL, ml.MAV_CMD_NAV_WAYPOINT)
    assert (float(home[8]), float(home[9]), float(home[10])) == (plan.home.latitude, plan.home.longitude,
                                                                 plan.home.altitude)
    wp = rows[2]
    assert float(wp[8]) == plan.items[1].latitude and float(wp[9]) == plan.items[1].longitude
    assert int(wp[2]) == ml.MAV_FRAME_GLOBAL_RELATIVE_ALT and int(wp[11]) == 1


def test_pymavlink_loader_reads_every_file_written(plan, tmp_path):
    path = write_waypoints(plan, tmp_path / "v.waypoints")
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    assert n == len(plan.items) + 1
    home = loader.wp(0)
    assert abs(home.x - plan.home.latitude) <= 1e-7 and abs(home.y - plan.home.longitude) <= 1e-7
    for it in plan.items:
        w = loader.wp(it.seq)
        assert (w.seq, w.frame, w.command, w.autocontinue) == (it.seq, it.frame, it.command, it.autocontinue)
        assert abs(w.x - it.latitude) <= 1e-7 and abs(w.y - it.longitude) <= 1e-7
        assert w.z == pytest.approx(it.altitude, abs=1e-6)
        assert (math.isnan(w.param4) and math.isnan(it.param4)) or w.param4 == it.param4


def _edit_line(text: str, line_no: int, col: int | None, value: str | None) -> str:
    lines = text.splitlines()
    cols = lines[line_no - 1].split("\t")
    if col is None:
        cols = cols[:-1]
    else:
        cols[col] = value
    lines[line_no - 1] = "\t".join(cols)
    return "\n".join(lines) + "\n"


GOOD = dumps_waypoints(PLANS["paper_chebyshev"])

MALFORMED = {
    "wrong_header": (GOOD.replace("QGC WPL 110", "QGC WPL 120", 1), "line 1", "is not 'QGC WPL 110'"),
    "empty": ("", "line 1", "empty file"),
    "header_only": ("QGC WPL 110\n", "line 2", "no home item"),
    "eleven_columns": (_edit_line(GOOD, 4, None, None), "line 4", "expected 12 tab-separated columns, found 11"),
    "spaces_not_tabs": (GOOD.replace("\t", " "), "line 2", "found 1"),
    "index_out_of_order": (_edit_line(GOOD, 5, 0, "7"), "line 5", "INDEX 7 out of order, expected 3"),
    "latitude_out_of_range": (_edit_line(GOOD, 4, 8, "-91.5"), "line 4", "latitude -91.5 out of range"),
    "longitude_out_of_range": (_edit_line(GOOD, 6, 9, "200.0"), "line 6", "longitude 200.0 out of range"),
    "home_latitude_out_of_range": (_edit_line(GOOD, 2, 8, "90.01"), "line 2", "latitude 90.01"),
    "unknown_frame": (_edit_line(GOOD, 3, 2, "42"), "line 3", "unknown frame 42"),
    "unknown_command": (_edit_line(GOOD, 3, 3, "31999"), "line 3", "unknown command 31999"),
    "frame_not_an_integer": (_edit_line(GOOD, 3, 2, "3.5"), "line 3", "COORD_FRAME '3.5' is not an integer"),
    "param_not_a_number": (_edit_line(GOOD, 4, 5, "fast"), "line 4", "PARAM2 'fast' is not a number"),
    "waypoint_in_mission_frame": (_edit_line(GOOD, 4, 2, str(ml.MAV_FRAME_MISSION)), "line 4",
                                  "MAV_CMD_NAV_WAYPOINT needs a global frame"),
    "current_not_a_flag": (_edit_line(GOOD, 4, 1, "2"), "line 4", "current must be 0 or 1"),
    "home_in_mission_frame": (_edit_line(GOOD, 2, 2, str(ml.MAV_FRAME_MISSION)), "line 2",
                              "home item must have a global frame"),
    "blank_line_inside": (GOOD.replace("\n", "\n\n", 1), "line 2", "found 1"),
    "infinite_altitude": (_edit_line(GOOD, 4, 10, "inf"), "line 4", "ALT 'inf' is not a finite number"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_waypoints_raise_one_error_naming_file_line_and_problem(case, tmp_path):
    text, where, problem = MALFORMED[case]
    path = tmp_path / f"{case}.waypoints"
    path.write_text(text)
    with pytest.raises(PlanFormatError) as err:
        read_waypoints(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {where}: "), msg
    assert problem in msg, msg


def test_crlf_line_endings_and_trailing_blank_lines_read_the_same():
    text = GOOD.replace("\n", "\r\n") + "\r\n\r\n"
    assert_same_plan(loads_waypoints(text, "crlf.waypoints"), PLANS["paper_chebyshev"], mission_only=True)


def test_read_mission_file_tells_plan_and_waypoints_apart_by_suffix(tmp_path):
    from mission_ctrl.plans import read_mission_file, write_plan
    plan = PLANS["euclidean_exact"]
    a = read_mission_file(write_plan(plan, tmp_path / "a.plan"))
    b = read_mission_file(write_waypoints(plan, tmp_path / "b.waypoints"), firmware_type=plan.firmware_type)
    assert_same_plan(plan, a)
    assert_same_plan(plan, b, mission_only=True)
    assert b.firmware_type == plan.firmware_type == ml.MAV_AUTOPILOT_PX4
    (tmp_path / "c.kml").write_text("<kml/>")
    with pytest.raises(PlanFormatError, match=r"c.kml: unknown suffix '.kml'"):
        read_mission_file(tmp_path / "c.kml")
