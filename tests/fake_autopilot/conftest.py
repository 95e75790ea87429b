"""Fixtures for the fake_autopilot tests: a lockstep swarm and a pymavlink ground station."""

from __future__ import annotations

from typing import Any

import pytest

from fake_autopilot import Swarm, VehicleConfig
from fake_autopilot.testing import Ground


@pytest.fixture
def swarm():
    s = Swarm(lockstep=True)
    s.start()
    yield s
    s.stop()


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


