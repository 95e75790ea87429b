"""coopsearch run --transport direct: the run folder, and run 0 of the experiment."""

import csv
import json
import subprocess
import sys

import numpy as np

from sim_bridge import scenario as sc
from sim_bridge.batch import run_batch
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
