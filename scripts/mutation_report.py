"""The score of the last mutation run, per module, from ``mutmut results --all true``."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter, defaultdict


def _row(name: str, c: Counter) -> None:
    n = sum(c.values())
    caught = c["killed"] + c["timeout"]
    print(f"{name:<40} {n:>8} {c['killed']:>7} {c['timeout']:>8} {c['survived']:>9} {caught / n:>6.1%}")


def main() -> int:
    out = subprocess.run(["mutmut", "results", "--all", "true"], capture_output=True, text=True,
                         check=False).stdout
    by_module: dict[str, Counter] = defaultdict(Counter)
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if not sep or "__mutmut_" not in name:
            continue
        module = name.split(".x_")[0].split(".xǁ")[0]
        by_module[module][status] += 1
    if not by_module:
        print("no mutation results (run `mutmut run` first)", file=sys.stderr)
        return 1
    total = Counter()
    # a mutant that makes a test hang past mutmut's timeout is caught too (CI would fail)
    print(f"{'module':<40} {'mutants':>8} {'killed':>7} {'timeout':>8} {'survived':>9} {'score':>7}")
    for module in sorted(by_module):
        c = by_module[module]
        total += c
        _row(module, c)
    _row("all", total)
    other = {k: v for k, v in total.items() if k not in ("killed", "timeout", "survived")}
    if other:
        print("other outcomes:", ", ".join(f"{k} {v}" for k, v in sorted(other.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
