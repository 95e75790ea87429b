"""Wall time of ``coopsearch experiment --preset paper --runs 50``, and the figure's share.

    python benchmarks/bench_cli_experiment.py [--repeats 5] [--runs 50] \\
        [--bytecode cached|none] [--tree DIR] [--json FILE]

Each repeat runs the whole command in a new process (interpreter start, imports, the
experiment, its files and figures.png) into a fresh folder; the median of the repeats is
reported. A second set of repeats runs the same command with :func:`sim_bridge.experiment.plot`
timed from inside (matplotlib's import included: it happens in there), which gives the
figure's share.

``--bytecode cached`` (the default) measures the command as an installed package runs it:
compiled modules cached (in a private PYTHONPYCACHEPREFIX, filled by one run that is not
counted). ``--bytecode none`` keeps the environment as it is; with PYTHONDONTWRITEBYTECODE
set and no cache in the source tree, every project module is compiled at each start.
``--tree DIR`` measures the source tree in DIR instead (e.g. an older version exported
with ``git archive``), put first on PYTHONPATH.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# runs the CLI with experiment.plot timed; prints the seconds it took on the last line
TIMED = """
import sys, time
from sim_bridge import experiment
from sim_bridge.cli import main
plot, spent = experiment.plot, []
def timed(*a, **k):
    t0 = time.perf_counter()
    try:
        return plot(*a, **k)
    finally:
        spent.append(time.perf_counter() - t0)
experiment.plot = timed
code = main(sys.argv[1:])
print(f"FIGURE_S {sum(spent):.6f}")
sys.exit(code)
"""


def command(runs: int, out: Path) -> list[str]:
    return ["experiment", "--preset", "paper", "--runs", str(runs), "--out", str(out)]


def environment(bytecode: str, cache: Path, tree: Path | None) -> dict[str, str]:
    env = dict(os.environ)
    if bytecode == "cached":
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(cache)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def once(argv: list[str], env: dict[str, str]) -> tuple[float, str]:
    """Wall seconds of one process, and its stdout."""
    t0 = time.perf_counter()
    r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({r.returncode}):\n{r.stderr}")
    return wall, r.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--bytecode", choices=("cached", "none"), default="cached")
    ap.add_argument("--tree", type=Path, help="measure the source tree in this folder")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        root = Path(tmp)
        env = environment(args.bytecode, root / "pycache", args.tree)
        plain = [sys.executable, "-m", "sim_bridge.cli"]
        timed = [sys.executable, "-c", TIMED]
        once(plain + command(args.runs, root / "warm-up"), env)  # fills the bytecode cache
        walls, figure_walls, figures = [], [], []
        for i in range(args.repeats):
            walls.append(once(plain + command(args.runs, root / f"plain-{i}"), env)[0])
            wall, out = once(timed + command(args.runs, root / f"timed-{i}"), env)
            figure_walls.append(wall)
            figures.append(float(out.strip().splitlines()[-1].split()[1]))
    result = {
        "command": f"coopsearch experiment --preset paper --runs {args.runs}",
        "bytecode": args.bytecode, "tree": str(args.tree or "installed"),
        "repeats": args.repeats,
        "wall_s": {"median": statistics.median(walls), "min": min(walls), "all": walls},
        "figure_s": {"median": statistics.median(figures), "min": min(figures), "all": figures},
        "wall_of_timed_runs_s": statistics.median(figure_walls),
    }
    share = result["figure_s"]["median"] / result["wall_of_timed_runs_s"]
    print(f"{result['command']} ({args.bytecode} bytecode, {result['tree']}), "
          f"median of {args.repeats}:")
    print(f"  whole command  {result['wall_s']['median']:.3f} s  (min {result['wall_s']['min']:.3f})")
    print(f"  figures.png    {result['figure_s']['median']:.3f} s  ({100 * share:.0f}% of "
          f"{result['wall_of_timed_runs_s']:.3f} s; matplotlib's import included)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
