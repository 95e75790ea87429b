"""Stopping a run from outside: SIGTERM handled like Ctrl-C, and told apart from it.

A service manager, ``kill`` or a CI timeout sends SIGTERM; without a handler Python dies
at once and the run's folder keeps no ``summary.json`` and a ``status.json`` that still
says ``running``. Inside :func:`sigterm_raises` SIGTERM raises :class:`Terminated`, a
:class:`KeyboardInterrupt`, so every cleanup written for Ctrl-C runs (vehicles sent home,
companions stopped, the summary written) and the folder says ``terminated``.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

EXIT_TERMINATED = 128 + signal.SIGTERM  # what a shell reports for a process ended by SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: stop as on Ctrl-C."""


def stop_reason(e: BaseException) -> str:
    """The ``error`` a stopped run records: ``terminated`` (SIGTERM) or ``interrupted``."""
    return "terminated" if isinstance(e, Terminated) else "interrupted"


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` in the main thread. Later SIGTERMs
    are ignored until the block ends, so the cleanup it started can finish (SIGKILL
    still ends the process). Outside the main thread, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
