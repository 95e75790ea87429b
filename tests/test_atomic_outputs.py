"""Output folders: whole files whatever the moment of a kill, marked incomplete until done,
never mixed with a previous run's files."""

from __future__ import annotations

import csv
import io
import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim_bridge import scenario as sc
from sim_bridge.experiment import RUNS_COLUMNS, SUMMARY_COLUMNS
from sim_bridge.output import RUN_COLUMNS, csv_line, output_files

SIM = [sys.executable, "-m", "sim_bridge.cli"]
PNG_END = b"IEND\xaeB`\x82"


def _csv(path: Path, columns) -> list[list[str]]:
    """Rows of a CSV that has the header ``columns`` and only whole rows."""
    data = path.read_bytes()
    assert data.endswith(b"\r\n"), f"{path.name}: a partial last line"
    rows = list(csv.reader(io.StringIO(data.decode(), newline="")))
    assert tuple(rows[0]) == tuple(columns), path.name
    assert all(len(r) == len(columns) for r in rows[1:]), path.name
    return rows[1:]


def _check_folder(out: Path, finished: bool) -> dict:
    """Every file in ``out`` is whole; returns status.json (empty if absent)."""
    from mission_ctrl.plans import read_geojson, read_plan, read_waypoints

    if not out.exists():
        return {}
    files = [p for p in out.iterdir() if not (p.name.startswith(".") and p.name.endswith(".tmp"))]
    for p in files:
        assert p.stat().st_size > 0, f"{p.name} is empty"
    names = {p.name for p in files}
    status = json.loads((out / "status.json").read_text()) if "status.json" in names else {}
    assert status or not names, f"files but no status.json: {sorted(names)}"
    if "config.toml" in names:
        sc.load(out / "config.toml")
    if "run.csv" in names:
        rows = _csv(out / "run.csv", RUN_COLUMNS)
        assert [int(r[0]) for r in rows] == list(range(len(rows)))
    if "summary.json" in names:
        json.loads((out / "summary.json").read_text())
    for png in ("map.png", "figures.png"):
        if png in names:
            assert (out / png).read_bytes().endswith(PNG_END), png
    for p in files:
        reader = {".plan": read_plan, ".waypoints": read_waypoints, ".geojson": read_geojson}
        if p.suffix in reader:
            reader[p.suffix](p)
    if "summary.csv" in names:
        _check_experiment(out, status)
    if finished:
        assert status.get("status") == "complete", status
    return status


def _check_experiment(out: Path, status: dict) -> None:
    cfg = sc.load(out / "config.toml")
    wanted, done = list(cfg.experiment.strategies), status["strategies_done"]
    summary = _csv(out / "summary.csv", SUMMARY_COLUMNS)
    runs = _csv(out / "runs.csv", RUNS_COLUMNS)
    # whole strategies only, in order, and at least those status.json says are done
    for rows, per in ((summary, cfg.search.T_f + 1), (runs, cfg.experiment.runs)):
        names = list(dict.fromkeys(r[0] for r in rows))
        assert names == wanted[:len(names)] and done == names[:len(done)], (names, done)
        assert len(rows) == len(names) * per
        assert all(sum(r[0] == n for r in rows) == per for n in names)


