"""MAVLink 2 signing on the ground link: a keyed ground flies a keyed vehicle; a ground
without the key (or with another) is ignored and says why; a keyed ground hears no
unsigned vehicle. Real fake autopilots on free 127.0.0.1 ports, free-running."""

from __future__ import annotations

import hashlib
import socket

import pytest

from coopsearch_dialect import mavlink
from fake_autopilot import Swarm, VehicleConfig
from fake_autopilot.link import load_signing_key as fake_load_signing_key
from fake_autopilot.testing import free_udp_port
from mission_ctrl.link import GroundLink, LinkError, action
from mission_ctrl.link.signing import SigningKeyError, load_signing_key, sign_outgoing
from mission_ctrl.plans import GeoPoint, search_mission
from mission_ctrl.plans.transfer import differences, download, upload

KEY = hashlib.sha256(b"coopsearch team key").digest()
WRONG = hashlib.sha256(b"not the team key").digest()
SYSID = 7
HOME = (47.397742, 8.545594, 488.0)


@pytest.fixture
def swarm():
    s = Swarm(lockstep=False, speedup=5.0)
    s.start()
    yield s
    s.stop()


def vehicle_sending_to_ground(swarm, key, autopilot="px4"):
    """A vehicle that sends to a free port; returns (vehicle, the ground's endpoint)."""
    port = free_udp_port()
    v = swarm.add(VehicleConfig(sysid=SYSID, autopilot=autopilot, endpoint=f"udpout:127.0.0.1:{port}",
                                signing_key=key, home=HOME, arm_settle_s=0.0))
    return v, f"udpin:127.0.0.1:{port}"


def vehicle_listening(swarm, key):
    """A vehicle that listens on a free port; returns (vehicle, the ground's endpoint)."""
    port = free_udp_port()
    v = swarm.add(VehicleConfig(sysid=SYSID, endpoint=f"udpin:127.0.0.1:{port}", signing_key=key,
                                home=HOME))
    return v, f"udpout:127.0.0.1:{port}"


def plan():
    lat, lon, alt = HOME
    return search_mission([(lat + 0.0005, lon), (lat + 0.0005, lon + 0.0007), (lat, lon + 0.0007)],
                          30.0, GeoPoint(lat, lon, alt))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_keyed_ground_flies_a_keyed_vehicle_heartbeats_command_and_upload(swarm, autopilot):
    v, endpoint = vehicle_sending_to_ground(swarm, KEY, autopilot)
    with GroundLink([endpoint], team=[SYSID], signing_key=KEY) as link:
        link.wait_heartbeats(5.0)
        assert SYSID in link.signing_vehicles
        link.run_one(action.set_mode(SYSID, link.vehicles[SYSID].flavour, "GUIDED"), 5.0)
        link.wait_for(lambda: link.vehicles[SYSID].mode in ("GUIDED", "LOITER"), 5.0, "GUIDED")
        link.run_one(action.arm(SYSID), 10.0)
        link.wait_for(lambda: link.vehicles[SYSID].armed, 5.0, "armed")
        sent = upload(link, SYSID, plan(), timeout=10.0)
        with_home = link.vehicles[SYSID].flavour.item0_is_home
        back = download(link, SYSID, timeout=10.0).vehicle_items(with_home)
        assert differences(sent, back, with_home) == []
        c = link.counters
        assert (c.unsigned, c.bad_signature, c.replayed, c.spoofed) == (0, 0, 0, 0)
    assert v.armed
    assert len(v.mission.plan(0)) == len(sent)
    assert v.stats["rx_rejected_unsigned"] == v.stats["rx_rejected_bad_signature"] == 0
    assert v.stats["rx_rejected_replay"] == 0


