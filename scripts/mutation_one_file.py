"""Run one test file against every mutant of some modules, in mutmut's mutated tree.

mutmut runs, for each mutant, every selected test that reaches the mutated function: for
the fake autopilot's mission service that means the slow end-to-end mission tests too
(about 45 minutes). This runs one fast file instead (seconds per hundred mutants) and says
which mutants it kills:

    mutmut run "fake_autopilot.*"   # once, or any run: it makes mutants/; stop it with Ctrl-C
    python scripts/mutation_one_file.py tests/fake_autopilot/test_fa_mission_rules.py \\
        fake_autopilot/services/mission.py fake_autopilot/services/mission_rules.py

It prints each survivor and the count killed per module.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
from collections import Counter
from pathlib import Path


def mutant_names(mutated: Path, module: str) -> list[str]:
    """The mutants mutmut wrote into a mutated source file."""
    names = re.findall(r"^\s*def (x_\w+__mutmut_\d+|xǁ\w+ǁ\w+__mutmut_\d+)\(", mutated.read_text(
        encoding="utf-8"), flags=re.M)
    return [f"{module}.{n}" for n in names]


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    test, sources = argv[0], argv[1:]
    root = Path("mutants")
    if not root.is_dir():
        print("no mutants/ here: run mutmut first", file=sys.stderr)
        return 2
    os.chdir(root)
    sys.path.insert(0, os.getcwd())
    import pytest
    from mutmut.mutation.trampoline import set_mutant_under_test

    args = [test, "-x", "-q", "-p", "no:cacheprovider", "-p", "no:xdist"]
    killed: Counter = Counter()
    total: Counter = Counter()
    for src in sources:
        module = src.removesuffix(".py").replace("/", ".")
        for name in mutant_names(Path(src), module):
            set_mutant_under_test(name)
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                rc = pytest.main(args)
            total[module] += 1
            if rc != 0:
                killed[module] += 1
            else:
                print(f"survived: {name}")
    set_mutant_under_test("")
    for module in total:
        print(f"{module}: {killed[module]} of {total[module]} killed by {test}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
