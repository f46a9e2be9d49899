#!/usr/bin/env bash
# One command on a fresh machine: set up, then run the test suite.
#
# The quick run (the default, 6-9 minutes on 2 cores) leaves out the tests marked
# ``slow`` (the long pipeline and simulation cases, 15 s or more each); ``--all`` runs
# every test, as CI does (.ci/run; about 30 minutes).
#
# Two phases: the tests that share the cores well (numerics, bags, analyses) run on two
# workers; then the tests that drive real-time ROS nodes (marked ``realtime`` by
# test/conftest.py) run one at a time, so a pipeline gets the machine it needs.  Arguments
# are passed to both phases (e.g. -x, -k NAME).
# Fails when either phase fails *or* when the suite collected no test (pytest's exit code 5
# is not green).
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh || exit 1
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export MPLBACKEND=Agg
workers=${STEWART_TEST_WORKERS:-2}
quick="and not slow"
if [ "${1:-}" = "--all" ]; then
  quick=""
  shift
fi
.venv/bin/python -m pytest -q -p xdist -n "$workers" -m "not realtime $quick" "$@"
rc1=$?
.venv/bin/python -m pytest -q -m "realtime $quick" "$@"
rc2=$?
# pytest's 5 = "no tests collected": fine for one phase (e.g. -k selects only one kind),
# a failure when both phases found nothing
if [ "$rc1" -eq 5 ] && [ "$rc2" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
fi
[ "$rc1" -eq 5 ] && rc1=0
[ "$rc2" -eq 5 ] && rc2=0
if [ "$rc1" -ne 0 ] || [ "$rc2" -ne 0 ]; then
  echo "tests failed (shared phase: exit $rc1, real-time phase: exit $rc2)" >&2
  exit 1
fi
echo "both phases passed"