def test_a_ground_without_the_key_is_ignored_by_a_keyed_vehicle_and_says_so(swarm):
    v, endpoint = vehicle_sending_to_ground(swarm, KEY)
    with GroundLink([endpoint], team=[SYSID]) as link:
        link.wait_heartbeats(5.0)  # an unkeyed ground hears signed frames
        with pytest.raises(LinkError) as e:
            link.run_one(action.arm(SYSID, timeout=0.3, retries=2), 5.0)
        assert "no COMMAND_ACK" in str(e.value)
        assert "signs its frames" in str(e.value) and "no signing key" in str(e.value)
        assert "\n" not in str(e.value)
        with pytest.raises(LinkError, match="no signing key"):
            upload(link, SYSID, plan(), timeout=2.0)
    assert not v.armed and v.mission.plan(0) == []
    assert v.stats["rx_rejected_unsigned"] >= 3


def test_a_ground_with_another_key_hears_nothing_is_ignored_and_says_so(swarm):
    v, endpoint = vehicle_listening(swarm, KEY)
    with GroundLink([endpoint], team=[SYSID], signing_key=WRONG) as link:
        with pytest.raises(LinkError) as e:
            link.run_one(action.arm(SYSID, timeout=0.3, retries=2), 5.0)
        assert "signed with another key" in str(e.value)
        with pytest.raises(LinkError, match="signed with another key"):
            link.wait_heartbeats(0.5)
        assert link.counters.bad_signature >= 1 and link.counters.received == 0
        assert not link.vehicles[SYSID].heard
    assert not v.armed
    assert v.stats["rx_rejected_bad_signature"] >= 3  # the commands and the GCS heartbeats


def test_a_keyed_ground_drops_an_unsigned_vehicle_and_counts_its_frames(swarm):
    v, endpoint = vehicle_sending_to_ground(swarm, None)
    with GroundLink([endpoint], team=[SYSID], signing_key=KEY) as link:
        with pytest.raises(LinkError, match="unsigned"):
            link.wait_heartbeats(1.0)
        assert link.counters.unsigned >= 2  # a heartbeat of each component at least
        assert link.counters.received == 0 and link.counters.bad_data == 0
        assert not link.vehicles[SYSID].heard and SYSID not in link.transport.routes


def test_load_signing_key_reads_hex_and_passphrase_as_the_fake_does(tmp_path):
    hexfile = tmp_path / "team.key"
    hexfile.write_text(KEY.hex().upper() + "\n")
    phrase = tmp_path / "phrase.txt"
    phrase.write_text("  coopsearch team key\n")
    for f, want in ((hexfile, KEY), (phrase, KEY)):
        assert load_signing_key(str(f)) == want == fake_load_signing_key(str(f))
    odd = tmp_path / "odd.txt"  # 64 characters, not hex: a passphrase
    odd.write_text("z" * 64)
    assert load_signing_key(str(odd)) == hashlib.sha256(b"z" * 64).digest() == fake_load_signing_key(str(odd))


@pytest.mark.parametrize("what", ["missing", "empty", "directory"])
def test_load_signing_key_refuses_a_bad_file_in_one_line(tmp_path, what):
    path = tmp_path / "team.key"
    if what == "empty":
        path.write_text(" \n")
    elif what == "directory":
        path.mkdir()
    with pytest.raises(SigningKeyError) as e:
        load_signing_key(str(path))
    msg = str(e.value)
    assert isinstance(e.value, ValueError)
    assert str(path) in msg and "\n" not in msg
    assert {"missing": "No such file", "empty": "empty", "directory": "directory"}[what] in msg


