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
from typing import Any, Callable, Iterable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A configuration that cannot run; the message names the field and the rule."""


class _Words(dict):
    """Names of parameters in a message's template, worded by ``word``."""

    def __init__(self, values: dict[str, Any], word: Callable[[str], str]) -> None:
        super().__init__(values)
        self.word = word

    def __missing__(self, name: str) -> str:
        return self.word(name)


def python_word(name: str) -> str:
    """A parameter as a Python caller gives it: ``out``, a flag as ``force=True``."""
    return f"{name}=True" if name in FLAGS else name


FLAGS = {"force"}  # parameters that are switches: said as ``force=True`` in Python


class UsageError(ValueError):
    """A call that cannot be done as asked: an ``out`` folder that cannot be used, an
    unknown file format, a plot of a key that is not varied. The message speaks of the
    parameters in Python's words (``out``, ``force=True``); a command line words it in
    its own (:meth:`worded` with its flags: ``--out``, ``--force``). In the template,
    ``{name}`` is a parameter's name unless ``values`` gives it a value."""

    def __init__(self, template: str, **values: Any) -> None:
        self.template, self.values = template, values
        super().__init__(self.worded(python_word))

    def worded(self, word: Callable[[str], str]) -> str:
        return self.template.format_map(_Words(self.values, word))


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


class ValueRule(ValueError):
    """A value outside its rule; the message is the value and the rule (no key: the caller
    names the option or key it came from)."""


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False, why: str = "") -> Callable[[Any], float]:
    """A finite number in the interval [lo, hi] (open ends if asked), read from text or a
    number; a value outside raises :class:`ValueRule` naming the rule. The CLI's option
    types and the Python API's checks use the same rules."""
    lo_s = "" if lo is None else ("(" if lo_open else "[") + f"{lo:g}"
    hi_s = "" if hi is None else f"{hi:g}" + (")" if hi_open else "]")
    rule = f"must be in {lo_s}, {hi_s}" if lo is not None and hi is not None else (
        f"must be {'>' if lo_open else '>='} {lo:g}" if lo is not None else
        f"must be {'<' if hi_open else '<='} {hi:g}")
    rule += f" ({why})" if why else ""

    def parse(text: Any) -> float:
        try:
            v = float(text)
        except (TypeError, ValueError):
            raise ValueRule(f"not a number: {text!r}") from None
        ok = math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v < hi if hi_open else v <= hi
        if not ok:
            raise ValueRule(f"{text}: {rule}")
        return v
    return parse


def integer(lo: int, hi: int, why: str = "") -> Callable[[Any], int]:
    """An integer in lo..hi, read from text or an int (:class:`ValueRule` if not)."""
    def parse(text: Any) -> int:
        try:
            v = int(text)
        except (TypeError, ValueError):
            raise ValueRule(f"not an integer: {text!r}") from None
        if not lo <= v <= hi:
            raise ValueRule(f"{text}: must be in {lo}..{hi}" + (f" ({why})" if why else ""))
        return v
    return parse


probability = number(0.0, 1.0, hi_open=True)

