"""Typed configuration parts and the rules that read them from TOML values.

Every part of the project owns the keys it needs as one frozen dataclass (the planner's
:class:`mission_ctrl.search.config.SearchConfig`, the grid's placement
:class:`mission_ctrl.geo.Placement`, the simulator's world and experiment). A scenario
file is these parts' keys side by side; this module turns one TOML value into the type of
the field it sets, and a bad value into a one-line :class:`ConfigError` naming the key.
"""

from __future__ import annotations

import difflib
import math
import sys
from dataclasses import fields
from typing import Any, Iterable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A configuration that cannot run; the message names the field and the rule."""


def field_types(cls: type) -> dict[str, str]:
    """Field name -> how its values are read: the ``kind`` in the field's metadata (e.g.
    ``float_or_inf``), else its annotation text (the type's name where the annotation is
    a type: a module without ``from __future__ import annotations``)."""
    return {f.name: f.metadata.get("kind", f.type if isinstance(f.type, str)
                                   else getattr(f.type, "__name__", str(f.type)))
            for f in fields(cls)}


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value if it parses as one, else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def coerce(key: str, kind: str, value: Any) -> Any:
    """``value`` as the field type ``kind`` (``int``, ``str``, ``float``, ``tuple[str, ...]``)."""
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{key}: must be an integer (got {value!r})")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{key}: must be a string (got {value!r})")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false (got {value!r})")
        return value
    if kind.startswith("tuple"):
        if isinstance(value, str):
            value = [v for v in value.split(",") if v.strip()]
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{key}: must be a list of strategy names (got {value!r})")
        return tuple(v.strip() for v in value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: must be a number (got {value!r})")
    value = float(value)
    if not math.isfinite(value) and not (kind == "float_or_inf" and value == math.inf):
        raise ConfigError(f"{key}: must be finite (got {value!r})"
                          if kind != "float_or_inf" else f"{key}: must be a number or inf (got {value!r})")
    return value


def unknown_key(key: str, known: Iterable[str]) -> ConfigError:
    """The error for a key no part owns, with the closest known one as a hint."""
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.5)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ConfigError(f"{key}: unknown field{hint}")


def rule_broken(part: Any, key: str, rule: str) -> ConfigError:
    """``key = value: rule``, the message of every validation rule."""
    return ConfigError(f"{key} = {getattr(part, key)!r}: {rule}")


def check_probabilities(part: Any, keys: Iterable[str]) -> None:
    for key in keys:
        if not 0.0 <= getattr(part, key) <= 1.0:
            raise rule_broken(part, key, "a probability must be in [0, 1]")
