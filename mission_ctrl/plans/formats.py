"""The file formats of mission plans, one class each, in one registry.

Every reader and writer of plan files dispatches here: by a format's short name (a CLI
``--format`` choice) or by a file's suffix (case-insensitive). A format's first suffix is
the one written when a file name is made for it; every suffix it has is read and written.

=========  ========================  =======
name       suffixes                  mission
=========  ========================  =======
plan       .plan                     yes
waypoints  .waypoints .txt .mission  yes
geojson    .geojson                  no
=========  ========================  =======

A format with a mission (:func:`mission_formats`) reads back as a :class:`~.model.Plan`
and can be uploaded to or downloaded from a vehicle; :attr:`PlanFormat.carries` names the
Plan fields its files keep (``.waypoints`` keep only home and mission items). GeoJSON holds
map features, not a mission: it writes a plan's features (:func:`~.builders.plan_features`)
or a whole search's (:meth:`GeoJsonFormat.write_features`) and is read back as features
only; reading it as a plan is a :class:`PlanFormatError`.

A new format is a subclass of :class:`PlanFormat` decorated with :func:`register_format`.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import ClassVar, Iterable

from .builders import plan_features
from .files import PlanFormatError
from .geojson import Feature, read_geojson, write_geojson
from .model import Plan
from .qgc_plan import read_plan, write_plan
from .wpl import read_waypoints, write_waypoints

PLAN_FIELDS = tuple(f.name for f in dataclasses.fields(Plan))


class PlanFormat:
    """A file format of mission plans: its name, suffixes, and how a plan is read and written."""

    name: ClassVar[str] = ""
    suffixes: ClassVar[tuple[str, ...]] = ()
    description: ClassVar[str] = ""
    carries: ClassVar[tuple[str, ...]] = ()  # the Plan fields a file gives back when read

    @property
    def suffix(self) -> str:
        """The suffix written when a file name is made for this format."""
        return self.suffixes[0]

    @property
    def carries_mission(self) -> bool:
        """Whether a file of this format reads back as a mission (can be uploaded, downloaded)."""
        return "items" in self.carries

    def read(self, path: str | os.PathLike, **plan_kwargs) -> Plan:
        """The plan of a file; ``plan_kwargs`` give the Plan fields the format does not carry."""
        raise NotImplementedError

    def write(self, plan: Plan, path: str | os.PathLike) -> Path:
        """Write ``plan`` to ``path`` (whole or not at all) and return the path."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} {' '.join(self.suffixes)}>"


_FORMATS: dict[str, PlanFormat] = {}
_BY_SUFFIX: dict[str, PlanFormat] = {}


def _registration_problem(fmt: PlanFormat) -> str | None:
    if not fmt.name.isidentifier() or fmt.name != fmt.name.lower():
        return f"name {fmt.name!r} must be a lower-case identifier"
    if fmt.name in _FORMATS:
        return f"name {fmt.name!r} is already registered"
    if not fmt.suffixes:
        return "no suffixes"
    for s in fmt.suffixes:
        if s != s.lower() or not s.startswith(".") or len(s) < 2 or "." in s[1:]:
            return f"suffix {s!r} must be one lower-case suffix such as '.plan'"
        if s in _BY_SUFFIX or fmt.suffixes.count(s) > 1:
            return f"suffix {s!r} is already taken"
    if not fmt.description or "\n" in fmt.description:
        return "the description must be one line"
    unknown = set(fmt.carries) - set(PLAN_FIELDS)
    if unknown:
        return f"carries {', '.join(sorted(unknown))}, which are not Plan fields"
    return None


def register_format(cls: type[PlanFormat]) -> type[PlanFormat]:
    """Class decorator: register a :class:`PlanFormat` by its name and suffixes."""
    fmt = cls()
    problem = _registration_problem(fmt)
    if problem:
        raise ValueError(f"format {cls.__name__}: {problem}")
    _FORMATS[fmt.name] = fmt
    for s in fmt.suffixes:
        _BY_SUFFIX[s] = fmt
    return cls


@register_format
class QgcPlanFormat(PlanFormat):
    name = "plan"
    suffixes = (".plan",)
    description = "QGroundControl plan (JSON): mission, home, vehicle, speeds, geofence and rally points"
    carries = PLAN_FIELDS

    def read(self, path: str | os.PathLike, **plan_kwargs) -> Plan:
        """Read a ``.plan`` file; it carries every field, so ``plan_kwargs`` are not used."""
        return read_plan(path)

    def write(self, plan: Plan, path: str | os.PathLike) -> Path:
        return write_plan(plan, path)


