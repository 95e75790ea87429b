"""coopsearch plan / upload / download: open-loop plans and the mission protocol."""

import os
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest

from sim_bridge import scenario as sc
from mission_ctrl.plans import read_plan, read_waypoints
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.open_loop import plan_open_loop
from mission_ctrl.search.seeding import tie_keys
from sim_bridge.world import World


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "sim_bridge.cli", *args],
                          capture_output=True, text=True, timeout=timeout)


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


@pytest.fixture
def vehicle(request):
    """A fake-autopilot process sending to a free port; yields (port, sysid)."""
    port = free_port()
    proc = subprocess.Popen(
        ["fake-autopilot", "--sysid", "7", "--autopilot", request.param, "--quiet",
         "--connect", f"udpout:127.0.0.1:{port}", "--speedup", "5"],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        yield port, 7
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(10)


@pytest.mark.parametrize("vehicle", ["ardupilot", "px4"], indirect=True)
@pytest.mark.parametrize("fmt", ["plan", "waypoints"])
def test_plan_upload_download_gives_the_same_mission(tmp_path, vehicle, fmt):
    port, sysid = vehicle
    r = cli("plan", "--seed", "2", "--set", "T_f=30", "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    src = tmp_path / "p" / f"vehicle-3.{fmt}"
    r = cli("upload", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", str(sysid), str(src))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "read back the same" in r.stdout
    back = tmp_path / f"back.{fmt}"
    r = cli("download", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", str(sysid),
            "--out", str(back))
    assert r.returncode == 0, r.stderr
    read = read_plan if fmt == "plan" else read_waypoints
    a, b = read(src).items, read(back).items
    assert len(a) == len(b) == 30 + 3
    for x, y in zip(a, b):
        assert (x.command, x.frame) == (y.command, y.frame)
        assert abs(x.latitude - y.latitude) < 1e-7 and abs(x.longitude - y.longitude) < 1e-7
        assert abs(x.altitude - y.altitude) < 1e-4


@pytest.mark.parametrize("vehicle", ["ardupilot"], indirect=True)
def test_nothing_is_uploaded_from_a_file_that_did_not_read_cleanly(tmp_path, vehicle):
    port, sysid = vehicle
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t0\t1\n"
                   "1\t0\t3\t16\t0\t0\t0\t0\t95.0\t8.0\t30\t1\n")
    r = cli("upload", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", str(sysid), str(bad))
    assert r.returncode == 2 and "bad.waypoints" in r.stderr and "line 3" in r.stderr
    out = tmp_path / "held.plan"
    r = cli("download", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", str(sysid),
            "--out", str(out))
    assert r.returncode == 0 and read_plan(out).items == []


def test_a_vehicle_that_never_answers_is_named(tmp_path):
    r = cli("download", "--connect", f"udpin:127.0.0.1:{free_port()}", "--sysid", "9",
            "--timeout", "1", "--out", str(tmp_path / "x.plan"))
    assert r.returncode == 1 and "no heartbeat from vehicle(s) 9" in r.stderr


def test_plan_command_writes_every_format_and_its_expectations(tmp_path):
    r = cli("plan", "--seed", "1", "--set", "T_f=40", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "expected coverage" in r.stdout and "expected residual uncertainty" in r.stdout
    for i in range(1, 6):
        assert len(read_plan(tmp_path / f"vehicle-{i}.plan").items) == 40 + 3
    assert (tmp_path / "search.geojson").exists()


def test_open_loop_expectations_match_a_monte_carlo_of_the_threats():
    s = sc.apply_sets(sc.preset("paper"), ["T_f=60", "pkill=0.3"])
    grid = make_grid(s.search.Lx, s.search.Ly)
    w = World.draw(s, 4, 0)
    plan = plan_open_loop(grid, s.search.strategy_params("cooperative"), w.threat, s.search.N, s.search.T_f,
                          tie_keys(4, 0, s.search.T_f, s.search.N))
    rng = np.random.default_rng(0)
    runs = 4000
    cells = plan.cells[1:]  # (T_f, N): scan cells at t = 1..T_f
    k = w.threat[cells]  # (T_f, N)
    dead_after = (rng.random((runs, s.search.T_f, s.search.N)) < k).cumsum(axis=1) > 0
    alive_at_scan = np.concatenate([np.ones((runs, 1, s.search.N), bool), ~dead_after[:, :-1]], axis=1)
    cov, unc = np.empty(runs), np.empty(runs)
    C = grid.n_cells
    for r in range(runs):
        scans = np.bincount(cells[alive_at_scan[r]], minlength=C)
        cov[r] = (scans > 0).sum()
        unc[r] = (0.5 ** scans).sum() / C
    se_c, se_u = cov.std() / np.sqrt(runs), unc.std() / np.sqrt(runs)
    assert abs(cov.mean() - plan.expected_coverage) < 4 * se_c + 1e-9
    assert abs(unc.mean() - plan.expected_uncertainty) < 4 * se_u + 1e-12
    assert plan.expected_uncertainty < 1.0 and plan.expected_coverage > 50


@pytest.mark.parametrize("vehicle", ["ardupilot"], indirect=True)
def test_the_ground_command_alone_downloads_into_every_mission_suffix(tmp_path, vehicle):
    """coopsearch-ground (no simulator) writes each suffix the format registry reads."""
    port, sysid = vehicle
    r = cli("plan", "--seed", "2", "--set", "T_f=12", "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    src = tmp_path / "p" / "vehicle-1.plan"
    ground = [sys.executable, "-m", "mission_ctrl.cli"]
    r = subprocess.run([*ground, "upload", "--connect", f"udpin:127.0.0.1:{port}", "--sysid",
                        str(sysid), str(src)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "read back the same" in r.stdout, r.stdout + r.stderr
    for suffix in (".mission", ".txt", ".waypoints"):
        back = tmp_path / f"back{suffix}"
        r = subprocess.run([*ground, "download", "--connect", f"udpin:127.0.0.1:{port}",
                            "--sysid", str(sysid), "--out", str(back)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert len(read_waypoints(back).items) == 12 + 3


def test_download_refuses_a_file_that_holds_no_mission_before_connecting(tmp_path):
    for name, words in (("x.geojson", "holds no mission"), ("x.kml", "unknown suffix")):
        r = cli("download", "--connect", f"udpin:127.0.0.1:{free_port()}", "--sysid", "9",
                "--timeout", "30", "--out", str(tmp_path / name), timeout=20)
        assert r.returncode == 2 and words in r.stderr and name in r.stderr


@pytest.mark.parametrize("vehicle", ["ardupilot", "px4"], indirect=True)
def test_the_geofence_goes_up_with_fence_and_comes_back_with_fence(tmp_path, vehicle):
    port, sysid = vehicle
    r = cli("plan", "--seed", "2", "--set", "T_f=10", "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    src = tmp_path / "p" / "vehicle-1.plan"
    sent = read_plan(src)
    assert sent.polygons and len(sent.polygons) > 1  # the area and the threats' regions
    link = ["--connect", f"udpin:127.0.0.1:{port}", "--sysid", str(sysid)]
    r = cli("upload", *link, str(src))
    assert r.returncode == 0 and "were not sent (--fence sends them" in r.stdout, r.stdout
    r = cli("upload", *link, str(src), "--fence")
    n = len(sent.fence_items())
    assert r.returncode == 0 and f"{n} geofence items and 0 rally points accepted" in r.stdout
    r = cli("download", *link, "--out", str(tmp_path / "plain.plan"))
    assert r.returncode == 0 and "no geofence: --fence fetches it" in r.stdout
    assert read_plan(tmp_path / "plain.plan").polygons == []
    r = cli("download", *link, "--fence", "--out", str(tmp_path / "back.plan"))
    assert r.returncode == 0 and f"{n} geofence items" in r.stdout, r.stdout + r.stderr
    back = read_plan(tmp_path / "back.plan")
    assert len(back.polygons) == len(sent.polygons)
    for a, b in zip(sent.polygons, back.polygons):
        assert a.inclusion == b.inclusion and len(a.vertices) == len(b.vertices)
        assert np.allclose(np.array(a.vertices), np.array(b.vertices), atol=1e-7)
