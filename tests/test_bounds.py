"""Every input is bounded: out of bounds is one line on stderr and exit status 2, at once.

The commands run as subprocesses, all started together (so the module takes a few
seconds); the validation functions are also tested directly.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

SIM = [sys.executable, "-m", "sim_bridge.cli"]
GROUND = [sys.executable, "-m", "mission_ctrl.cli"]
FAKE = [sys.executable, "-m", "fake_autopilot.cli"]
PREFIX = {"sim": "coopsearch: error:", "ground": "coopsearch-ground: error:",
          "fake": "fake-autopilot: error:"}
CMD = {"sim": SIM, "ground": GROUND, "fake": FAKE}
TIMEOUT = 20


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


UDPIN = "udpin:127.0.0.1:{port}"
# (id, program, arguments, a word the one line must hold); {tmp}, {port}: filled in below
CASES = [
    ("grid-area", "sim", ["run", "--set", "Lx=100000", "--set", "Ly=100000"], "Lx, Ly"),
    ("grid-thin", "sim", ["run", "--set", "Lx=4", "--set", "Ly=1000000"], "Lx, Ly"),
    ("grid-ratio", "sim", ["run", "--set", "Lx=12", "--set", "Ly=1201"], "Ly = 1201"),
    ("grid-narrow", "sim", ["run", "--set", "Lx=4", "--set", "Ly=126"], "narrower"),
    ("steps-huge", "sim", ["run", "--steps", "99999999999999999999"], "T_f"),
    ("steps-2e9", "sim", ["run", "--steps", "2000000000"], "T_f"),
    ("plan-steps", "sim", ["plan", "--steps", "2000000000", "--out", "{tmp}/p"], "T_f"),
    ("runs-huge", "sim", ["experiment", "--runs", "99999999999999999999"], "runs"),
    ("run-steps", "sim", ["experiment", "--runs", "100000", "--set", "T_f=1000"], "runs, T_f"),
    ("speedup-inf", "sim", ["run", "--transport", "mavlink", "--speedup", "inf"], "--speedup"),
    ("speedup-1e300", "sim", ["run", "--transport", "mavlink", "--speedup", "1e300"], "--speedup"),
    ("speedup-1e5", "sim", ["run", "--transport", "mavlink", "--speedup", "100000"], "--speedup"),
    ("latency-inf", "sim", ["run", "--transport", "mavlink", "--latency-ms", "inf"], "--latency-ms"),
    ("workers", "sim", ["sweep", "--workers", "-1", "--vary", "T=2", "--out", "{tmp}/w"], "--workers"),
    ("scheduler", "sim", ["sweep", "--scheduler", "garbage", "--vary", "T=2", "--out", "{tmp}/s"],
     "--scheduler"),
    ("nested-plan", "sim", ["upload", "--connect", UDPIN, "--sysid", "1", "{tmp}/deep.plan"],
     "deep.plan"),
    ("nested-plan-ground", "ground", ["upload", "--connect", UDPIN, "--sysid", "1",
                                  "{tmp}/deep.plan"], "nested"),
    ("fa-heading-nan", "fake", ["--heading", "nan"], "heading"),
    ("fa-heading-inf", "fake", ["--heading", "inf"], "heading"),
    ("fa-heading-range", "fake", ["--heading", "400"], "heading"),
    ("fa-speedup", "fake", ["--speedup", "100000"], "speedup"),
    ("team-size", "sim", ["run", "--set", "N=500"], "N = 500"),
    ("team-size-edge", "sim", ["run", "--set", "N=21"], "Lx = 20"),
    ("sysid-0", "sim", ["upload", "--connect", UDPIN, "--sysid", "0", "{tmp}/ok.plan"], "--sysid"),
    ("sysid-256", "sim", ["download", "--connect", UDPIN, "--sysid", "256", "--out", "{tmp}/d.plan"],
     "--sysid"),
    ("sysid-neg", "ground", ["upload", "--connect", UDPIN, "--sysid", "-1", "{tmp}/ok.plan"],
     "--sysid"),
    ("direct-loss", "sim", ["run", "--loss", "0.1"], "--loss"),
    ("direct-latency", "sim", ["run", "--latency-ms", "5"], "--latency-ms"),
    ("out-under-file", "sim", ["run", "--out", "{tmp}/a-file/x"], "--out"),
    ("out-empty", "sim", ["run", "--out", ""], "--out"),
    ("experiment-out-file", "sim", ["experiment", "--out", "{tmp}/a-file"], "--out"),
    ("download-out-under-file", "ground", ["download", "--connect", UDPIN, "--sysid", "1",
                                           "--out", "{tmp}/a-file/x.plan"], "--out"),
    ("strategies-empty", "sim", ["experiment", "--strategies", ""], "--strategies"),
    ("sweep-strategies-empty", "sim", ["sweep", "--strategies", "", "--vary", "T=2", "--out",
                                       "{tmp}/e"], "--strategies"),
    ("empty-mission", "sim", ["upload", "--connect", UDPIN, "--sysid", "1", "{tmp}/empty.plan"],
     "no items"),
    ("endpoint-run", "sim", ["run", "--transport", "mavlink", "--connect", "garbage"], "endpoint"),
    ("endpoint-gcs", "sim", ["run", "--transport", "mavlink", "--gcs", "udpout:x:99999"], "port"),
    ("endpoint-upload", "ground", ["upload", "--connect", "garbage", "--sysid", "1",
                                   "{tmp}/ok.plan"], "endpoint"),
    ("timeout-inf", "ground", ["download", "--connect", UDPIN, "--sysid", "1", "--timeout", "inf",
                               "--out", "{tmp}/t.plan"], "--timeout"),
]
if os.geteuid() != 0:  # root writes into read-only folders
    CASES.append(("out-read-only", "sim", ["run", "--out", "{tmp}/read-only/x"], "--out"))


def _inputs(tmp) -> None:
    from mission_ctrl.plans import write_plan
    from mission_ctrl.plans.model import GeoPoint, Plan

    (tmp / "deep.plan").write_text("[" * 100_000)
    (tmp / "a-file").write_text("not a folder")
    write_plan(Plan([], GeoPoint(47.0, 8.0, 400.0)), tmp / "empty.plan")
    r = subprocess.run([*SIM, "plan", "--set", "T_f=5", "--out", str(tmp / "plan")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    (tmp / "ok.plan").write_bytes((tmp / "plan" / "vehicle-1.plan").read_bytes())
    (tmp / "read-only").mkdir()
    (tmp / "read-only").chmod(0o555)


def _run(case, tmp, cwd) -> tuple[int, str, float]:
    _, prog, args, _ = case
    args = [a.format(tmp=tmp, port=_port()) for a in args]
    t0 = time.monotonic()
    try:
        r = subprocess.run(CMD[prog] + args, capture_output=True, text=True, timeout=TIMEOUT,
                           cwd=cwd)
    except subprocess.TimeoutExpired:
        return -1, f"timed out after {TIMEOUT} s", TIMEOUT
    return r.returncode, r.stderr, time.monotonic() - t0


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every case's (status, stderr, seconds), the processes run side by side."""
    tmp = tmp_path_factory.mktemp("bounds")
    cwd = tmp_path_factory.mktemp("cwd")  # where a run without --out would write
    _inputs(tmp)
    with ThreadPoolExecutor(max_workers=6) as pool:
        futures = {c[0]: pool.submit(_run, c, tmp, cwd) for c in CASES}
        out = {k: f.result() for k, f in futures.items()}
    out["cwd files"] = sorted(p.name for p in cwd.iterdir())
    return out


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_out_of_bounds_is_one_line_and_status_2(case, results):
    name, prog, _, word = case
    status, stderr, seconds = results[name]
    lines = stderr.splitlines()
    assert status == 2, stderr
    assert "Traceback" not in stderr
    assert len(lines) == 1 and lines[0].strip(), stderr
    assert lines[0].startswith(PREFIX[prog]) and word in lines[0], lines[0]
    assert seconds < TIMEOUT
    assert results["cwd files"] == []  # nothing was computed or written before the check


