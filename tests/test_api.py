"""The Python API: the same results as the commands' files, nothing written without
``out``, and bad input refused with the commands' one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim_bridge import api
from sim_bridge.experiment import SUMMARY_COLUMNS


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "sim_bridge.cli", *args], capture_output=True,
                          text=True, timeout=180, cwd=cwd)


def text(path: Path) -> str:
    return path.read_bytes().decode()  # as written: the CSVs end their lines with CRLF


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_an_experiment_gives_back_the_commands_csvs_as_arrays_and_records(tmp_path,
                                                                          monkeypatch):
    r = cli("experiment", "--runs", "4", "--seed", "3", "--set", "T_f=30", "--out",
            str(tmp_path / "cli"), "-q")
    assert r.returncode == 0, r.stderr
    monkeypatch.chdir(tmp_path)
    res = api.experiment(api.scenario(T_f=30), runs=4, seed=3)
    assert res.out is None and sorted(p.name for p in tmp_path.iterdir()) == ["cli"]
    assert res.summary_csv() == text(tmp_path / "cli" / "summary.csv")
    assert res.runs_csv() == text(tmp_path / "cli" / "runs.csv")
    assert res.strategies == ("cooperative", "greedy", "random")
    for name in res.strategies:
        for metric in ("found", "true", "false", "uncertainty", "alive"):
            assert res.arrays[name][metric].shape == (4, 31)
        assert np.array_equal(res[name].found, res.arrays[name]["found"])
    recs = res.to_records()
    assert len(recs) == 3 * 31 and tuple(recs[0]) == SUMMARY_COLUMNS
    assert recs[-1]["found_mean"] == pytest.approx(res["random"].found[:, -1].mean())
    assert len(res.to_records("runs")) == 12
    mean, half = res.interval("cooperative", "uncertainty")
    assert mean.shape == half.shape == (31,) and (half >= 0).all()
    assert "paired differences first - second" in res.report()
    # with out: the command's folder, byte for byte (figures included)
    again = api.experiment(api.scenario(T_f=30), runs=4, seed=3, out=tmp_path / "api")
    assert again.out == tmp_path / "api"
    assert files(tmp_path / "api") == files(tmp_path / "cli")


def test_a_run_gives_back_run_csv_and_the_summary(tmp_path, monkeypatch):
    r = cli("run", "--seed", "4", "--steps", "60", "--strategy", "greedy", "--out",
            str(tmp_path / "cli"), "-q")
    assert r.returncode == 0, r.stderr
    monkeypatch.chdir(tmp_path)
    seen = []
    res = api.run("paper", "greedy", seed=4, steps=60, progress=lambda t, m: seen.append(t))
    assert res.out is None and sorted(p.name for p in tmp_path.iterdir()) == ["cli"]
    assert seen == list(range(61))
    assert res.run_csv() == text(tmp_path / "cli" / "run.csv")
    doc = json.loads(text(tmp_path / "cli" / "summary.json"))
    assert {k: v for k, v in res.summary.items() if k != "elapsed_s"} == \
        {k: v for k, v in doc.items() if k != "elapsed_s"}
    m = res.metrics
    assert m["t"].tolist() == list(range(61)) and m["found"][-1] == res.final["found"]
    assert [len(p) for p in res.paths] == [len(v["cells"]) for v in doc["vehicles"]]
    assert res.scenario.search.T_f == 60 and res.seed == 4 and res.error is None
    out = api.run("paper", "greedy", seed=4, steps=60, out=tmp_path / "api")
    got, want = files(tmp_path / "api"), files(tmp_path / "cli")
    assert got.keys() == want.keys()
    assert all(got[k] == want[k] for k in got if k != "summary.json")
    assert out.summary["final"] == doc["final"]


def test_a_sweep_gives_back_its_records(tmp_path, monkeypatch):
    r = cli("sweep", "--runs", "3", "--set", "T_f=20", "--vary", "w_c=0,1", "--workers", "1",
            "--strategies", "cooperative,random", "--out", str(tmp_path / "cli"), "-q")
    assert r.returncode == 0, r.stderr
    monkeypatch.chdir(tmp_path)
    res = api.sweep(api.scenario(T_f=20), {"w_c": [0, 1]}, runs=3, workers=1,
                    strategies=["cooperative", "random"])
    assert res.out is None and sorted(p.name for p in tmp_path.iterdir()) == ["cli"]
    assert res.sweep_csv() == text(tmp_path / "cli" / "sweep.csv")
    recs = res.records
    assert len(recs) == 2 * 2 * 3 and recs[0]["setting"] == "w_c=0.0" and recs[0]["w_c"] == 0.0
    summary = res.summary()
    assert [(s["setting"], s["strategy"], s["runs"]) for s in summary] == [
        ("w_c=0.0", "cooperative", 3), ("w_c=0.0", "random", 3),
        ("w_c=1.0", "cooperative", 3), ("w_c=1.0", "random", 3)]
    # the --vary strings say the same
    same = api.sweep(api.scenario(T_f=20), ["w_c=0,1"], runs=3, workers=1,
                     strategies="cooperative,random")
    assert same.rows == res.rows


def test_a_plan_gives_back_each_vehicles_cells_and_mission(tmp_path, monkeypatch):
    r = cli("plan", "--seed", "3", "--steps", "40", "--out", str(tmp_path / "cli"))
    assert r.returncode == 0, r.stderr
    monkeypatch.chdir(tmp_path)
    res = api.plan(seed=3, steps=40)
    assert res.out is None and sorted(p.name for p in tmp_path.iterdir()) == ["cli"]
    assert len(res.cells) == 5 and all(len(c) == 41 for c in res.cells)
    assert f"expected coverage: {res.expected['coverage']:.1f}" in r.stdout
    from mission_ctrl.plans import read_plan

    for i, mission in enumerate(res.missions):
        assert len(mission.items) == len(res.cells[i]) + 2  # takeoff, the cells, RTL
        assert len(read_plan(tmp_path / "cli" / f"vehicle-{i + 1}.plan").items) == len(mission.items)
    written = api.plan(seed=3, steps=40, out=tmp_path / "api")
    assert files(tmp_path / "api") == files(tmp_path / "cli")
    assert sorted(p.name for p in written.files) == sorted(
        p for p in files(tmp_path / "cli") if p.startswith(("vehicle-", "search")))


def _cli_error(*args, cwd):
    r = cli(*args, cwd=cwd)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert line.count("\n") == 0 and line.startswith("coopsearch: error: ")
    return line[len("coopsearch: error: "):]


@pytest.mark.parametrize("argv, call", [
    (["run", "--strategy", "nope"], lambda out: api.run(strategy="nope", out=out)),
    (["run", "--steps", "0"], lambda out: api.run(steps=0, out=out)),
    (["run", "--set", "pc=0.01"], lambda out: api.run(api.scenario(sets=["pc=0.01"]), out=out)),
    (["experiment", "--runs", "0"], lambda out: api.experiment(runs=0, out=out)),
    (["experiment", "--strategies", "cooperative,sneaky"],
     lambda out: api.experiment(strategies="cooperative,sneaky", out=out)),
    (["experiment", "--preset", "nope"], lambda out: api.experiment("nope", out=out)),
    (["sweep", "--vary", "w_x=1,2"], lambda out: api.sweep(vary={"w_x": [1, 2]}, out=out)),
    (["sweep", "--vary", "T=0,1"], lambda out: api.sweep(vary={"T": [0, 1]}, out=out)),
    (["sweep", "--vary", "w_c=0,1", "--plot", "T"],
     lambda out: api.sweep(vary={"w_c": [0, 1]}, plots=["T"], out=out)),
    (["plan", "--format", "kml"], lambda out: api.plan(formats=["kml"], out=out)),
])
def test_bad_input_raises_the_commands_one_line_error_and_makes_no_folder(tmp_path, argv, call):
    """The same error as the command's, worded in the command's flags where it names a
    parameter (a UsageError), word for word otherwise; no folder made either way."""
    from mission_ctrl.cli import flag_of

    want = _cli_error(*argv, "--out", str(tmp_path / "cli"), cwd=tmp_path)
    with pytest.raises((api.ScenarioError, api.UsageError)) as e:
        call(tmp_path / "api")
    said = e.value.worded(flag_of) if isinstance(e.value, api.UsageError) else str(e.value)
    assert said == want
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_used_folder_is_refused_in_pythons_words_and_in_the_commands():
    """The API says ``out`` and ``force=True``, the command ``--out`` and ``--force``."""
    import tempfile

    from mission_ctrl.cli import flag_of

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        api.run(steps=2, out=out)
        with pytest.raises(api.UsageError) as e:
            api.run(steps=2, out=out)
        assert str(e.value).startswith(f"out {out}: already holds a run's files")
        assert "give force=True to remove them first" in str(e.value)
        assert "--" not in str(e.value)
        assert e.value.worded(flag_of).startswith(f"--out {out}: already holds")
        assert "give --force to remove them first" in e.value.worded(flag_of)
        assert api.run(steps=2, out=out, force=True).summary["error"] is None


def test_the_transport_and_its_options_are_checked():
    for kwargs, words in (({"transport": "pigeon"}, "transport 'pigeon'"),
                          ({"loss": 0.1}, "loss: only with transport='mavlink'"),
                          ({"transport": "mavlink", "loss": 1.5}, "loss: 1.5: must be in"),
                          ({"transport": "mavlink", "warp": 9}, "warp: not an option"),
                          ({"transport": "mavlink", "connect": ("tcp-ish:x",)}, "connect:"),
                          ({"transport": "mavlink", "autopilot": "betaflight"}, "autopilot:")):
        with pytest.raises(api.ScenarioError, match=words):
            api.run(steps=3, **kwargs)


def test_scenarios_and_presets():
    s = api.scenario("paper", sets=["T=4"], T_f=40, w_c=0.5)
    assert (s.search.T, s.search.T_f, s.search.w_c) == (4, 40, 0.5)
    assert api.scenario(s) == s and api.scenario(s, N=3).search.N == 3
    [paper] = [p for p in api.presets() if p.name == "paper"]
    assert "Section V" in paper.description
    with pytest.raises(api.ScenarioError, match="pk: unknown field"):
        api.scenario(pk=0.3)
    with pytest.raises(api.ScenarioError, match="give one of them"):
        api.scenario("paper", file="x.toml")
    assert api.experiment_scenario(strategies="cooperative", ablation=True).experiment.strategies[1:] \
        == ("cooperative:w_c=0", "cooperative:T=1", "cooperative:T=2", "cooperative:T=4")


def test_the_api_is_reachable_from_the_package():
    import sim_bridge

    assert sim_bridge.api.run is api.run
