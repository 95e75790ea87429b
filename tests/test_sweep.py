"""coopsearch sweep: the same sweep.csv whatever runs it, and resuming without redoing."""

import csv
import subprocess
import sys

import pytest

from sim_bridge import scenario as sc
from sim_bridge import sweep as sw

VARY = [("w_c", [0.0, 1.0]), ("T", [1, 2])]


def base():
    return sc.apply_sets(sc.preset("paper"), ["T_f=30", "runs=12", "strategies=cooperative,random"])


def test_serial_pool_and_dask_give_identical_sweeps(tmp_path):
    pytest.importorskip("dask.distributed")
    paths = []
    for name, ex in (("serial", sw.Executor("serial")), ("pool", sw.Executor("pool", 2)),
                     ("dask", sw.Executor("dask", 2, "local"))):
        paths.append(sw.run_sweep(base(), VARY, tmp_path / name, ex, block=5))
    texts = [p.read_text() for p in paths]
    assert texts[0] == texts[1] == texts[2]
    rows = list(csv.DictReader(open(paths[0])))
    assert len(rows) == 4 * 2 * 12
    assert list(rows[0]) == ["setting", "w_c", "T", "strategy", "run", "found", "true", "false",
                             "uncertainty", "alive"]


def test_settings_share_their_environments_and_match_the_experiment(tmp_path):
    from sim_bridge.run_batch import run_batch

    path = sw.run_sweep(base(), VARY, tmp_path, sw.Executor("serial"), block=12)
    rows = [r for r in csv.DictReader(open(path))
            if r["setting"] == "w_c=1.0,T=2" and r["strategy"] == "cooperative"]
    s = sc.apply_sets(base(), ["w_c=1", "T=2"])
    m = run_batch(s, "cooperative", range(12))
    assert [int(r["found"]) for r in rows] == m.found[:, -1].astype(int).tolist()
    # random ignores the planner keys: every setting saw the same runs
    rnd = {}
    for r in csv.DictReader(open(path)):
        if r["strategy"] == "random":
            rnd.setdefault(r["setting"], []).append(r["uncertainty"])
    assert len(set(map(tuple, rnd.values()))) == 1


def test_an_interrupted_sweep_resumes_without_redoing_finished_work(tmp_path):
    first = sw.run_sweep(base(), VARY, tmp_path, sw.Executor("serial"), block=4).read_text()
    parts = sorted((tmp_path / "parts").glob("*.json"))
    kept = {p: p.stat().st_mtime_ns for p in parts[3:]}
    for p in parts[:3]:
        p.unlink()  # as if the sweep had stopped before these
    calls = []
    orig = sw.run_task

    def counting(base_, task):
        calls.append(task)
        return orig(base_, task)

    sw.run_task, saved = counting, sw.run_task
    try:
        again = sw.run_sweep(base(), VARY, tmp_path, sw.Executor("serial"), block=4).read_text()
    finally:
        sw.run_task = saved
    assert again == first
    assert len(calls) == 3
    assert all(p.stat().st_mtime_ns == t for p, t in kept.items())


def test_bad_variations_are_refused(tmp_path):
    for vary in (["w_x=1,2"], ["T=0,1"], ["pc=0.05"], ["T"], ["seed=1,2"]):
        r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "sweep", "--vary", *vary,
                            "--out", str(tmp_path / "x")], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, (vary, r.stderr)


def test_sweep_command_writes_csv_and_figure(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "sweep", "--vary", "w_c=0,1",
                        "--runs", "4", "--set", "T_f=20", "--out", str(tmp_path), "-q",
                        "--workers", "2"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert len(list(csv.DictReader(open(tmp_path / "sweep.csv")))) == 2 * 3 * 4


def test_a_sweep_on_a_dask_scheduler_over_tcp_gives_the_same_csv(tmp_path):
    pytest.importorskip("dask.distributed")
    import os
    import signal
    import socket
    import time

    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        deadline = time.monotonic() + 30
        while True:  # until the scheduler listens
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "dask scheduler did not start"
                time.sleep(0.2)
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}",
             "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        got = sw.run_sweep(base(), VARY, tmp_path / "tcp",
                           sw.Executor("dask", None, f"tcp://127.0.0.1:{port}"), block=6)
        ref = sw.run_sweep(base(), VARY, tmp_path / "serial", sw.Executor("serial"), block=6)
        assert got.read_text() == ref.read_text()
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)


def test_a_sweep_plots_its_measures_against_a_varied_key_and_refuses_another(tmp_path):
    args = [sys.executable, "-m", "sim_bridge.cli", "sweep", "--runs", "3", "--set", "T_f=10",
            "--strategies", "cooperative", "--vary", "comm_range=1,inf", "--workers", "1",
            "-q", "--out"]
    r = subprocess.run([*args, str(tmp_path / "a"), "--plot", "comm_range"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    png = tmp_path / "a" / "sweep-comm_range.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    r = subprocess.run([*args, str(tmp_path / "b"), "--plot", "T"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "--plot" in r.stderr and not (tmp_path / "b" / "sweep.csv").exists()


def test_variations_given_as_a_mapping_are_read_as_vary_strings():
    assert sw.vary_from({"w_c": [0, 0.5, 1], "T": (2, 3)}) == sw.parse_vary(["w_c=0,0.5,1", "T=2,3"])
    assert sw.vary_from({"comm_range": [1, float("inf")], "attack_metric": "euclidean"}) == \
        sw.parse_vary(["comm_range=1,inf", "attack_metric=euclidean"])
    assert sw.vary_from(["w_c=0,1"]) == [("w_c", [0.0, 1.0])]
    for bad, words in (({"seed": [1, 2]}, "--vary seed: not a parameter"),
                       ({"w_x": [1]}, "w_x: unknown field"), ({"T": []}, "expected key=v1")):
        with pytest.raises(sc.ScenarioError, match=words):
            sw.vary_from(bad)


def test_a_sweep_in_memory_gives_the_rows_of_its_csv(tmp_path):
    tasks = sw.plan_tasks(base(), VARY, block=5)
    results = sw.run_tasks(base(), tasks, sw.Executor("serial"))
    columns, rows = sw.sweep_table(base(), VARY, tasks, results)
    path = sw.run_sweep(base(), VARY, tmp_path, sw.Executor("serial"), block=5)
    assert sw.sweep_csv(columns, rows) == path.read_bytes().decode()
    assert not (tmp_path / "elsewhere").exists()
