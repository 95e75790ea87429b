"""The registry of mission file formats: lookups by name and suffix, round trips, refusals."""

from __future__ import annotations

import pytest
from pl_samples import PLANS, assert_same_plan
from pymavlink import mavutil

from mission_ctrl.plans import (GeoJsonFormat, Plan, PlanFormat, PlanFormatError, dumps_geojson, dumps_plan,
                                dumps_waypoints, all_formats, format_for_path, format_named, format_names,
                                mission_formats, plan_features, read_mission_file, register_format,
                                same_features, write_mission_file)
from mission_ctrl.plans import formats as formats_module
from mission_ctrl.plans.formats import PLAN_FIELDS

ml = mavutil.mavlink

# the Plan fields QGC WPL 110 does not carry, given back through read(**plan_kwargs)
VEHICLE_FIELDS = ("vehicle_type", "firmware_type", "cruise_speed", "hover_speed")
ALL_SUFFIXES = [s for f in all_formats() for s in f.suffixes]
MISSION_SUFFIXES = [s for f in mission_formats() for s in f.suffixes]


def documented_table() -> list[tuple[str, tuple[str, ...], bool]]:
    """(name, suffixes, mission) of the rows of the table in the formats module's docstring."""
    lines = formats_module.__doc__.splitlines()
    rules = [i for i, line in enumerate(lines) if line.startswith("=====")]
    assert len(rules) == 3, "the module docstring has one table: rule, header, rule, rows, rule"
    rows = []
    for line in lines[rules[1] + 1:rules[2]]:
        name, *suffixes, mission = line.split()
        assert mission in ("yes", "no"), line
        rows.append((name, tuple(suffixes), mission == "yes"))
    return rows


def not_carried(fmt: PlanFormat, plan: Plan) -> dict:
    return {k: getattr(plan, k) for k in VEHICLE_FIELDS if k not in fmt.carries}


def assert_carried_parts_equal(fmt: PlanFormat, plan: Plan, back: Plan, given: dict) -> None:
    """``back`` has every field the format carries (and those given) as ``plan``, the rest as a new Plan."""
    if set(fmt.carries) == set(PLAN_FIELDS):
        assert_same_plan(plan, back)
        return
    assert set(fmt.carries) == {"items", "home"}, "this check knows formats of every field or of the mission"
    assert_same_plan(plan, back, mission_only=True)
    fresh = Plan([], plan.home)
    for k in set(PLAN_FIELDS) - set(fmt.carries):
        assert getattr(back, k) == (given[k] if k in given else getattr(fresh, k)), k


def test_registry_names_and_suffixes_are_the_documented_table():
    table = documented_table()
    assert [(f.name, f.suffixes, f.carries_mission) for f in all_formats()] == table
    assert format_names() == tuple(name for name, _, _ in table) == ("plan", "waypoints", "geojson")
    assert [f.name for f in mission_formats()] == [name for name, _, mission in table if mission]
    assert all(f.suffix == f.suffixes[0] for f in all_formats())
    assert len(ALL_SUFFIXES) == len(set(ALL_SUFFIXES)), "a suffix belongs to one format"
    assert all(f.description and "\n" not in f.description for f in all_formats())


@pytest.mark.parametrize("name", format_names())
def test_every_registered_format_round_trips_a_sample_plan(name, plan, tmp_path):
    fmt = format_named(name)
    path = tmp_path / f"sample{fmt.suffix}"
    assert fmt.write(plan, path) == path
    assert format_for_path(path) is fmt
    if fmt.carries_mission:
        given = not_carried(fmt, plan)
        back = format_for_path(path).read(path, **given)
        assert_carried_parts_equal(fmt, plan, back, given)
    else:  # GeoJSON: the plan's features come back, a plan does not
        assert same_features(fmt.read_features(path), plan_features(plan))
        with pytest.raises(PlanFormatError, match="not a mission") as err:
            fmt.read(path)
        assert str(err.value).startswith(f"{path}: ")


@pytest.mark.parametrize("name", format_names())
def test_registry_writes_the_bytes_of_the_format_modules(name, plan, tmp_path):
    expected = {"plan": dumps_plan, "waypoints": dumps_waypoints,
                "geojson": lambda p: dumps_geojson(plan_features(p))}[name](plan)
    path = format_named(name).write(plan, tmp_path / f"x{format_named(name).suffix}")
    assert path.read_bytes() == expected.encode("utf-8")


