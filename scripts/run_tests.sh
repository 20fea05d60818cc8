#!/usr/bin/env bash
# The whole test suite, as `make test` runs it, in two phases:
#   1. every test that is not `serial`, on FST_TEST_WORKERS processes (pytest-xdist; default
#      `auto`: one per CPU); the tests of a file that share a module-scoped fixture (an FE run,
#      a table) go to one worker, which builds it once (`--dist loadgroup`, the groups set by
#      tests/conftest.py), the others one by one, the longest files first; the workers share
#      one hermetic scratch directory, so a table one of them builds the other reads;
#   2. the `serial` tests (live DDS nodes, whose timing another test's load would change; marked
#      by tests/conftest.py), in one process, on a machine no other test loads, with the
#      table cache the first phase filled.
# Arguments go to both phases (a subset: `scripts/run_tests.sh tests/vehicle tests/invert`).
# A phase that selects no test (pytest's exit 5) fails only when neither selects any.
#
# Environment: FST_VENV (the venv, default .venv), FST_TEST_WORKERS (default auto).
set -uo pipefail
cd "$(dirname "$0")/.."
py=${FST_VENV:-.venv}/bin/python
workers=${FST_TEST_WORKERS:-auto}
# one hermetic scratch directory (table cache, ROS logs) for both phases: a table the first
# builds, the second reads (tests/conftest.py points every cache into it); removed at the end
scratch=$(mktemp -d "${TMPDIR:-/tmp}/fst_ros_tests_XXXXXX")
trap 'rm -rf "$scratch"' EXIT
export FST_ROS_TEST_SCRATCH=$scratch FST_ROS_TEST_SCRATCH_SHARED=1
t0=$(date +%s)
"$py" -m pytest -n "$workers" --dist loadgroup --no-loadscope-reorder -m 'not serial' "$@"
parallel=$?
echo "run_tests: parallel phase $(($(date +%s) - t0)) s (exit $parallel); the serial phase next"
# last, so that pytest's summary of the serial phase closes the output
"$py" -m pytest -p no:xdist -m serial "$@"
serial=$?
for rc in "$parallel" "$serial"; do
  case "$rc" in 0|5) ;; *) exit "$rc" ;; esac
done
[ "$parallel" = 5 ] && [ "$serial" = 5 ] && exit 5
exit 0
