"""MAVProxy, headless with commands piped to its stdin, drives the ardupilot flavour.

MAVProxy runs in its own session/process group and the whole group is ended at the
end: some of its modules start child processes that outlive a plain SIGTERM.
"""

from __future__ import annotations

import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("MAVProxy")

from fake_autopilot import Swarm, VehicleConfig  # noqa: E402
from fake_autopilot.testing import free_udp_port  # noqa: E402

MODULES = "link,signing,log,wp,rally,fence,param,arm,mode,cmdlong,misc,output"


def _mavproxy_cmd() -> list[str]:
    exe = shutil.which("mavproxy.py")
    return [sys.executable, exe] if exe else [sys.executable, "-m", "MAVProxy.mavproxy"]


class _Reader(threading.Thread):
    def __init__(self, stream) -> None:
        super().__init__(daemon=True)
        self.stream, self.lines, self.all = stream, queue.Queue(), []

    def run(self) -> None:
        for line in iter(self.stream.readline, ""):
            self.all.append(line)
            self.lines.put(line)

    def expect(self, text: str, timeout: float = 15.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            if text in line:
                return line
        raise AssertionError(f"MAVProxy never printed {text!r}; output:\n{''.join(self.all[-60:])}")


def _end_group(proc: subprocess.Popen) -> None:
    if proc.poll() is not None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # children may still be there
        except ProcessLookupError:
            pass
        return
    for sig, wait in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
            break
        except subprocess.TimeoutExpired:
            continue
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _start_mavproxy(port: int, tmp_path) -> tuple[subprocess.Popen, _Reader]:
    """MAVProxy on udpin:127.0.0.1:PORT, in its own session, with a line reader."""
    proc = subprocess.Popen(
        _mavproxy_cmd() + [f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={tmp_path}",
                           f"--default-modules={MODULES}"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True, cwd=tmp_path)
    reader = _Reader(proc.stdout)
    reader.start()
    return proc, reader


@pytest.mark.slow
def test_mavproxy_loads_lists_waypoints_changes_mode_and_arms(tmp_path):
    port = free_udp_port()
    swarm = Swarm(lockstep=False, speedup=1.0)
    v = swarm.add(VehicleConfig(sysid=1, autopilot="ardupilot", endpoint=f"udpout:127.0.0.1:{port}",
                                arm_settle_s=1.0))
    lat, lon = v.geo.lat0, v.geo.lon0
    wp = tmp_path / "mission.waypoints"
    wp.write_text("QGC WPL 110\n"
                  f"0\t1\t0\t16\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t488.000000\t1\n"
                  "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.000000\t1\n"
                  f"2\t0\t3\t16\t0\t0\t0\t0\t{lat + 0.0005:.7f}\t{lon:.7f}\t10.000000\t1\n"
                  f"3\t0\t3\t16\t0\t0\t0\t0\t{lat + 0.0005:.7f}\t{lon + 0.0005:.7f}\t10.000000\t1\n")
    swarm.start()
    proc, reader = _start_mavproxy(port, tmp_path)

    def say(cmd: str) -> None:
        proc.stdin.write(cmd + "\n")
        proc.stdin.flush()

    try:
        reader.expect("Detected vehicle 1:1", 30)
        reader.expect("Received", 30)  # the parameter list
        say(f"wp load {wp}")
        reader.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        assert len(v.mission.plan(0)) == 4
        say("wp list")
        reader.expect("Saved 4 waypoints")
        say("mode GUIDED")
        reader.expect("Mode GUIDED")
        assert v.mode_name == "GUIDED"
        say("arm throttle")
        reader.expect("ARMED")
        assert v.armed
    finally:
        _end_group(proc)
        swarm.stop()


@pytest.mark.slow
def test_mavproxy_loads_a_mission_written_by_coopsearch_plan(tmp_path):
    """`coopsearch plan` -> .waypoints -> MAVProxy `wp load` -> the vehicle holds it."""
    from mission_ctrl.plans import read_waypoints

    out = tmp_path / "plan"
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "plan", "--seed", "3",
                        "--set", "T_f=20", "--format", "waypoints", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    wp = out / "vehicle-2.waypoints"
    items = read_waypoints(wp).items
    port = free_udp_port()
    swarm = Swarm(lockstep=False, speedup=1.0)
    v = swarm.add(VehicleConfig(sysid=1, autopilot="ardupilot", endpoint=f"udpout:127.0.0.1:{port}"))
    swarm.start()
    proc, reader = _start_mavproxy(port, tmp_path)
    try:
        reader.expect("Detected vehicle 1:1", 30)
        proc.stdin.write(f"wp load {wp}\n")
        proc.stdin.flush()
        reader.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 30)
        held = v.mission.plan(0)
        assert len(held) == len(items) + 1  # plus home at 0
        for it, h in zip(items, held[1:]):
            assert h.command == it.command
            if it.is_global:
                assert abs(h.x / 1e7 - it.latitude) < 2e-7 and abs(h.y / 1e7 - it.longitude) < 2e-7
    finally:
        _end_group(proc)
        swarm.stop()


@pytest.mark.slow
def test_mavproxy_watches_a_coopsearch_run_on_the_gcs_port(tmp_path):
    """`coopsearch run --gcs udpout:...`: MAVProxy on that port sees every vehicle fly."""
    port = free_udp_port()
    proc, reader = _start_mavproxy(port, tmp_path)
    try:
        run = subprocess.run(
            [sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
             "--steps", "12", "--gcs", f"udpout:127.0.0.1:{port}", "--out", str(tmp_path / "run"),
             "-q"], capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        seen = {line.split("Detected vehicle ")[1].split(":")[0]
                for line in reader.all if "Detected vehicle " in line}
        assert seen == {"1", "2", "3", "4", "5"}
    finally:
        _end_group(proc)
