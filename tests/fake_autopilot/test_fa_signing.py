"""MAVLink 2 signing: unsigned, wrongly signed and replayed messages are rejected and counted."""

from __future__ import annotations

import hashlib
import socket

from coopsearch_dialect import mavlink as mav
from fake_autopilot.link import load_signing_key, signing_now
from fake_autopilot.testing import wait_until

M = mav
KEY = hashlib.sha256(b"coopsearch test key").digest()


def _sign(conn, key):
    conn.mav.signing.secret_key = key
    conn.mav.signing.sign_outgoing = True
    conn.mav.signing.link_id = 1
    conn.mav.signing.timestamp = signing_now()


def test_signed_vehicle_answers_signed_ground_only(ground, make_vehicle):
    v = make_vehicle(signing_key=KEY)
    _sign(ground.conn, KEY)
    ground.drain()  # parsed before the key was set
    hb = ground.wait("HEARTBEAT")
    assert hb is not None and hb.get_signed()
    assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    # unsigned
    ground.conn.mav.signing.sign_outgoing = False
    ground.mav.command_long_send(v.sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    # wrong key
    ground.conn.mav.signing.sign_outgoing = True
    ground.conn.mav.signing.secret_key = hashlib.sha256(b"wrong").digest()
    ground.mav.command_long_send(v.sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    assert ground.wait("COMMAND_ACK", timeout=0.5, dt=0.0) is None
    assert v.armed
    assert v.stats["rx_rejected_unsigned"] >= 1 and v.stats["rx_rejected_bad_signature"] >= 1


def test_replayed_signed_frame_is_rejected(ground, make_vehicle):
    v = make_vehicle(signing_key=KEY)
    packer = M.MAVLink(None, srcSystem=255, srcComponent=190)
    packer.signing.secret_key, packer.signing.sign_outgoing = KEY, True
    packer.signing.link_id, packer.signing.timestamp = 2, signing_now()
    frame = M.MAVLink_command_long_message(v.sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    buf = frame.pack(packer)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(buf, v.link.local_address)
    wait_until(lambda: v.armed, what="the signed ARM command to arm the vehicle")
    v.disarm()
    s.sendto(buf, v.link.local_address)  # the same frame again
    # until the vehicle has taken the frame in: armed again, or the replay rejected
    wait_until(lambda: v.armed or v.stats["rx_rejected_replay"], what="the replayed frame to be handled")
    s.close()
    assert not v.armed and v.stats["rx_rejected_replay"] == 1


def test_signing_key_file_hex_or_passphrase(tmp_path):
    hexfile = tmp_path / "k.hex"
    hexfile.write_text(KEY.hex() + "\n")
    assert load_signing_key(str(hexfile)) == KEY
    phrase = tmp_path / "k.txt"
    phrase.write_text("coopsearch test key\n")
    assert load_signing_key(str(phrase)) == KEY