def _kill_at(args: list[str], out: Path, delay: float) -> int:
    """Start the command and SIGKILL it ``delay`` s after its folder is first marked (or
    ``delay`` s after the start, if the kill is meant to land before that); the exit
    status (0 if it finished first). The start is waited for, not timed: a loaded
    machine takes longer to import and check."""
    proc = subprocess.Popen(SIM + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60.0
        while delay >= 0 and not (out / "status.json").exists() and proc.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        proc.wait(abs(delay))
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
    return proc.wait(60)


_rng = random.Random(2026)
# one kill before the folder is made (negative: counted from the start), three while it
# is written (its files are made within ~2 s of work)
DELAYS = [-0.05] + sorted(_rng.uniform(0.0, 1.5) for _ in range(3))


@pytest.mark.parametrize("kind", ["run", "experiment"])
def test_a_kill_at_any_moment_leaves_whole_files_and_an_incomplete_marker(tmp_path, kind):
    args = (["run", "--steps", "3000", "-q"] if kind == "run"
            else ["experiment", "--runs", "200", "--set", "T_f=250", "-q"])  # ~2 s of work
    seen = set()
    for i, delay in enumerate(DELAYS):
        out = tmp_path / f"{kind}-{i}"
        status = _kill_at([*args, "--out", str(out)], out, delay)
        state = _check_folder(out, finished=status == 0).get("status")
        assert state in (None, "running", "complete"), (delay, state)
        if state == "complete":  # finished, though perhaps killed on its way out
            need = ({"summary.json", "map.png", "vehicle-5.plan", "search.geojson"}
                    if kind == "run" else {"summary.csv", "runs.csv", "figures.png"})
            assert need <= {p.name for p in out.iterdir()}, (delay, state)
        seen.add(state)
    assert "running" in seen  # at least one kill landed while it was writing


def test_a_used_folder_is_refused_and_force_replaces_only_its_own_files(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([*SIM, "run", "--steps", "10", "-q", "--out", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    (out / "notes.txt").write_text("mine")
    (out / ".summary.json.1234.tmp").write_text('{"trunc')  # a write cut short by a kill
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    for cmd in (["run", "--steps", "10"], ["experiment", "--runs", "2"], ["plan"]):
        r = subprocess.run([*SIM, *cmd, "-q" if cmd[0] != "plan" else "--seed=0", "--out",
                            str(out)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
        assert r.stderr.startswith("coopsearch: error: --out") and "--force" in r.stderr
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # untouched
    r = subprocess.run([*SIM, "run", "--steps", "10", "--set", "N=3", "-q", "--force", "--out",
                        str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    assert "notes.txt" in names and "vehicle-3.plan" in names
    assert not names & {"vehicle-4.plan", "vehicle-5.waypoints", ".summary.json.1234.tmp"}
    assert len(json.loads((out / "summary.json").read_text())["vehicles"]) == 3
    _check_folder(out, finished=True)


def test_output_files_are_only_the_projects():
    from tempfile import TemporaryDirectory

    with TemporaryDirectory() as d:
        for name in ("run.csv", "vehicle-12.waypoints", "vehicle-1.mission", ".map.png.77.tmp",
                     "vehicle-x.plan", "notes.txt", "run.csv.bak", "parts.json"):
            (Path(d) / name).write_text("x")
        assert sorted(p.name for p in output_files(Path(d))) == [
            ".map.png.77.tmp", "run.csv", "vehicle-1.mission", "vehicle-12.waypoints"]


def test_rows_are_written_as_the_csv_module_writes_them():
    buf = io.StringIO(newline="")
    csv.writer(buf).writerow(["0", "1.5", "cooperative:T=2:w_c=0"])
    assert csv_line(["0", "1.5", "cooperative:T=2:w_c=0"]) == buf.getvalue()


def test_a_map_that_cannot_be_drawn_is_recorded_and_the_run_completes(tmp_path, monkeypatch):
    from sim_bridge import output
    from sim_bridge.runs import run_direct

    def broken(fig, path, dpi):
        raise ValueError("Image size of 850x85100 pixels is too large")

    monkeypatch.setattr(output, "save_figure", broken)
    s = sc.apply_sets(sc.preset("paper"), ["T_f=5"])
    summary = run_direct(s, "cooperative", 0, tmp_path)
    assert summary["error"] is None
    assert not (tmp_path / "map.png").exists()
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["error"] is None and "Image size" in doc["plot_error"]
    status = _check_folder(tmp_path, finished=True)
    assert "map.png" in status["plot_error"]


def test_a_tall_grid_draws_its_map(tmp_path):
    r = subprocess.run([*SIM, "run", "--set", "Lx=4", "--set", "Ly=125", "--set", "N=2",
                        "--set", "targets=5", "--set", "M=1", "--steps", "5", "-q", "--out",
                        str(tmp_path / "tall")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr
    assert "plot_error" not in json.loads((tmp_path / "tall" / "summary.json").read_text())
    _check_folder(tmp_path / "tall", finished=True)


def test_an_experiment_folder_says_when_it_is_complete(tmp_path):
    from sim_bridge.experiment import run_experiment

    s = sc.apply_sets(sc.preset("paper"), ["T_f=8", "runs=2", "strategies=greedy,random"])
    t0 = time.perf_counter()
    run_experiment(s, tmp_path)
    assert time.perf_counter() - t0 < 30
    status = _check_folder(tmp_path, finished=True)
    assert status["strategies_done"] == ["greedy", "random"] == status["strategies"]
