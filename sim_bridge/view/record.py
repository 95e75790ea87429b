"""``view.jsonl.gz``: what the view needs of every step of a run, for its replay.

Gzip'd JSON lines. The first line is the scene (:func:`.frame.scene`); then one line
per step: ``t``, the vehicles' states ``s`` and committed next states ``c``, ``a``
alive (0/1), ``m`` the metrics, ``l`` the link's counters, and ``d`` the maps that
changed since the step before: for each map key a flat list ``[cell, level, ...]`` of
the cells whose uint8 level changed, or the whole map as base64 when more than a
quarter of it changed (and the first time a map is written). A recording never
changes a run's numbers: it only reads the session.

The file is brought up to date at its first step and then every second; reading drops
(and counts) a line that is not one of these, and keeps the lines before a cut-off end
(a run killed mid-write).
"""

from __future__ import annotations

import base64
import gzip
import io
import json
import os
import time
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .frame import FORMAT, StepState

FILE = "view.jsonl.gz"
FLUSH_S = 1.0  # the file is brought up to date (a gzip sync point) this often while it grows


class RecordingError(ValueError):
    """A file that is not a run's view recording."""


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(a.tobytes()).decode("ascii")


def step_line(st: StepState, before: np.ndarray | None) -> dict[str, Any]:
    """The line of one step, given the layers of the step before (None: the first)."""
    L = st.layers
    if before is None or before.shape != L.shape:
        d: dict[str, Any] = {k: _b64(a) for k, a in zip(st.names, L)}
    else:
        rows, cells = np.nonzero(L != before)
        d, C = {}, L.shape[1]
        for r, c, v in zip(rows.tolist(), cells.tolist(), L[rows, cells].tolist()):
            d.setdefault(st.names[r], []).extend((c, v))
        for k, pairs in d.items():
            if len(pairs) * 2 > C:  # more than a quarter of the map: the whole of it
                d[k] = _b64(L[st.names.index(k)])
    return {"t": st.t, "s": st.states, "c": st.committed, "a": [int(x) for x in st.alive],
            "m": st.metrics, "l": st.link, "d": d}


class Recorder:
    """Writes ``view.jsonl.gz`` step by step; the file is made at the first step, so a
    run that never started leaves none."""

    def __init__(self, path: Path, scene: dict[str, Any]) -> None:
        self.path, self.scene = Path(path), scene
        self._f: Any = None
        self._raw: Any = None
        self._flushed = 0.0
        self._before: np.ndarray | None = None

    def write(self, st: StepState) -> None:
        first = self._f is None
        if first:  # no name or time in the gzip header: the same run, the same bytes
            # made under a hidden name and renamed once it holds the first step, so a kill
            # never leaves an empty file under the real one (writes go on to the same file)
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            raw = open(tmp, "wb")
            gz = gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=6, mtime=0)
            self._raw, self._f = raw, io.TextIOWrapper(gz, encoding="utf-8")
            scene = {k: v for k, v in self.scene.items() if k != "folder"}  # where it is now
            self._f.write(json.dumps(scene, separators=(",", ":")) + "\n")
            self._flushed = -FLUSH_S
        self._f.write(json.dumps(step_line(st, self._before), separators=(",", ":")) + "\n")
        self._before = st.layers
        now = time.monotonic()
        if now - self._flushed >= FLUSH_S:  # a killed run keeps what came before
            self._flushed = now
            self._f.flush()
            self._f.buffer.flush()
            self._raw.flush()
        if first:
            os.replace(self._raw.name, self.path)

    def close(self) -> None:
        if self._f is not None and not self._f.closed:
            self._f.close()
            self._raw.close()


Change = dict[str, "np.ndarray | tuple[np.ndarray, np.ndarray]"]  # a step's ``d``, read


def _change(d: dict[str, Any], C: int) -> Change:
    """A step's changed maps checked: whole maps, or the ``(cells, levels)`` that changed."""
    out: Change = {}
    for k, v in d.items():
        if isinstance(v, str):
            a = np.frombuffer(base64.b64decode(v, validate=True), dtype=np.uint8)
            if a.size != C:
                raise ValueError(f"map {k}: {a.size} cells, not {C}")
            out[k] = a
        else:
            pairs = np.asarray(v, dtype=np.int64).reshape(-1, 2)
            bad = pairs.size and (pairs.min() < 0 or pairs[:, 0].max() >= C
                                  or pairs[:, 1].max() > 255)
            if bad:
                raise ValueError(f"map {k}: a cell or level out of range")
            out[k] = (pairs[:, 0].astype(np.int32), pairs[:, 1].astype(np.uint8))
    return out


