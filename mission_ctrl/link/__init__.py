"""MAVLink to a team of vehicles, one module per microservice.

- :mod:`.endpoints`, :mod:`.transport`: every pymavlink and MAVSDK connection form (UDP,
  TCP client and server, serial), per-peer parsing, routes by system id, counters;
- :mod:`.ground`: :class:`GroundLink`, the receive loop, vehicles' states, scans;
- :mod:`.heartbeat`: who is there, in what state;
- :mod:`.liveness`: who is lost and why (termination, silence, no progress): one policy;
- :mod:`.command`: COMMAND_LONG / COMMAND_INT with acks and retries;
- :mod:`.action`: arm, modes, takeoff, reposition, RTL, land;
- :mod:`.telemetry`: SET_MESSAGE_INTERVAL for the streams the planner needs;
- :mod:`.mission`: upload, download, clear, set current, with the spec's timeouts;
- :mod:`.flavours`: the registry of autopilot flavours (ArduPilot, PX4), one class each.
"""

from .base import LinkError, Transaction
from .ground import GroundLink
from .transport import EndpointError

__all__ = ["EndpointError", "GroundLink", "LinkError", "Transaction"]
