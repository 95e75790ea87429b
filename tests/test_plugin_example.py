"""What a test of your own MAVLink code looks like with the coopsearch pytest plugin.

``pip install coopsearch`` registers the plugin (entry point ``pytest11``: ``coopsearch``);
any test may then ask for ``fake_vehicle`` (one simulated vehicle, running) or
``fake_fleet`` (a factory of fleets). The client under test connects to
``fake_vehicle.mavsdk_url`` or ``fake_vehicle.pymavlink_url`` exactly as it would connect to
PX4 or ArduPilot SITL, and the test checks what the client saw against
``fake_vehicle.state``, the simulator's true state. The first three tests are the
documented example (docs/testing.md shows them); they pass with either flavour
(``--fake-autopilot ardupilot``) and clock (``--fake-lockstep``). The rest test the plugin.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import socket
import threading
from pathlib import Path
from typing import Any, Iterator

import pytest
from pymavlink import mavutil

pytest_plugins = ["pytester"]


# -- the example ----------------------------------------------------------------------------
@pytest.fixture
def gcs() -> Iterator[Any]:
    """A MAVSDK ground station (the native ``mavsdk`` 4.x binding), destroyed after the test."""
    mavsdk = pytest.importorskip("mavsdk")
    m = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    yield m
    m.destroy()


def test_mavsdk_arms_and_takes_off(fake_vehicle, gcs):
    from mavsdk.plugins.action import Action, ActionError
    from mavsdk.plugins.telemetry import Telemetry

    gcs.add_any_connection(fake_vehicle.mavsdk_url)
    system = fake_vehicle.wait_until(lambda: gcs.first_autopilot(0.5), timeout=10, what="an autopilot")
    assert system.get_system_id() == fake_vehicle.sysid
    telemetry, action = Telemetry(system), Action(system)
    telemetry.set_rate_position(10.0)  # ArduPilot streams nothing until asked

    def arm() -> bool:  # ArduPilot refuses while its sensors settle (5 simulated s)
        try:
            action.arm()
            return True
        except ActionError:
            return False

    action.set_takeoff_altitude(10.0)
    fake_vehicle.wait_until(arm, timeout=10, what="arming accepted", poll=0.2)
    action.takeoff()
    fake_vehicle.wait_until(lambda: telemetry.position().relative_altitude_m > 9.9, timeout=20, what="10 m")
    truth = fake_vehicle.state  # what the simulator knows, to check what the client saw
    assert truth.armed and truth.airborne
    assert truth.alt == pytest.approx(telemetry.position().relative_altitude_m, abs=0.2)


def test_pymavlink_arms_and_takes_off(fake_vehicle):
    conn = mavutil.mavlink_connection(fake_vehicle.pymavlink_url, source_system=255)
    try:
        def recv(mtype: str, cond: Any = lambda m: True, timeout: float = 10.0) -> Any:
            def match() -> Any:  # never blocks: a lockstep clock moves while it waits
                m = conn.recv_match(type=mtype)
                return m if m is not None and cond(m) else None
            return fake_vehicle.wait_until(match, timeout=timeout, what=mtype)

        hb = recv("HEARTBEAT", lambda m: m.get_srcComponent() == 1)  # the autopilot's, not its payload's
        assert conn.target_system == fake_vehicle.sysid
        mav = mavutil.mavlink
        ardupilot = hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA

        def command(cmd: int, *params: float) -> int:
            """COMMAND_LONG, sent again until acknowledged (a lossy link drops either)."""
            for confirmation in range(5):
                conn.mav.command_long_send(conn.target_system, 1, cmd, confirmation, *params,
                                           *[0.0] * (7 - len(params)))
                try:
                    return recv("COMMAND_ACK", lambda m: m.command == cmd, timeout=1.0).result
                except TimeoutError:
                    pass
            raise TimeoutError(f"no COMMAND_ACK for command {cmd}")

        # ArduPilot streams nothing until asked: GLOBAL_POSITION_INT at 10 Hz
        assert command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000) == 0
        home = recv("GLOBAL_POSITION_INT")
        # ArduPilot takes off in GUIDED to an altitude above home; PX4 to one above sea level
        if ardupilot:
            assert command(mav.MAV_CMD_DO_SET_MODE, 1, conn.mode_mapping()["GUIDED"]) == 0
        fake_vehicle.wait_until(lambda: command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0,
                                timeout=10, what="arming accepted", poll=0.2)
        target = 10.0 if ardupilot else (home.alt - home.relative_alt) / 1000 + 10.0
        nan = float("nan")
        assert command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, target) == 0
        pos = recv("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 9900, timeout=20)
        truth = fake_vehicle.state
        assert truth.armed and truth.airborne
        assert truth.alt == pytest.approx(pos.relative_alt / 1000, abs=0.2)
    finally:
        conn.close()


def test_fleet_of_three_px4(fake_fleet, gcs):
    fleet = fake_fleet(3, autopilot="px4")
    for v in fleet:
        gcs.add_any_connection(v.mavsdk_url)
    fleet.wait_until(lambda: len([s for s in gcs.get_systems() if s.has_autopilot()]) == 3, timeout=10,
                     what="three autopilots")
    assert sorted(s.get_system_id() for s in gcs.get_systems()) == fleet.sysids == [1, 2, 3]
    assert len({v.port for v in fleet}) == 3


# -- the plugin itself ---------------------------------------------------------------------
INNER_STATE = """
import json, pytest

