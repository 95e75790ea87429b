#!/usr/bin/env bash
# Mutation testing with the fast tests (mutmut, configured in pyproject.toml under
# [tool.mutmut]); prints the score per module. Not part of .ci/run: the whole run takes
# about 1.5 hours on two cores. Survivors: `mutmut results`, `mutmut show NAME`.
#
#   bash scripts/mutation.sh          # everything in scope
#   bash scripts/mutation.sh core     # the planner core (mission_ctrl/search)
#   bash scripts/mutation.sh edges    # the world and radio, the link's retries and
#                                     # liveness, the fake autopilot's mission service
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip show mutmut >/dev/null 2>&1 || python -m pip install -q 'mutmut==3.10.0'
case "${1:-all}" in
  all) names=() ;;
  core) names=("mission_ctrl.search.*") ;;
  edges) names=("sim_bridge.*" "mission_ctrl.link.*" "fake_autopilot.*") ;;
  *) echo "usage: $0 [all|core|edges]" >&2; exit 2 ;;
esac
rm -rf mutants
mutmut run --max-children "${MUTMUT_CHILDREN:-2}" "${names[@]}" >/dev/null || true
python scripts/mutation_report.py
