"""Heartbeat and telemetry services, both flavours."""

from __future__ import annotations

import pytest

from coopsearch_dialect import mavlink as mav


def test_autopilot_and_sensor_components_each_send_heartbeats(ground, make_vehicle):
    v = make_vehicle(sysid=3, autopilot="px4", vehicle="copter")
    ap = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.get_srcSystem() == 3)
    payload = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == v.config.sensor_component)
    assert (ap.type, ap.autopilot) == (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4)
    assert ap.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert (payload.type, payload.autopilot) == (mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID)
    assert payload.get_srcSystem() == 3


def test_ardupilot_plane_heartbeat_uses_arduplane_mode_numbers(ground, make_vehicle):
    make_vehicle(sysid=4, autopilot="ardupilot", vehicle="plane")
    hb = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)


def test_heartbeat_is_sent_at_once_when_armed(ground, make_vehicle, swarm):
    v = make_vehicle(sysid=1)
    swarm.step(0.5)
    ground.drain()
    ground.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    hb = ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.base_mode & 128, dt=0.0)
    assert hb is not None and v.armed


def test_px4_streams_position_without_being_asked(ground, make_vehicle):
    make_vehicle(autopilot="px4")
    for t in ("GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS", "GPS_RAW_INT", "VFR_HUD",
              "EXTENDED_SYS_STATE", "HOME_POSITION", "MISSION_CURRENT", "BATTERY_STATUS"):
        assert ground.wait(t, timeout=3) is not None, t


def test_ardupilot_streams_nothing_until_asked(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot")
    swarm.run_for(5.0)
    types = {m.get_type() for m in ground.drain()}
    assert "GLOBAL_POSITION_INT" not in types and "ATTITUDE" not in types
    # SET_MESSAGE_INTERVAL (what MAVSDK's set_rate_* sends) starts one stream
    ack = ground.command(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 500_000)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert ground.wait("GLOBAL_POSITION_INT") is not None


def test_ardupilot_request_data_stream_and_sr_params_start_groups(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot")
    ground.mav.request_data_stream_send(v.sysid, 1, mav.MAV_DATA_STREAM_EXTRA1, 4, 1)
    assert ground.wait("ATTITUDE") is not None
    ground.mav.param_set_send(v.sysid, 1, b"SR0_POSITION", 2.0, mav.MAV_PARAM_TYPE_INT16)
    assert ground.wait("GLOBAL_POSITION_INT") is not None


def test_set_message_interval_sets_rate_in_simulated_time(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    ack = ground.command(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 100_000)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    ground.drain()
    swarm.run_for(10.0, dt=0.1)
    n = sum(1 for m in ground.wait_all(0.5) if m.get_type() == "ATTITUDE")
    assert 90 <= n <= 105
    ack = ground.command(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    ground.drain()
    swarm.run_for(3.0)
    assert not [m for m in ground.wait_all(0.3) if m.get_type() == "ATTITUDE"]


def test_get_message_interval_answers_message_interval(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    ground.mav.command_long_send(v.sysid, 1, mav.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                 mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0, 0, 0, 0, 0, 0)
    mi = ground.wait("MESSAGE_INTERVAL")
    assert mi.message_id == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT and mi.interval_us == 200_000


# as real PX4 and ArduCopter SITL announce them (docs/conformance.md): PX4 says bytewise,
# ArduPilot names no encoding (clients take C-cast for ArduPilot)
@pytest.mark.parametrize("flavour,encoding_bit", [
    ("px4", mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), ("ardupilot", 0)])
def test_autopilot_version_reports_true_capabilities(ground, make_vehicle, flavour, encoding_bit):
    v = make_vehicle(autopilot=flavour)
    ack = ground.command(v.sysid, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    av = ground.wait("AUTOPILOT_VERSION")
    caps = av.capabilities
    assert caps & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT and caps & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    encodings = mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert caps & encodings == encoding_bit
    assert not caps & mav.MAV_PROTOCOL_CAPABILITY_FTP  # FTP is NAKed, so not claimed


def test_request_message_for_unknown_message_is_unsupported(ground, make_vehicle):
    v = make_vehicle()
    assert ground.command(v.sysid, mav.MAV_CMD_REQUEST_MESSAGE, 12345).result == mav.MAV_RESULT_UNSUPPORTED


def test_sys_status_shows_prearm_unhealthy_while_ardupilot_settles(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=3.0)
    ground.command(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_SYS_STATUS, 200_000)
    st = ground.wait("SYS_STATUS")
    assert not st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    swarm.run_for(3.5)
    ground.drain()
    st = ground.wait("SYS_STATUS")
    assert st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    assert st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
