"""The run's side of the view: called once per step by every runner, it records the
step (``view.jsonl.gz``) and, with a live server, hands it the step's state.

The run thread never waits on a viewer and never builds what the page is sent: it
gives the server the step's snapshot (a few small lists and the quantised maps, made
for the recording anyway) by swapping one reference
(:meth:`.server.ViewServer.publish`); the server's own thread turns the newest one into
a frame when a page asks, at most ``fps`` times a second.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .frame import (N_ORIENT, PATH_STEPS, OwnMaps, StepState, frame, history_row, recent_path,
                    snapshot)
from .record import FILE, Recorder


class ViewTap:
    """Per-step hook of one run: record it, and show it live (``server``, optional)."""

    def __init__(self, out: Path | None, scene: dict[str, Any], is_target: np.ndarray,
                 server: Any = None, record: bool = True) -> None:
        self.scene, self.is_target, self.server = scene, np.asarray(is_target, bool), server
        self.recorder = Recorder(Path(out) / FILE, scene) if out is not None and record else None
        self._cells: list[deque] = [deque(maxlen=PATH_STEPS + 1) for _ in range(scene["N"])]
        self._st: StepState | None = None
        if server is not None:
            server.start_run(scene)

    def step(self, t: int, ses: Any, metrics: dict[str, Any], link: dict[str, int] | None = None,
             own: OwnMaps | None = None) -> None:
        """Step ``t`` of the session: recorded, and handed to the live server."""
        if self.recorder is None and self.server is None:
            return
        st = snapshot(t, ses, metrics, link, own)
        if self.recorder is not None:
            self.recorder.write(st)
        if self.server is None:
            return
        for q, s in zip(self._cells, st.states):
            q.append(s // N_ORIENT)
        self.server.add_history(history_row(st))
        self._st = st
        self.server.publish(self._later(st))

    def _later(self, st: StepState, done: bool = False) -> Callable[[], dict[str, Any]]:
        """The step's frame, to be built in the server's thread (from copies made now)."""
        paths = [tuple(q) for q in self._cells]
        sc, is_target = self.scene, self.is_target
        return lambda: frame(sc, st, [recent_path(p) for p in paths], is_target, done)

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        if self.server is not None:
            if self._st is not None:  # the last step, whenever the run ended
                self.server.publish(self._later(self._st, done=True))
            self.server.end_run()


def link_of(counters: Any, prefix: str = "", **extra: int) -> dict[str, int]:
    """What the view shows of a MAVLink link's counters, their names after ``prefix``
    (``extra``: late decisions...)."""
    names = ("received", "bad_data", "unknown_system", "sent", "send_errors", "unsigned",
             "bad_signature", "replayed", "spoofed", "duplicates", "malformed")
    out = {prefix + k: int(getattr(counters, k)) for k in names if hasattr(counters, k)}
    out.update({k: int(v) for k, v in extra.items()})
    return out