def test_inner(fake_vehicle, fake_fleet):
    v, fleet = fake_vehicle, fake_fleet(2, first_sysid=5)
    link = v.vehicle.link
    json.dump({{"autopilot": v.autopilot, "speedup": v.fleet.speedup, "lockstep": v.fleet.lockstep,
               "loss": [link.faults.loss_in, link.faults.loss_out], "latency": link.faults.latency_ms,
               "seeds": [u.vehicle.link.faults.seed for u in fleet], "sysids": fleet.sysids,
               "ports": [u.port for u in [v, *fleet]],
               "local": [u.vehicle.link.local_address[1] for u in [v, *fleet]]}}, open({out!r}, "w"))
"""


def _inner(pytester: pytest.Pytester, *args: str, ini: str = "") -> dict[str, Any]:
    """Run a tiny test in this process with ``args``; return what its fixtures reported."""
    out = pytester.path / "inner.json"
    pytester.makepyfile(test_inner=INNER_STATE.format(out=str(out)))
    if ini:
        pytester.makeini(ini)
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", *args)
    result.assert_outcomes(passed=1)
    return json.loads(out.read_text())


def _io_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "fake-autopilot-io"]


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def test_defaults_and_teardown_stops_everything(pytester):
    before = set(_io_threads())
    got = _inner(pytester)
    assert (got["autopilot"], got["speedup"], got["lockstep"]) == ("px4", 10.0, False)
    assert got["loss"] == [0.0, 0.0] and got["sysids"] == [5, 6]
    assert len(set(got["ports"])) == 3
    assert set(_io_threads()) <= before  # every fleet's I/O thread has ended
    assert all(_port_free(p) for p in got["ports"] + got["local"])  # and every socket is closed


def test_command_line_options_apply(pytester):
    got = _inner(pytester, "--fake-autopilot", "ardupilot", "--fake-speedup", "3", "--fake-loss", "0.25",
                 "--fake-latency-ms", "5", "--fake-seed", "7")
    assert (got["autopilot"], got["speedup"], got["lockstep"]) == ("ardupilot", 3.0, False)
    assert got["loss"] == [0.25, 0.25] and got["latency"] == 5.0
    assert got["seeds"] == [7, 8]  # vehicle i of a fleet draws from SEED + i


def test_ini_options_apply_and_the_command_line_wins(pytester):
    ini = "[pytest]\nfake_autopilot = ardupilot\nfake_lockstep = true\nfake_loss = 0.1\n"
    got = _inner(pytester, ini=ini)
    assert (got["autopilot"], got["lockstep"], got["loss"]) == ("ardupilot", True, [0.1, 0.1])
    got = _inner(pytester, "--fake-autopilot", "px4", "--fake-loss", "0", "--no-fake-lockstep", ini=ini)
    assert (got["autopilot"], got["lockstep"], got["loss"]) == ("px4", False, [0.0, 0.0])


@pytest.mark.parametrize("args, ini, text", [
    (["--fake-loss", "2"], "", "loss must be a probability"),
    (["--fake-speedup", "0"], "", "speedup must be > 0"),
    (["--fake-autopilot", "inav"], "", "invalid choice"),
    ([], "[pytest]\nfake_speedup = fast\n", "speedup must be a number"),
], ids=["loss", "speedup", "flavour", "ini"])
def test_bad_options_are_usage_errors(pytester, args, ini, text):
    pytester.makepyfile(test_inner="def test_inner(): pass\n")
    if ini:
        pytester.makeini(ini)
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", *args)
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    assert text in str(result.stderr)


@pytest.mark.fake_autopilot(autopilot="ardupilot", lockstep=True, arm_settle_s=0.0)
def test_marker_sets_this_test_and_the_factory_overrides_it(fake_vehicle, fake_fleet):
    assert fake_vehicle.autopilot == "ardupilot" and fake_vehicle.fleet.lockstep
    assert fake_vehicle.vehicle.settle_s == 0.0  # VehicleConfig fields pass through
    other = fake_fleet(1, autopilot="px4", lockstep=False, speedup=20)
    assert other[0].autopilot == "px4" and not other.lockstep and other.speedup == 20


def test_lockstep_time_moves_only_when_stepped(fake_fleet):
    fleet = fake_fleet(2, lockstep=True)
    t0 = fleet[0].state.time
    threading.Event().wait(0.2)  # the I/O thread serves the links meanwhile, the clock stays
    assert fleet[1].state.time == t0
    fleet.step(2.5)
    assert [v.state.time for v in fleet] == pytest.approx([t0 + 2.5] * 2)


def test_free_running_step_waits_for_simulated_time(fake_fleet):
    fleet = fake_fleet(1, speedup=20)
    t0 = fleet[0].state.time
    fleet.step(2.0)
    assert fleet[0].state.time >= t0 + 2.0


def test_state_is_a_read_only_snapshot(fake_vehicle):
    s = fake_vehicle.state
    assert (s.sysid, s.armed, s.alive, s.alt) == (fake_vehicle.sysid, False, True, 0.0)
    assert s.alt_amsl == pytest.approx(fake_vehicle.vehicle.geo.alt0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.alt = 5.0  # type: ignore[misc]
    assert fake_vehicle.pymavlink_url == f"udpin:127.0.0.1:{fake_vehicle.port}"
    assert fake_vehicle.mavsdk_url == f"udpin://127.0.0.1:{fake_vehicle.port}"


def test_a_bad_vehicle_setting_raises_and_leaves_nothing_running(fake_fleet):
    before = set(_io_threads())
    with pytest.raises(ValueError, match="vehicle must be"):
        fake_fleet(2, vehicle="boat")
    assert set(_io_threads()) == before


def test_fleet_spacing_and_sysids(fake_fleet):
    fleet = fake_fleet(3, first_sysid=10, spacing_m=20.0)
    assert fleet.sysids == [10, 11, 12]
    homes = [v.vehicle.geo for v in fleet]
    assert homes[2].to_ne(homes[0].lat0, homes[0].lon0)[1] == pytest.approx(-40.0, abs=0.01)
    assert fleet.add().sysid == 13 and len(fleet) == 4


def test_the_docs_show_the_example_as_it_is():
    src = Path(__file__).read_text(encoding="utf-8")
    example = src[src.index("@pytest.fixture\ndef gcs"):src.index("# -- the plugin itself")].rstrip()
    doc = (Path(__file__).resolve().parents[1] / "docs" / "testing.md").read_text(encoding="utf-8")
    assert example in doc


def test_explicit_none_means_the_option_value(fake_fleet):
    plain = fake_fleet(1)
    nones = fake_fleet(1, None, None, lockstep=None, loss=None, latency_ms=None, seed=None)
    assert (nones[0].autopilot, nones.speedup, nones.lockstep) == (plain[0].autopilot, plain.speedup, plain.lockstep)
    assert nones[0].vehicle.link.faults == plain[0].vehicle.link.faults


def test_plugin_is_registered_once_and_imports_lazily(pytestconfig):
    import fake_autopilot.flavours
    from fake_autopilot import pytest_plugin

    pm = pytestconfig.pluginmanager
    assert pm.get_plugin("coopsearch") is pytest_plugin
    assert [p for p in pm.get_plugins() if p is pytest_plugin] == [pytest_plugin]
    assert set(pytest_plugin.FLAVOURS) == set(fake_autopilot.flavours.FLAVOURS)
    tree = ast.parse(Path(pytest_plugin.__file__).read_text(encoding="utf-8"))
    top = {a.name for n in tree.body if isinstance(n, ast.Import) for a in n.names}
    top |= {n.module for n in tree.body if isinstance(n, ast.ImportFrom)}
    assert top <= {"__future__", "argparse", "math", "typing", "pytest"}  # the simulator only inside fixtures
