"""The plugin's fixtures against real SITL: ``--fake-autopilot sitl-ardupilot`` / ``sitl-px4``.

The SITL tests (marked slow) need ``ARDUPILOT_SITL_BIN``, ``ARDUPILOT_SITL_DEFAULTS``,
``PX4_SITL_BIN`` and ``PX4_SITL_ETC`` (``. sitl/env.sh``; CI sets them) and are skipped,
naming the variable, without them. The usage errors need no SITL at all. Every SITL process
is started by a fixture of the plugin, which stops it at teardown.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from fake_autopilot.pytest_plugin import SITL
from fake_autopilot.sitl import STACKS
from fake_autopilot.sitl_fleet import MONITOR_SYSID, Unavailable

pytest_plugins = ["pytester"]
ROOT = Path(__file__).resolve().parents[1]
RUN_TIMEOUT = 280.0
mav = mavutil.mavlink


def _need(*choices: str) -> None:
    for choice in choices:
        missing = STACKS[SITL[choice][0]].missing()
        if missing:
            pytest.skip(f"set {missing} to run the fixtures against {choice}")


def _pytest(*args: str, env: dict[str, str] | None = None, shell: str | None = None) -> subprocess.CompletedProcess:
    """pytest in a child process from the repository root, reporting every outcome (-rA)."""
    env = {**os.environ, "PYTEST_ADDOPTS": "-rA -p no:cacheprovider", **(env or {})}
    argv = ["bash", "-c", shell] if shell else [sys.executable, "-m", "pytest", *args]
    return subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT)


def _outcomes(r: subprocess.CompletedProcess) -> dict[str, str]:
    """test name -> its -rA line (``PASSED tests/..::name``, ``SKIPPED [1] file:line: reason``)."""
    out: dict[str, str] = {}
    for line in r.stdout.splitlines():
        m = re.match(r"(PASSED|FAILED|ERROR) \S+::(\w+)", line)
        if m:
            out[m.group(2)] = line
    return out


def _skips(r: subprocess.CompletedProcess) -> list[str]:
    return [line for line in r.stdout.splitlines() if line.startswith("SKIPPED")]


def readme_recipe() -> str:
    """The README's command that runs the example against real SITL, as written."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = [line.strip() for block in re.findall(r"```\n(.*?)```", text, flags=re.S)
             for line in block.splitlines() if "--fake-autopilot sitl-" in line]
    assert len(found) == 1, found
    return found[0]


# -- usage errors: no SITL needed --------------------------------------------------------
@pytest.mark.parametrize("choice, var", [("sitl-px4", "PX4_SITL_BIN"), ("sitl-ardupilot", "ARDUPILOT_SITL_DEFAULTS")])
def test_a_missing_variable_is_a_one_line_usage_error_naming_it(choice, var, tmp_path):
    (tmp_path / "test_x.py").write_text("def test_x(fake_vehicle):\n    pass\n")
    env = {k: v for k, v in os.environ.items() if k not in SITL[choice][1]}
    env.update({k: str(tmp_path / "test_x.py") for k in SITL[choice][1] if k != var})  # the others set
    r = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", str(tmp_path), "--fake-autopilot",
                        choice], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == pytest.ExitCode.USAGE_ERROR, r.stdout + r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("ERROR:")]
    assert len(errors) == 1 and var in errors[0] and choice in errors[0], r.stderr


@pytest.mark.parametrize("args, text", [
    (["--fake-lockstep"], "no lockstep clock"),
    (["--fake-loss", "0.1"], "no fault injection (loss)"),
    (["--fake-latency-ms", "20"], "no fault injection (latency_ms)"),
], ids=["lockstep", "loss", "latency"])
def test_what_only_the_simulator_does_is_a_usage_error_with_sitl(pytester, args, text):
    pytester.makepyfile(test_inner="def test_inner(): pass\n")
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", "--fake-autopilot", "sitl-px4", *args)
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    assert text in str(result.stderr)


def test_a_marker_asking_for_sitl_without_its_variables_stops_the_run(pytester, monkeypatch):
    monkeypatch.delenv("PX4_SITL_BIN", raising=False)
    pytester.makepyfile(test_inner="""
import pytest

@pytest.mark.fake_autopilot(autopilot="sitl-px4")
def test_inner(fake_vehicle):
    pass
""")
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    assert "PX4_SITL_BIN" in str(result.stderr)


def test_the_plugin_spells_out_the_stacks_variables():
    assert {choice: STACKS[flavour].variables for choice, (flavour, _) in SITL.items()} == \
           {choice: variables for choice, (_, variables) in SITL.items()}


# -- the example against real SITL ---------------------------------------------------------
@pytest.mark.slow
def test_the_readme_recipe_runs_the_example_on_ardupilot_sitl_and_says_why_it_skips_the_rest():
    _need("sitl-ardupilot", "sitl-px4")  # its fleet of three asks for PX4
    r = _pytest(shell=readme_recipe())
    ran = _outcomes(r)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    for name in ("test_mavsdk_arms_and_takes_off", "test_pymavlink_arms_and_takes_off", "test_fleet_of_three_px4",
                 "test_free_running_step_waits_for_simulated_time"):
        assert ran.get(name, "").startswith("PASSED"), (name, r.stdout[-3000:])
    skips = "\n".join(_skips(r))
    assert "no lockstep clock" in skips  # the marker's and the factory's lockstep=True
    assert "needs the fake simulator: fake_vehicle.vehicle" in skips  # the handle's fake-only object
    assert "vehicle='boat'" in skips  # a fake-only vehicle setting


