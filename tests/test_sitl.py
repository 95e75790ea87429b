"""The search flown against real ArduCopter and PX4 SITL (:mod:`fake_autopilot.sitl`).

The binaries come from ``ARDUPILOT_SITL_BIN`` / ``ARDUPILOT_SITL_DEFAULTS`` and
``PX4_SITL_BIN`` / ``PX4_SITL_ETC`` (``.ci/run`` sources the machine's ``sitl/env.sh``;
on another machine, point them at your own builds). Without them these tests are
skipped, saying which variable is missing. Every test claims SITL instance numbers no
other test holds (lock files and the instances' own ports), so parallel workers never
share one; every process is stopped by the test that started it.

What real firmware is asked for here, on both stacks: the ground-planned search with
three vehicles over UDP, one of them killed mid-search; onboard planners, one companion per
vehicle; a whole plan uploaded with its fence and rally points and read back equal. On
ArduCopter also: three vehicles over its own TCP ports, given a signing key with
``setup-signing`` and flown signed.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fake_autopilot.sitl import STACKS, SitlVehicle, start_sitl, stop_all

pytestmark = pytest.mark.slow

# a small grid: the flights between cells are short, what is tested is the protocol
SMALL = ["--set", "M=0", "--set", "cell_size=10"]
RUN_TIMEOUT = 300.0


def _need(stack: str) -> None:
    missing = STACKS[stack].missing()
    if missing:
        pytest.skip(f"set {missing} to fly against {stack} SITL")


@pytest.fixture
def sitl(tmp_path):
    """``sitl(stack, n, **kw)``: started instances, all stopped at teardown."""
    started: list[SitlVehicle] = []

    def make(stack: str, n: int, **kw) -> list[SitlVehicle]:
        _need(stack)
        vs = start_sitl(stack, n, workdir=tmp_path / "sitl", **kw)
        started.extend(vs)
        return vs

    yield make
    stop_all(started)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "sim_bridge.cli", *args]


def _rows(path: Path) -> list[list[str]]:
    with open(path) as f:
        return list(csv.reader(f))


def _explain(r: subprocess.CompletedProcess | None, vs: list[SitlVehicle], out: Path) -> str:
    text = "" if r is None else (r.stdout or "") + (r.stderr or "")
    summary = out / "summary.json"
    if summary.exists():
        text += "\nsummary error: " + str(json.loads(summary.read_text()).get("error"))
    for v in vs:
        if not v.alive:
            text += f"\n{v.stack} {v.instance} exited: {v.output()[-800:]}"
    return text


def _search(out: Path, vs: list[SitlVehicle], steps: int, *more: str) -> subprocess.CompletedProcess:
    connects = [a for v in vs for a in ("--connect", v.connect)]
    return subprocess.run(_cli("run", "--transport", "mavlink", *connects, *SMALL,
                               "--steps", str(steps), "--out", str(out), "--quiet", *more),
                          capture_output=True, text=True, timeout=RUN_TIMEOUT)


def _check_complete(out: Path, steps: int, alive: int) -> dict:
    rows = _rows(out / "run.csv")
    assert rows[0][:6] == ["t", "found", "true", "false", "uncertainty", "alive"]
    assert [int(r[0]) for r in rows[1:]] == list(range(steps + 1))
    assert int(rows[-1][5]) == alive
    assert float(rows[-1][4]) < 1.0  # the scans were learned from
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("stack", ["ardupilot", "px4"])
def test_the_ground_flies_three_sitl_vehicles_over_udp_and_one_killed_mid_search_is_lost(sitl, tmp_path,
                                                                                         stack):
    """Three vehicles search; at step 2 the third one's process is killed (it stops talking
    at once, as a vehicle shot down does): it is lost for its silence, the two others
    finish every step."""
    vs = sitl(stack, 3)
    out = tmp_path / "run"
    connects = [a for v in vs for a in ("--connect", v.connect)]
    steps = 10
    run = subprocess.Popen(_cli("run", "--transport", "mavlink", *connects, *SMALL,
                                "--steps", str(steps), "--out", str(out), "--quiet"),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           start_new_session=True)
    try:
        deadline = time.monotonic() + RUN_TIMEOUT
        while not ((out / "run.csv").exists() and len(_rows(out / "run.csv")) >= 4):
            assert run.poll() is None, _explain(None, vs, out) + run.communicate()[1]
            assert time.monotonic() < deadline, "the search did not reach step 2"
            time.sleep(0.2)
        vs[2].kill()
        stdout, stderr = run.communicate(timeout=RUN_TIMEOUT)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait(10)
    assert run.returncode == 0, stdout + stderr + _explain(None, vs, out)
    summary = _check_complete(out, steps, alive=2)
    assert summary["error"] is None
    assert [v["sysid"] for v in summary["vehicles"]] == sorted(v.sysid for v in vs)
    lost = summary["vehicles"][2]
    assert not lost["alive"] and "silent" in lost["lost"], lost
    assert 3 <= len(lost["cells"]) < steps + 1
    assert all(v["alive"] and len(v["cells"]) == steps + 1 for v in summary["vehicles"][:2])
    assert summary["world"]["scans"] >= 2 * steps + 2


def test_onboard_planners_fly_px4_sitl_vehicles_one_companion_each(sitl, tmp_path):
    stack = "px4"  # ArduCopter's: the README's recipe below
    vs = sitl(stack, 3)
    out = tmp_path / "onboard"
    r = _search(out, vs, 6, "--planners", "onboard", "--set", "comm_range=6")
    assert r.returncode == 0, _explain(r, vs, out)
    summary = _check_complete(out, 6, alive=3)
    assert [v["planner"] for v in summary["vehicles"]] == ["searched to the end"] * 3
    assert all((out / f"onboard-{i}.log").exists() for i in (1, 2, 3))


def _ground(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mission_ctrl.cli", *args], capture_output=True,
                          text=True, timeout=RUN_TIMEOUT)


@pytest.mark.parametrize("stack", ["ardupilot", "px4"])
def test_a_whole_plan_with_fence_and_rally_points_uploads_and_reads_back_equal(sitl, tmp_path, stack):
    from mission_ctrl.plans import read_mission_file
    from mission_ctrl.plans.transfer import differences

    r = subprocess.run(_cli("plan", "--preset", "paper", "--seed", "3", "--out", str(tmp_path / "plan")),
                       capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert r.returncode == 0, r.stderr
    plan_file = tmp_path / "plan" / "vehicle-1.plan"
    doc = json.loads(plan_file.read_text())
    lat, lon, _ = doc["mission"]["plannedHomePosition"]
    doc["rallyPoints"]["points"] = [[lat + 0.001, lon + 0.001, 30.0], [lat - 0.001, lon + 0.002, 40.0]]
    plan_file.write_text(json.dumps(doc))  # an operator's rally points, as QGroundControl adds them
    (v,) = sitl(stack, 1, transport="tcp" if stack == "ardupilot" else "udp")
    up = _ground("upload", "--connect", v.connect, "--sysid", str(v.sysid), "--fence", str(plan_file))
    assert up.returncode == 0, up.stdout + up.stderr + _explain(None, [v], tmp_path)
    back_file = tmp_path / "back.plan"
    down = _ground("download", "--connect", v.connect, "--sysid", str(v.sysid), "--fence",
                   "--out", str(back_file))
    assert down.returncode == 0, down.stdout + down.stderr
    sent, back = read_mission_file(plan_file), read_mission_file(back_file)
    with_home = stack == "ardupilot"
    assert len(sent.items) == len(back.items) > 200
    assert differences(sent.vehicle_items(with_home), back.vehicle_items(with_home), with_home) == []
    assert len(back.fence_items()) == len(sent.fence_items()) == 24
    assert differences(sent.fence_items(), back.fence_items()) == []
    assert differences(sent.rally_items(), back.rally_items()) == []


def test_three_arducopter_sitl_vehicles_take_a_signing_key_and_fly_the_search_signed_over_tcp(sitl, tmp_path):
    """ArduCopter's own TCP ports (5760 + 10 i); each vehicle is given the key
    (setup-signing), then the whole search is signed."""
    vs = sitl("ardupilot", 3, transport="tcp")
    key = tmp_path / "key"
    key.write_text("the team's passphrase")
    for v in vs:
        r = _ground("setup-signing", "--connect", v.connect, "--sysid", str(v.sysid), "--signing-key", str(key))
        assert r.returncode == 0, r.stdout + r.stderr + _explain(None, vs, tmp_path)
    out = tmp_path / "signed"
    r = _search(out, vs, 6, "--signing-key", str(key))
    assert r.returncode == 0, _explain(r, vs, out)
    summary = _check_complete(out, 6, alive=3)
    assert summary["error"] is None
    assert [v["sysid"] for v in summary["vehicles"]] == sorted(v.sysid for v in vs)
    assert all(v["alive"] and len(v["cells"]) == 7 for v in summary["vehicles"])
    assert summary["link"]["received"] > 0
    assert summary["link"]["unsigned"] == summary["link"]["bad_signature"] == 0
    # ArduPilot enforces signing on its other ports (SITL's SERIAL0 counts as USB, where it
    # takes unsigned frames too, as on a real vehicle's USB): SERIAL1 is TCP 5762 + 10 i
    serial1 = f"tcp:127.0.0.1:{5762 + 10 * vs[0].instance}"
    plain = _ground("download", "--connect", serial1, "--sysid", str(vs[0].sysid), "--timeout", "5",
                    "--out", str(tmp_path / "unsigned.plan"))
    assert plain.returncode == 1 and not (tmp_path / "unsigned.plan").exists(), plain.stdout + plain.stderr
    signed = _ground("download", "--connect", serial1, "--sysid", str(vs[0].sysid), "--signing-key", str(key),
                     "--out", str(tmp_path / "signed.plan"))
    assert signed.returncode == 0 and (tmp_path / "signed.plan").exists(), signed.stdout + signed.stderr


README = Path(__file__).resolve().parent.parent / "README.md"


def _end_session(proc: subprocess.Popen) -> None:
    """SIGTERM to every process of ``proc``'s session, then SIGKILL to what is left."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.1)
    proc.wait(10)


