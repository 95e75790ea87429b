"""Every surviving mutant of the last mutation run, one line each, with why it survives.

``python scripts/mutation_survivors.py > docs/mutation-survivors.md`` after a run. The
reasons come from ``scripts/mutation_equivalents.toml``: a mutant named there, or whose
changed line matches a pattern there, is written down with that reason; any other
survivor is listed as "not yet looked at" and makes the script exit with status 1.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

HERE = Path(__file__).resolve().parent


def survivors() -> list[str]:
    out = subprocess.run(["mutmut", "results"], capture_output=True, text=True, check=False).stdout
    names = []
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and status in ("survived", "no tests"):
            names.append(name)
    return names


def change(name: str) -> tuple[str, str]:
    """The mutant's removed and added line (stripped)."""
    diff = subprocess.run(["mutmut", "show", name], capture_output=True, text=True,
                          check=False).stdout.splitlines()
    old = [ln[1:].strip() for ln in diff if ln.startswith("-") and not ln.startswith("---")]
    new = [ln[1:].strip() for ln in diff if ln.startswith("+") and not ln.startswith("+++")]
    return " / ".join(old), " / ".join(new)


def reason(name: str, old: str, new: str, rules: dict) -> str | None:
    if name in rules.get("mutants", {}):
        return rules["mutants"][name]
    for rule in rules.get("patterns", []):
        if re.search(rule["module"], name) and re.search(rule["new"], new) and \
                re.search(rule.get("old", ""), old):
            return rule["reason"]
    return None


def main() -> int:
    rules = tomllib.loads((HERE / "mutation_equivalents.toml").read_text(encoding="utf-8"))
    names = survivors()
    if not names:
        print("no survivors (run `bash scripts/mutation.sh` first)", file=sys.stderr)
        return 1
    print("# Surviving mutants, one by one\n")
    print("Made by `python scripts/mutation_survivors.py` from the last run; see "
          "[mutation.md](mutation.md).\n")
    print("| mutant | change | why it survives |")
    print("| --- | --- | --- |")
    open_ = 0
    for name in names:
        old, new = change(name)
        why = reason(name, old, new, rules)
        if why is None:
            open_ += 1
            why = "not yet looked at"
        cell = f"`{old}` → `{new}`".replace("|", "\\|")
        print(f"| `{name}` | {cell} | {why} |")
    print(f"\n{len(names)} survivors, {open_} not yet looked at.")
    return 1 if open_ else 0


if __name__ == "__main__":
    sys.exit(main())
