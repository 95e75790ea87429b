"""coopsearch run --transport direct: the run folder, and run 0 of the experiment."""

import csv
import json
import subprocess
import sys

import numpy as np

from sim_bridge import scenario as sc
from sim_bridge.run_batch import run_batch
from sim_bridge.output import RUN_COLUMNS


def test_run_writes_its_folder_and_equals_run_0_of_the_experiment(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "-m", "sim_bridge.cli", "run", "--seed", "4", "--steps", "60",
         "--strategy", "greedy", "--out", str(out), "-q"],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    with open(out / "run.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == RUN_COLUMNS
    assert [int(x[0]) for x in rows[1:]] == list(range(61))
    s = sc.apply_sets(sc.preset("paper"), ["T_f=60"])
    m = run_batch(s, "greedy", [0], seed=4)
    for col in ("found", "true", "false", "alive"):
        got = [int(x[RUN_COLUMNS.index(col)]) for x in rows[1:]]
        assert got == getattr(m, col)[0].astype(int).tolist()
    np.testing.assert_allclose([float(x[4]) for x in rows[1:]], m.uncertainty[0], rtol=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["final"]["found"] == int(m.found[0, -1])
    assert len(summary["vehicles"]) == 5
    assert sc.load(out / "config.toml").search.T_f == 60
    assert (out / "map.png").read_bytes()[:4] == b"\x89PNG"
    # the flown paths as missions: takeoff, one waypoint per cell flown, RTL
    from mission_ctrl.plans import read_geojson, read_plan, read_waypoints

    for i, v in enumerate(summary["vehicles"]):
        plan = read_plan(out / f"vehicle-{i + 1}.plan")
        assert len(plan.items) == len(v["cells"]) + 2
        assert len(read_waypoints(out / f"vehicle-{i + 1}.waypoints").items) == len(plan.items)
    kinds = [f.kind for f in read_geojson(out / "search.geojson")]
    assert kinds.count("vehicle_path") == 5 and kinds.count("threat_region") == 5


def test_run_refuses_bad_input_before_writing(tmp_path):
    for args in (["--strategy", "nope"], ["--steps", "0"], ["--set", "pc=0.01"]):
        r = subprocess.run(
            [sys.executable, "-m", "sim_bridge.cli", "run", *args, "--out", str(tmp_path / "x")],
            capture_output=True, text=True, timeout=60,
        )
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert not (tmp_path / "x").exists()


def _rows(path):
    try:
        return path.read_bytes().count(b"\n") - 1
    except OSError:
        return 0


def _terminate_when_flying(args, out, rows=5, timeout=120):
    """Start ``coopsearch run ARGS --out OUT``, SIGTERM it once run.csv has ``rows`` rows."""
    import os
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "run", *args, "--out",
                             str(out), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while _rows(out / "run.csv") < rows:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run did not start"
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    return proc.returncode, err


def test_sigterm_stops_a_direct_run_like_ctrl_c_and_says_terminated(tmp_path):
    out = tmp_path / "run"
    code, err = _terminate_when_flying(["--steps", "50000"], out)
    assert code == 143 and "terminated" in err and "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"] == "terminated" and 5 <= summary["steps_done"] < 50000
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted" and status["error"] == "terminated"
    assert _rows(out / "run.csv") == summary["steps_done"] + 1


def test_sigterm_stops_a_mavlink_run_like_ctrl_c_and_says_terminated(tmp_path):
    out = tmp_path / "mav"
    code, err = _terminate_when_flying(["--transport", "mavlink", "--steps", "250"], out)
    assert code == 143 and "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"] == "terminated" and summary["steps_done"] < 250
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted" and status["error"] == "terminated"
    assert (out / "vehicle-1.plan").exists()  # the flown paths are kept, as on Ctrl-C


def test_a_refused_endpoint_leaves_no_folder_behind(tmp_path):
    args = [sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
            "--connect", "udpin:999.1.1.1:1", "--out"]
    r = subprocess.run([*args, str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "x").exists()
    (tmp_path / "mine").mkdir()  # a folder of the user's keeps what it held, and only that
    (tmp_path / "mine" / "notes.txt").write_text("x")
    r = subprocess.run([*args, str(tmp_path / "mine")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]


def test_only_a_folder_with_nothing_flown_is_discarded(tmp_path):
    from sim_bridge.folders import discard_unstarted
    from sim_bridge.output import RunWriter

    s = sc.preset("paper")
    for rows, created in ((0, True), (1, True), (0, False)):
        out = tmp_path / f"r{rows}{created}"
        w = RunWriter(out, s)
        for t in range(rows):
            w.row(t, {k: [0] for k in RUN_COLUMNS[1:]})
        w.close()
        assert discard_unstarted(out, created) == (rows == 0)
        assert out.exists() == (rows > 0 or not created)
