"""The onboard planners' companion processes: one ``coopsearch onboard`` per vehicle.

Every companion is stopped at the end, on Ctrl-C and on any error: terminated, killed
after a grace, and told by the kernel to stop if this process dies first.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mission_ctrl.link import LinkError

from ..scenario import Scenario

START_TIMEOUT = 60.0  # s for a companion to open its autopilot link


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the companion gets SIGTERM if the run's process dies without stopping it."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Companions:
    """One ``coopsearch onboard`` process per vehicle."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.procs: list[subprocess.Popen] = []
        self.tmp = tempfile.TemporaryDirectory(prefix="coopsearch-onboard-")
        self.logs: list[Any] = []

    def key_file(self, key: bytes) -> str:
        path = Path(self.tmp.name) / "key"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(key.hex())
        return str(path)

    def start(self, args: list[list[str]]) -> list[int]:
        """Start them; the local port of each one's autopilot link."""
        files = []
        for n, a in enumerate(args):
            port_file = Path(self.tmp.name) / f"port-{n}"
            log = open(self.out / f"onboard-{n + 1}.log", "w")
            self.logs.append(log)
            self.procs.append(subprocess.Popen(
                [sys.executable, "-m", "sim_bridge.cli", "onboard", *a, "--port-file",
                 str(port_file)], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                preexec_fn=_die_with_parent))
            files.append(port_file)
        deadline = time.monotonic() + START_TIMEOUT
        ports: list[int] = []
        for n, (proc, f) in enumerate(zip(self.procs, files)):
            while not f.exists():
                if proc.poll() is not None:
                    raise LinkError(f"onboard planner {n + 1} exited at start "
                                    f"(status {proc.returncode}; see onboard-{n + 1}.log)")
                if time.monotonic() > deadline:
                    raise LinkError(f"onboard planner {n + 1} did not start within "
                                    f"{START_TIMEOUT:g} s")
                time.sleep(0.02)
            ports.append(int(f.read_text()))
        return ports

    def stop(self, finished: bool, grace: float = 10.0) -> list[int | None]:
        """Stop every companion; their exit codes. After a finished search they are given
        ``grace`` s to send their vehicles home and exit; otherwise, or then, SIGTERM
        (they send their vehicles home and exit), and SIGKILL after another grace."""
        if finished:
            self._wait(grace)
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        self._wait(grace)
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                p.wait(5.0)
        for log in self.logs:
            log.close()
        self.tmp.cleanup()
        return [p.returncode for p in self.procs]

    def _wait(self, grace: float) -> None:
        deadline = time.monotonic() + grace
        for p in self.procs:
            try:
                p.wait(max(0.01, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


def companion_args(s: Scenario, out: Path, strategy: str, seed: int, sysids: list[int],
                   mesh_port: int, report_port: int, key_file: str | None,
                   lockstep: bool) -> list[list[str]]:
    team = ",".join(map(str, sysids))
    base = ["--scenario", str(out / "config.toml"), "--strategy", strategy, "--seed", str(seed),
            "--team", team, "--mesh", f"udpout:127.0.0.1:{mesh_port}",
            "--report", f"udpout:127.0.0.1:{report_port}", *(["--lockstep"] if lockstep else [])]
    if key_file:
        base += ["--signing-key", key_file]
    return [["--connect", "udpin:127.0.0.1:0", "--sysid", str(x), *base] for x in sysids]
