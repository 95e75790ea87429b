"""The Python API sim_bridge uses: lockstep stepping, tick callbacks, free running, state."""

from __future__ import annotations

import time

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot import Swarm, VehicleConfig
from fake_autopilot import flavours as fl
from fake_autopilot.testing import Ground, free_udp_port, holds_for, wait_until


def _fly_far(v):
    v.arm(force=True)
    v.set_mode(v.flavour.mode_for(v.config.vehicle, fl.GUIDED))
    v.navigator.request_takeoff(20.0)


def test_lockstep_time_moves_only_on_step_and_callbacks_see_every_substep(swarm):
    v = swarm.add(VehicleConfig(sysid=1, endpoint=f"udpout:127.0.0.1:{free_udp_port()}"))
    ticks = []
    swarm.on_tick(lambda s, dt: ticks.append((s.sim_time, dt)))
    # the I/O thread runs, and for half a wall second the clock stays where it is
    holds_for(lambda: v.sim_time == 0.0 and swarm.sim_time == 0.0 and not ticks, 0.5,
              "the lockstep clock to stay at 0 between steps")
    swarm.step(1.0)
    assert len(ticks) == 10 and all(abs(dt - 0.1) < 1e-9 for _, dt in ticks)
    assert abs(swarm.sim_time - 1.0) < 1e-9 and abs(v.sim_time - 1.0) < 1e-9
    swarm.step(0.05)
    assert len(ticks) == 11 and abs(ticks[-1][1] - 0.05) < 1e-9


def test_lockstep_runs_are_deterministic():
    def run():
        with Swarm(lockstep=True) as s:
            vs = s.add_many(3, VehicleConfig(sysid=1, endpoint=f"udpout:127.0.0.1:{free_udp_port()}"))
            for v in vs:
                _fly_far(v)
                v.navigator.guided = (100.0 * v.sysid, -50.0, 30.0)
            s.run_for(60.0, dt=0.5)
            return [(round(v.state.north, 9), round(v.state.east, 9), round(v.state.up, 9), v.heading_deg) for v in vs]

    assert run() == run()


def test_step_is_refused_when_running_free():
    with Swarm(lockstep=False, speedup=2.0) as s:
        with pytest.raises(RuntimeError):
            s.step(1.0)


def test_free_running_clock_follows_speedup():
    with Swarm(lockstep=False, speedup=20.0) as s:
        s.add(VehicleConfig(sysid=1, endpoint=f"udpout:127.0.0.1:{free_udp_port()}"))
        s.start()
        wait_until(lambda: s.sim_time > 0.0, what="the free-running clock to start")
        t0, w0 = s.sim_time, time.monotonic()
        # 20 simulated seconds: one wall second at the expected rate
        wait_until(lambda: s.sim_time - t0 >= 20.0, timeout=20.0, what="20 s of simulated time")
        rate = (s.sim_time - t0) / (time.monotonic() - w0)
    assert 16.0 <= rate <= 21.0


def test_heartbeats_continue_while_a_lockstep_world_is_paused(swarm):
    g = Ground(None)
    try:
        swarm.add(VehicleConfig(sysid=1, endpoint=g.endpoint))
        arrived = []  # wall times the autopilot's heartbeats came in

        def beats() -> bool:
            now = time.monotonic()
            arrived.extend(now for m in g.drain() if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1)
            return len(arrived) >= 2

        wait_until(beats, what="two heartbeats of the paused vehicle", poll=0.01)
        assert arrived[1] - arrived[0] < 2.6, f"{arrived[1] - arrived[0]:.2f} s of wall time between heartbeats"
        assert swarm.sim_time == 0.0
    finally:
        g.close()


def test_true_state_is_readable(swarm):
    v = swarm.add(VehicleConfig(sysid=9, endpoint=f"udpout:127.0.0.1:{free_udp_port()}",
                                home=(10.0, 20.0, 100.0), heading_deg=90))
    _fly_far(v)
    swarm.run_for(10.0)
    snap = v.snapshot()
    assert snap["armed"] and snap["airborne"] and snap["alive"] and snap["mode"] == "AUTO.LOITER"
    assert abs(v.alt - 20.0) < 0.5 and abs(v.lat - 10.0) < 1e-6 and abs(v.heading_deg - 90) < 1e-6
    assert swarm.vehicle(9) is v and len(swarm) == 1


def test_duplicate_sysid_is_refused(swarm):
    swarm.add(VehicleConfig(sysid=1, endpoint=f"udpout:127.0.0.1:{free_udp_port()}"))
    with pytest.raises(ValueError):
        swarm.add(VehicleConfig(sysid=1, endpoint=f"udpout:127.0.0.1:{free_udp_port()}"))


def test_udpin_vehicle_answers_whoever_talks_to_it(swarm):
    port = free_udp_port()
    v = swarm.add(VehicleConfig(sysid=4, endpoint=f"udpin:127.0.0.1:{port}"))
    import coopsearch_dialect as cd
    g = cd.connect(f"udpout:127.0.0.1:{port}")
    try:
        g.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = g.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb is not None and hb.get_srcSystem() == 4
        assert v.gcs_seen
    finally:
        g.close()


def test_invalid_configs_are_refused():
    from fake_autopilot.link import parse_endpoint

    for bad in (dict(sysid=0), dict(autopilot="inav"), dict(vehicle="rover"), dict(home=(95.0, 0.0, 0.0))):
        with pytest.raises(ValueError):
            VehicleConfig(**bad).validate()
    for bad in ("tcp:127.0.0.1:0", "udpout:127.0.0.1:0", "udpin:127.0.0.1:x"):
        with pytest.raises(ValueError):
            parse_endpoint(bad)
