"""GCS failsafe: leave guided flight when the controller falls silent, as the autopilots do.

Once a controller has been heard (a HEARTBEAT that the flavour's
:class:`~fake_autopilot.flavours.LinkLossFailsafe` counts: ArduPilot's from the system id
in SYSID_MYGCS, PX4's any of type MAV_TYPE_GCS), an armed vehicle in the air in a watched
mode (guided flight) that hears no such heartbeat for the flavour's timeout parameter
switches to the mode its action parameter names and says so in a STATUSTEXT. It does not
act on the ground, disarmed, or in any other mode (RTL and LAND included), and never
before a controller was heard.

The silence is counted in simulated time, as the vehicle's link outages are, so an outage
shorter than the timeout never triggers it. It is also counted in wall time
(``VehicleConfig.failsafe_wall_clock``, on by default): a controller beats once per wall
second whatever the simulated clock does, so at ``--speedup 20``, or in a lockstep world
that flies a leg as fast as it can, its beats arrive tens of simulated seconds apart
while it is alive and well. A world whose controller beats in simulated time turns the
wall-time count off.

Once triggered the vehicle stays in the failsafe's mode: a heartbeat that comes back
only clears the failsafe (with a STATUSTEXT), it changes no mode; the controller takes
over again by commanding one. The parameters are read at every check, so a PARAM_SET
applies at once.
"""

from __future__ import annotations

import time
from typing import Any

from coopsearch_dialect import mavlink as mav

from .. import flavours as fl
from . import Service


class FailsafeService(Service):
    """Watches the controller's heartbeats and runs the flavour's GCS failsafe."""

    def __init__(self, vehicle: Any) -> None:
        super().__init__(vehicle)
        self.spec: fl.LinkLossFailsafe | None = vehicle.flavour.link_loss
        self.heard_sim: float | None = None  # last controller heartbeat, simulated time
        self.heard_wall = 0.0  # ... and wall (monotonic) time
        self.active = False  # triggered, and no controller heartbeat since

    def handlers(self):
        return {"HEARTBEAT": self.on_heartbeat}

    def from_controller(self, msg: Any) -> bool:
        """Whether this heartbeat keeps the failsafe away."""
        spec = self.spec
        if spec is None:
            return False
        if spec.gcs_sysid_param is not None:
            return msg.get_srcSystem() == self.v.params.get(spec.gcs_sysid_param)
        return msg.type == mav.MAV_TYPE_GCS

    def on_heartbeat(self, msg: Any) -> None:
        if not self.from_controller(msg):
            return
        self.heard_sim, self.heard_wall = self.v.sim_time, time.monotonic()
        if self.active:
            self.active = False
            self.v.statustext(self.spec.cleared_text, self.spec.cleared_severity)

    def timeout(self) -> float:
        """Seconds of silence before the failsafe acts (the flavour's timeout parameter)."""
        return float(self.v.params.get(self.spec.timeout_param))

    def silent(self) -> bool:
        """Whether the controller has been silent for the timeout (both clocks, see above)."""
        if self.heard_sim is None:
            return False
        t = self.timeout()
        if self.v.sim_time - self.heard_sim < t:
            return False
        return not self.v.config.failsafe_wall_clock or time.monotonic() - self.heard_wall >= t

    def action(self) -> fl.ModeDef | None:
        """The mode the action parameter asks for (None: disabled), or the fallback mode
        when this airframe has no such mode."""
        v, spec = self.v, self.spec
        name = spec.mode_name(v.params.get(spec.action_param, 0.0))
        if name is None:
            return None
        return v.flavour.mode_by_name(v.config.vehicle, name) or \
            v.flavour.mode_by_name(v.config.vehicle, spec.fallback)

    def tick(self) -> None:
        v = self.v
        if self.heard_sim is None or self.active or not v.armed or not v.state.airborne:
            return  # cheapest tests first: this runs after every physics step
        if v.mode.behaviour not in self.spec.watched or not self.silent():
            return
        mode = self.action()
        if mode is not None:
            self.trigger(mode)

    def trigger(self, mode: fl.ModeDef) -> None:
        """Switch to ``mode`` and say so. A hold in the mode the vehicle is already in
        (PX4's AUTO.LOITER) stops it where it is."""
        v = self.v
        self.active = True
        v.stats["gcs_failsafe"] += 1
        v.statustext(self.spec.text, self.spec.severity)
        if mode == v.mode:
            v.navigator.guided = v.navigator.here()
            v.navigator.arrived = False
        else:
            v.set_mode(mode, reason="gcs failsafe")
