#!/usr/bin/env bash
# Create or reuse the project's virtual environment and install the pinned dependencies.
#
#   scripts/bootstrap_env.sh        -> prints nothing on success when the venv is up to date
#
# Environment:
#   FST_VENV      venv directory (default: .venv in the repository)
#   PYTHON        interpreter used to create the venv (default: python3)
#   FST_ROS_FROM  where rclpy comes from: auto (default) | wheels | system
#                 auto = "system" when ROS_DISTRO=jazzy is sourced and rclpy imports,
#                 otherwise "wheels" (ROS 2 Jazzy from PyPI wheels into the venv).
#   FST_EXTRAS    optional extras to install as well (comma-separated; known: dask, the
#                 pins of requirements/lock-dask.txt: builds on a Dask cluster). `make test`
#                 asks for dask; `make demo` for none. Each extra has a stamp of its own.
#   FST_PINS      another platform's versions of some packages (known: noble, the pins of
#                 requirements/noble.txt: Ubuntu 24.04's numpy, scipy, matplotlib, PyYAML):
#                 the lock's pin of each package named there is replaced by that file's.
#                 For a second venv (`make test-noble`: FST_VENV=.venv-noble FST_PINS=noble).
# Installing again is a no-op (no download) unless the lock file, the mode or the package
# metadata changed: a stamp in the venv records what was installed.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
venv=${FST_VENV:-$repo/.venv}
py=${PYTHON:-python3}
from=${FST_ROS_FROM:-auto}
lock=$repo/requirements/lock.txt
extras=${FST_EXTRAS:-}
pins=${FST_PINS:-}
case "$pins" in
  ''|noble) ;;
  *) echo "bootstrap_env: FST_PINS may be noble only (got '$pins')" >&2; exit 2 ;;
esac
if [ -n "$pins" ]; then
  # the lock with the pins of requirements/$pins.txt in place of its own for those packages
  override=$repo/requirements/$pins.txt
  lock=$(mktemp "${TMPDIR:-/tmp}/fst_ros_lock_XXXXXX")
  trap 'rm -f "$lock"' EXIT
  names=$(sed -n -E 's/^([A-Za-z0-9_.-]+)==.*/\1/p' "$override" | paste -sd'|')
  { grep -v -i -E "^($names)==" "$repo/requirements/lock.txt"; grep -E '^[^#]' "$override"; } \
    > "$lock"
fi
for extra in ${extras//,/ }; do
  case "$extra" in
    dask) ;;
    *) echo "bootstrap_env: FST_EXTRAS may list dask only (got '$extra')" >&2; exit 2 ;;
  esac
done

case "$from" in
  auto)
    if [ "${ROS_DISTRO:-}" = jazzy ] && "$py" -c 'import rclpy' >/dev/null 2>&1; then
      mode=system
    else
      mode=wheels
    fi ;;
  wheels|system) mode=$from ;;
  *) echo "bootstrap_env: FST_ROS_FROM must be auto, wheels or system (got '$from')" >&2; exit 2 ;;
esac
if [ "$mode" = system ] && ! "$py" -c 'import rclpy' >/dev/null 2>&1; then
  echo "bootstrap_env: FST_ROS_FROM=system but '$py' cannot import rclpy;" \
       "source /opt/ros/jazzy/setup.bash first" >&2
  exit 2
fi

stamp_input() {
  echo "mode=$mode"
  [ -z "$pins" ] || echo "pins=$pins"
  "$py" -c 'import sys; print(sys.version)'
  cat "$lock" "$repo/setup.py" "$repo/setup.cfg" "$repo/package.xml"
}
want=$(stamp_input | sha256sum | cut -d' ' -f1)
stamp=$venv/.fst_ros_stamp
install_extras() {      # each extra: its pins, recorded by a stamp of its own
  for extra in ${extras//,/ }; do
    elock=$repo/requirements/lock-$extra.txt
    ewant=$( { echo "$want"; cat "$elock"; } | sha256sum | cut -d' ' -f1)
    estamp=$venv/.fst_ros_stamp_$extra
    if [ -f "$estamp" ] && [ "$(cat "$estamp")" = "$ewant" ]; then
      continue
    fi
    echo "bootstrap_env: installing the extra $extra" >&2
    "$venv/bin/python" -m pip install -q --disable-pip-version-check --prefer-binary \
      --no-deps -r "$elock"
    echo "$ewant" > "$estamp"
  done
}
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  install_extras
  exit 0
fi

echo "bootstrap_env: preparing $venv (ROS 2 from: $mode)" >&2
if [ ! -x "$venv/bin/python" ]; then
  if [ "$mode" = system ]; then
    "$py" -m venv --system-site-packages "$venv"
  else
    "$py" -m venv "$venv"
  fi
fi
vpy=$venv/bin/python
pipq() { "$vpy" -m pip install -q --disable-pip-version-check --prefer-binary "$@"; }

if [ "$mode" = wheels ]; then
  pipq -r "$lock"
else
  # A sourced ROS 2 install provides rclpy, the message packages and (through its own
  # dependencies) numpy and PyYAML, built together: keep those, install the rest of the lock.
  reqs=$(mktemp)
  trap 'rm -f "$reqs"; [ -z "$pins" ] || rm -f "$lock"' EXIT
  grep -v -E '^(ros-|#)' "$lock" > "$reqs.all"
  for mod_pkg in numpy:numpy scipy:scipy yaml:PyYAML; do
    mod=${mod_pkg%%:*}; pkg=${mod_pkg##*:}
    if "$vpy" -c "import $mod" >/dev/null 2>&1; then
      grep -v -i -E "^$pkg==" "$reqs.all" > "$reqs" && mv "$reqs" "$reqs.all"
    fi
  done
  mv "$reqs.all" "$reqs"
  pipq --no-deps -r "$reqs"
fi
pipq --no-deps --no-build-isolation -e "$repo"
"$vpy" -c 'import rclpy, numpy, scipy, mcap, rosbags, fst_ros' \
  || { echo "bootstrap_env: the environment does not import; see above" >&2; exit 1; }
echo "$want" > "$stamp"
install_extras
echo "bootstrap_env: ready ($("$vpy" -V), rclpy from $mode${pins:+, $pins pins})" >&2
