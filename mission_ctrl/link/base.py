"""Transactions: one exchange with one vehicle (a command, a mission transfer), with its
own timeouts and retries, advanced by the link's single receive loop.

A transaction never blocks: the link hands it every message from its vehicle
(:meth:`handle`) and the time (:meth:`tick`); it sends through the link and sets ``done``
(with ``error`` when it failed). Many transactions with many vehicles run side by side in
one thread, and tests can drive them with a fake clock.
"""

from __future__ import annotations

from typing import Any, Protocol


class Link(Protocol):
    """What a transaction needs of the link that runs it (:class:`.ground.GroundLink`)."""

    sysid: int  # the ground's own system id
    vehicles: dict[int, Any]  # system id -> VehicleState
    liveness: Any  # the LivenessPolicy that says who is lost

    def send(self, msg: Any, sysid: int | None = None) -> bool: ...

    def clock(self) -> float: ...


class Transaction:
    """Base class: subclasses implement ``start``, ``handle`` and ``tick``."""

    def __init__(self, sysid: int) -> None:
        self.sysid = sysid
        self.done = False
        self.error: str | None = None
        self.result: Any = None
        self.link: Link | None = None

    @property
    def key(self) -> tuple | None:
        """Transactions with the same key run one after another (None: no conflict).

        A COMMAND_ACK names only the command, and mission messages only the mission type,
        so two such exchanges with one vehicle at once could not be told apart.
        """
        return None

    @property
    def ok(self) -> bool:
        return self.done and self.error is None

    def attach(self, link: Link, now: float) -> None:
        self.link = link
        self.start(now)

    def send(self, msg: Any) -> None:
        assert self.link is not None
        self.link.send(msg, self.sysid)

    def finish(self, result: Any = None) -> None:
        self.done, self.result = True, result

    def fail(self, error: str) -> None:
        self.done, self.error = True, error

    def start(self, now: float) -> None:
        raise NotImplementedError

    def handle(self, msg: Any, now: float) -> None:
        raise NotImplementedError

    def tick(self, now: float) -> None:
        raise NotImplementedError


class LinkError(RuntimeError):
    """A vehicle that does not answer or refuses; the message says which and why."""
