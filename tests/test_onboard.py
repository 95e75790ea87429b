"""Onboard planners: a companion process per vehicle, a simulated mesh, a ground that only
watches (coopsearch run --planners onboard, coopsearch onboard)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim_bridge import scenario as sc
from sim_bridge.runs import LoopOptions
from sim_bridge.runs import run_onboard
from sim_bridge.runs import run_direct


def rows(path: Path) -> list[list[str]]:
    with open(path) as f:
        return list(csv.reader(f))


def procs_with(text: str) -> list[int]:
    """Live processes whose command line contains ``text`` (Linux /proc)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().split(") ", 1)[1][0]
        except OSError:
            continue
        if text in cmd and state != "Z":
            pids.append(int(d.name))
    return pids


def wait_until(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.05)


def fly(tmp_path: Path, name: str, s, seed: int, **opts):
    out = tmp_path / name
    summary = run_onboard(s, "cooperative", seed, out, LoopOptions(planners="onboard", **opts))
    return summary, rows(out / "run.csv")


def direct(tmp_path: Path, s, seed: int) -> list[list[str]]:
    out = tmp_path / f"direct-{seed}"
    run_direct(s, "cooperative", seed, out)
    return rows(out / "run.csv")


def test_five_companion_processes_in_lockstep_equal_the_direct_run(tmp_path):
    """The paper preset, comm_range 3, comm_loss 0.3, 250 steps: byte for byte."""
    s = sc.apply_sets(sc.preset("paper"), ["comm_range=3", "comm_loss=0.3"])
    summary, got = fly(tmp_path, "onboard", s, 0)
    assert summary["error"] is None
    assert got == direct(tmp_path, s, 0)
    assert summary["world"]["kills"], "the comparison should see deaths"
    for v in summary["vehicles"]:
        assert v["planner"] == "searched to the end" if v["alive"] else \
            v["planner"].endswith("its vehicle was lost")
        assert v["planner_exit"] == (0 if v["alive"] else 1)
    assert summary["mesh"]["received"] > 0 and summary["mesh"]["malformed"] == 0
    assert not procs_with(str(tmp_path / "onboard")), "a companion outlived the run"


@pytest.mark.parametrize("sets, opts", [
    (["comm_range=4", "comm_delay=1", "comm_relay=true"], {}),
    ([], {}),
    (["comm_range=3", "comm_loss=0.3"], {"loss": 0.2}),
    (["comm_range=3", "comm_loss=0.3"], {"signing_key": bytes(range(32))}),
], ids=["relay-and-delay", "perfect-radio", "link-loss", "signed"])
def test_onboard_lockstep_equals_direct_with_relay_a_perfect_radio_lossy_links_and_signing(
        tmp_path, sets, opts):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=30", "pkill=0.4", *sets])
    summary, got = fly(tmp_path, "onboard", s, 3, **opts)
    assert summary["error"] is None
    assert got == direct(tmp_path, s, 3)
    if "signing_key" in opts:
        assert summary["mesh"]["unsigned"] == summary["mesh"]["bad_signature"] == 0
        assert summary["mesh"]["received"] > 0


