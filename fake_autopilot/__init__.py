"""fake_autopilot: a lightweight simulated MAVLink autopilot that real ground stations accept.

The vehicle side of the project. It never imports the ground side; everything it shares
with it is MAVLink on a socket (and the neutral ``coopsearch_dialect``). Entry points:

* ``fake-autopilot`` console command (:mod:`fake_autopilot.cli`);
* :class:`Swarm` and :class:`VehicleConfig` for many vehicles in one process, with a
  lockstep or free-running clock (see ``fake_autopilot/README.md``).
"""

from .link import FaultConfig, load_signing_key
from .services.mission import MissionFaults
from .services.sensor import Reading
from .swarm import Swarm
from .vehicle import DEFAULT_HOME, Vehicle, VehicleConfig

__all__ = ["Swarm", "Vehicle", "VehicleConfig", "FaultConfig", "MissionFaults", "Reading", "DEFAULT_HOME",
           "load_signing_key"]