@pytest.mark.slow
def test_the_example_on_px4_sitl_keeps_the_system_ids_it_can_and_skips_the_others():
    _need("sitl-px4")
    example = "tests/test_plugin_example.py"
    tests = ["test_fleet_of_three_px4", "test_free_running_step_waits_for_simulated_time",
             "test_lockstep_time_moves_only_when_stepped", "test_fleet_spacing_and_sysids",
             "test_explicit_none_means_the_option_value"]
    r = _pytest(*[f"{example}::{t}" for t in tests], "--fake-autopilot", "sitl-px4", "--fake-speedup", "10")
    ran = _outcomes(r)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert [t for t in tests if ran.get(t, "").startswith("PASSED")] == tests[:2], r.stdout[-3000:]
    skips = "\n".join(_skips(r))
    assert "no lockstep clock" in skips
    assert "PX4 SITL has system ids 1-10 only (instance + 1); asked for 10-12" in skips
    assert "system id 1 is running already in this test" in skips


# -- state against what the client saw -------------------------------------------------------
def _fly_up(url: str, sysid: int, ardupilot: bool, wait_until: Any, settled: Any) -> tuple[Any, list[Any]]:
    """pymavlink: arm, take off to 10 m; the client's first GLOBAL_POSITION_INT above 9 m once
    ``settled()``, and everything the client received."""
    conn = mavutil.mavlink_connection(url, source_system=255)
    seen: list[Any] = []
    try:
        def recv(mtype: str, cond: Any = lambda m: True, timeout: float = 10.0) -> Any:
            def match() -> Any:  # everything that has arrived, never blocking
                while (m := conn.recv_match()) is not None:
                    seen.append(m)
                    if m.get_type() == mtype and cond(m):
                        return m
                return None
            return wait_until(match, timeout=timeout, what=mtype, poll=0.01)

        def command(cmd: int, *params: float) -> int:
            for _ in range(5):
                conn.mav.command_long_send(sysid, 1, cmd, 0, *params, *[0.0] * (7 - len(params)))
                try:
                    return recv("COMMAND_ACK", lambda m: m.command == cmd, timeout=1.0).result
                except TimeoutError:
                    pass
            raise TimeoutError(f"no COMMAND_ACK for {cmd}")

        recv("HEARTBEAT")
        assert command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000) == 0
        home = recv("GLOBAL_POSITION_INT")
        if ardupilot:
            assert command(mav.MAV_CMD_DO_SET_MODE, 1, conn.mode_mapping()["GUIDED"]) == 0
        wait_until(lambda: command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0, timeout=20, what="armed", poll=0.2)
        nan = float("nan")
        target = 10.0 if ardupilot else (home.alt - home.relative_alt) / 1000 + 10.0
        assert command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, target) == 0
        pos = recv("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 9000 and settled(), timeout=30)
        return pos, seen
    finally:
        conn.close()


@pytest.mark.slow
@pytest.mark.parametrize("choice, mode, tolerance_m", [
    ("sitl-ardupilot", "GUIDED", 0.3),  # its EKF follows SITL's truth within centimetres
    ("sitl-px4", "AUTO.LOITER", 1.5),   # PX4's estimate of SIH's truth: about a metre off
])
def test_state_is_the_sitls_truth_and_agrees_with_what_the_client_saw(fake_fleet, choice, mode, tolerance_m):
    _need(choice)
    v = fake_fleet(1, autopilot=choice, speedup=5)[0]
    before = v.state
    assert (before.sysid, before.armed, before.airborne, before.alive) == (v.sysid, False, False, True)
    assert before.alt == pytest.approx(0.0, abs=0.05) and before.speed == pytest.approx(0.0, abs=0.1)
    pos, seen = _fly_up(v.pymavlink_url, v.sysid, choice == "sitl-ardupilot", v.wait_until,
                        lambda: v.state.mode == mode)  # PX4: AUTO.TAKEOFF until it holds
    truth = v.state
    assert truth.armed and truth.airborne and truth.mode == mode and truth.alive
    assert truth.time > before.time
    assert truth.alt_amsl == pytest.approx(pos.alt / 1000, abs=tolerance_m)  # same reference: sea level
    assert truth.alt == pytest.approx(truth.alt_amsl - before.alt_amsl, abs=1e-6)
    assert truth.alt > 8.0
    assert (truth.lat, truth.lon) == (pytest.approx(pos.lat / 1e7, abs=2e-5), pytest.approx(pos.lon / 1e7, abs=2e-5))
    assert v.sysid in {m.get_srcSystem() for m in seen}
    assert MONITOR_SYSID not in {m.get_srcSystem() for m in seen}  # the state's channel never reached the client
    with pytest.raises(Unavailable, match="needs the fake simulator"):
        v.vehicle  # the plugin turns this into a skip when a test lets it escape


@pytest.mark.slow
def test_every_sitl_process_is_stopped_at_teardown_even_when_the_test_fails(pytester):
    _need("sitl-ardupilot")
    pids = pytester.path / "pids"
    pytester.makepyfile(test_inner=f"""
def test_inner(fake_fleet):
    fleet = fake_fleet(2)
    open({str(pids)!r}, "w").write(" ".join(str(v.sitl.process.pid) for v in fleet))
    assert fleet.sysids == [1, 2] and [v.state.alive for v in fleet] == [True, True]
    assert False, "the test fails"
""")
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", "--fake-autopilot", "sitl-ardupilot")
    result.assert_outcomes(failed=1)
    assert "the test fails" in str(result.stdout)
    for pid in map(int, pids.read_text().split()):
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)  # reaped by the fixture: no such process left
