"""Link fault injection: latency, outages, duplication, reordering, loss counters."""

from __future__ import annotations

import time

from coopsearch_dialect import mavlink as mav
from fake_autopilot import FaultConfig
from fake_autopilot.testing import holds_for


def test_latency_delays_answers(ground, make_vehicle):
    v = make_vehicle(faults=FaultConfig(latency_ms=150))
    ground.drain()
    t0 = time.monotonic()
    ack = ground.command(v.sysid, mav.MAV_CMD_REQUEST_MESSAGE, 148, timeout=3)
    rtt = time.monotonic() - t0
    assert ack is not None and 0.29 <= rtt <= 1.5


def test_outage_silences_the_link_for_its_simulated_interval(ground, make_vehicle, swarm):
    v = make_vehicle(faults=FaultConfig(outages=((5.0, 10.0),)))
    swarm.run_for(5.5 - swarm.sim_time)
    ground.drain()
    # silence from the vehicle through 4 more simulated seconds, stepped 0.1 s at a time
    holds_for(lambda: [m for m in ground.drain() if m.get_srcSystem() == v.sysid] == [], 4.0,
              "no message from the vehicle during the outage", clock=lambda: swarm.sim_time,
              step=lambda: swarm.step(0.1))
    assert v.stats["tx_dropped_outage"] > 0
    swarm.run_for(1.0)
    assert ground.wait("HEARTBEAT", timeout=2) is not None


def test_duplication_and_reordering_are_applied_and_counted(ground, make_vehicle, swarm):
    v = make_vehicle(faults=FaultConfig(duplicate=0.3, reorder=0.3, seed=3))
    swarm.run_for(20.0)
    ground.wait_all(0.3)
    assert v.stats["tx_duplicated"] > 0 and v.stats["tx_reordered"] > 0
    assert v.stats["tx_datagrams"] > v.stats["tx_msgs"] * 1.1


def test_inbound_loss_drops_commands_and_counts_them(ground, make_vehicle):
    v = make_vehicle(faults=FaultConfig(loss_in=1.0))
    assert ground.command(v.sysid, mav.MAV_CMD_REQUEST_MESSAGE, 148, timeout=0.5) is None
    assert v.stats["rx_dropped_loss"] >= 1