def test_a_failed_transfer_says_nothing_was_flown(tmp_path):
    r = subprocess.run([*GROUND, "download", "--connect", UDPIN.format(port=_port()), "--sysid",
                        "9", "--timeout", "0.5", "--out", str(tmp_path / "x.plan")],
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 1 and len(r.stderr.splitlines()) == 1, r.stderr
    assert "nothing was flown" in r.stderr and "what was flown is on disk" not in r.stderr
    assert r.stderr.startswith("coopsearch-ground: error: download from vehicle 9 failed")
    assert not (tmp_path / "x.plan").exists()


# -- the validation functions, directly ------------------------------------------------------

def test_search_bounds():
    from mission_ctrl.config import ConfigError
    from mission_ctrl.search.config import MAX_CELLS, MAX_T_F, SearchConfig

    SearchConfig(Lx=500, Ly=500, N=500).check_grid_size()  # the benchmarks' largest
    SearchConfig(Lx=500, Ly=500, N=500).check_team_size()
    SearchConfig(Lx=1000, Ly=1000).check_grid_size()
    SearchConfig(Lx=10_000, Ly=100).check_grid_size()
    SearchConfig(Lx=4, Ly=125).check_grid_size()  # narrow: a full reach table of 500 cells
    SearchConfig(T_f=MAX_T_F).check_planner()
    for bad, check in (({"Lx": 1001, "Ly": 1000}, "check_grid_size"),
                       ({"Lx": 4, "Ly": 126}, "check_grid_size"),
                       ({"Lx": 12, "Ly": 1201}, "check_grid_size"),
                       ({"Lx": 10_001, "Ly": 100}, "check_grid_size"),
                       ({"T_f": MAX_T_F + 1}, "check_planner"),
                       ({"N": 21}, "check_team_size")):
        with pytest.raises(ConfigError) as e:
            getattr(SearchConfig(**bad), check)()
        assert "\n" not in str(e.value)
    assert MAX_CELLS == 1_000_000


def test_experiment_bounds():
    from sim_bridge import scenario as sc
    from sim_bridge.experiment import MAX_RUN_STEPS, check_size

    sc.ExperimentConfig(runs=sc.MAX_RUNS).check()
    with pytest.raises(sc.ScenarioError, match="runs"):
        sc.ExperimentConfig(runs=sc.MAX_RUNS + 1).check()
    check_size(sc.preset("paper").with_values(runs=100_000))  # 100,000 runs of 250 steps
    with pytest.raises(sc.ScenarioError, match="runs, T_f"):
        check_size(sc.preset("paper").with_values(runs=MAX_RUN_STEPS // 1000, T_f=1000))
    assert sc.strategy_list(None) is None and sc.strategy_list("greedy, random") == ["greedy", "random"]
    with pytest.raises(sc.ScenarioError, match="--strategies"):
        sc.strategy_list(" , ")


def test_option_types():
    import argparse

    from mission_ctrl.cli import endpoint, number, path_arg, sysid

    speed = number(0, 1000, lo_open=True)
    assert speed("1000") == 1000.0 and speed("0.5") == 0.5
    for text in ("0", "-1", "inf", "nan", "1000.1", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            speed(text)
    assert sysid("1") == 1 and sysid("255") == 255
    for text in ("0", "256", "-1", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError):
            sysid(text)
    for bad in ("", "  "):
        with pytest.raises(argparse.ArgumentTypeError):
            path_arg(bad)
    assert endpoint("udpin:0.0.0.0:14550") == "udpin:0.0.0.0:14550"
    for bad in ("tcp:127.0.0.1:0", "carrier-pigeon:1", "/dev/ttyUSB0"):
        with pytest.raises(argparse.ArgumentTypeError):
            endpoint(bad)


def test_sweep_executor_bounds():
    from sim_bridge import sweep as sw

    assert sw.check_scheduler("local") == "local"
    assert sw.check_scheduler("tcp://127.0.0.1:8786") and sw.check_scheduler("tcp://[::1]:8786")
    for bad in ("garbage", "tcp://host", "tcp://host:0", "tcp://host:70000", "http://h:1", ""):
        with pytest.raises(sw.ScenarioError):
            sw.check_scheduler(bad)
    for bad in (0, -1, sw.MAX_WORKERS + 1):
        with pytest.raises(sw.ScenarioError, match="--workers"):
            sw.Executor("pool", bad)


def test_json_nesting_is_bounded():
    from mission_ctrl.plans import PlanFormatError
    from mission_ctrl.plans.files import MAX_JSON_DEPTH, json_depth_problem, loads_json
    from mission_ctrl.plans.geojson import loads_geojson
    from mission_ctrl.plans.qgc_plan import loads_plan

    assert json_depth_problem("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH) is None
    assert json_depth_problem('["' + "[" * 1000 + '"]') is None  # brackets inside a string
    assert loads_json('{"a": "[[[\\"]]]"}', "x") == {"a": '[[["]]]'}
    for loads in (loads_plan, loads_geojson):
        with pytest.raises(PlanFormatError, match="nested") as e:
            loads("[" * 100_000, "deep.json")
        assert str(e.value).startswith("deep.json: ")


def test_a_swarm_at_any_speedup_stays_responsive():
    from fake_autopilot.swarm import MAX_ROUND_SIM_S, Swarm
    from fake_autopilot.testing import free_udp_port, wait_until
    from fake_autopilot.vehicle import VehicleConfig

    swarm = Swarm(lockstep=False, speedup=1e9)
    for i in range(3):
        swarm.add(VehicleConfig(sysid=i + 1, endpoint=f"udpout:127.0.0.1:{free_udp_port()}"))
    swarm.start()
    thread = swarm._thread
    # the I/O thread busy with rounds of the largest size before it is asked to stop
    wait_until(lambda: swarm.sim_time >= 3 * MAX_ROUND_SIM_S or swarm.error is not None, timeout=TIMEOUT,
               what="three full rounds of the free-running clock")
    assert swarm._round_dt(3600.0) <= 30.0
    t0 = time.monotonic()
    swarm.stop()
    assert time.monotonic() - t0 < 2.0 and not thread.is_alive()
    assert swarm.error is None


def test_fake_autopilot_at_its_highest_speedup_stops_on_sigterm():
    import signal

    import coopsearch_dialect as cd
    from coopsearch_dialect import mavlink as mav
    from fake_autopilot.testing import wait_until

    port = _port()
    ground = cd.connect(f"udpin:127.0.0.1:{port}")  # where vehicle 1 sends
    proc = subprocess.Popen([*FAKE, "--speedup", "1000", "--count", "3", "--quiet", "--connect",
                             f"udpout:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True)

    def clock_ms() -> int:
        """Vehicle 1's simulated clock, asked for with REQUEST_MESSAGE (0: no answer yet)."""
        ground.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_SYSTEM_TIME,
                                     0, 0, 0, 0, 0, 0)
        m = ground.recv_match(type="SYSTEM_TIME", blocking=True, timeout=0.2)
        return 0 if m is None else m.time_boot_ms

    try:
        # up, its signal handlers in place, and its clock running at the full speedup
        wait_until(lambda: proc.poll() is not None or clock_ms() >= 60_000, timeout=TIMEOUT,
                   what="the fake autopilot's clock to pass 60 simulated seconds")
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        ground.close()
