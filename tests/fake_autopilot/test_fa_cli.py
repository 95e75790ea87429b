"""The fake-autopilot command: arguments, several vehicles, clean exit on signals."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

import coopsearch_dialect as cd
from fake_autopilot.testing import free_udp_port

CMD = [sys.executable, "-m", "fake_autopilot.cli"]


@pytest.mark.parametrize("args,needle", [
    (["--sysid", "0"], "sysid"),
    (["--sysid", "250", "--count", "10"], "sysid"),
    (["--autopilot", "inav"], "autopilot"),
    (["--connect", "tcp:127.0.0.1:0"], "endpoint"),
    (["--home", "91,8,400"], "home"),
    (["--loss", "1.5"], "probability"),
    (["--speedup", "-1"], "speedup"),
    (["--mission-fault", "explode"], "mission fault"),
    (["--signing-key", "/nonexistent/key"], "signing-key"),
])
def test_bad_arguments_exit_2_with_one_line(args, needle):
    r = subprocess.run(CMD + args, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("fake-autopilot: error:")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_count_vehicles_on_consecutive_ports_and_clean_exit_on_signal(sig):
    base = free_udp_port()
    grounds = [cd.connect(f"udpin:127.0.0.1:{base + i}") for i in range(2)]
    proc = subprocess.Popen(CMD + ["--sysid", "10", "--count", "2", "--autopilot", "ardupilot",
                                   "--connect", f"udpout:127.0.0.1:{base}", "--speedup", "5", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for i, g in enumerate(grounds):
            hb = g.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
            assert hb is not None and hb.get_srcSystem() == 10 + i
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        for g in grounds:
            g.close()


def test_busy_port_is_a_one_line_error_with_status_1():
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        r = subprocess.run(CMD + ["--connect", f"udpin:127.0.0.1:{s.getsockname()[1]}"],
                           capture_output=True, text=True, timeout=30)
    finally:
        s.close()
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1 and "cannot open" in r.stderr


def test_console_script_is_declared():
    from importlib.metadata import entry_points
    eps = {e.name: e.value for e in entry_points(group="console_scripts")}
    assert eps.get("fake-autopilot") == "fake_autopilot.cli:main"


def test_signing_key_option_makes_the_vehicle_sign_and_reject_unsigned(tmp_path):
    import hashlib

    from coopsearch_dialect import mavlink as mav
    from fake_autopilot.link import signing_now

    keyfile = tmp_path / "key"
    keyfile.write_text("field trial passphrase\n")
    key = hashlib.sha256(b"field trial passphrase").digest()
    port = free_udp_port()
    g = cd.connect(f"udpin:127.0.0.1:{port}")
    g.mav.signing.secret_key, g.mav.signing.timestamp = key, signing_now()
    proc = subprocess.Popen(CMD + ["--connect", f"udpout:127.0.0.1:{port}", "--signing-key", str(keyfile),
                                   "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        hb = g.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert hb is not None and hb.get_signed()
        g.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)  # unsigned
        assert g.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None
        g.mav.signing.sign_outgoing = True
        g.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        assert g.recv_match(type="COMMAND_ACK", blocking=True, timeout=3.0) is not None
    finally:
        proc.terminate()
        proc.communicate(timeout=10)
        g.close()
    assert proc.returncode == 0
