"""Every connection string form on both sides: the one parser and its refusals, the ground
and the simulated vehicles over TCP (either side listening), several systems over one TCP
connection, serial devices, the watching station, faults on a stream, refusals at the
command line, and external autopilots of both flavours flown over UDP and TCP."""

from __future__ import annotations

import argparse
import os
import select
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from typing import Callable, Iterator

import pytest

import coopsearch_dialect as cd
from coopsearch_dialect import mavlink as M
from coopsearch_dialect.endpoints import EndpointError, EndpointSpec, split_frames
from fake_autopilot import FaultConfig, Swarm, VehicleConfig
from fake_autopilot.link import Link
from fake_autopilot.testing import free_udp_port
from mission_ctrl.link import GroundLink
from mission_ctrl.link.endpoints import Endpoint, parse_endpoint
from mission_ctrl.link.mission import UploadTx
from mission_ctrl.plans.transfer import download_items, upload_items

FORMS = ("udpin:, udpout:, udp:, tcp:, tcpin:, DEVICE:BAUD, DEVICE,BAUD, udp://, udpin://, "
         "udpout://, tcp://, tcpin://, serial://")


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 nobody listens on (it was free a moment ago)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def until(cond: Callable[[], bool], timeout: float, what: str, step: Callable[[], None]) -> None:
    """Call ``step`` until ``cond()`` holds; fail naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        step()


def mission(n: int = 6) -> list:
    """Takeoff, waypoints, land: MISSION_ITEM_INT messages seq 0..n-1."""
    def one(i: int):
        cmd = M.MAV_CMD_NAV_TAKEOFF if i == 0 else M.MAV_CMD_NAV_LAND if i == n - 1 else M.MAV_CMD_NAV_WAYPOINT
        return M.MAVLink_mission_item_int_message(
            0, 0, i, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, 0, 0, 0, 0,
            473977420 + 900 * i, 85455940 + 1300 * i, 20.0 + i, 0)
    return [one(i) for i in range(n)]


def same_items(got, sent) -> bool:
    key = lambda m: (m.seq, m.command, m.x, m.y, round(m.z, 3))  # noqa: E731
    return got is not None and [key(m) for m in got] == [key(m) for m in sent]


def heartbeat_frame(sysid: int) -> bytes:
    enc = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                       0, 0, M.MAV_STATE_STANDBY, 3).pack(enc)


@pytest.fixture
def swarm() -> Iterator[Swarm]:
    s = Swarm(lockstep=False, speedup=5)
    s.start()
    yield s
    s.stop()


# -- the parser --------------------------------------------------------------------------------
ACCEPTED = {
    "udpin:127.0.0.1:14550": EndpointSpec("udpin", "127.0.0.1", 14550),
    "udpin:127.0.0.1:0": EndpointSpec("udpin", "127.0.0.1", 0),
    "udpin::14550": EndpointSpec("udpin", "0.0.0.0", 14550),
    "udpout:localhost:14540": EndpointSpec("udpout", "localhost", 14540),
    "udp:127.0.0.1:14550": EndpointSpec("udpin", "127.0.0.1", 14550),
    "tcp:127.0.0.1:5760": EndpointSpec("tcp", "127.0.0.1", 5760),
    "tcpin:0.0.0.0:5760": EndpointSpec("tcpin", "0.0.0.0", 5760),
    "tcpin::5760": EndpointSpec("tcpin", "0.0.0.0", 5760),
    "/dev/ttyUSB0:57600": EndpointSpec("serial", device="/dev/ttyUSB0", baud=57600),
    "/dev/ttyACM0,115200": EndpointSpec("serial", device="/dev/ttyACM0", baud=115200),
    "/dev/serial/by-id/usb-FTDI_X-if00-port0:921600":
        EndpointSpec("serial", device="/dev/serial/by-id/usb-FTDI_X-if00-port0", baud=921600),
    "COM3:57600": EndpointSpec("serial", device="COM3", baud=57600),
    "udp://:14540": EndpointSpec("udpin", "0.0.0.0", 14540),
    "udp://0.0.0.0:14540": EndpointSpec("udpin", "0.0.0.0", 14540),
    "udp://127.0.0.1:14540": EndpointSpec("udpin", "127.0.0.1", 14540),
    "udpin://0.0.0.0:14540": EndpointSpec("udpin", "0.0.0.0", 14540),
    "udpout://127.0.0.1:14550": EndpointSpec("udpout", "127.0.0.1", 14550),
    "tcp://127.0.0.1:5760": EndpointSpec("tcp", "127.0.0.1", 5760),
    "tcpout://sitl.local:5760": EndpointSpec("tcp", "sitl.local", 5760),
    "tcpin://:5760": EndpointSpec("tcpin", "0.0.0.0", 5760),
    "serial:///dev/ttyUSB0:57600": EndpointSpec("serial", device="/dev/ttyUSB0", baud=57600),
    "serial://COM4,9600": EndpointSpec("serial", device="COM4", baud=9600),
}


@pytest.mark.parametrize("text", sorted(ACCEPTED))
def test_every_form_parses_to_its_spec_on_both_sides(text):
    from fake_autopilot.link import parse_endpoint as vehicle_side

    assert parse_endpoint(text) == vehicle_side(text) == ACCEPTED[text]
    spec = ACCEPTED[text]
    assert parse_endpoint(str(spec)) == spec  # the printed (pymavlink) form means the same


REFUSED = {
    "": "unknown form (expected one of " + FORMS + ")",
    "14550": "unknown form (expected one of " + FORMS + ")",
    "foo:1:2": "unknown scheme 'foo:' (expected one of " + FORMS + ")",
    "localhost:14550": "unknown scheme 'localhost:' (expected one of " + FORMS + ")",
    "http://127.0.0.1:80": "unknown scheme 'http://' (expected one of " + FORMS + ")",
    "udpin:127.0.0.1": "expected udpin:HOST:PORT",
    "udp://14540": "expected udp://[HOST]:PORT",
    "udpin:127.0.0.1:x": "port must be an integer in 0..65535, got 'x'",
    "udpin:127.0.0.1:70000": "port must be an integer in 0..65535, got '70000'",
    "udpin:127.0.0.1:-1": "port must be an integer in 0..65535, got '-1'",
    "udpout:127.0.0.1:0": "port must be an integer in 1..65535, got '0'",
    "tcp:127.0.0.1:0": "port must be an integer in 1..65535, got '0'",
    "tcp://127.0.0.1:5760/": "port must be an integer in 1..65535, got '5760/'",
    "tcp::5760": "HOST missing (expected tcp:HOST:PORT)",
    "udpout://:14550": "HOST missing (expected udpout://HOST:PORT)",
    "udpin:a b:1": "bad host 'a b' (expected udpin:HOST:PORT)",
    "udpin://0.0.0.0:14540:1": "bad host '0.0.0.0:14540' (expected udpin://[HOST]:PORT)",
    "/dev/ttyUSB0": "a serial device needs a baud rate (DEVICE:BAUD or DEVICE,BAUD)",
    "/dev/ttyUSB0:": "a serial device needs a baud rate (DEVICE:BAUD or DEVICE,BAUD)",
    "serial:///dev/ttyUSB0": "a serial device needs a baud rate (DEVICE:BAUD or DEVICE,BAUD)",
    "/dev/ttyUSB0:fast": "baud rate must be a positive integer, got 'fast'",
    "/dev/ttyUSB0,0": "baud rate must be a positive integer, got '0'",
}


@pytest.mark.parametrize("text", sorted(REFUSED))
def test_every_malformed_form_is_refused_in_one_line_naming_it_and_the_rule(text):
    from fake_autopilot.link import parse_endpoint as vehicle_side

    for parse in (parse_endpoint, vehicle_side):
        with pytest.raises(EndpointError) as e:
            parse(text)
        assert str(e.value) == f"endpoint {text!r}: {REFUSED[text]}"
        assert "\n" not in str(e.value)


def test_frames_are_cut_from_a_byte_stream_whatever_the_pieces():
    signed = M.MAVLink(None, srcSystem=3, srcComponent=1)
    signed.signing.secret_key, signed.signing.sign_outgoing = bytes(32), True
    v1 = M.MAVLink(None, srcSystem=4, srcComponent=1)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    frames = [heartbeat_frame(1), M.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(signed),
              bytes(M.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(v1, force_mavlink1=True)),
              M.MAVLink_statustext_message(6, b"x" * 50).pack(M.MAVLink(None, 9, 1))]
    stream = b"".join(frames)
    for size in (1, 2, 7, 13, len(stream)):
        buf, got = bytearray(), []
        for i in range(0, len(stream), size):
            buf += stream[i:i + size]
            got += split_frames(buf)
        assert got == frames and not buf
    buf = bytearray(b"\x00\x01junk" + frames[0] + frames[1][:5])
    assert split_frames(buf) == [b"\x00\x01junk", frames[0]] and buf == frames[1][:5]


# -- opening -----------------------------------------------------------------------------------
def test_the_url_form_of_a_listening_port_opens_on_both_sides():
    """``udpin://0.0.0.0:14540`` used to fail with a resolver error (the scheme's slashes
    taken for the host)."""
    ep = Endpoint.open("udpin://127.0.0.1:0")
    link = Link("udpin://127.0.0.1:0")
    try:
        assert ep.local_port > 0 and link.local_address[1] > 0
    finally:
        ep.close()
        link.close()


def test_an_unreachable_tcp_server_is_refused_at_open_in_one_line():
    port = free_tcp_port()
    text = f"tcp:127.0.0.1:{port}"
    for opener in (Endpoint.open, lambda t: GroundLink([t])):
        with pytest.raises(EndpointError) as e:
            opener(text)
        assert str(e.value) == f"endpoint {text!r}: cannot connect: Connection refused"
    with pytest.raises(OSError):
        Link(text)


def test_pymavlink_connections_take_the_url_forms_too():
    port = free_udp_port()
    listener = cd.connect(f"udpin://127.0.0.1:{port}")
    sender = cd.connect(f"udpout://127.0.0.1:{port}", source_system=7, source_component=1)
    try:
        sender.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb is not None and hb.get_srcSystem() == 7
    finally:
        listener.close()
        sender.close()


# -- the ground and the vehicles over TCP ----------------------------------------------------------
@pytest.mark.parametrize("vehicles_at,ground_at", [
    ("tcpin:127.0.0.1:{p}", "tcp://127.0.0.1:{p}"),  # the vehicles listen, as SITL does
    ("tcp:127.0.0.1:{p}", "tcpin://127.0.0.1:{p}"),  # the ground listens
])
def test_several_vehicles_over_one_tcp_connection_take_and_give_back_their_missions(
        swarm, vehicles_at, ground_at):
    port = free_tcp_port()
    sysids = [41, 42, 43]
    first = vehicles_at.startswith("tcpin")
    vs = [swarm.add(VehicleConfig(sysid=s, endpoint=vehicles_at.format(p=port))) for s in sysids] if first else []
    link = GroundLink([ground_at.format(p=port)], team=sysids)
    try:
        if not first:
            vs = [swarm.add(VehicleConfig(sysid=s, endpoint=vehicles_at.format(p=port))) for s in sysids]
        link.wait_heartbeats(10.0)
        routes = {link.transport.routes[s][1] for s in sysids}
        assert len(routes) == 1, "one connection carries every vehicle"
        for s in sysids:
            items = mission(4 + s % 3)
            upload_items(link, s, items, timeout=10.0)
            assert same_items(download_items(link, s, timeout=10.0), items)
        c = link.counters
        assert c.bad_data == c.spoofed == c.unknown_system == 0
        assert all(v.stats["rx_truncated"] == 0 for v in vs)
    finally:
        link.close()


def test_missions_go_through_a_lossy_tcp_link(swarm):
    """The vehicle's fault injection drops whole frames of the stream, both ways."""
    port = free_tcp_port()
    vs = [swarm.add(VehicleConfig(sysid=s, endpoint=f"tcpin:127.0.0.1:{port}",
                                  faults=FaultConfig(loss_in=0.2, loss_out=0.2, seed=s)))
          for s in (51, 52)]
    with GroundLink([f"tcp:127.0.0.1:{port}"], team=[51, 52]) as link:
        link.wait_heartbeats(10.0)
        ups = link.run([UploadTx(v.sysid, mission(6)) for v in vs], 30.0)
        assert [u.error for u in ups] == [None, None]
        assert all(same_items(download_items(link, v.sysid, timeout=30.0), mission(6)) for v in vs)
        assert link.counters.bad_data == 0
    assert sum(v.stats["tx_dropped_loss"] + v.stats["rx_dropped_loss"] for v in vs) > 10


