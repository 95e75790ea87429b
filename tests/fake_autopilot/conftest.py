"""Fixtures for the fake_autopilot tests: a lockstep swarm and a pymavlink ground station.

The swarm comes from the project's own pytest plugin (``fake_fleet``, registered by the
``pytest11`` entry point, so not named in ``pytest_plugins`` here), which stops it at
teardown; vehicles are added to it directly so that they all send to the one ``ground``.
"""

from __future__ import annotations

from typing import Any

import pytest

from fake_autopilot import Swarm, VehicleConfig
from fake_autopilot.testing import Ground


@pytest.fixture
def swarm(fake_fleet) -> Swarm:
    """An empty, started lockstep swarm (a fleet of none), stopped at teardown."""
    return fake_fleet(0, lockstep=True, speedup=1.0).swarm


@pytest.fixture
def ground(swarm):
    g = Ground(swarm)
    yield g
    g.close()


@pytest.fixture
def make_vehicle(swarm, ground):
    """Add a vehicle that talks to the ``ground`` fixture; keyword args go to VehicleConfig."""

    def make(**kw: Any):
        kw.setdefault("endpoint", ground.endpoint)
        v = swarm.add(VehicleConfig(**kw))
        assert ground.wait("HEARTBEAT", lambda m: m.get_srcSystem() == v.sysid, timeout=3) is not None
        return v

    return make


