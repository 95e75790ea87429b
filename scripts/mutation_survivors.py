"""Every surviving mutant of the last mutation run, one line each, with why it survives.

``python scripts/mutation_survivors.py > docs/mutation-survivors.md`` after a run
(``python scripts/mutation_survivors.py NAMES``: the survivors named in the file NAMES, as
re-run since; those killed then are listed apart). The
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


def statuses() -> dict[str, str]:
    out = subprocess.run(["mutmut", "results", "--all", "true"], capture_output=True, text=True,
                         check=False).stdout
    got = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep:
            got[name] = status
    return got


def survivors(names_file: str | None) -> tuple[list[str], list[str]]:
    """The survivors, and those of ``names_file`` (the survivors of an earlier whole run)
    that a later run of just them killed."""
    status = statuses()
    if names_file is None:
        return [n for n, s in status.items() if s in ("survived", "no tests")], []
    names = [ln.strip() for ln in Path(names_file).read_text().splitlines() if ln.strip()]
    killed = [n for n in names if status.get(n) in ("killed", "timeout")]
    return [n for n in names if n not in killed], killed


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
    names, rechecked = survivors(sys.argv[1] if len(sys.argv) > 1 else None)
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
    if rechecked:
        print(f"\nKilled when run again after the whole run, by tests added since "
              f"({len(rechecked)}):\n")
        for name in rechecked:
            print(f"- `{name}`")
    return 1 if open_ else 0


if __name__ == "__main__":
    sys.exit(main())
