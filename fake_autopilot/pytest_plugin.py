"""pytest plugin: simulated vehicles for testing MAVLink code (``pip install coopsearch``).

Registered through the ``pytest11`` entry point ``coopsearch``, so any project that has
coopsearch installed gets the fixtures

* ``fake_vehicle``: one running vehicle (:class:`fake_autopilot.testing.FakeVehicle`) with
  ``.mavsdk_url``, ``.pymavlink_url``, ``.sysid`` and ``.state`` (its true state);
* ``fake_fleet``: a factory, ``fake_fleet(n, autopilot="px4", speedup=10)`` returning a
  :class:`fake_autopilot.testing.FakeFleet`; everything it made is stopped at teardown;

the command-line options ``--fake-autopilot``, ``--fake-speedup``, ``--[no-]fake-lockstep``,
``--fake-loss``, ``--fake-latency-ms`` and ``--fake-seed`` (each also an ini option,
``fake_autopilot = ardupilot`` and so on) and the marker
``@pytest.mark.fake_autopilot(**settings)`` for one test. A setting given to the factory
wins over the marker, the marker over the command line, the command line over the ini file.

An explicit ``faults=FaultConfig(...)`` replaces ``loss`` and ``latency_ms``.

``--fake-autopilot sitl-px4`` / ``sitl-ardupilot`` runs the same fixtures against real SITL
(:mod:`fake_autopilot.sitl_fleet`, binaries from the variables in :data:`SITL`): a flavour
named by a marker or a factory then picks that stack's SITL. What only the fake simulator
can do is refused: on the command line or in the ini file a usage error, in a marker or a
factory call (lockstep, faults, fake-only vehicle settings) and on the handle (``vehicle``,
``fleet.swarm``) a skip that says why.

This module imports only pytest and the standard library; the simulator is imported inside
the fixtures. See docs/testing.md.
"""

from __future__ import annotations

import argparse
import math
from typing import Any, Callable, Iterator

import pytest

FLAVOURS = ("px4", "ardupilot")  # fake_autopilot.flavours.FLAVOURS, spelled out to stay lazy
# real SITL instead of the fake: choice -> (flavour, the variables its binaries come from);
# fake_autopilot.sitl.STACKS[flavour].variables, spelled out to stay lazy
SITL: dict[str, tuple[str, tuple[str, ...]]] = {
    "sitl-px4": ("px4", ("PX4_SITL_BIN", "PX4_SITL_ETC")),
    "sitl-ardupilot": ("ardupilot", ("ARDUPILOT_SITL_BIN", "ARDUPILOT_SITL_DEFAULTS")),
}
CHOICES = FLAVOURS + tuple(SITL)
SITL_SETTINGS = ("home", "params", "vehicle")  # the VehicleConfig fields real SITL takes
DEFAULTS: dict[str, Any] = {"autopilot": "px4", "speedup": 10.0, "lockstep": False,
                            "loss": 0.0, "latency_ms": 0.0, "seed": None}
# setting -> (command-line flag, metavar, ini name, help)
OPTIONS: dict[str, tuple[str, str, str, str]] = {
    "autopilot": ("--fake-autopilot", "NAME", "fake_autopilot",
                  "default autopilot flavour: px4 or ardupilot (px4); sitl-px4 or sitl-ardupilot: real SITL"),
    "speedup": ("--fake-speedup", "X", "fake_speedup", "simulated seconds per wall second when free-running (10)"),
    "lockstep": ("--fake-lockstep", "", "fake_lockstep",
                 "simulated time moves only when the test steps it: fleet.step, wait_until (off)"),
    "loss": ("--fake-loss", "P", "fake_loss", "datagram loss probability, both directions (0)"),
    "latency_ms": ("--fake-latency-ms", "MS", "fake_latency_ms", "added link latency, wall ms (0)"),
    "seed": ("--fake-seed", "N", "fake_seed", "seed of the fault draws; vehicle i uses N+i (random)"),
}
_SETTINGS = pytest.StashKey[dict]()  # the session's resolved settings
MARKER = ("fake_autopilot(**settings): settings of this test's fake_vehicle and fake_fleet "
          "(autopilot, speedup, lockstep, loss, latency_ms, seed, faults, VehicleConfig fields)")


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("coopsearch", "simulated MAVLink vehicles (fake_autopilot fixtures)")
    for name, (flag, metavar, ini, text) in OPTIONS.items():
        if name == "lockstep":  # --fake-lockstep / --no-fake-lockstep (over the ini value)
            group.addoption(flag, action=argparse.BooleanOptionalAction, default=None, dest=f"fake_{name}",
                            help=text)
            parser.addini(ini, text, type="bool", default=False)
            continue
        kind = {"autopilot": str, "seed": int}.get(name, float)
        choices = CHOICES if name == "autopilot" else None
        group.addoption(flag, type=kind, choices=choices, default=None, dest=f"fake_{name}", help=text,
                        metavar=None if choices else metavar)
        parser.addini(ini, text)