def _logs(where: Path, out: str) -> str:
    """The end of each SITL log the README line wrote, and the run's own summary error."""
    text = ""
    for log in sorted(where.glob("*/*.log")):
        text += f"\n--- {log.relative_to(where)}:\n" + log.read_text(errors="replace")[-600:]
    summary = where / out / "summary.json"
    if summary.exists():
        text += "\nsummary error: " + str(json.loads(summary.read_text()).get("error"))
    return text


def _readme_line(start: str) -> str:
    (line,) = [ln for ln in README.read_text().splitlines() if ln.startswith(start)]
    return line


@pytest.mark.parametrize("stack, start, out, planners", [
    ("ardupilot", "for i in 0 1 2; do mkdir -p sitl-", "sitl", "onboard"),
    ("px4", "for i in 0 1 2; do mkdir -p px4-", "px4", "ground")], ids=["ardupilot", "px4"])
def test_the_readme_sitl_recipe_runs_as_written(tmp_path, stack, start, out, planners):
    """The README's line, unchanged, on the instances it names (0-2, held meanwhile so
    that no other test starts SITL on them): three vehicles, ten steps, all home."""
    from fake_autopilot.sitl import hold_instances

    _need(stack)
    line = _readme_line(start)
    with hold_instances(stack, [0, 1, 2]):
        run = subprocess.Popen(["bash", "-c", line], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            stdout, stderr = run.communicate(timeout=RUN_TIMEOUT)
        finally:
            _end_session(run)  # whatever of the line is still running, SITL included
    # the line's status is its last command's (the kill): the run's own output says how it went
    said = line + "\n" + stdout[-2000:] + stderr[-2000:] + _logs(tmp_path, out)
    assert run.returncode == 0, said
    try:
        summary = _check_complete(tmp_path / out, 10, alive=3)
    except (AssertionError, FileNotFoundError, IndexError) as e:
        raise AssertionError(f"{e}\n{said}") from e
    assert summary["error"] is None
    assert summary.get("planners", "ground") == planners
