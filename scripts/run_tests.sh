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
#   3. the `noble_smoke` tests (the node starts and answers, the demo, one physics test of each
#      package) in a second venv with Ubuntu 24.04's numpy, scipy, matplotlib and PyYAML
#      (requirements/noble.txt: what a sourced /opt/ros/jazzy runs with), made or reused by
#      scripts/bootstrap_env.sh (FST_PINS=noble); `make test-noble` runs this phase alone.
#      FST_SKIP_NOBLE=1 skips it (local runs). The venv is made in the background from the
#      start of the first phase (downloads, mostly), so the phase itself runs only its tests.
# Arguments go to every phase (a subset: `scripts/run_tests.sh tests/vehicle tests/invert`).
# A phase that selects no test (pytest's exit 5) fails only when none selects any.
#
# Environment: FST_VENV (the venv, default .venv), FST_TEST_WORKERS (default auto),
# FST_NOBLE_VENV (the second venv, default .venv-noble), FST_SKIP_NOBLE (1: no third phase),
# FST_PHASES (default "parallel serial noble": the phases to run, in that order).
set -uo pipefail
cd "$(dirname "$0")/.."
py=${FST_VENV:-.venv}/bin/python
workers=${FST_TEST_WORKERS:-auto}
# one hermetic scratch directory (table cache, ROS logs) for both phases: a table the first
# builds, the second reads (tests/conftest.py points every cache into it); removed at the end
scratch=$(mktemp -d "${TMPDIR:-/tmp}/fst_ros_tests_XXXXXX")
trap 'rm -rf "$scratch"' EXIT
export FST_ROS_TEST_SCRATCH=$scratch FST_ROS_TEST_SCRATCH_SHARED=1
phases=(${FST_PHASES:-parallel serial noble})
if [ "${FST_SKIP_NOBLE:-0}" = 1 ]; then
  kept=(); for p in "${phases[@]}"; do [ "$p" = noble ] || kept+=("$p"); done
  phases=("${kept[@]}")
fi
for phase in "${phases[@]}"; do
  case "$phase" in parallel|serial|noble) ;;
    *) echo "run_tests: FST_PHASES may list parallel, serial and noble (got '$phase')" >&2
       exit 2 ;;
  esac
done
noble=${FST_NOBLE_VENV:-.venv-noble}
noble_pid=
if [[ " ${phases[*]} " == *" noble "* ]] && [ "${phases[0]}" != noble ]; then
  # the Noble venv is made (or checked) while the first phases run: mostly downloads, so
  # the third phase then only runs its tests; at the lowest CPU priority (nice 19), so its
  # unpacking takes the cores' idle time, not the tests'; its log is shown if it fails
  ( FST_VENV=$noble FST_PINS=noble FST_EXTRAS= nice -n 19 scripts/bootstrap_env.sh \
      >"$scratch/noble_bootstrap.log" 2>&1 ) &
  noble_pid=$!
  trap 'kill "$noble_pid" 2>/dev/null; rm -rf "$scratch"' EXIT
fi
codes=()
for i in "${!phases[@]}"; do
  phase=${phases[$i]}
  t0=$(date +%s)
  case "$phase" in
    parallel)
      "$py" -m pytest -n "$workers" --dist loadgroup --no-loadscope-reorder -m 'not serial' "$@"
      rc=$? ;;
    serial)
      "$py" -m pytest -p no:xdist -m serial "$@"
      rc=$? ;;
    noble)
      # its own scratch directory: its tables are built with Noble's numpy and scipy
      mkdir -p "$scratch/noble"
      if [ -n "$noble_pid" ]; then
        wait "$noble_pid"; made=$?
        cat "$scratch/noble_bootstrap.log"
        how="made during the earlier phases, waited"
      else
        FST_VENV=$noble FST_PINS=noble FST_EXTRAS= scripts/bootstrap_env.sh; made=$?
        how="ready in"
      fi
      if [ "$made" = 0 ]; then
        ready="$how $(($(date +%s) - t0)) s"
        versions=$("$noble/bin/python" -c 'import numpy, scipy, matplotlib, yaml
print(f"numpy {numpy.__version__}, scipy {scipy.__version__}, "
      f"matplotlib {matplotlib.__version__}, PyYAML {yaml.__version__}")')
        # printed by tests/conftest.py just above pytest's closing summary line
        FST_ROS_TEST_SCRATCH=$scratch/noble \
        FST_ROS_PHASE_SUMMARY="run_tests: Noble phase ($versions): venv $ready" \
          "$noble/bin/python" -m pytest -p no:xdist -m noble_smoke "$@"
        rc=$?
      else
        rc=1
        echo "run_tests: Noble phase: scripts/bootstrap_env.sh could not make $noble" >&2
      fi ;;
  esac
  codes+=("$rc")
  # the last phase's pytest summary closes the output: a phase's time is told before the next
  next=${phases[$((i + 1))]:-}
  [ -z "$next" ] || echo "run_tests: $phase phase $(($(date +%s) - t0)) s (exit $rc);" \
                         "the $next phase next"
done
all5=1
for rc in "${codes[@]}"; do
  case "$rc" in 0) all5=0 ;; 5) ;; *) exit "$rc" ;; esac
done
[ "$all5" = 1 ] && exit 5
exit 0
