"""How many simulated vehicles one process sustains, and the CPU each one costs.

For each speedup (default 10x and 100x) and vehicle count, the benchmark starts a
free-running swarm of PX4-flavour copters with the default telemetry rates, all
airborne and flying, sending to a UDP sink in a separate process (so the ground's
receive cost is not counted), runs for a few wall seconds and reports

* ``sim/wall``: simulated seconds per wall second actually achieved,
* ``busy``: fraction of wall time the I/O-and-physics thread was working,
* ``cpu``: process CPU time per wall second (1.0 = one core),
* ``cpu/veh``: that divided by the vehicle count, in percent of a core,
* ``msg/s``: MAVLink messages sent per wall second.

A configuration counts as sustained when sim/wall is within 5 % of the speedup while
both the thread's busy fraction and the process CPU stay below 95 % of one core. Run::

    python benchmarks/bench_fake_autopilot.py [--speedups 10,100] [--counts 10,25,50,100] [--seconds 5]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time

from fake_autopilot import Swarm, VehicleConfig
from fake_autopilot import flavours as fl

SINK = r"""
import socket, sys, select
socks = []
for _ in range(int(sys.argv[1])):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(("127.0.0.1", 0)); s.setblocking(False); socks.append(s)
print(",".join(str(s.getsockname()[1]) for s in socks), flush=True)
while True:
    r, _, _ = select.select(socks, [], [], 1.0)
    for s in r:
        try:
            while True:
                s.recv(65535)
        except BlockingIOError:
            pass
"""


def _fly(v) -> None:
    """Arm, take off and send the vehicle on a long leg so kinematics and streams all run."""
    with v.lock:
        v.arm(force=True)
        v.state.airborne = True
        v.state.up = 30.0
        v.set_mode(v.flavour.mode_for(v.config.vehicle, fl.GUIDED))
        ang = (v.sysid * 2.399963) % (2 * math.pi)
        v.navigator.guided = (5000 * math.cos(ang), 5000 * math.sin(ang), 40.0)


def run(count: int, speedup: float, seconds: float, ports: list[int], max_dt: float = 0.1) -> dict[str, float]:
    swarm = Swarm(lockstep=False, speedup=speedup)
    try:
        for i in range(count):
            v = swarm.add(VehicleConfig(sysid=i + 1, autopilot="px4", vehicle="copter",
                                        endpoint=f"udpout:127.0.0.1:{ports[i % len(ports)]}",
                                        max_dt=max_dt))
            _fly(v)
        swarm.start()
        time.sleep(1.0)  # warm-up
        sent0 = sum(v.stats["tx_msgs"] for v in swarm.vehicles)
        sim0, busy0, cpu0, wall0 = swarm.sim_time, swarm.busy_s, time.process_time(), time.monotonic()
        time.sleep(seconds)
        wall = time.monotonic() - wall0
        cpu = time.process_time() - cpu0
        busy = swarm.busy_s - busy0
        sim = swarm.sim_time - sim0
        sent = sum(v.stats["tx_msgs"] for v in swarm.vehicles) - sent0
        flying = sum(1 for v in swarm.vehicles if v.airborne and v.state.speed > 1.0)
    finally:
        swarm.stop()
    ratio = sim / wall
    return {"count": count, "speedup": speedup, "ratio": ratio, "busy": busy / wall, "cpu": cpu / wall,
            "cpu_per_vehicle": cpu / wall / count, "msgs": sent / wall, "flying": flying,
            "sustained": ratio >= 0.95 * speedup and busy / wall < 0.95 and cpu / wall < 0.95}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speedups", default="10,100")
    ap.add_argument("--counts", default="10,15,20,25,50,100,150,200,250")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--max-dt", type=float, default=0.1, help="physics sub-step, simulated s (default 0.1)")
    args = ap.parse_args(argv)
    speedups = [float(x) for x in args.speedups.split(",")]
    counts = [int(x) for x in args.counts.split(",")]
    sink = subprocess.Popen([sys.executable, "-c", SINK, "16"], stdout=subprocess.PIPE, text=True)
    try:
        ports = [int(p) for p in sink.stdout.readline().strip().split(",")]
        print(f"fake_autopilot benchmark: PX4 copters, default streams, {os.cpu_count()} CPUs, "
              f"{args.seconds:g} s per run, physics sub-step {args.max_dt:g} s")
        print(f"{'speedup':>7} {'vehicles':>8} {'sim/wall':>8} {'busy':>6} {'cpu':>6} {'cpu/veh':>8} "
              f"{'msg/s':>8}  sustained")
        best: dict[float, int] = {}
        for s in speedups:
            for n in counts:
                r = run(n, s, args.seconds, ports, args.max_dt)
                print(f"{s:>7g} {n:>8d} {r['ratio']:>8.1f} {r['busy']:>6.0%} {r['cpu']:>6.2f} "
                      f"{r['cpu_per_vehicle'] * 100:>7.2f}% {r['msgs']:>8.0f}  {'yes' if r['sustained'] else 'no'}",
                      flush=True)
                if r["sustained"]:
                    best[s] = max(best.get(s, 0), n)
                else:
                    break  # more vehicles will not do better
        for s in speedups:
            print(f"sustained at {s:g}x: {best.get(s, 0)} vehicles (largest count tried that kept up)")
    finally:
        sink.kill()
        sink.wait(5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
