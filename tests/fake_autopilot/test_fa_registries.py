"""The registries: MAV_CMD handlers, mission-item rules, vehicle models and autopilot
flavours, and what depends on them (dispatch, the command line, the vehicle's airframe)."""

from __future__ import annotations

import math

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot import VehicleConfig
from fake_autopilot import flavours as fl
from fake_autopilot import models
from fake_autopilot.cli import build_parser
from fake_autopilot.mission_items import ITEMS, flies
from fake_autopilot.services.command import COMMANDS, handles
from fake_autopilot.services.mission import MISSION_COMMANDS
from fake_autopilot.testing import item, upload

M = mav


def _send_command(ground, sysid: int, command: int, as_int: bool):
    return ground.command_int(sysid, command) if as_int else ground.command(sysid, command)


@pytest.mark.parametrize("as_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
def test_every_registered_command_reaches_its_handler_and_is_acked_with_its_result(
        ground, make_vehicle, monkeypatch, as_int):
    v = make_vehicle(autopilot="px4")
    calls: dict[int, list[tuple[bool, int]]] = {}
    for cmd, fn in list(COMMANDS.items()):
        def spy(svc, c, fn=fn):
            result = fn(svc, c)
            calls.setdefault(c.command, []).append((c.is_int, result))
            return result
        monkeypatch.setitem(COMMANDS, cmd, spy)
    assert len(COMMANDS) >= 16  # arm, takeoff, land, RTL, mission start, modes, reposition, ...
    for cmd in sorted(COMMANDS):
        ack = _send_command(ground, v.sysid, cmd, as_int)
        assert ack is not None, cmd
        assert calls.get(cmd) == [(as_int, ack.result)], cmd
        assert ack.result != M.MAV_RESULT_UNSUPPORTED, cmd
    assert set(calls) == set(COMMANDS)


def test_each_table_refuses_a_second_entry_for_the_same_name():
    before = (dict(COMMANDS), dict(ITEMS), dict(models.MODELS), dict(fl.FLAVOURS))
    with pytest.raises(ValueError):
        handles(M.MAV_CMD_NAV_TAKEOFF)(lambda svc, c: M.MAV_RESULT_ACCEPTED)
    with pytest.raises(ValueError):
        flies(M.MAV_CMD_NAV_WAYPOINT)(lambda nav, it, dt: None)

    with pytest.raises(ValueError):
        @models.register_model
        class Copter2(models.Copter):
            name = "copter"

    with pytest.raises(ValueError):
        @fl.register_flavour("px4")
        class Px4Again(fl.Px4):
            pass

    assert (COMMANDS, ITEMS, models.MODELS, fl.FLAVOURS) == before


def test_cli_choices_are_the_registered_flavour_and_model_names():
    actions = {a.dest: a for a in build_parser()._actions}
    assert list(actions["autopilot"].choices) == fl.flavour_names() == list(fl.FLAVOURS) == ["px4", "ardupilot"]
    assert list(actions["vehicle"].choices) == models.model_names() == list(models.MODELS) == ["copter", "plane"]
    assert actions["autopilot"].default in fl.FLAVOURS and actions["vehicle"].default in models.MODELS


def test_registered_names_build_their_objects_and_others_are_refused():
    for name in fl.flavour_names():
        assert fl.get_flavour(name).name == name and type(fl.get_flavour(name)) is fl.FLAVOURS[name]
    for name in models.model_names():
        assert models.get_model(name).name == name and type(models.get_model(name)) is models.MODELS[name]
    with pytest.raises(ValueError, match="copter, plane"):
        models.get_model("boat")
    with pytest.raises(ValueError, match="copter or plane"):
        VehicleConfig(vehicle="boat").validate()
    with pytest.raises(ValueError, match="px4, ardupilot"):
        VehicleConfig(autopilot="inav").validate()


def test_every_flavour_has_modes_parameters_and_an_initial_mode_for_every_model():
    for fname in fl.flavour_names():
        f = fl.get_flavour(fname)
        for kind in models.model_names():
            behaviours = {m.behaviour for m in f.modes(kind)}
            assert {fl.GUIDED, fl.AUTO, fl.RTL} <= behaviours, (fname, kind)
            assert f.initial_mode(kind) in f.modes(kind)
            assert f.params(kind) and kind in f.unarmable


def test_every_mission_item_rule_is_for_a_command_the_mission_protocol_accepts():
    assert set(ITEMS) <= MISSION_COMMANDS
    assert {M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_DO_JUMP, M.MAV_CMD_DO_CHANGE_SPEED} <= set(ITEMS)


def _reached(ground):
    return [m.seq for m in ground.seen if m.get_type() == "MISSION_ITEM_REACHED"]


def test_a_mission_item_without_a_rule_is_passed_at_once(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    assert M.MAV_CMD_DO_SET_SERVO in MISSION_COMMANDS and M.MAV_CMD_DO_SET_SERVO not in ITEMS
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 10),
             item(0, M.MAV_CMD_DO_SET_SERVO, p1=1, p2=1500),
             item(0, M.MAV_CMD_NAV_WAYPOINT, *v.geo.to_latlon(20, 0), 10)]
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert ground.command(v.sysid, M.MAV_CMD_MISSION_START, 0, 0).result == 0
    current_after_takeoff = None
    for _ in range(400):
        swarm.step(0.25)
        ground.drain()
        if current_after_takeoff is None and 0 in _reached(ground):
            current_after_takeoff = v.navigator.current  # the servo item is already behind
        if v.navigator.complete:
            break
    assert _reached(ground) == [0, 1, 2]
    assert current_after_takeoff == 2