def test_a_watching_ground_station_is_relayed_unchanged_and_commands_only_with_the_key(swarm):
    v, endpoint = vehicle_sending_to_ground(swarm, KEY)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.setblocking(False)
    link = GroundLink([endpoint], team=[SYSID], signing_key=KEY,
                      forward=f"udpout:127.0.0.1:{gcs.getsockname()[1]}")
    try:
        link.wait_heartbeats(5.0)
        checker = mavlink.MAVLink(None)
        checker.signing.secret_key = KEY
        relayed: list = []

        def hear_gcs() -> bool:
            try:
                relayed.extend(checker.parse_buffer(gcs.recvfrom(65535)[0]) or [])
            except BlockingIOError:
                pass
            return any(m.get_type() == "HEARTBEAT" for m in relayed)

        link.wait_for(hear_gcs, 3.0, "a vehicle heartbeat at the ground station")
        assert all(m.get_signed() for m in relayed if m.get_type() != "BAD_DATA")
        down = ("127.0.0.1", link.transport.forward.local_port)
        packer = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
        arm = mavlink.MAVLink_command_long_message(SYSID, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                                                   0, 1, 0, 0, 0, 0, 0, 0)
        gcs.sendto(arm.pack(packer), down)  # unsigned: relayed, refused by the vehicle
        link.wait_for(lambda: v.stats["rx_rejected_unsigned"] >= 1, 3.0, "the vehicle's refusal")
        assert not v.armed
        sign_outgoing(packer, KEY)
        gcs.sendto(arm.pack(packer), down)  # signed by the ground station itself: obeyed
        link.wait_for(lambda: v.armed, 3.0, "the vehicle armed by the ground station")
        assert link.counters.forwarded_down == 2
    finally:
        link.close()
        gcs.close()


@pytest.mark.parametrize("argv", [
    ["sim_bridge.cli", "run", "--transport", "mavlink", "--steps", "3"],
    ["sim_bridge.cli", "upload", "--connect", "udpin:127.0.0.1:9", "--sysid", "1", "x.plan"],
    ["mission_ctrl.cli", "download", "--connect", "udpin:127.0.0.1:9", "--sysid", "1",
     "--out", "x.plan"],
])
def test_every_command_that_talks_to_vehicles_takes_a_signing_key_and_refuses_a_bad_one(
        tmp_path, argv):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", *argv, "--signing-key", str(tmp_path / "none")],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "--signing-key" in lines[0] and "none" in lines[0] and "Traceback" not in r.stderr


def test_the_direct_transport_refuses_a_signing_key(tmp_path):
    import subprocess
    import sys

    (tmp_path / "k").write_text("passphrase")
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--steps", "3",
                        "--signing-key", str(tmp_path / "k"), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--signing-key" in r.stderr and "Traceback" not in r.stderr


def _ground_cli(*args: str):
    import subprocess
    import sys
    return subprocess.run([sys.executable, "-m", "mission_ctrl.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_setup_signing_gives_an_ardupilot_its_key_and_then_only_signed_frames_count(swarm, tmp_path):
    v, endpoint = vehicle_sending_to_ground(swarm, None, "ardupilot")
    keyfile = tmp_path / "key"
    keyfile.write_text(KEY.hex())
    r = _ground_cli("setup-signing", "--connect", endpoint, "--sysid", str(SYSID),
                    "--signing-key", str(keyfile))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "signs with the key" in r.stdout and v.link.signing_key == KEY
    with GroundLink([endpoint], team=[SYSID], signing_key=KEY) as link:
        link.wait_heartbeats(10.0)
        link.run_one(action.set_mode(SYSID, link.vehicles[SYSID].flavour, "GUIDED"), 10.0)
    assert v.mode.name == "GUIDED"
    with GroundLink([endpoint], team=[SYSID]) as link:  # without the key: heard, not obeyed
        link.wait_heartbeats(10.0)
        with pytest.raises(LinkError):
            link.run_one(action.set_mode(SYSID, link.vehicles[SYSID].flavour, "LOITER",
                                         timeout=0.2, retries=3), 5.0)
    assert v.mode.name == "GUIDED" and v.stats["rx_rejected_unsigned"] > 0


def test_setup_signing_is_refused_in_one_line_by_a_vehicle_that_does_not_take_it(swarm, tmp_path):
    v, endpoint = vehicle_sending_to_ground(swarm, None, "px4")
    keyfile = tmp_path / "key"
    keyfile.write_text("a passphrase")
    r = _ground_cli("setup-signing", "--connect", endpoint, "--sysid", str(SYSID), "--timeout", "2",
                    "--signing-key", str(keyfile))
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stderr.count("\n") == 1 and "does not sign with the key" in r.stderr
    assert v.link.signing_key is None and v.stats["rx_ignored"] > 0
