"""``python -m tests.conformance [--write] [--flavour px4|ardupilot]``: run the comparison
against the real SITL (``. sitl/env.sh`` first), print the differences, and with
``--write`` rewrite docs/conformance.md. Exit status 1 when a difference has no reason."""

from __future__ import annotations

import argparse
import sys

from .report import DIFFERS, DOC, render
from .run import FLAVOURS, observe
from .targets import missing_sitl


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.conformance", description=__doc__)
    ap.add_argument("--write", action="store_true", help=f"rewrite {DOC.name}")
    ap.add_argument("--flavour", choices=FLAVOURS, action="append")
    args = ap.parse_args(argv)
    results, durations, bad = {}, {}, 0
    for flavour in args.flavour or FLAVOURS:
        missing = missing_sitl(flavour)
        if missing:
            ap.exit(2, f"{ap.prog}: error: set {missing} for the {flavour} SITL\n")
        obs = observe(flavour)
        results[flavour], durations[flavour] = obs.rows, obs.durations
        for r in obs.rows:
            if r.verdict == DIFFERS:
                bad += 1
                print(f"{flavour}: {r.aspect}: fake {r.fake!r}, real {r.real!r}")
        print(f"{flavour}: {len(obs.rows)} rows, real side {obs.durations['real'].get('(total)', 0):.0f} s")
    if args.write:
        if set(results) != set(FLAVOURS):
            ap.exit(2, f"{ap.prog}: error: --write needs every flavour\n")
        DOC.write_text(render(results, durations))
        print(f"wrote {DOC}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