def _kill_when(t_kill: int, sysid: int, marker: str):
    killed = {}

    def progress(t: int, m: dict, extra: str = "") -> None:
        if t == t_kill and not killed:
            pids = [p for p in procs_with(marker) if f"--sysid {sysid} " in
                    Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ").decode()]
            assert len(pids) == 1
            os.kill(pids[0], signal.SIGKILL)
            killed["at"] = t
    return progress, killed


def test_a_companion_killed_mid_run_leaves_the_others_searching_to_the_end(tmp_path):
    """Its vehicle's failsafe takes it home; the mesh and the ground let it go; the
    others finish with its stale record; the files say who stopped and when."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=40", "M=0"])
    out = tmp_path / "kill"
    progress, killed = _kill_when(10, 3, str(out))
    summary = run_onboard(s, "cooperative", 1, out, LoopOptions(planners="onboard"),
                          progress=progress)
    got = rows(out / "run.csv")
    assert killed["at"] == 10 and summary["error"] is None
    assert [int(r[0]) for r in got[1:]] == list(range(41))
    v3 = summary["vehicles"][2]
    assert v3["planner_exit"] == -signal.SIGKILL
    assert v3["planner"].startswith("silent after step") and not v3["alive"]
    assert 9 <= int(v3["planner"].split("step ")[1].split(":")[0]) <= 11
    assert summary["mesh"]["silent_planners"] == {"2": int(summary["mesh"]["silent_planners"]["2"])}
    for i in (0, 1, 3, 4):  # no threats: everyone else searched to the end
        v = summary["vehicles"][i]
        assert v["alive"] and v["planner"] == "searched to the end" and v["planner_exit"] == 0
        assert len(v["cells"]) == 41
    assert int(got[-1][5]) == 4
    assert not procs_with(str(out))


def _start_cli_run(out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
         "--planners", "onboard", "--set", "comm_range=4", "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def _running(out: Path) -> bool:
    return len(procs_with(f"{out}/config.toml")) == 5 and (out / "run.csv").exists() \
        and len(rows(out / "run.csv")) > 3


def _wait_running(proc: subprocess.Popen, out: Path) -> None:
    """Until the run's five companions search (a loaded machine starts six Python
    processes slowly); a run that ended first fails at once, saying why."""
    def running() -> bool:
        if proc.poll() is not None:
            raise AssertionError(f"the run ended first (status {proc.returncode}): "
                                 f"{proc.stderr.read().decode(errors='replace')[-1500:]}")
        return _running(out)
    wait_until(running, 180, "the search to run")


def test_ctrl_c_stops_the_run_and_every_companion(tmp_path):
    out = tmp_path / "ctrl-c"
    proc = _start_cli_run(out)
    try:
        _wait_running(proc, out)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        proc.wait(30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    assert proc.returncode == 130
    wait_until(lambda: not procs_with(str(out)), 15, "the companions to exit")
    assert '"status": "interrupted"' in (out / "status.json").read_text()


def test_a_run_killed_outright_takes_its_companions_with_it(tmp_path):
    out = tmp_path / "killed"
    proc = _start_cli_run(out)
    try:
        _wait_running(proc, out)
        proc.kill()  # no chance to clean up: the kernel tells the companions
        proc.wait(10)
        wait_until(lambda: not procs_with(str(out)), 15, "the companions to exit")
    finally:
        for pid in procs_with(str(out)):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("args, words", [
    (["--sysid", "9"], "--sysid 9 is not in the team"),
    (["--sysid", "1", "--team", "1,2"], "--team: 2 system ids for a team of N = 5"),
    (["--sysid", "1", "--mesh", "tcp:127.0.0.1:5"], "mesh endpoint 'tcp:127.0.0.1:5'"),
    (["--sysid", "1", "--team", "1,1,2,3,4"], "distinct system ids"),
])
def test_onboard_bad_input_is_one_line_and_exit_2(args, words):
    base = ["--connect", "udpin:127.0.0.1:0", "--mesh", "udpout:127.0.0.1:9"]
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "onboard", *base, *args],
                       capture_output=True, text=True, timeout=60)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr


def test_planners_onboard_refuses_what_it_cannot_do(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink",
                        "--planners", "onboard", "--gcs", "udpout:127.0.0.1:9", "--out",
                        str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--planners onboard" in r.stderr
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--planners", "onboard",
                        "--out", str(tmp_path / "y")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--planners onboard: with --transport mavlink" in r.stderr


def test_free_running_onboard_planners_decide_on_arrival_and_search_to_the_end(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=20", "M=0", "comm_range=6", "comm_loss=0.2"])
    summary, got = fly(tmp_path, "free", s, 2, lockstep=False, speedup=20)
    assert summary["error"] is None and summary["clock"] == "free-running x20"
    assert [int(r[0]) for r in got[1:]] == list(range(21))
    assert got[0][-1] == "messages_delivered" and sum(int(r[-1]) for r in got[1:]) > 0
    assert [int(r[-2]) for r in got[1:]] == [0] + [5] * 20  # every vehicle's news, each step
    assert all(v["alive"] and v["planner"] == "searched to the end" and v["planner_exit"] == 0
               for v in summary["vehicles"])
    assert float(got[-1][4]) < 0.99


def test_onboard_planners_fly_external_autopilots(tmp_path):
    """Three fake-autopilot processes as external vehicles (as SITL would be): the bridge
    makes their scans, one companion process flies each."""
    from test_closed_loop import _consecutive_free_ports

    base = _consecutive_free_ports(3)
    proc = subprocess.Popen(
        ["fake-autopilot", "--sysid", "11", "--autopilot", "px4", "--count", "3",
         "--connect", f"udpout:127.0.0.1:{base}", "--speedup", "20", "--quiet",
         "--home", "47.397742,8.545594,488"],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        s = sc.apply_sets(sc.preset("paper"), ["T_f=15", "M=0", "comm_range=6"])
        summary, got = fly(tmp_path, "ext", s, 0, step_timeout=20.0,
                           connect=tuple(f"udpin:127.0.0.1:{base + i}" for i in range(3)))
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(10)
    assert summary["error"] is None and summary["clock"] == "external"
    assert [v["sysid"] for v in summary["vehicles"]] == [11, 12, 13]
    assert [int(r[0]) for r in got[1:]] == list(range(16))
    assert all(v["planner"] == "searched to the end" for v in summary["vehicles"])
    assert not procs_with(str(tmp_path / "ext"))


def test_a_run_whose_every_planner_failed_before_its_first_step_is_a_failure_naming_why(tmp_path):
    from types import SimpleNamespace

    from sim_bridge.runs.mavlink_onboard import none_searched as _none_searched

    (tmp_path / "onboard-1.log").write_text("onboard 1: 1 vehicles answering\n"
                                            "coopsearch: error: requesting telemetry failed\n")
    none_flew = SimpleNamespace(cells=[[], [], []])
    why = _none_searched([1, 1, 1], none_flew, tmp_path)
    assert why is not None and why.endswith("coopsearch: error: requesting telemetry failed")
    assert _none_searched([1, 0, 1], none_flew, tmp_path) is None  # one searched to the end
    assert _none_searched([1, 1, 1], SimpleNamespace(cells=[[], [3], []]), tmp_path) is None