def _from_config(config: pytest.Config) -> dict[str, Any]:
    """Settings from the command line, else the ini file, else the defaults; checked."""
    out = dict(DEFAULTS)
    for name, (_, _, ini, _) in OPTIONS.items():
        value = config.getoption(f"fake_{name}")
        if value is None:
            value = config.getini(ini)
            if value in (None, "", []):
                continue
        out[name] = value
    try:
        out = _checked(out)
    except ValueError as e:
        raise pytest.UsageError(f"coopsearch fixtures: {e}") from None
    if out["autopilot"] in SITL:
        refused = _simulator_only(out)
        if refused:
            raise pytest.UsageError(f"coopsearch fixtures: --fake-autopilot {out['autopilot']}: {refused}")
    _need_variables(out["autopilot"])
    return out


def _need_variables(choice: str) -> None:
    """UsageError naming the first variable a SITL choice needs that is unset or names no file."""
    import os  # here: the module imports only pytest and the standard library's few

    for var in SITL.get(choice, ("", ()))[1]:
        value = os.environ.get(var)
        if not value:
            raise pytest.UsageError(f"coopsearch fixtures: --fake-autopilot {choice} needs {var} "
                                    f"(set it to your SITL build; see docs/testing.md)")
        if not os.path.exists(value):
            raise pytest.UsageError(f"coopsearch fixtures: --fake-autopilot {choice} needs {var}, "
                                    f"which names no file: {value}")


def _simulator_only(s: dict[str, Any]) -> str | None:
    """Why settings cannot run on real SITL (what only the fake simulator does), else None."""
    if s.get("lockstep"):
        return "real SITL has no lockstep clock (lockstep); it runs at its own speed factor"
    faults = [k for k in ("loss", "latency_ms") if s.get(k)] + (["faults"] if s.get("faults") is not None else [])
    if faults:
        return f"real SITL has no fault injection ({', '.join(faults)})"
    fake_only = sorted(k for k in s if k not in DEFAULTS and k not in ("faults", *SITL_SETTINGS))
    if s.get("vehicle", "copter") != "copter":
        fake_only.insert(0, f"vehicle={s['vehicle']!r}")
    if fake_only:
        return f"real SITL is a copter without the fake's vehicle settings ({', '.join(fake_only)})"
    return None


def _checked(s: dict[str, Any]) -> dict[str, Any]:
    """Converted and range-checked settings (ValueError names the bad one)."""
    s = dict(s)
    if s["autopilot"] not in CHOICES:
        raise ValueError(f"autopilot must be one of {', '.join(CHOICES)}, got {s['autopilot']!r}")
    for name, kind in (("speedup", float), ("loss", float), ("latency_ms", float), ("seed", int)):
        if s[name] is not None:
            try:
                s[name] = kind(s[name])
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number, got {s[name]!r}") from None
    if not (s["speedup"] > 0 and math.isfinite(s["speedup"])):
        raise ValueError(f"speedup must be > 0, got {s['speedup']}")
    if not 0.0 <= s["loss"] <= 1.0:
        raise ValueError(f"loss must be a probability in [0, 1], got {s['loss']}")
    if not s["latency_ms"] >= 0:
        raise ValueError(f"latency must be >= 0 ms, got {s['latency_ms']}")
    if isinstance(s["lockstep"], str):
        s["lockstep"] = s["lockstep"].strip().lower() in ("1", "true", "yes", "on")
    return s


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", MARKER)
    config.stash[_SETTINGS] = _from_config(config)


def pytest_report_header(config: pytest.Config) -> str:
    s = config.stash[_SETTINGS]
    clock = "lockstep" if s["lockstep"] else f"speedup {s['speedup']:g}"
    return f"coopsearch fixtures: {s['autopilot']}, {clock}, loss {s['loss']:g}, latency {s['latency_ms']:g} ms"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """A marker that asks for real SITL whose variables are missing stops the run at once."""
    for item in items:
        marker = item.get_closest_marker("fake_autopilot")
        if marker is not None and marker.kwargs.get("autopilot") in SITL:
            _need_variables(marker.kwargs["autopilot"])


