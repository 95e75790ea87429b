"""The search flown against a real SITL, when one is installed.

- ArduPilot: ``ARDUPILOT_SITL_BIN`` is the ``arducopter`` binary (``build/sitl/bin/arducopter``
  of an ArduPilot checkout) and ``ARDUPILOT_SITL_DEFAULTS`` its defaults file
  (``Tools/autotest/default_params/copter.parm``). Two instances (``-I 0``, ``-I 1``,
  system ids 1 and 2) serve TCP on 5760 and 5770, as ``sim_vehicle.py`` starts them.
- PX4: ``PX4_SITL_BIN`` is the ``px4`` binary of ``make px4_sitl`` and ``PX4_SITL_ETC`` its
  ``build/px4_sitl_default/etc`` folder; two instances run the built-in SIH simulator
  (no Gazebo) and send to UDP 14540 and 14541.

Without them these tests are skipped, saying which variable is missing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ARDU = os.environ.get("ARDUPILOT_SITL_BIN")
PX4 = os.environ.get("PX4_SITL_BIN")
HOME = "47.397742,8.545594,488,0"


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def _search(out: Path, connect: list[str]) -> subprocess.CompletedProcess:
    args = [a for c in connect for a in ("--connect", c)]
    return subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
                           *args, "--set", "M=0", "--steps", "8", "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
@pytest.mark.skipif(not ARDU, reason="set ARDUPILOT_SITL_BIN (and ARDUPILOT_SITL_DEFAULTS) "
                    "to fly against ArduPilot SITL")
def test_the_search_flies_two_arducopter_sitl_instances(tmp_path):
    defaults = os.environ.get("ARDUPILOT_SITL_DEFAULTS")
    procs = []
    try:
        for i in range(2):
            wd = Path(tempfile.mkdtemp(dir=tmp_path))
            cmd = [ARDU, "--model", "+", "--speedup", "5", "-I", str(i), "--sysid", str(i + 1),
                   "--home", HOME, *(["--defaults", defaults] if defaults else [])]
            procs.append(subprocess.Popen(cmd, cwd=wd, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
        r = _search(tmp_path / "run", ["tcp:127.0.0.1:5760", "tcp:127.0.0.1:5770"])
    finally:
        _stop(procs)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "run" / "run.csv").read_text().splitlines()[-1].startswith("8,")


@pytest.mark.slow
@pytest.mark.skipif(not PX4, reason="set PX4_SITL_BIN and PX4_SITL_ETC to fly against PX4 SITL")
def test_the_search_flies_two_px4_sitl_instances(tmp_path):
    etc = os.environ.get("PX4_SITL_ETC", str(Path(PX4).parent.parent / "etc"))
    env = {**os.environ, "PX4_SIMULATOR": "sihsim", "PX4_SYS_AUTOSTART": "10040",
           "PX4_HOME_LAT": "47.397742", "PX4_HOME_LON": "8.545594", "PX4_HOME_ALT": "488"}
    procs = []
    try:
        for i in range(2):
            wd = Path(tempfile.mkdtemp(dir=tmp_path))
            procs.append(subprocess.Popen([PX4, "-i", str(i), "-d", etc], cwd=wd, env=env,
                                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
        r = _search(tmp_path / "run", ["udpin:127.0.0.1:14540", "udpin:127.0.0.1:14541"])
    finally:
        _stop(procs)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "run" / "run.csv").read_text().splitlines()[-1].startswith("8,")
