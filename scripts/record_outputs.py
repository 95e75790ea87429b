"""Record what the commands write, to compare before and after a change that must not
change a number (a restructure, a speed-up).

    python scripts/record_outputs.py record BEFORE      # on the old code
    python scripts/record_outputs.py record AFTER       # on the new code
    python scripts/record_outputs.py compare BEFORE AFTER

``record`` runs a fixed set of commands (direct and lockstep runs, ground and onboard
planners, the networked model, an experiment, a sweep, a plan) into the folder and
writes ``manifest.json``: a digest of every file that must come out byte-identical
(CSVs, plan and mission files, GeoJSON, config.toml, the replay's records), and every
field of each ``summary.json`` but the ones that measure the machine (wall times, frame
counters of a real socket). ``compare`` says every difference and exits 1 if there is
one; a summary field only the new record has is listed as added, not as a difference.
Figures (PNG) are listed by name only: their pixels may change.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

SMALL = ["--set", "Lx=12", "--set", "Ly=12", "--set", "N=3", "--set", "M=4", "--set", "targets=6"]
CASES: dict[str, list[str]] = {
    "run-direct": ["run", *SMALL, "--seed", "3", "--steps", "25"],
    "run-direct-coordinated": ["run", *SMALL, "--strategy", "coordinated", "--seed", "4",
                               "--steps", "20"],
    "run-direct-networked": ["run", *SMALL, "--seed", "2", "--steps", "20", "--set",
                             "comm_range=3", "--set", "comm_loss=0.3"],
    "run-lockstep": ["run", *SMALL, "--transport", "mavlink", "--seed", "3", "--steps", "12"],
    "run-lockstep-networked": ["run", *SMALL, "--transport", "mavlink", "--seed", "2",
                               "--steps", "10", "--set", "comm_range=3", "--set",
                               "comm_loss=0.3"],
    "run-lockstep-px4": ["run", *SMALL, "--transport", "mavlink", "--autopilot", "px4",
                         "--seed", "5", "--steps", "8"],
    "run-onboard": ["run", *SMALL, "--transport", "mavlink", "--planners", "onboard",
                    "--seed", "2", "--steps", "8", "--set", "comm_range=4"],
    "experiment": ["experiment", *SMALL, "--runs", "6", "--seed", "7", "--set", "T_f=20",
                   "--strategies", "random,greedy,cooperative,cooperative:T=2:w_c=0,coordinated"],
    "sweep": ["sweep", *SMALL, "--runs", "4", "--set", "T_f=15", "--strategies", "cooperative",
              "--vary", "comm_range=1,inf"],
    "plan": ["plan", *SMALL, "--set", "T_f=15", "--seed", "6"],
}
# what measures the machine, not the search: left out of the comparison
VOLATILE = {"elapsed_s", "effective_speedup", "link", "mesh", "late_decisions", "wall_s",
            "timing", "seconds", "runs_per_s"}


def _digest(path: Path) -> str:
    data = path.read_bytes()
    if path.suffix == ".gz":  # the gzip header holds a time: its content is what counts
        data = gzip.decompress(data)
    if path.name.endswith(".jsonl.gz"):  # a replay: its link counters measure the machine
        lines = [json.loads(ln) for ln in data.splitlines() if ln.strip()]
        data = "\n".join(json.dumps({k: v for k, v in d.items() if k != "l"}, sort_keys=True)
                         if isinstance(d, dict) else json.dumps(d) for d in lines).encode()
    return hashlib.sha256(data).hexdigest()


def _fields(doc: Any, prefix: str = "") -> dict[str, Any]:
    """A JSON document as {dotted.path: leaf}, without the volatile keys."""
    out: dict[str, Any] = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k not in VOLATILE:
                out.update(_fields(v, f"{prefix}{k}."))
    elif isinstance(doc, list) and doc and all(isinstance(x, dict) for x in doc):
        for i, v in enumerate(doc):
            out.update(_fields(v, f"{prefix}{i}."))
    else:
        out[prefix.rstrip(".")] = doc
    return out


def record(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {}
    for name, args in CASES.items():
        out = folder / name
        shutil.rmtree(out, ignore_errors=True)
        quiet = ["-q"] if args[0] in ("run", "experiment", "sweep") else []
        cmd = [sys.executable, "-m", "sim_bridge.cli", *args, "--out", str(out), *quiet]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        entry: dict[str, Any] = {"status": r.returncode, "files": {}, "summary": {},
                                 "figures": []}
        if r.returncode:
            entry["stderr"] = r.stderr[-2000:]
        for f in sorted(p for p in out.rglob("*") if p.is_file()):
            rel = str(f.relative_to(out))
            if f.suffix == ".png":
                entry["figures"].append(rel)
            elif f.name in ("summary.json", "status.json") or f.suffix == ".log":
                if f.name == "summary.json":
                    entry["summary"][rel] = _fields(json.loads(f.read_text()))
            else:
                entry["files"][rel] = _digest(f)
        manifest[name] = entry
        print(f"{name}: status {r.returncode}, {len(entry['files'])} files", file=sys.stderr)
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))


def compare(before: Path, after: Path) -> int:
    a = json.loads((before / "manifest.json").read_text())
    b = json.loads((after / "manifest.json").read_text())
    bad = []
    for name in sorted(set(a) | set(b)):
        x, y = a.get(name), b.get(name)
        if x is None or y is None:
            bad.append(f"{name}: only in {'after' if x is None else 'before'}")
            continue
        if x["status"] != y["status"]:
            bad.append(f"{name}: status {x['status']} -> {y['status']}")
        for f in sorted(set(x["files"]) | set(y["files"])):
            if x["files"].get(f) != y["files"].get(f):
                bad.append(f"{name}/{f}: " + ("missing" if f not in y["files"] else
                                             "new" if f not in x["files"] else "differs"))
        for s in sorted(set(x["summary"]) | set(y["summary"])):
            fx, fy = x["summary"].get(s, {}), y["summary"].get(s, {})
            for k in sorted(fx):
                if k not in fy:
                    bad.append(f"{name}/{s}: {k} dropped")
                elif fx[k] != fy[k]:
                    bad.append(f"{name}/{s}: {k}: {fx[k]!r} -> {fy[k]!r}")
            added = sorted(set(fy) - set(fx))
            if added:
                print(f"{name}/{s}: added {', '.join(added)}")
        if set(x["figures"]) != set(y["figures"]):
            bad.append(f"{name}: figures {x['figures']} -> {y['figures']}")
    for line in bad:
        print(line)
    print("identical" if not bad else f"{len(bad)} differences")
    return 1 if bad else 0


def main(argv: list[str]) -> int:
    if len(argv) >= 2 and argv[0] == "record":
        record(Path(argv[1]))
        return 0
    if len(argv) == 3 and argv[0] == "compare":
        return compare(Path(argv[1]), Path(argv[2]))
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
