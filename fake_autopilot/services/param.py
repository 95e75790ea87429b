"""Parameter protocol: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET -> PARAM_VALUE.

Values go on the wire in the flavour's encoding (PX4 bytewise, ArduPilot C cast).
Unknown names, NaN/infinite values and out-of-range values are not stored: the first
two are dropped and counted, an out-of-range value is answered with the unchanged
PARAM_VALUE (as the autopilots do) and counted. ``VehicleConfig.params`` sets initial values.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav

from ..flavours import INT_TYPES, ParamDef
from . import Service

SYSID_PARAMS = ("MAV_SYS_ID", "SYSID_THISMAV")  # mirror VehicleConfig.sysid, not settable at start


class ParamService(Service):
    """Holds the flavour's parameter table and serves the parameter protocol."""

    def __init__(self, vehicle: Any) -> None:
        super().__init__(vehicle)
        self.defs: list[ParamDef] = vehicle.flavour.params(vehicle.config.vehicle)
        self.index = {d.name: i for i, d in enumerate(self.defs)}
        self.values: dict[str, float] = {d.name: float(d.default) for d in self.defs}
        for name in SYSID_PARAMS:
            if name in self.values:
                self.values[name] = float(vehicle.config.sysid)
        for name, value in vehicle.config.params.items():  # checked by VehicleConfig.validate
            self.values[name] = float(value)
        self.listeners: list[Callable[[str, float], None]] = []

    def handlers(self):
        return {"PARAM_REQUEST_LIST": self.on_list, "PARAM_REQUEST_READ": self.on_read,
                "PARAM_SET": self.on_set}

    def get(self, name: str, default: float | None = None) -> float | None:
        return self.values.get(name, default)

    def set_quiet(self, name: str, value: float) -> None:
        """Set without announcing (internal use, e.g. REQUEST_DATA_STREAM mirrors SRn_)."""
        if name in self.values:
            self.values[name] = float(value)

    def value_message(self, name: str) -> Any:
        d = self.defs[self.index[name]]
        wire = self.v.flavour.encode_param(self.values[name], d.type)
        return mav.MAVLink_param_value_message(name.encode(), wire, d.type, len(self.defs), self.index[name])

    def on_list(self, m: Any) -> None:
        for d in self.defs:
            self.send(self.value_message(d.name))

    @staticmethod
    def _name(raw: Any) -> str:
        if isinstance(raw, bytes):
            raw = raw.decode("ascii", "replace")
        return str(raw).split("\x00", 1)[0]

    def on_read(self, m: Any) -> None:
        name = self._name(m.param_id)
        if m.param_index >= 0:
            if m.param_index >= len(self.defs):
                self.v.stats["param_unknown"] += 1
                return
            name = self.defs[m.param_index].name
        if name not in self.values:
            self.v.stats["param_unknown"] += 1
            return
        self.send(self.value_message(name))

    def on_set(self, m: Any) -> None:
        name = self._name(m.param_id)
        if name not in self.values:
            self.v.stats["param_unknown"] += 1
            return
        d = self.defs[self.index[name]]
        if not math.isfinite(m.param_value):
            self.v.stats["rx_invalid_field"] += 1
            return
        value = self.v.flavour.decode_param(m.param_value, d.type) if m.param_type == d.type or \
            m.param_type in INT_TYPES else float(m.param_value)
        if not math.isfinite(value):
            self.v.stats["rx_invalid_field"] += 1
            return
        if d.type in INT_TYPES:
            value = float(round(value))
        if not d.min <= value <= d.max:
            self.v.stats["param_out_of_range"] += 1
            self.send(self.value_message(name))
            return
        self.values[name] = value
        for fn in self.listeners:
            fn(name, value)
        self.send(self.value_message(name))
