"""Command service: COMMAND_LONG/COMMAND_INT with COMMAND_ACK, modes, arming rules."""

from __future__ import annotations

import math

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot.services.command import COMMANDS
from fake_autopilot.testing import NAN, fly_up

C = mav


@pytest.mark.parametrize("as_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
def test_a_command_without_a_handler_is_unsupported_and_counted(ground, make_vehicle, as_int):
    v = make_vehicle()
    send = ground.command_int if as_int else ground.command
    for n, cmd in enumerate((C.MAV_CMD_DO_SET_SERVO, 31999), start=1):  # a known MAV_CMD, then a made-up one
        assert cmd not in COMMANDS
        assert send(v.sysid, cmd).result == C.MAV_RESULT_UNSUPPORTED
        assert v.stats["cmd_unsupported"] == n


def test_arm_and_disarm_on_the_ground(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED
    assert v.armed
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == C.MAV_RESULT_ACCEPTED
    assert not v.armed


def test_px4_takeoff_while_disarmed_is_accepted_and_switches_to_takeoff_mode_on_the_ground(ground, make_vehicle,
                                                                                            swarm):
    v = make_vehicle(autopilot="px4")  # as real PX4 SITL answers (docs/conformance.md)
    assert ground.command(v.sysid, C.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7).result == C.MAV_RESULT_ACCEPTED
    assert v.mode.name == "AUTO.TAKEOFF"
    swarm.run_for(3.0)
    assert not v.armed and not v.airborne


def test_ardupilot_takeoff_while_disarmed_fails(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0)
    assert ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 4).result == C.MAV_RESULT_ACCEPTED  # GUIDED
    assert ground.command(v.sysid, C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == C.MAV_RESULT_FAILED


def test_px4_takeoff_with_nan_params_climbs_to_mis_takeoff_alt(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert ground.command(v.sysid, C.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7).result == 0
    swarm.run_for(5.0)
    assert v.airborne and abs(v.alt - 2.5) < 0.2
    assert v.mode_name == "AUTO.LOITER"


def test_disarm_in_flight_is_denied_unless_forced(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    fly_up(ground, v, 10)
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == C.MAV_RESULT_DENIED
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == C.MAV_RESULT_ACCEPTED
    swarm.run_for(5.0)
    assert not v.airborne and v.alt == 0.0


def test_px4_do_set_mode_uses_main_and_sub_modes(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    ack = ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 3)  # POSCTL
    assert ack.result == C.MAV_RESULT_ACCEPTED
    hb = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, dt=0.0)
    assert hb.custom_mode == 3 << 16 and v.mode_name == "POSCTL"
    assert ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 42).result == C.MAV_RESULT_DENIED


def test_ardupilot_do_set_mode_uses_arducopter_numbers(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    assert ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 4).result == C.MAV_RESULT_ACCEPTED
    assert v.mode_name == "GUIDED"
    hb = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, dt=0.0)
    assert hb.custom_mode == 4
    assert ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 99).result == C.MAV_RESULT_DENIED