@register_format
class WaypointsFormat(PlanFormat):
    name = "waypoints"
    suffixes = (".waypoints", ".txt", ".mission")
    description = "QGC WPL 110 text (Mission Planner, MAVProxy): home as item 0 and the mission items"
    carries = ("items", "home")

    def read(self, path: str | os.PathLike, **plan_kwargs) -> Plan:
        return read_waypoints(path, **plan_kwargs)

    def write(self, plan: Plan, path: str | os.PathLike) -> Path:
        return write_waypoints(plan, path)


@register_format
class GeoJsonFormat(PlanFormat):
    name = "geojson"
    suffixes = (".geojson",)
    description = "GeoJSON (RFC 7946) map features of a plan or a search; not read back as a mission"
    carries = ()

    def read(self, path: str | os.PathLike, **plan_kwargs) -> Plan:
        """Refused: a GeoJSON file holds map features, not a mission (see :meth:`read_features`)."""
        raise PlanFormatError(str(path), "", "a GeoJSON file holds map features, not a mission: "
                              "it cannot be read as a plan")

    def write(self, plan: Plan, path: str | os.PathLike) -> Path:
        """Write the plan's features: fence polygons, rally points, home and the mission's path."""
        return write_geojson(plan_features(plan), path)

    def read_features(self, path: str | os.PathLike) -> list[Feature]:
        return read_geojson(path)

    def write_features(self, features: Iterable[Feature], path: str | os.PathLike) -> Path:
        return write_geojson(features, path)


# --- lookups ---------------------------------------------------------------------------

def all_formats() -> tuple[PlanFormat, ...]:
    """Every registered format, in the order of registration."""
    return tuple(_FORMATS.values())


def format_names() -> tuple[str, ...]:
    """The names of every format (CLI ``choices``), in the order of registration."""
    return tuple(_FORMATS)


def mission_formats() -> tuple[PlanFormat, ...]:
    """The formats whose files read back as a mission: those that can be uploaded and downloaded."""
    return tuple(f for f in _FORMATS.values() if f.carries_mission)


def format_named(name: str) -> PlanFormat:
    """The format called ``name``; ValueError (one line, listing the known names) if none is."""
    try:
        return _FORMATS[name]
    except KeyError:
        raise ValueError(f"unknown file format {name!r} (known: {', '.join(_FORMATS)})") from None


def _suffix_list(fmts: Iterable[PlanFormat]) -> str:
    suffixes = [s for f in fmts for s in f.suffixes]
    return ", ".join(suffixes[:-1]) + " or " + suffixes[-1] if len(suffixes) > 1 else suffixes[0]


def format_for_path(path: str | os.PathLike, *, mission: bool = False) -> PlanFormat:
    """The format of a file from its suffix, case-insensitive.

    With ``mission``, only formats that carry a mission. A PlanFormatError names the file and
    the suffixes known.
    """
    suffix = Path(path).suffix.lower()
    fmt = _BY_SUFFIX.get(suffix)
    known = mission_formats() if mission else all_formats()
    if fmt is not None and fmt in known:
        return fmt
    expected = f"expected {_suffix_list(known)}"
    if fmt is not None:
        raise PlanFormatError(str(path), "", f"a {suffix} file ({fmt.name}) holds no mission: {expected}")
    if not suffix:
        raise PlanFormatError(str(path), "", f"no suffix: {expected}")
    raise PlanFormatError(str(path), "", f"unknown suffix {suffix!r}: {expected}")


def read_mission_file(path: str | os.PathLike, **plan_kwargs) -> Plan:
    """Read a mission file in the format its suffix names (``.plan``, ``.waypoints``, ...).

    ``plan_kwargs`` give what the format does not carry (for ``QGC WPL 110``: vehicle and
    firmware type, speeds); a ``.plan`` file carries everything and does not use them.
    """
    return format_for_path(path, mission=True).read(path, **plan_kwargs)


def write_mission_file(plan: Plan, path: str | os.PathLike) -> Path:
    """Write ``plan`` in the mission format its suffix names; every suffix read is written."""
    return format_for_path(path, mission=True).write(plan, path)
