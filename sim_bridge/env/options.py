"""The keys an environment is made from: a preset, scenario keys, and the env's own options.

``parallel_env(preset="paper", N=3, comm_range=4, reward="targets", window=5)``: every key
but the env options (:class:`EnvOptions`) is a scenario key, read and checked as
``--set`` and ``api.scenario`` read them, so a bad key or value is refused before
anything is built, by the scenario's one-line :class:`~mission_ctrl.config.ConfigError`
(a ``ValueError``) naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from mission_ctrl.config import ConfigError, rule_broken, unknown_key

from ..scenario import OWNER, Scenario, from_dict, preset, validate

REWARDS = ("paper", "targets")
INVALID_ACTIONS = ("raise", "replace")
RENDER_MODES = ("ansi", "rgb_array")
SOURCES = ("preset", "scenario")  # where the scenario comes from, before its keys


@dataclass(frozen=True)
class EnvOptions:
    """What the environment adds to a scenario."""

    reward: str = "paper"  # "paper": eq. 14's terms of the cell entered; "targets": truth
    window: int | None = None  # None: the whole maps; W: a (2W+1)^2 window on the UAV
    render_mode: str | None = None  # None, "ansi" or "rgb_array"
    # an action outside the mask: "raise" (ValueError) or "replace" it by the default
    # move (f, else l, else r: the rule of u(0))
    invalid_action: str = "raise"

    def check(self, scenario: Scenario) -> EnvOptions:
        """Raise ConfigError naming the first option that breaks its rule."""
        if self.reward not in REWARDS:
            raise rule_broken(self, "reward", f"must be one of {', '.join(REWARDS)}")
        if self.window is not None:
            side = max(scenario.search.Lx, scenario.search.Ly)
            if isinstance(self.window, bool) or not isinstance(self.window, int):
                raise rule_broken(self, "window", "must be None or an integer number of cells")
            if not 0 <= self.window <= side:
                raise rule_broken(self, "window", f"must be in 0..{side} cells (None: the "
                                  "whole maps)")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise rule_broken(self, "render_mode", f"must be None or one of "
                              f"{', '.join(RENDER_MODES)}")
        if self.invalid_action not in INVALID_ACTIONS:
            raise rule_broken(self, "invalid_action",
                              f"must be one of {', '.join(INVALID_ACTIONS)}")
        return self


OPTION_KEYS = tuple(f.name for f in fields(EnvOptions))


def configure(keys: dict[str, Any], **defaults: Any) -> tuple[Scenario, EnvOptions]:
    """The validated scenario and env options of ``keys``: ``preset`` (default ``paper``)
    or ``scenario`` (a :class:`Scenario`), then scenario keys with Python values
    (``N=3``, ``comm_range=4``), and :data:`OPTION_KEYS` (``defaults`` overrides their
    defaults: ``gym_env`` replaces invalid actions)."""
    keys = dict(keys)
    known = (*SOURCES, *OPTION_KEYS, *OWNER)
    for key in keys:
        if key not in known:
            raise unknown_key(key, known)
    if "preset" in keys and "scenario" in keys:
        raise ConfigError("preset, scenario: give one of them")
    base = keys.pop("scenario", None)
    name = keys.pop("preset", "paper")
    if base is not None and not isinstance(base, Scenario):
        raise ConfigError(f"scenario: must be a Scenario (got {type(base).__name__})")
    if not isinstance(name, str):
        raise ConfigError(f"preset: must be a preset's name (got {name!r})")
    chosen = {**defaults, **{k: keys.pop(k) for k in OPTION_KEYS if k in keys}}
    scenario = from_dict(keys, validate(base) if base is not None else preset(name))
    return scenario, EnvOptions(**chosen).check(scenario)