def test_legacy_set_mode_message_changes_mode(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot")
    ground.mav.set_mode_send(v.sysid, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    assert ground.wait("HEARTBEAT", lambda m: m.custom_mode == 5 and m.get_srcComponent() == 1)
    assert v.mode_name == "LOITER"


def test_auto_mode_without_mission_is_denied(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    assert ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == C.MAV_RESULT_DENIED


def test_ardupilot_refuses_to_arm_while_settling_with_statustext(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=20.0)
    ack = ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == C.MAV_RESULT_FAILED and not v.armed
    texts = [m.text for m in ground.seen if m.get_type() == "STATUSTEXT"]
    assert any("PreArm" in t for t in texts)
    swarm.run_for(20.5)
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED


def test_force_arm_skips_the_settling_check(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=30.0)
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == C.MAV_RESULT_ACCEPTED


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_auto_disarm_about_ten_seconds_after_arming_without_takeoff(ground, make_vehicle, swarm, flavour):
    v = make_vehicle(autopilot=flavour, arm_settle_s=0.0)
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    swarm.run_for(9.0)
    assert v.armed
    swarm.run_for(1.5)
    assert not v.armed


def test_ardupilot_copter_needs_guided_for_takeoff(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0.0)
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert ground.command(v.sysid, C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == C.MAV_RESULT_FAILED
    assert ground.command(v.sysid, C.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
    assert ground.command(v.sysid, C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == 0
    swarm.run_for(6.0)
    assert v.airborne and abs(v.alt - 10) < 0.5


def test_ardupilot_copter_cannot_arm_in_auto(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0.0)
    v.set_mode(v.flavour.mode_by_name("copter", "AUTO"))
    assert ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_FAILED


@pytest.mark.parametrize("autopilot, frame, z", [
    ("px4", C.MAV_FRAME_GLOBAL_INT, 20.0 + 488.0), ("ardupilot", C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 20.0),
    ("ardupilot", C.MAV_FRAME_GLOBAL_INT, 20.0 + 488.0)])
def test_reposition_by_command_int_flies_there(ground, make_vehicle, swarm, autopilot, frame, z):
    v = make_vehicle(autopilot=autopilot, home=(47.397742, 8.545594, 488.0), arm_settle_s=0.0)
    fly_up(ground, v, 10)
    lat, lon = v.geo.to_latlon(100.0, 50.0)
    ground.drain()
    ground.mav.command_int_send(v.sysid, 1, frame, C.MAV_CMD_DO_REPOSITION, 0, 0,
                                -1, C.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, NAN, int(lat * 1e7), int(lon * 1e7), z)
    ack = ground.wait("COMMAND_ACK", lambda m: m.command == C.MAV_CMD_DO_REPOSITION, dt=0.0)
    assert ack.result == C.MAV_RESULT_ACCEPTED
    swarm.run_for(30.0)
    assert math.hypot(v.state.north - 100, v.state.east - 50) < 1.0 and abs(v.alt - 20) < 0.5


def test_px4_reads_a_reposition_altitude_as_amsl_whatever_the_frame(ground, make_vehicle, swarm):
    """As real PX4 SITL does: 30 m in the relative frame is 30 m AMSL, below a home at
    488 m, so the vehicle descends and lands there (and disarms on landing)."""
    v = make_vehicle(autopilot="px4", home=(47.397742, 8.545594, 488.0))
    fly_up(ground, v, 10)
    lat, lon = v.geo.to_latlon(20.0, 0.0)
    ground.mav.command_int_send(v.sysid, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, C.MAV_CMD_DO_REPOSITION, 0, 0,
                                -1, C.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, NAN, int(lat * 1e7), int(lon * 1e7), 30)
    ack = ground.wait("COMMAND_ACK", lambda m: m.command == C.MAV_CMD_DO_REPOSITION, dt=0.0)
    assert ack.result == C.MAV_RESULT_ACCEPTED
    swarm.run_for(30.0)
    assert not v.airborne and v.alt == 0.0 and not v.armed


def test_reposition_with_out_of_range_latitude_is_denied(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    fly_up(ground, v, 5)
    assert ground.command(v.sysid, C.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, 123.0, 8.0, 20).result == C.MAV_RESULT_DENIED


def test_change_speed_limits_cruise(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    fly_up(ground, v, 5)
    assert ground.command(v.sysid, C.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0, -1, 0).result == 0
    lat, lon = v.geo.to_latlon(300.0, 0.0)
    assert ground.command(v.sysid, C.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, 5 + v.geo.alt0).result == 0
    swarm.run_for(10.0)
    assert 2.9 <= v.state.speed <= 3.01


def test_rtl_returns_home_and_lands_a_copter(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    fly_up(ground, v, 10)
    lat, lon = v.geo.to_latlon(80.0, 0.0)
    ground.command(v.sysid, C.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, v.geo.alt0 + 10)
    swarm.run_for(20.0)
    assert ground.command(v.sysid, C.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == 0
    assert v.mode_name == "AUTO.RTL"
    swarm.run_for(120.0, dt=0.5)
    assert not v.airborne and not v.armed and math.hypot(v.state.north, v.state.east) < 1.5


def test_land_command_lands_and_disarms(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0)
    fly_up(ground, v, 8)
    assert ground.command(v.sysid, C.MAV_CMD_NAV_LAND).result == 0
    swarm.run_for(30.0, dt=0.5)
    assert not v.airborne and not v.armed


def test_flight_termination_falls_and_reports_termination_state(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    fly_up(ground, v, 10)
    assert ground.command(v.sysid, C.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == 0
    hb = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, dt=0.0)
    assert hb.system_status == C.MAV_STATE_FLIGHT_TERMINATION
    swarm.run_for(5.0)
    assert not v.airborne and v.alive


def test_plane_cannot_stop_or_turn_on_the_spot(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4", vehicle="plane")
    fly_up(ground, v, 40)
    speeds, headings = [], []
    for _ in range(100):
        swarm.step(0.1)
        speeds.append(v.state.speed)
        headings.append(v.heading_deg)
    assert min(speeds) >= v.limits.min_speed - 1e-6
    max_turn = max(abs((b - a + 180) % 360 - 180) for a, b in zip(headings, headings[1:]))
    assert max_turn <= math.degrees(v.limits.turn_rate(v.limits.min_speed)) * 0.1 + 1e-6


def test_set_position_target_global_int_moves_an_ardupilot_in_guided(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0)
    fly_up(ground, v, 10)
    lat, lon = v.geo.to_latlon(-40.0, 30.0)
    ground.mav.set_position_target_global_int_send(0, v.sysid, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                   0b110111111000, int(lat * 1e7), int(lon * 1e7), 15,
                                                   0, 0, 0, 0, 0, 0, 0, 0)
    ground.wait_all(0.2)
    swarm.run_for(20.0)
    assert math.hypot(v.state.north + 40, v.state.east - 30) < 1.0 and abs(v.alt - 15) < 0.5
    ground.mav.set_position_target_global_int_send(0, v.sysid, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                   0b110111111000, 950_000_000, 0, 15, 0, 0, 0, 0, 0, 0, 0, 0)
    ground.wait_all(0.2)
    assert v.stats["rx_invalid_field"] == 1


def test_extended_sys_state_reports_landed_state_through_a_flight(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    states = []
    ground.command(v.sysid, C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 100_000)
    ground.command(v.sysid, C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ground.command(v.sysid, C.MAV_CMD_NAV_TAKEOFF, *[NAN] * 6, v.geo.alt0 + 5)
    for _ in range(60):
        swarm.step(0.2)
        states += [m.landed_state for m in ground.drain() if m.get_type() == "EXTENDED_SYS_STATE"]
    ground.command(v.sysid, C.MAV_CMD_NAV_LAND)
    for _ in range(100):
        swarm.step(0.2)
        states += [m.landed_state for m in ground.drain() if m.get_type() == "EXTENDED_SYS_STATE"]
    seq = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    assert seq[-4:] == [C.MAV_LANDED_STATE_TAKEOFF, C.MAV_LANDED_STATE_IN_AIR,
                        C.MAV_LANDED_STATE_LANDING, C.MAV_LANDED_STATE_ON_GROUND]
