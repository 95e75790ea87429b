"""fake_autopilot: a lightweight simulated MAVLink autopilot that real ground stations accept.

The vehicle side of the project. It never imports the ground side; everything it shares
with it is MAVLink on a socket (and the neutral ``coopsearch_dialect``). Entry points:

* ``fake-autopilot`` console command (:mod:`fake_autopilot.cli`);
* :class:`Swarm` and :class:`VehicleConfig` for many vehicles in one process, with a
  lockstep or free-running clock (see ``fake_autopilot/README.md``).
"""

from importlib import import_module
from typing import Any

# the names below load their modules on first use: a pytest run with the plugin
# installed, or a tool that needs only one part, does not pay for the whole simulator
_WHERE = {"FaultConfig": ".link", "load_signing_key": ".link", "MissionFaults": ".services.mission",
          "Reading": ".services.sensor", "Swarm": ".swarm", "DEFAULT_HOME": ".vehicle",
          "Vehicle": ".vehicle", "VehicleConfig": ".vehicle"}

__all__ = ["Swarm", "Vehicle", "VehicleConfig", "FaultConfig", "MissionFaults", "Reading", "DEFAULT_HOME",
           "load_signing_key"]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(_WHERE[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
