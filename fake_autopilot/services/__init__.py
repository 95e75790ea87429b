"""Vehicle-side MAVLink microservices, one module each.

Every service is a small class bound to one :class:`~fake_autopilot.vehicle.Vehicle`
and one component. It declares the messages it handles in :meth:`Service.handlers`,
does periodic work in :meth:`Service.tick` (after each physics step, simulated time) and
:meth:`Service.wall_tick` (protocol timers, wall-clock time).
"""

from __future__ import annotations

from typing import Any, Callable

AUTOPILOT_COMPONENT = 1


class Service:
    """Base class of a microservice."""

    component: int = AUTOPILOT_COMPONENT

    def __init__(self, vehicle: Any) -> None:  # the Vehicle (not imported: it imports the services)
        self.v = vehicle

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {}

    def tick(self) -> None:
        pass

    def wall_tick(self, now: float) -> None:
        pass

    def send(self, msg: Any) -> None:
        self.v.send(msg, self.component)
