#!/usr/bin/env bash
# Mutation testing of the planner core with its fast tests (mutmut, configured in
# pyproject.toml under [tool.mutmut]); prints the score per module. Not part of .ci/run:
# a run takes several minutes on two cores. Survivors: `mutmut results`, `mutmut show NAME`.
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip show mutmut >/dev/null 2>&1 || python -m pip install -q 'mutmut==3.10.0'
rm -rf mutants
mutmut run --max-children "${MUTMUT_CHILDREN:-2}" >/dev/null || true
python scripts/mutation_report.py
