"""Signing service: SETUP_SIGNING gives the vehicle a MAVLink 2 signing key over the link.

As real ArduPilot takes it: addressed to the autopilot's own system and component (1, not
0), only while disarmed (it says "Won't setup signing when armed"), no answer; from then
on the vehicle signs every frame with the key and accepts only frames signed with it. An
all-zero key turns signing off again. A flavour without it (``takes_setup_signing``
False: PX4, which needs MAV_SIGN_CFG) ignores the message, counted as ``rx_ignored``.
"""

from __future__ import annotations

from typing import Any

from coopsearch_dialect import mavlink as mav

from . import Service


class SigningService(Service):
    def handlers(self):
        return {"SETUP_SIGNING": self.on_setup_signing}

    def on_setup_signing(self, m: Any) -> None:
        v = self.v
        if m.target_system != v.config.sysid or m.target_component != self.component \
                or not v.flavour.takes_setup_signing:
            v.stats["rx_ignored"] += 1
            return
        if v.armed:
            v.statustext("ERROR: Won't setup signing when armed", mav.MAV_SEVERITY_WARNING)
            return
        key = bytes(m.secret_key)
        v.link.set_signing_key(None if not any(key) else key)
        v.stats["signing_setup"] += 1
