"""Many vehicles in one process: one I/O thread, lockstep or free-running clock.

``Swarm`` owns the vehicles and a background thread that serves every vehicle's link
all the time (so ground stations can upload missions and read parameters while a
lockstep world is paused between steps). Simulated time advances

* in **lockstep**: only when the caller says so, with :meth:`Swarm.step` (the caller's
  thread does the physics, under the swarm lock), or
* **free-running**: in the I/O thread, at ``speedup`` times wall-clock time.

A free-running clock advances at most ``MAX_ROUND_SIM_S`` simulated seconds (and at most
``MAX_LAG_WALL_S`` of wall time's worth) per round of the I/O thread: when the physics
cannot keep pace the clock falls behind instead of piling up work, so that the thread still
serves the links and stops promptly at any speedup.

Per-tick callbacks (:meth:`Swarm.on_tick`) run after every physics sub-step with the
swarm lock held; they are where a world model decides scans and kills.
"""

from __future__ import annotations

import logging
import math
import selectors
import socket
import threading
import time
from dataclasses import replace
from typing import Any, Callable, Iterator

from .vehicle import Vehicle, VehicleConfig

log = logging.getLogger(__name__)

TickCallback = Callable[["Swarm", float], None]
MAX_ROUND_SIM_S = 30.0  # simulated seconds per round: 300 physics sub-steps of 0.1 s
MAX_LAG_WALL_S = 0.5  # wall seconds of lag caught up in one round; more is dropped


class Swarm:
    """A set of simulated vehicles sharing one clock and one I/O thread.

    Example (lockstep)::

        with Swarm(lockstep=True) as swarm:
            v = swarm.add(VehicleConfig(sysid=1, endpoint="udpout:127.0.0.1:14540"))
            swarm.start()
            for _ in range(600):
                swarm.step(0.1)
    """

    def __init__(self, lockstep: bool = True, speedup: float = 1.0, tick_hz: float = 50.0) -> None:
        if not speedup > 0 or not math.isfinite(speedup):
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.lockstep = lockstep
        self.speedup = speedup
        self.tick_period = 1.0 / tick_hz
        self.lock = threading.RLock()
        # notified (lock held) after every round of the I/O thread: a world that waits for
        # the vehicles to hear something waits on this instead of polling
        self.served = threading.Condition(self.lock)
        self.vehicles: list[Vehicle] = []
        self._callbacks: list[TickCallback] = []
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._selector = selectors.DefaultSelector()  # epoll on Linux: no 1024-socket limit
        self._selector.register(self._wake_r, selectors.EVENT_READ)
        self.sim_time = 0.0
        self.busy_s = 0.0  # wall time the I/O thread spent working (not waiting)
        self.error: BaseException | None = None

    # -- building ---------------------------------------------------------------------------
    def add(self, config: VehicleConfig | None = None, **kwargs: Any) -> Vehicle:
        """Create a vehicle from a config (fields may be overridden by keyword) and add it."""
        cfg = replace(config or VehicleConfig(), **kwargs)
        with self.lock:
            if any(v.config.sysid == cfg.sysid for v in self.vehicles):
                raise ValueError(f"sysid {cfg.sysid} already in the swarm")
            v = Vehicle(cfg, lock=self.lock)
            v.sim_time = self.sim_time
            self.vehicles.append(v)
            self._selector.register(v.link.sock, selectors.EVENT_READ)
        self._wake()
        return v

    def add_many(self, count: int, base: VehicleConfig, port_step: int = 1) -> list[Vehicle]:
        """``count`` vehicles with sysids S..S+count-1 on ports P..P+count-1 (P from ``base``)."""
        mode, host, port = base.endpoint.split(":")
        return [self.add(base, sysid=base.sysid + i, endpoint=f"{mode}:{host}:{int(port) + i * port_step}")
                for i in range(count)]

    def vehicle(self, sysid: int) -> Vehicle:
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise KeyError(sysid)

    def __iter__(self) -> Iterator[Vehicle]:
        return iter(list(self.vehicles))

    def __len__(self) -> int:
        return len(self.vehicles)

    def on_tick(self, callback: TickCallback) -> None:
        """Call ``callback(swarm, dt)`` after every physics sub-step (lock held)."""
        self._callbacks.append(callback)

    # -- running ----------------------------------------------------------------------------
    def start(self) -> "Swarm":
        """Start the I/O thread (and, when free-running, the clock)."""
        if self._thread is not None:
            return self
        self._running.set()
        self._thread = threading.Thread(target=self._loop, name="fake-autopilot-io", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the I/O thread and close every link. Idempotent."""
        self._running.clear()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        with self.lock:
            for v in self.vehicles:
                v.close()
        try:
            self._selector.close()
        except (OSError, ValueError):
            pass
        for s in (self._wake_r, self._wake_w):
            try:
                s.close()
            except OSError:
                pass

    def __enter__(self) -> "Swarm":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def step(self, dt: float) -> None:
        """Lockstep: advance every vehicle by ``dt`` simulated seconds, now, in this thread."""
        if not self.lockstep:
            raise RuntimeError("step() is for lockstep swarms; this one runs free")
        with self.lock:
            self._advance(dt)

    def run_for(self, sim_seconds: float, dt: float = 0.1) -> None:
        """Lockstep helper: ``step(dt)`` until ``sim_seconds`` more have passed."""
        end = self.sim_time + sim_seconds
        while self.sim_time < end - 1e-9:
            self.step(min(dt, end - self.sim_time))

    def _advance(self, dt: float) -> None:
        if dt <= 0:
            return
        max_dt = min((v.config.max_dt for v in self.vehicles), default=0.1)
        n = max(1, math.ceil(dt / max_dt - 1e-9))
        sub = dt / n
        for _ in range(n):
            for v in self.vehicles:
                v._tick(sub)
            self.sim_time += sub
            for cb in self._callbacks:
                cb(self, sub)

    def _round_dt(self, wall: float) -> float:
        """Simulated seconds one free-running round advances after ``wall`` seconds."""
        return min(min(wall, MAX_LAG_WALL_S) * self.speedup, MAX_ROUND_SIM_S)

    def _wake(self) -> None:
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass

    def _loop(self) -> None:
        last = time.monotonic()
        next_tick = last + self.tick_period
        try:
            while self._running.is_set():
                with self.lock:
                    due = min((v.link.next_due() for v in self.vehicles), default=math.inf)
                now = time.monotonic()
                timeout = min(0.05, max(0.0, due - now))
                if not self.lockstep:
                    timeout = min(timeout, max(0.0, next_tick - now))
                try:
                    ready = [key.fileobj for key, _ in self._selector.select(timeout)]
                except (OSError, ValueError):
                    ready = []  # closed under us while stopping
                    time.sleep(0.01)
                t0 = time.monotonic()
                if self._wake_r in ready:
                    try:
                        self._wake_r.recv(4096)
                    except OSError:
                        pass
                with self.lock:
                    now = time.monotonic()
                    for v in self.vehicles:
                        try:
                            v.poll(now)
                        except Exception:  # one vehicle's bug must not silence the others
                            v.stats["internal_error"] += 1
                            log.exception("vehicle %d: error while serving its link", v.sysid)
                    if not self.lockstep and now >= next_tick:
                        self._advance(self._round_dt(now - last))
                        last = now
                        next_tick = max(next_tick + self.tick_period, now)
                    self.served.notify_all()
                self.busy_s += time.monotonic() - t0
        except BaseException as e:  # keep the failure for the owner to see
            self.error = e
            log.exception("fake autopilot I/O thread failed")
