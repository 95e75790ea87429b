"""Parameter protocol with each flavour's encoding, and the FTP NAK."""

from __future__ import annotations

import struct

from coopsearch_dialect import mavlink as mav
from fake_autopilot.testing import NAN

M = mav


def _pv(ground, name):
    return ground.wait("PARAM_VALUE", lambda m: m.param_id == name, dt=0.0)


def test_param_list_sends_every_parameter_once_with_count_and_index(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    ground.mav.param_request_list_send(v.sysid, 1)
    ground.wait("PARAM_VALUE", dt=0.0)
    values = [m for m in ground.seen + ground.wait_all(0.3) if m.get_type() == "PARAM_VALUE"]
    count = values[0].param_count
    assert count == len(v.params.defs)
    assert sorted({m.param_index for m in values}) == list(range(count))


def test_px4_integer_params_are_bytewise_encoded(ground, make_vehicle):
    v = make_vehicle(autopilot="px4", sysid=7)
    ground.mav.param_request_read_send(v.sysid, 1, b"MAV_SYS_ID", -1)
    pv = _pv(ground, "MAV_SYS_ID")
    assert pv.param_type == M.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 7


def test_ardupilot_integer_params_are_c_cast(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", sysid=9)
    ground.mav.param_request_read_send(v.sysid, 1, b"SYSID_THISMAV", -1)
    pv = _pv(ground, "SYSID_THISMAV")
    assert pv.param_value == 9.0 and pv.param_type == M.MAV_PARAM_TYPE_INT16


def test_read_by_index(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    ground.mav.param_request_read_send(v.sysid, 1, b"", 2)
    pv = ground.wait("PARAM_VALUE", dt=0.0)
    assert pv.param_index == 2 and pv.param_id == v.params.defs[2].name


def test_set_px4_int_param_bytewise_and_float_param(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    wire = struct.unpack("<f", struct.pack("<i", 3))[0]
    ground.mav.param_set_send(v.sysid, 1, b"NAV_DLL_ACT", wire, M.MAV_PARAM_TYPE_INT32)
    pv = _pv(ground, "NAV_DLL_ACT")
    assert struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 3
    ground.mav.param_set_send(v.sysid, 1, b"MPC_XY_CRUISE", 7.5, M.MAV_PARAM_TYPE_REAL32)
    assert _pv(ground, "MPC_XY_CRUISE").param_value == 7.5
    assert v.limits.cruise_speed == 7.5  # the simulation uses it


def test_nan_value_is_dropped_and_counted(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    ground.mav.param_set_send(v.sysid, 1, b"WPNAV_SPEED", NAN, M.MAV_PARAM_TYPE_REAL32)
    ground.wait_all(0.3)
    assert v.stats["rx_invalid_field"] == 1 and v.params.get("WPNAV_SPEED") == 1000.0


def test_out_of_range_value_is_refused_with_unchanged_value(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    ground.mav.param_set_send(v.sysid, 1, b"WPNAV_SPEED", 1e9, M.MAV_PARAM_TYPE_REAL32)
    assert _pv(ground, "WPNAV_SPEED").param_value == 1000.0
    assert v.stats["param_out_of_range"] == 1


def test_unknown_param_is_ignored_and_counted(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    ground.mav.param_set_send(v.sysid, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    ground.mav.param_request_read_send(v.sysid, 1, b"NO_SUCH_PARAM", -1)
    assert ground.wait("PARAM_VALUE", timeout=0.4, dt=0.0) is None
    assert v.stats["param_unknown"] == 2


def test_ftp_requests_get_a_nak_at_once(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    payload = struct.pack("<HBBBBBBI", 5, 0, 4, 0, 0, 0, 0, 0) + bytes(239)  # OpenFileRO
    ground.mav.file_transfer_protocol_send(0, v.sysid, 1, list(payload))
    r = ground.wait("FILE_TRANSFER_PROTOCOL", dt=0.0, timeout=1.0)
    seq, _session, opcode, size, req = struct.unpack_from("<HBBBB", bytes(r.payload))
    assert (seq, opcode, size, req) == (6, 129, 1, 4)