@pytest.mark.parametrize("suffix", MISSION_SUFFIXES + [s.upper() for s in MISSION_SUFFIXES])
def test_every_mission_suffix_read_is_also_written(suffix, tmp_path):
    plan = PLANS["euclidean_exact"]  # PX4: the firmware must come back from plan_kwargs
    path = write_mission_file(plan, tmp_path / f"m{suffix}")
    fmt = format_for_path(path)
    given = not_carried(fmt, plan)
    back = read_mission_file(path, **given)
    assert_carried_parts_equal(fmt, plan, back, given)
    assert back.firmware_type == ml.MAV_AUTOPILOT_PX4


def test_dot_mission_file_round_trips_as_qgc_wpl_110(tmp_path):
    plan = PLANS["rich_hand_made"]
    path = write_mission_file(plan, tmp_path / "vehicle-1.mission")
    assert path.read_text().splitlines()[0] == "QGC WPL 110"
    assert path.read_text() == dumps_waypoints(plan)
    back = read_mission_file(path, cruise_speed=9.0)
    assert_same_plan(plan, back, mission_only=True)
    assert back.cruise_speed == 9.0 and back.circles == [] and back.rally_points == []


@pytest.mark.parametrize("suffix", ALL_SUFFIXES)
def test_suffix_lookup_ignores_case(suffix, tmp_path):
    fmt = next(f for f in all_formats() if suffix in f.suffixes)
    for variant in (suffix, suffix.upper(), suffix[:2].upper() + suffix[2:]):
        assert format_for_path(tmp_path / f"Vehicle-1{variant}") is fmt
        assert format_for_path(f"vehicle-1{variant}") is fmt  # a str as well as a Path


@pytest.mark.parametrize("name", ["c.kml", "mission", "plan.json", "vehicle-1.plan.bak", "x.PLANS"])
def test_unknown_suffix_is_refused_naming_the_file_and_the_known_suffixes(name, tmp_path):
    path = tmp_path / name
    with pytest.raises(PlanFormatError) as err:
        format_for_path(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg, msg
    assert all(s in msg for s in ALL_SUFFIXES), msg
    with pytest.raises(PlanFormatError, match="unknown suffix|no suffix"):
        read_mission_file(path)


def test_mission_lookups_refuse_geojson_and_list_only_mission_suffixes(tmp_path):
    path = tmp_path / "search.GeoJSON"
    with pytest.raises(PlanFormatError, match="holds no mission") as err:
        format_for_path(path, mission=True)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and all(s in msg for s in MISSION_SUFFIXES), msg
    assert ".geojson" not in msg.lower().split("expected")[1], msg
    assert isinstance(format_for_path(path), GeoJsonFormat)
    with pytest.raises(PlanFormatError, match="holds no mission"):
        write_mission_file(PLANS["paper_chebyshev"], path)
    assert not path.exists()
    with pytest.raises(PlanFormatError, match="holds no mission"):
        read_mission_file(path)


def test_unknown_format_name_is_one_line_listing_the_known_names():
    with pytest.raises(ValueError) as err:
        format_named("kml")
    msg = str(err.value)
    assert "'kml'" in msg and "\n" not in msg
    assert all(n in msg for n in format_names())
    with pytest.raises(ValueError):
        format_named("PLAN")  # names are exact, as CLI choices are


@pytest.mark.parametrize("attrs, problem", [
    ({"name": "plan", "suffixes": (".qgcplan",)}, "'plan' is already registered"),
    ({"name": "wpl", "suffixes": (".TXT",)}, "lower-case suffix"),
    ({"name": "wpl", "suffixes": (".wpl", ".txt")}, "'.txt' is already taken"),
    ({"name": "wpl", "suffixes": ()}, "no suffixes"),
    ({"name": "wpl", "suffixes": (".wpl",), "description": ""}, "one line"),
    ({"name": "wpl", "suffixes": (".wpl",), "carries": ("items", "speed")},
     "speed, which are not Plan fields"),
])
def test_register_format_refuses_a_clash_or_a_malformed_format(attrs, problem):
    before = (all_formats(), dict(formats_module._BY_SUFFIX))
    cls = type("Clash", (PlanFormat,), {"description": "a format that should not register", **attrs})
    with pytest.raises(ValueError, match=problem):
        register_format(cls)
    assert (all_formats(), dict(formats_module._BY_SUFFIX)) == before
