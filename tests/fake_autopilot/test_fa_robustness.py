"""Bad input never crashes a vehicle: garbage, bad CRC, truncation, foreign targets, fuzz."""

from __future__ import annotations

import random
import socket

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot.testing import NAN

M = mav


def _raw(v):
    """A raw UDP socket aimed at the vehicle's own port, plus a packer for frames."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    packer = M.MAVLink(None, srcSystem=250, srcComponent=190)
    return s, packer, v.link.local_address


def _still_answers(ground, v):
    ack = ground.command(v.sysid, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    return ack is not None and ack.result == M.MAV_RESULT_ACCEPTED


def test_garbage_bad_crc_and_truncated_frames_are_counted_not_fatal(ground, make_vehicle):
    v = make_vehicle()
    s, packer, addr = _raw(v)
    good = M.MAVLink_command_long_message(v.sysid, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0).pack(packer)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    s.sendto(bytes(random.Random(1).randbytes(300)).replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x00"), addr)
    s.sendto(bytes(bad_crc), addr)
    s.sendto(good[:-5], addr)
    s.sendto(good[:-5] + good, addr)  # truncated frame followed by a good one in one datagram
    ground.wait_all(0.3)
    s.close()
    assert v.stats["rx_garbage"] >= 1 and v.stats["rx_bad_crc"] >= 1 and v.stats["rx_truncated"] >= 1
    assert _still_answers(ground, v)


def test_messages_for_other_systems_are_ignored(ground, make_vehicle):
    v = make_vehicle(sysid=1)
    ground.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert ground.wait("COMMAND_ACK", timeout=0.4, dt=0.0) is None
    assert not v.armed and v.stats["rx_other_system"] == 1
    ground.mav.command_long_send(1, 77, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert ground.wait("COMMAND_ACK", timeout=0.4, dt=0.0) is None and not v.armed


def test_broadcast_commands_are_answered_by_the_autopilot_only(ground, make_vehicle):
    make_vehicle()
    ground.mav.command_long_send(0, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    ack = ground.wait("COMMAND_ACK", dt=0.0)
    assert ack.get_srcComponent() == 1
    assert ground.wait("COMMAND_ACK", timeout=0.3, dt=0.0) is None


def test_mavlink1_frames_are_parsed(ground, make_vehicle):
    v = make_vehicle()
    s, packer, addr = _raw(v)
    frame = M.MAVLink_command_long_message(v.sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    packer.srcSystem = 255
    buf = frame.pack(packer, force_mavlink1=True)
    assert buf[0] == 0xFE
    ground.drain()
    s.sendto(buf, addr)
    s.close()
    ack = ground.wait("COMMAND_ACK", dt=0.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED and v.armed


def test_nan_in_required_command_params_is_denied(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0)
    assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, NAN).result == M.MAV_RESULT_DENIED
    assert ground.command(v.sysid, M.MAV_CMD_DO_SET_MODE, 1, NAN).result == M.MAV_RESULT_DENIED
    assert ground.command(v.sysid, M.MAV_CMD_SET_MESSAGE_INTERVAL, NAN, 1000).result == M.MAV_RESULT_DENIED


def _random_value(rng, ftype, n):
    def one():
        if ftype == "float":
            return rng.choice([NAN, float("inf"), -1e30, 0.0, rng.uniform(-1e6, 1e6)])
        if ftype == "double":
            return rng.choice([NAN, 0.0, rng.uniform(-1e9, 1e9)])
        if ftype == "char":
            return bytes(rng.randrange(32, 127) for _ in range(n))
        bits = int("".join(c for c in ftype if c.isdigit()) or 8)
        if ftype.startswith("u"):
            return rng.randrange(0, 2 ** bits)
        return rng.randrange(-(2 ** (bits - 1)), 2 ** (bits - 1))
    if ftype == "char":
        return one()
    return [one() for _ in range(n)] if n > 1 else one()


@pytest.mark.slow
def test_fuzz_crc_valid_random_frames_of_every_common_message(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0)
    s, packer, addr = _raw(v)
    rng = random.Random(20240601)
    classes = [c for c in M.mavlink_map.values() if c.msgname != "BAD_DATA"]
    sent = 0
    for _round in range(3):
        for cls in classes:
            args = []
            for name, ftype, n in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths or [0] * len(cls.fieldnames)):
                val = _random_value(rng, ftype, n)
                if name == "target_system":
                    val = rng.choice([0, v.sysid, v.sysid, 200])
                args.append(val)
            try:
                msg = cls(*args)
                buf = msg.pack(packer)
            except Exception:
                continue  # a value pymavlink itself cannot pack
            s.sendto(buf, addr)
            sent += 1
        ground.wait_all(0.1)
    s.close()
    assert sent > 3 * 150
    assert v.alive and v.stats["rx_msgs"] >= sent * 0.9
    ground.drain()
    assert _still_answers(ground, v)


def test_generic_common_dialect_parser_skips_scan_frames_and_keeps_going():
    from pymavlink.dialects.v20 import common

    enc = M.MAVLink(None, srcSystem=1, srcComponent=191)
    scan = M.MAVLink_coopsearch_scan_message(5, 0, 0, 0, 1, 2, 0, 0, 0.0, 0.0, 1).pack(enc)
    status = M.MAVLink_coopsearch_sensor_status_message(5, 1, 0, 0, 0).pack(enc)
    hb = M.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3).pack(enc)
    parser = common.MAVLink(None)
    parser.robust_parsing = True
    msgs = parser.parse_buffer(scan + status + hb)
    assert [m.get_type() for m in msgs] == ["UNKNOWN_59100", "UNKNOWN_59102", "HEARTBEAT"]
