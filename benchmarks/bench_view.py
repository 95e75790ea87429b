"""What the live view and the replay recording cost a run: the paper preset, seed 2,
direct transport (``coopsearch run --preset paper --seed 2``).

    python benchmarks/bench_view.py [--repeats 7] [--json FILE]

In one process pinned to one core (the run, the view's server thread and the client
thread share it: the worst case), alternating so every variant sees the same machine,
the run's own time (``elapsed_s`` of summary.json: the step loop) of

- ``baseline``: no recording (switched off internally) and no view;
- ``recording``: what every run does, ``view.jsonl.gz`` written;
- ``view, no client``: ``--view`` with no page open;
- ``view, 1 client``: ``--view`` with a client reading the stream (server-sent events)
  in a thread, at the default frame rate (10 a second);
- ``view, 1 client, 60 fps``: the same at 60 frames a second.

Each is the median of ``--repeats``; the ratios are against the baseline (the issue's
bound: the view costs at most 10% at the default rate, and nothing without a client
beyond the recording).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import threading
import urllib.request
from pathlib import Path

import one_core  # noqa: E402  (before numpy: one thread)

from sim_bridge import api  # noqa: E402
from sim_bridge.runs import run_direct  # noqa: E402
from sim_bridge.view.record import FILE  # noqa: E402
from sim_bridge.view.server import DEFAULT_FPS, ViewServer  # noqa: E402

VARIANTS = ("baseline", "recording", "view, no client", "view, 1 client",
            "view, 1 client, 60 fps")


class Reader(threading.Thread):
    """A page: reads the stream's frames until the server stops."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url, self.frames = url, 0
        self.connected = threading.Event()

    def run(self) -> None:
        try:
            with urllib.request.urlopen(self.url + "api/stream", timeout=30) as r:
                self.connected.set()
                for line in r:
                    if line.startswith(b"data: "):
                        self.frames += 1
        except OSError:
            self.connected.set()


def one_run(variant: str, s, folder: Path) -> tuple[float, int]:
    """The run's own time in one variant, and the frames its client read."""
    if variant in ("baseline", "recording"):
        summary = run_direct(s, "cooperative", 2, folder, record=variant == "recording")
        return summary["elapsed_s"], 0
    fps = 60.0 if "60 fps" in variant else DEFAULT_FPS
    with ViewServer(fps=fps) as server:
        reader = None
        if "client" in variant and "no client" not in variant:
            server.start_run({})  # the stream opens before the run starts, as a page would
            reader = Reader(server.url)
            reader.start()
            reader.connected.wait(10)
        summary = run_direct(s, "cooperative", 2, folder, view=server)
    if reader is not None:
        reader.join(10)
    return summary["elapsed_s"], reader.frames if reader else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    one_core.pin()
    s = api.scenario("paper", seed=2)
    times: dict[str, list[float]] = {v: [] for v in VARIANTS}
    frames: dict[str, list[int]] = {v: [] for v in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        one_run("recording", s, Path(tmp) / "warm-up")
        size = (Path(tmp) / "warm-up" / FILE).stat().st_size
        for r in range(args.repeats):  # alternating: the same machine state for all
            for v in VARIANTS:
                t, n = one_run(v, s, Path(tmp) / f"{r}-{VARIANTS.index(v)}")
                times[v].append(t)
                frames[v].append(n)
    med = {v: statistics.median(t) for v, t in times.items()}
    base = med["baseline"]
    print(f"paper preset, seed 2, direct, 250 steps; median of {args.repeats} "
          f"({platform.machine()}, Python {sys.version.split()[0]}, one core)")
    print(f"{'variant':<24} {'run s':>8} {'ratio':>7} {'frames read':>12}")
    for v in VARIANTS:
        print(f"{v:<24} {med[v]:8.3f} {med[v] / base:7.3f} {statistics.median(frames[v]):12.0f}")
    print(f"{FILE}: {size / 1024:.1f} KiB")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": platform.platform(), "python": sys.version.split()[0],
                       "run_s": med, "ratio": {v: med[v] / base for v in VARIANTS},
                       "frames": {v: statistics.median(n) for v, n in frames.items()},
                       "recording_bytes": size}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