def _apply(maps: dict[str, np.ndarray], change: Change, C: int) -> dict[str, np.ndarray]:
    """The maps after a step's change (new arrays for the maps it changes, the others
    shared)."""
    out = dict(maps)
    for k, v in change.items():
        if isinstance(v, tuple):
            a = out.get(k, np.zeros(C, np.uint8)).copy()
            a[v[0]] = v[1]
        else:
            a = v
        out[k] = a
    return out


def _parse(doc: Any, N: int, n_states: int) -> dict[str, Any]:
    """A step line checked: its fields of the right kinds and sizes."""
    if not isinstance(doc, dict) or not isinstance(doc.get("t"), int):
        raise ValueError("not a step line")
    for k in ("s", "c", "a"):
        v = doc.get(k)
        if not isinstance(v, list) or len(v) != N or not all(isinstance(x, int) for x in v):
            raise ValueError(f"{k}: not {N} integers")
        if k != "a" and any(not 0 <= x < n_states for x in v):
            raise ValueError(f"{k}: a state out of the grid")
    if not all(isinstance(doc.get(k, {}), dict) for k in ("m", "l", "d")):
        raise ValueError("m, l, d: not objects")
    return doc


def _lines(path: Path) -> Iterator[str]:
    """The file's lines; a cut-off end ends them (what came before is kept)."""
    try:
        with gzip.open(path, "rt", encoding="utf-8", errors="replace") as f:
            yield from f
    except (EOFError, zlib.error, gzip.BadGzipFile):
        return


KEYFRAME = 32  # a replay keeps the whole maps of every 32nd step and rebuilds the others


@dataclass
class Recording:
    """A run's recording, read: the scene and every step kept. The maps of step ``i`` are
    :meth:`maps_at`; only every :data:`KEYFRAME`-th step's are held whole, so a long run
    on a large grid replays in the memory of its changes."""

    scene: dict[str, Any]
    states: list[StepState] = field(default_factory=list)  # without their maps
    dropped: int = 0  # lines that were not step lines
    _keys: list[dict[str, np.ndarray]] = field(default_factory=list, repr=False)
    _changes: list[Change] = field(default_factory=list, repr=False)

    def add(self, st: StepState, change: Change, maps: dict[str, np.ndarray]) -> None:
        if len(self.states) % KEYFRAME == 0:
            self._keys.append(maps)
        self.states.append(st)
        self._changes.append(change)

    def maps_at(self, i: int) -> dict[str, np.ndarray]:
        """The maps of the ``i``-th step kept, rebuilt from the keyframe before it."""
        k = i // KEYFRAME
        maps, C = self._keys[k], int(self.scene["Lx"]) * int(self.scene["Ly"])
        for j in range(k * KEYFRAME + 1, i + 1):
            maps = _apply(maps, self._changes[j], C)
        return maps

    def step(self, i: int) -> StepState:
        """The ``i``-th step kept, with its maps."""
        return replace(self.states[i], by_name=self.maps_at(i))


def read_recording(path: Path) -> Recording:
    """Read a ``view.jsonl.gz``; RecordingError if it is not one."""
    path = Path(path)
    lines = _lines(path)
    try:
        scene = json.loads(next(lines))
    except (StopIteration, ValueError, OSError) as e:
        raise RecordingError(f"{path}: not a view recording ({type(e).__name__})") from None
    if not isinstance(scene, dict) or scene.get("format") != FORMAT:
        raise RecordingError(f"{path}: not a view recording (no {FORMAT} header)")
    try:
        N, C = int(scene["N"]), int(scene["Lx"]) * int(scene["Ly"])
    except (KeyError, TypeError, ValueError):
        raise RecordingError(f"{path}: a view recording without its grid") from None
    rec, maps = Recording(scene), {}
    for text in lines:
        try:
            doc = _parse(json.loads(text), N, C * 8)
            change = _change(doc["d"], C)
        except (ValueError, TypeError, KeyError, IndexError):
            rec.dropped += 1
            continue
        maps = _apply(maps, change, C)
        rec.add(StepState(doc["t"], doc["s"], doc["c"], [bool(a) for a in doc["a"]],
                          doc["m"], doc["l"], tuple(maps)), change, maps)
    if not rec.states:
        raise RecordingError(f"{path}: a view recording with no step")
    return rec