@pytest.hookimpl(wrapper=True)
def pytest_pyfunc_call(pyfuncitem: pytest.Function) -> Any:
    """What only the fake simulator has, asked of a SITL handle, skips the test saying so."""
    try:
        return (yield)
    except Exception as e:
        if type(e).__module__ == "fake_autopilot.sitl_fleet" and type(e).__name__ == "Unavailable":
            pytest.skip(str(e))
        raise


def _test_settings(request: pytest.FixtureRequest) -> dict[str, Any]:
    """The session's settings with this test's ``fake_autopilot`` marker applied."""
    s = dict(request.config.stash[_SETTINGS])
    marker = request.node.get_closest_marker("fake_autopilot")
    if marker is not None:
        s.update(marker.kwargs)
    return s


def _on_sitl(session: dict[str, Any], s: dict[str, Any]) -> dict[str, Any]:
    """In a SITL session a flavour named by a marker or a factory means that stack's SITL."""
    if session["autopilot"] in SITL and s["autopilot"] in FLAVOURS:
        return {**s, "autopilot": f"sitl-{s['autopilot']}"}
    return s


def _build_sitl(s: dict[str, Any], n: int, first_sysid: int, spacing_m: float) -> Any:
    """A ready fleet of real SITL vehicles; skips the test for what only the fake can do."""
    refused = _simulator_only(s)
    if refused:
        pytest.skip(f"{s['autopilot']}: {refused}")
    _need_variables(s["autopilot"])
    from fake_autopilot.sitl_fleet import start_fleet

    extra = {k: s[k] for k in ("home", "params") if s.get(k) is not None}
    return start_fleet(s["autopilot"], n, speedup=s["speedup"], first_sysid=first_sysid, spacing_m=spacing_m,
                       **extra)


def _build(settings: dict[str, Any], n: int, first_sysid: int, spacing_m: float) -> Any:
    """A started fleet of ``n`` vehicles from resolved settings (VehicleConfig fields pass through)."""
    if settings["autopilot"] in SITL:
        return _build_sitl(settings, n, first_sysid, spacing_m)
    from fake_autopilot import FaultConfig
    from fake_autopilot.testing import FakeFleet

    s = dict(settings)
    faults = s.pop("faults", None)
    loss, latency, seed = s.pop("loss"), s.pop("latency_ms"), s.pop("seed")
    if faults is None:
        faults = FaultConfig(loss_in=loss, loss_out=loss, latency_ms=latency)
    fleet = FakeFleet(autopilot=s.pop("autopilot"), speedup=s.pop("speedup"), lockstep=bool(s.pop("lockstep")),
                      faults=faults, **s)
    try:
        fleet.add_many(n, first_sysid=first_sysid, spacing_m=spacing_m, seed=seed)
        return fleet.start()
    except BaseException:
        fleet.stop()
        raise


@pytest.fixture
def fake_fleet(request: pytest.FixtureRequest) -> Iterator[Callable[..., Any]]:
    """Factory of fleets: ``fake_fleet(n, autopilot=None, speedup=None, *, lockstep=None,
    first_sysid=1, spacing_m=0.0, loss=None, latency_ms=None, seed=None, faults=None,
    **vehicle_config)``; None means the marker's or the option's value. Every fleet it
    made is stopped at teardown."""
    made: list[Any] = []
    base = _test_settings(request)
    session = request.config.stash[_SETTINGS]

    def make(n: int = 1, autopilot: str | None = None, speedup: float | None = None, *,
             lockstep: bool | None = None, first_sysid: int = 1, spacing_m: float = 0.0, **more: Any) -> Any:
        given = {"autopilot": autopilot, "speedup": speedup, "lockstep": lockstep, **more}
        s = {**base, **{k: v for k, v in given.items() if v is not None or k not in DEFAULTS}}
        fleet = _build(_on_sitl(session, _checked(s)), n, first_sysid, spacing_m)
        made.append(fleet)
        return fleet

    yield make
    errors = []
    for fleet in made:
        fleet.stop()  # a SITL fleet: every instance it started, SIGTERM then SIGKILL
        if type(fleet).__name__ == "FakeFleet" and fleet.swarm.error is not None:
            errors.append(fleet.swarm.error)
    if errors:
        raise RuntimeError("the simulator's I/O thread failed during the test") from errors[0]


@pytest.fixture
def fake_vehicle(fake_fleet: Callable[..., Any]) -> Any:
    """One running vehicle (sysid 1) on its own port; stopped at teardown."""
    return fake_fleet(1)[0]