@pytest.mark.parametrize("kind", ["copter", "plane"])
def test_each_model_flies_a_mission_its_own_way(ground, make_vehicle, swarm, kind):
    """The copter waits out a waypoint's hold time and may hover; the plane passes the
    waypoint at once, never drops below its minimum speed and refuses a second takeoff."""
    v = make_vehicle(autopilot="px4", vehicle=kind)
    assert type(v.model) is models.MODELS[kind]
    hb = ground.wait("HEARTBEAT", lambda m: m.get_srcSystem() == v.sysid and m.get_srcComponent() == 1)
    assert hb.type == v.model.mav_type == {"copter": M.MAV_TYPE_QUADROTOR, "plane": M.MAV_TYPE_FIXED_WING}[kind]
    hold_s = 20.0
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 30),
             item(0, M.MAV_CMD_NAV_WAYPOINT, *v.geo.to_latlon(300, 0), 30, p1=hold_s),
             item(0, M.MAV_CMD_NAV_WAYPOINT, *v.geo.to_latlon(300, 300), 30)]
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert ground.command(v.sysid, M.MAV_CMD_MISSION_START, 0, 0).result == 0
    arrived_at = left_at = None
    min_speed = math.inf
    for _ in range(1200):
        swarm.step(0.25)
        ground.drain()
        nav = v.navigator
        if nav.current == 1 and nav.arrived and arrived_at is None:
            arrived_at = v.sim_time
        if nav.current == 2 and left_at is None:
            left_at = v.sim_time
            if arrived_at is None:  # passed within one step
                arrived_at = v.sim_time
        if v.airborne and nav.current >= 1:
            min_speed = min(min_speed, v.state.speed)
        if nav.complete:
            break
    assert _reached(ground) == [0, 1, 2] and v.airborne
    waited = left_at - arrived_at
    airborne_takeoff = ground.command(v.sysid, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, v.geo.alt0 + 40).result
    if kind == "copter":
        assert hold_s <= waited <= hold_s + 1.0
        assert min_speed < 0.5  # it stopped at the waypoint
        assert airborne_takeoff == M.MAV_RESULT_ACCEPTED
    else:
        assert waited <= 0.5
        assert min_speed >= v.limits.min_speed - 1e-6 > 0
        assert airborne_takeoff == M.MAV_RESULT_DENIED