def test_partial_frames_wait_on_the_ground_for_their_rest():
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    with GroundLink([f"tcp:127.0.0.1:{port}"]) as link:
        conn, _ = server.accept()
        stream = heartbeat_frame(5) + heartbeat_frame(6) + heartbeat_frame(5)
        for i in range(0, len(stream), 9):  # 9-byte pieces: every frame split, twice
            conn.sendall(stream[i:i + 9])
            link.pump(0.005)
        until(lambda: link.counters.received == 3, 5.0, "three heartbeats", lambda: link.pump(0.01))
        assert set(link.vehicles) == {5, 6} and link.counters.bad_data == 0
        conn.close()
    server.close()


def test_a_vehicle_that_reconnects_over_tcp_is_its_system_again_at_once():
    """Without a key a route holds while alive; a closed TCP connection is not alive, so the
    same system on a new connection is taken at once, not refused as a forgery."""
    port = free_tcp_port()
    with GroundLink([f"tcpin:127.0.0.1:{port}"], team=[61]) as link:
        first = Swarm(lockstep=False, speedup=5).start()
        first.add(VehicleConfig(sysid=61, endpoint=f"tcp:127.0.0.1:{port}"))
        link.wait_heartbeats(10.0)
        old = link.transport.routes[61][1]
        first.stop()
        second = Swarm(lockstep=False, speedup=5).start()
        try:
            second.add(VehicleConfig(sysid=61, endpoint=f"tcp:127.0.0.1:{port}"))
            until(lambda: link.transport.routes[61][1] != old, 3.0, "the new connection",
                  lambda: link.pump(0.02))
            assert link.counters.spoofed == 0
            upload_items(link, 61, mission(), timeout=10.0)
        finally:
            second.stop()


