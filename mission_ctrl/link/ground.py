"""One ground endpoint talking to a team of vehicles.

:class:`GroundLink` owns the sockets, the vehicles' states, the running transactions and
the scan receiver. Everything advances in :meth:`pump`: receive what has arrived, fold it
into the vehicles' states, acknowledge and collect scans, hand messages to transactions,
let transactions retry, send the GCS heartbeat, declare silent vehicles lost. Blocking
helpers (:meth:`run`, :meth:`wait_for`) pump until their condition holds or time runs out.

What reaches :meth:`_dispatch` has passed the transport's checks (:mod:`.transport`): with
a signing key only frames signed with it, without one only frames from the address each
system was established at, so a forged frame changes no vehicle's state, liveness or
transactions. When a vehicle does not answer, the errors say whether signing is why (the
vehicle signs and the ground has no key, or frames were refused for their signature).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Iterable, Sequence

from coopsearch_dialect import MSG_ID_SCAN, Scan, ScanReceiver, mavlink

from .base import LinkError, Transaction
from .heartbeat import GCS_HEARTBEAT_PERIOD, VehicleState, gcs_heartbeat, says_terminated, update_state
from .liveness import HEARTBEAT_TIMEOUT, LivenessPolicy
from .transport import GCS_SYSID, Transport


class GroundLink:
    """The ground side of the team's MAVLink.

    ``endpoints``: connection strings (``udpin:127.0.0.1:14550``, one per vehicle or one
    shared); ``team``: the system ids to fly (messages from others are counted and
    ignored; ``None`` accepts any system that sends a vehicle heartbeat); ``signing_key``:
    the 32-byte MAVLink 2 signing key (:func:`.signing.load_signing_key`) to sign every
    frame with and to demand of every vehicle's frame (``None``: no signing). ``forward``:
    a ground station to relay to, trusted as configured (see :mod:`.transport`).
    """

    def __init__(
        self,
        endpoints: Sequence[str],
        team: Iterable[int] | None = None,
        heartbeat_timeout: float = HEARTBEAT_TIMEOUT,
        clock: Callable[[], float] = time.monotonic,
        on_scan: Callable[[Scan], None] | None = None,
        forward: str | None = None,
        signing_key: bytes | None = None,
    ) -> None:
        self.transport = Transport(endpoints, forward, signing_key=signing_key, clock=clock,
                                   route_timeout=heartbeat_timeout)
        self.signing_key = signing_key
        self.signing_vehicles: set[int] = set()  # systems heard sending signed frames
        self.clock = clock
        self.liveness = LivenessPolicy(heartbeat_timeout=heartbeat_timeout)
        self.fixed_team = team is not None
        self.vehicles: dict[int, VehicleState] = {s: VehicleState(s) for s in (team or ())}
        self.transactions: list[Transaction] = []
        self.queued: list[Transaction] = []  # waiting for a running one with the same key
        # indexes of the two lists, rebuilt when they change: with a hundred vehicles a
        # message must not visit every running transaction, nor a start every key
        self._by_sysid: dict[int, list[Transaction]] | None = None
        self._keys: set | None = None
        self.scans = ScanReceiver()
        self.on_scan = on_scan
        self.new_scans: list[Scan] = []
        self.sysid = GCS_SYSID
        self._next_heartbeat = 0.0
        self.listeners: list[Callable[[Any], None]] = []

    @property
    def counters(self):
        return self.transport.counters

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> GroundLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # sending
    def send(self, msg: Any, sysid: int | None = None) -> bool:
        return self.transport.send(msg, sysid)

    def _changed(self) -> None:
        self._by_sysid = self._keys = None

    def _busy_keys(self) -> set:
        """Keys of every transaction running or queued."""
        if self._keys is None:
            self._keys = {t.key for t in self.transactions + self.queued} - {None}
        return self._keys

    def _running(self, sysid: int) -> list[Transaction]:
        if self._by_sysid is None:
            self._by_sysid = {}
            for t in self.transactions:
                self._by_sysid.setdefault(t.sysid, []).append(t)
        return self._by_sysid.get(sysid, [])

    def start(self, tx: Transaction) -> Transaction:
        """Begin a transaction (or queue it behind one with the same key)."""
        key = tx.key
        if key is not None and key in self._busy_keys():
            tx.link = self
            self.queued.append(tx)
            return tx
        tx.attach(self, self.clock())
        if not tx.done:
            self.transactions.append(tx)
            if self._keys is not None and key is not None:
                self._keys.add(key)
            if self._by_sysid is not None:
                self._by_sysid.setdefault(tx.sysid, []).append(tx)
        return tx

    def _start_queued(self) -> None:
        busy = {t.key for t in self.transactions}
        waiting, self.queued = self.queued, []
        for tx in waiting:
            if tx.done:
                continue
            if tx.key in busy:
                self.queued.append(tx)
            else:
                busy.add(tx.key)
                tx.attach(self, self.clock())
                if not tx.done:
                    self.transactions.append(tx)
        self._changed()

    # the loop
    def pump(self, timeout: float = 0.02) -> list[Any]:
        """Receive for up to ``timeout`` s and advance everything; returns the messages."""
        msgs = self.transport.receive(timeout)
        now = self.clock()
        for m in msgs:
            self._dispatch(m, now)
        for tx in list(self.transactions):
            if not tx.done:
                tx.tick(now)
        n = len(self.transactions)
        self.transactions = [tx for tx in self.transactions if not tx.done]
        if len(self.transactions) != n:
            self._changed()
        if self.queued:
            self._start_queued()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + GCS_HEARTBEAT_PERIOD
            self.send(gcs_heartbeat())
        for v in self.vehicles.values():
            if v.heard and v.loss is None:
                v.loss = self.liveness.silence(v.last_seen, now)
        return msgs

    def _dispatch(self, m: Any, now: float) -> None:
        sysid = m.get_srcSystem()
        header = getattr(m, "_header", None)
        if header is not None and header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED:
            self.signing_vehicles.add(sysid)
        v = self.vehicles.get(sysid)
        if v is None:
            if self.fixed_team or m.get_type() != "HEARTBEAT" or m.type == 6:  # 6 = GCS
                self.counters.unknown_system += 1
                return
            v = self.vehicles[sysid] = VehicleState(sysid)
        if v.loss is not None and self.liveness.recovers(v.loss):
            v.loss = None  # heard again after a silence: back in the team
        update_state(v, m, now)
        if v.loss is None and says_terminated(m):
            v.loss = self.liveness.terminated(now)
        if m.get_msgId() == MSG_ID_SCAN:
            self.send(self.scans.ack_for(m), sysid)
            scan = self.scans.accept(m)
            if scan is not None:
                self.new_scans.append(scan)
                if self.on_scan is not None:
                    self.on_scan(scan)
        for tx in self._running(sysid):
            if not tx.done:
                tx.handle(m, now)
        for fn in self.listeners:
            fn(m)

    def take_scans(self) -> list[Scan]:
        """Scans received since the last call, each exactly once."""
        out, self.new_scans = self.new_scans, []
        return out

    def run(self, txs: Sequence[Transaction], timeout: float) -> list[Transaction]:
        """Start ``txs`` and pump until all are done or ``timeout`` s passed."""
        for tx in txs:
            if tx.link is None:
                self.start(tx)
        deadline = self.clock() + timeout
        while not all(tx.done for tx in txs) and self.clock() < deadline:
            self.pump(0.01)
        for tx in txs:
            if not tx.done:
                tx.fail("timed out")
                if tx in self.transactions:
                    self.transactions.remove(tx)
                if tx in self.queued:
                    self.queued.remove(tx)
                self._changed()
        return list(txs)

    def run_one(self, tx: Transaction, timeout: float = 30.0) -> Any:
        """Run one transaction; raise LinkError naming the vehicle if it fails."""
        self.run([tx], timeout)
        if tx.error:
            raise LinkError(f"vehicle {tx.sysid}: {tx.error}{self.signing_hint([tx.sysid])}")
        return tx.result

    def signing_hint(self, sysids: Iterable[int]) -> str:
        """Why vehicles may not be answering, if signing may be why (``""``: it is not), to
        append to an error: ``" (vehicle 7 signs its frames and ignores unsigned ones: this
        ground has no signing key)"``. With a key, for vehicles not heard (or gone silent):
        how many frames the key refused."""
        sysids = set(sysids)
        if self.signing_key is None:
            signing = sorted(sysids & self.signing_vehicles)
            if signing:
                return (f" (vehicle {', '.join(map(str, signing))} signs its frames and ignores "
                        "unsigned ones: this ground has no signing key)")
            return ""
        unheard = [s for s in sysids if s not in self.vehicles or not self.vehicles[s].alive]
        c = self.counters
        refused = [f"{n} {what}" for n, what in (
            (c.bad_signature, "signed with another key"), (c.unsigned, "unsigned"),
            (c.replayed, "replayed")) if n]
        if unheard and refused:
            return f" (frames refused by this ground's signing key: {', '.join(refused)})"
        return ""
        refused = [f"{n} {what}" for n, what in (
            (getattr(c, "bad_signature", 0), "signed with another key"),
            (getattr(c, "unsigned", 0), "unsigned"),
            (getattr(c, "replayed", 0), "replayed")) if n]
        if refused:
            return f" (frames refused by this ground's signing key: {', '.join(refused)})"
        return ""

    def wait_for(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        """Pump until ``cond()`` holds; LinkError saying ``what`` was awaited otherwise."""
        deadline = self.clock() + timeout
        while not cond():
            if self.clock() >= deadline:
                raise LinkError(f"timed out after {timeout:g} s waiting for {what}")
            self.pump(0.01)

    def wait_booted(self, timeout: float = 30.0) -> None:
        """Until no team vehicle says it is still booting (heartbeat ``system_status``
        MAV_STATE_BOOT): real ArduPilot answers a mission upload in its first moments with
        MAV_MISSION_NO_SPACE, before its storage is up. (MAV_STATE_UNINIT is not waited
        out: simple devices send it for good.)"""
        self.wait_for(lambda: all(v.system_status != mavlink.MAV_STATE_BOOT or not v.alive
                                  for v in self.vehicles.values()), timeout,
                      "the vehicles to finish booting (heartbeat system_status)")

    def wait_heartbeats(self, timeout: float = 10.0) -> None:
        """Until every team vehicle has sent a heartbeat (LinkError naming the missing)."""
        deadline = self.clock() + timeout
        while True:
            missing = [s for s, v in self.vehicles.items() if v.last_heartbeat < 0]
            if not missing:
                return
            if self.clock() >= deadline:
                raise LinkError(
                    f"no heartbeat from vehicle(s) {', '.join(map(str, missing))} "
                    f"within {timeout:g} s{self.signing_hint(missing)}"
                )
            self.pump(0.02)
