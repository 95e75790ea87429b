"""``coopsearch view DIR``: a finished run's recording served on the same page, with
play, pause and a step slider (the page asks for each step it shows)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .frame import N_ORIENT, PATH_STEPS, frame, history_row, recent_path, target_mask
from .record import FILE, Recording, RecordingError, read_recording
from .server import ViewServer


class Replay:
    """The frames of a recorded run, built on demand (the last few kept)."""

    def __init__(self, rec: Recording) -> None:
        self.rec, self.scene = rec, rec.scene
        self.is_target = target_mask(rec.scene)
        self._cache: dict[int, dict[str, Any]] = {}

    def __len__(self) -> int:
        return len(self.rec.states)

    def info(self) -> dict[str, Any]:
        st = self.rec.states
        return {"steps": len(st), "first_t": st[0].t, "last_t": st[-1].t,
                "dropped": self.rec.dropped}

    def frame(self, i: int) -> dict[str, Any]:
        """The ``i``-th recorded step as the live page would have drawn it."""
        hit = self._cache.get(i)
        if hit is None:
            states = self.rec.states
            window = states[max(0, i - PATH_STEPS): i + 1]
            paths = [recent_path([s.states[v] // N_ORIENT for s in window])
                     for v in range(self.scene["N"])]
            hit = frame(self.scene, self.rec.step(i), paths, self.is_target,
                        done=i == len(states) - 1)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[i] = hit
        return hit

    def history(self) -> list[list]:
        return [history_row(s) for s in self.rec.states]


def load_run(folder: Path) -> Replay:
    """The replay of a run's folder; RecordingError (one line) if it holds none."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RecordingError(f"{folder}: not a folder")
    path = folder / FILE
    if not path.is_file():
        raise RecordingError(f"{folder}: not a run's folder with a view recording (no {FILE})")
    return Replay(read_recording(path))


def serve_replay(folder: Path, host: str = "127.0.0.1", port: int = 0) -> ViewServer:
    """A started server replaying the run in ``folder`` (stop it with ``.stop()``)."""
    replay = load_run(folder)
    server = ViewServer(host, port)
    server.use_replay(replay)
    return server.start()