def test_the_ground_connects_again_when_the_tcp_server_comes_back():
    port = free_tcp_port()
    first = Swarm(lockstep=False, speedup=5).start()
    first.add(VehicleConfig(sysid=62, endpoint=f"tcpin:127.0.0.1:{port}"))
    with GroundLink([f"tcp:127.0.0.1:{port}"], team=[62]) as link:
        link.wait_heartbeats(10.0)
        first.stop()
        link.pump(0.2)
        second = Swarm(lockstep=False, speedup=5).start()
        try:
            back = second.add(VehicleConfig(sysid=62, endpoint=f"tcpin:127.0.0.1:{port}"))
            until(lambda: back.stats["rx_msgs"] > 0, 6.0, "the ground to connect again",
                  lambda: link.pump(0.05))
            upload_items(link, 62, mission(), timeout=10.0)
        finally:
            second.stop()


def test_a_watching_station_over_tcp_sees_the_team_and_commands_it(swarm):
    port, gcs = free_tcp_port(), free_tcp_port()
    v = swarm.add(VehicleConfig(sysid=71, endpoint=f"tcpin:127.0.0.1:{port}"))
    with GroundLink([f"tcp:127.0.0.1:{port}"], team=[71], forward=f"tcpin:127.0.0.1:{gcs}") as link:
        watcher = cd.connect(f"tcp://127.0.0.1:{gcs}", source_system=250, source_component=190)
        try:
            seen: list = []

            def step() -> None:
                link.pump(0.01)
                m = watcher.recv_match(blocking=False)
                if m is not None:
                    seen.append(m)

            until(lambda: any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 71 for m in seen),
                  5.0, "the vehicle's heartbeat at the station", step)
            watcher.mav.command_long_send(71, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                          M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
            until(lambda: any(m.get_type() == "COMMAND_ACK" and m.target_system == 250 for m in seen),
                  5.0, "the vehicle's answer at the station", step)
            assert link.counters.forwarded_down >= 1 and v.stats["rx_msgs"] > 0
        finally:
            watcher.close()


# -- serial --------------------------------------------------------------------------------------
@contextmanager
def pty() -> Iterator[tuple[int, str]]:
    """A pseudo-terminal: (the far end's fd, the serial device's path)."""
    master, slave = os.openpty()
    try:
        yield master, os.ttyname(slave)
    finally:
        os.close(master)
        os.close(slave)


def read_frames(fd: int, until_type: str, sysid: int, timeout: float = 5.0,
                pump: Callable[[], None] = lambda: None) -> None:
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        pump()
        if select.select([fd], [], [], 0.02)[0]:
            for m in parser.parse_buffer(os.read(fd, 4096)) or []:
                if m.get_type() == until_type and m.get_srcSystem() == sysid:
                    return
    raise AssertionError(f"no {until_type} from system {sysid} on the serial line")


def test_the_ground_on_a_serial_device_hears_several_vehicles_and_answers():
    with pty() as (far, device):
        with GroundLink([f"serial://{device}:57600"]) as link:
            stream = heartbeat_frame(21) + heartbeat_frame(22)
            for i in range(0, len(stream), 5):
                os.write(far, stream[i:i + 5])
                link.pump(0.005)
            until(lambda: set(link.vehicles) == {21, 22}, 5.0, "both vehicles",
                  lambda: link.pump(0.01))
            read_frames(far, "HEARTBEAT", 255, pump=lambda: link.pump(0.0))
            assert link.counters.bad_data == 0


def test_a_simulated_vehicle_on_a_serial_device(swarm):
    with pty() as (far, device):
        v = swarm.add(VehicleConfig(sysid=23, endpoint=f"{device},115200"))
        read_frames(far, "HEARTBEAT", 23)
        os.write(far, M.MAVLink_command_long_message(23, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                                     M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0,
                                                     0, 0, 0).pack(M.MAVLink(None, 255, 190)))
        read_frames(far, "COMMAND_ACK", 23)
        assert v.stats["rx_msgs"] >= 1
        v.close()


# -- the command lines -------------------------------------------------------------------------
def _refused(main: Callable[[list[str]], int], argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("option", ["--connect", "--gcs"])
def test_coopsearch_run_refuses_an_unreachable_tcp_server_and_writes_nothing(tmp_path, capsys, option):
    from sim_bridge.cli import main

    port, out = free_tcp_port(), tmp_path / "DIR"
    text = f"tcp:127.0.0.1:{port}"
    line = _refused(main, ["run", "--transport", "mavlink", option, text, "--out", str(out)], capsys)
    assert line == (f"coopsearch: error: argument {option}: endpoint {text!r}: cannot connect: "
                    "Connection refused")
    assert not out.exists()


@pytest.mark.parametrize("text", ["foo:1:2", "udpin:127.0.0.1:99999", "/dev/ttyUSB0",
                                  "udpout::14550", "serial:///dev/nonexistent-tty:57600"])
def test_coopsearch_run_refuses_a_malformed_endpoint_and_writes_nothing(tmp_path, capsys, text):
    from sim_bridge.cli import main

    out = tmp_path / "DIR"
    line = _refused(main, ["run", "--transport", "mavlink", "--connect", text, "--out", str(out)], capsys)
    assert line.startswith(f"coopsearch: error: argument --connect: endpoint {text!r}: ")
    assert not out.exists()


@pytest.mark.parametrize("command", ["upload", "download"])
def test_the_ground_command_refuses_what_cannot_be_reached_in_the_same_words(tmp_path, capsys, command):
    from mission_ctrl.cli import main

    text = f"tcp://127.0.0.1:{free_tcp_port()}"
    file = ["--out", str(tmp_path / "m.plan")] if command == "download" else [str(tmp_path / "m.plan")]
    line = _refused(main, [command, "--connect", text, "--sysid", "1", *file], capsys)
    assert line == (f"coopsearch-ground: error: argument --connect: endpoint {text!r}: "
                    "cannot connect: Connection refused")
    assert list(tmp_path.iterdir()) == []


def test_the_fake_autopilot_refuses_a_malformed_endpoint_in_the_ground_s_words(capsys):
    from fake_autopilot.cli import build_parser, configs_from_args
    from mission_ctrl.cli import endpoint

    for text in ("foo:1:2", "tcp:127.0.0.1:0", "/dev/ttyUSB0", "udp://14540"):
        p = build_parser()
        line = _refused(lambda argv: configs_from_args(p.parse_args(argv), p), ["--connect", text], capsys)
        with pytest.raises(argparse.ArgumentTypeError) as ground:
            endpoint(text)
        assert line == f"fake-autopilot: error: {ground.value}"


@pytest.mark.parametrize("argv,endpoints", [
    (["--connect", "udp://:14540", "--count", "2"], ["udpin:0.0.0.0:14540", "udpin:0.0.0.0:14541"]),
    (["--connect", "tcpin:127.0.0.1:5760", "--count", "2", "--port-step", "10"],
     ["tcpin:127.0.0.1:5760", "tcpin:127.0.0.1:5770"]),  # SITL's instances
    (["--connect", "tcpin://127.0.0.1:5760", "--count", "3", "--port-step", "0"],
     ["tcpin:127.0.0.1:5760"] * 3),
    (["--connect", "tcp://127.0.0.1:5762", "--count", "2", "--port-step", "0"],
     ["tcp:127.0.0.1:5762"] * 2),
    (["--connect", "serial:///dev/ttyUSB0:57600", "--count", "2"], ["/dev/ttyUSB0:57600"] * 2),
])
def test_the_fake_autopilot_takes_every_form_for_each_of_its_vehicles(argv, endpoints):
    from fake_autopilot.cli import build_parser, configs_from_args

    p = build_parser()
    assert [c.endpoint for c in configs_from_args(p.parse_args(argv), p)] == endpoints


FA = [sys.executable, "-m", "fake_autopilot.cli"]


@contextmanager
def fake_autopilot(*args: str) -> Iterator[subprocess.Popen]:
    """A fake-autopilot process in its own session, stopped (the whole group) afterwards."""
    proc = subprocess.Popen([*FA, "--quiet", *args], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
        proc.stderr.close()  # type: ignore[union-attr]


def wait_listening(port: int, proc: subprocess.Popen, timeout: float = 15.0) -> None:
    """Until the process accepts TCP connections on ``port`` (the probe is closed again)."""
    deadline = time.monotonic() + timeout
    while True:
        assert proc.poll() is None, proc.stderr.read().decode()  # type: ignore[union-attr]
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            assert time.monotonic() < deadline, f"nothing listens on {port}"
            time.sleep(0.02)


def test_the_fake_autopilot_refuses_an_unreachable_tcp_server_in_one_line_with_status_1():
    text = f"tcp:127.0.0.1:{free_tcp_port()}"
    r = subprocess.run([*FA, "--connect", text], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1
    assert r.stderr.strip() == f"fake-autopilot: error: cannot open {text}: Connection refused"


def test_fake_autopilot_vehicles_share_one_tcp_port_as_sitl_instances_would():
    port = free_tcp_port()
    with fake_autopilot("--sysid", "81", "--count", "3", "--port-step", "0", "--autopilot", "px4",
                        "--connect", f"tcpin:127.0.0.1:{port}", "--speedup", "5") as proc:
        wait_listening(port, proc)
        with GroundLink([f"tcp:127.0.0.1:{port}"], team=[81, 82, 83]) as link:
            link.wait_heartbeats(10.0)
            upload_items(link, 82, mission(), timeout=10.0)
            assert same_items(download_items(link, 82, timeout=10.0), mission())


# -- external autopilots flown over UDP and TCP ---------------------------------------------------
@pytest.mark.slow
@pytest.mark.timeout(60)
@pytest.mark.parametrize("run", range(5))
@pytest.mark.parametrize("transport", ["udp", "tcp"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_an_external_autopilot_flies_a_short_search_over_each_transport(tmp_path, autopilot, transport, run):
    """``--connect`` with a fake-autopilot process: over UDP it sends to the bridge's
    ``udpin://`` URL; over TCP it listens as SITL does and the bridge connects (``tcp:``)."""
    from sim_bridge import scenario as sc
    from sim_bridge.runs import LoopOptions, run_mavlink

    if transport == "tcp":
        port = free_tcp_port()
        vehicle_at, connect = f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    else:
        port = free_udp_port()
        vehicle_at, connect = f"udpout:127.0.0.1:{port}", f"udpin://127.0.0.1:{port}"
    s = sc.apply_sets(sc.preset("paper"), ["T_f=5", "M=0"])
    with fake_autopilot("--sysid", str(11 + run), "--autopilot", autopilot, "--connect", vehicle_at,
                        "--speedup", "40", "--home", "47.397742,8.545594,488") as proc:
        if transport == "tcp":
            wait_listening(port, proc)
        summary = run_mavlink(s, "cooperative", run, tmp_path / "run",
                              LoopOptions(connect=(connect,), step_timeout=20.0))
    assert summary["error"] is None and summary["clock"] == "external"
    assert [(v["sysid"], v["alive"]) for v in summary["vehicles"]] == [(11 + run, True)]
    assert summary["world"]["scans"] >= 5
    rows = (tmp_path / "run" / "run.csv").read_text().splitlines()
    assert rows[-1].split(",")[0] == "5"


# -- one link carrying several vehicles ------------------------------------------------------------
def _fly_shared(tmp_path, vehicle_at: str, connect: str, port: int, vehicles: int | None = None,
                proto: str = "udp"):
    from sim_bridge import scenario as sc
    from sim_bridge.runs import LoopOptions, run_mavlink

    s = sc.apply_sets(sc.preset("paper"), ["T_f=4", "M=0"])
    with fake_autopilot("--sysid", "23", "--count", "3", "--port-step", "0", "--connect", vehicle_at,
                        "--speedup", "40", "--home", "47.397742,8.545594,488") as proc:
        if proto == "tcp":
            wait_listening(port, proc)
        return run_mavlink(s, "cooperative", 0, tmp_path / "run",
                           LoopOptions(connect=(connect,), vehicles=vehicles, step_timeout=20.0))


@pytest.mark.timeout(90)
@pytest.mark.parametrize("proto", ["udp", "tcp"])
def test_one_link_carrying_three_vehicles_flies_all_three_sorted_by_system_id(tmp_path, proto):
    """Three vehicles behind one endpoint (one UDP port they all send to, or one TCP port
    as SITL instances or a router offer): the team is all three, in system id order."""
    if proto == "tcp":
        port = free_tcp_port()
        vehicle_at, connect = f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    else:
        port = free_udp_port()
        vehicle_at, connect = f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"
    summary = _fly_shared(tmp_path, vehicle_at, connect, port, proto=proto)
    assert summary["error"] is None
    assert [(v["sysid"], v["alive"]) for v in summary["vehicles"]] == [(23, True), (24, True), (25, True)]
    assert summary["world"]["scans"] >= 3 * 4
    assert summary["world"]["foreign_frames"] == 0
    rows = (tmp_path / "run" / "run.csv").read_text().splitlines()
    assert rows[-1].split(",")[0] == "4"
    assert "N = 3" in (tmp_path / "run" / "config.toml").read_text()


@pytest.mark.timeout(90)
def test_asking_for_fewer_vehicles_than_a_link_carries_flies_the_lowest_system_ids(tmp_path):
    port = free_udp_port()
    summary = _fly_shared(tmp_path, f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}", port,
                          vehicles=2)
    assert summary["error"] is None
    assert [v["sysid"] for v in summary["vehicles"]] == [23, 24]
    assert summary["world"]["foreign_frames"] > 0  # vehicle 25's, not relayed


@pytest.mark.timeout(60)
def test_two_endpoints_that_lead_to_one_system_id_are_refused_in_one_line(tmp_path):
    from mission_ctrl.link import LinkError
    from sim_bridge.external import ExternalBridge

    a, b = free_udp_port(), free_udp_port()
    with fake_autopilot("--sysid", "7", "--connect", f"udpout:127.0.0.1:{a}", "--speedup", "5"), \
            fake_autopilot("--sysid", "7", "--connect", f"udpout:127.0.0.1:{b}", "--speedup", "5"):
        bridge = ExternalBridge([f"udpin:127.0.0.1:{a}", f"udpin:127.0.0.1:{b}"])
        try:
            with pytest.raises(LinkError, match=r"two endpoints lead to the same system id: "
                                                r"udpin:127\.0\.0\.1:\d+ \(system id 7\)"):
                bridge.sysids(timeout=15.0)
        finally:
            bridge.close()


@pytest.mark.timeout(60)
def test_waiting_for_more_vehicles_than_answer_names_how_many_were_heard():
    from mission_ctrl.link import LinkError
    from sim_bridge.external import ExternalBridge

    port = free_udp_port()
    with fake_autopilot("--sysid", "5", "--count", "2", "--port-step", "0",
                        "--connect", f"udpout:127.0.0.1:{port}", "--speedup", "5"):
        bridge = ExternalBridge([f"udpin:127.0.0.1:{port}"])
        try:
            with pytest.raises(LinkError, match=r"^2 of 3 vehicles heard within 4 s \(system ids \[5, 6\]\)$"):
                bridge.sysids(timeout=4.0, count=3)
        finally:
            bridge.close()


def test_vehicles_without_connect_is_refused_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
                        "--vehicles", "2", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].endswith(
        "--vehicles: only with --connect (the built-in team is N of the scenario)")
    assert not (tmp_path / "o").exists()


@pytest.mark.timeout(120)
def test_onboard_planners_fly_three_vehicles_behind_one_link_from_the_command_line(tmp_path):
    port = free_udp_port()
    with fake_autopilot("--sysid", "1", "--count", "3", "--port-step", "0",
                        "--connect", f"udpout:127.0.0.1:{port}", "--speedup", "20"):
        r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
                            "--planners", "onboard", "--connect", f"udpin:127.0.0.1:{port}",
                            "--steps", "6", "--set", "comm_range=6", "--quiet",
                            "--out", str(tmp_path / "o")],
                           capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    assert "t = 6 " in r.stdout and "alive 3/3" in r.stdout
    import json
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert [(v["sysid"], v["alive"]) for v in summary["vehicles"]] == [(1, True), (2, True), (3, True)]
