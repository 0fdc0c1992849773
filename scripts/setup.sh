#!/usr/bin/env bash
# Set up tmkit from nothing, idempotently:
#   1. a venv in .venv (CPython 3.11+),
#   2. every dependency from requirements.txt (pinned),
#   3. the CMake-export fix for the ROS wheels,
#   4. colcon build of ros_ws (symlink install),
#   5. the checker's kernels compiled ahead of time into tmkit's cache (tmkit kernels build).
# Each step is skipped when its inputs have not changed since it last succeeded,
# so a second run finishes in seconds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
VENV="$ROOT/.venv"
STAMPS="$VENV/.tmkit-stamps"
PY="${PYTHON:-python3}"

say() { printf '[setup] %s\n' "$*"; }
sha() { cat "$@" | sha256sum | cut -d' ' -f1; }

# 1. venv
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "tmkit needs Python 3.11 or newer, found " + sys.version.split()[0])'
  say "creating venv $VENV with $("$PY" --version)"
  "$PY" -m venv "$VENV"
fi
mkdir -p "$STAMPS"
# The colcon build's stamp lives with the build it describes, in this checkout's workspace:
# a venv shared by several checkouts (or linked into a clone) must not make one checkout's
# build look up to date, or stale, for another's sources.
COLCON_STAMP="$ROOT/ros_ws/install/.tmkit-colcon-stamp"

# 2. dependencies
req_sum="$(sha requirements.txt)"
if [ "$(cat "$STAMPS/requirements" 2>/dev/null || true)" != "$req_sum" ]; then
  say "installing pinned dependencies (requirements.txt) ..."
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$(grep -E '^pip==' requirements.txt)" 2>&1 | { grep -v "^WARNING: Location" || true; }
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements.txt 2>&1 | { grep -v "^WARNING: Location" || true; }
  rm -f "$STAMPS/cmake-fix" "$COLCON_STAMP"
  echo "$req_sum" > "$STAMPS/requirements"
else
  say "dependencies up to date"
fi

# 3. CMake exports of the ROS wheels
if [ ! -f "$STAMPS/cmake-fix" ]; then
  "$VENV/bin/python" scripts/fix_cmake_exports.py
  touch "$STAMPS/cmake-fix"
fi

# 4. colcon build (symlink install: Python edits need no rebuild; build files do)
# The interface packages in interfaces/ (published ROS interfaces that have no wheel: control_msgs,
# tf2_msgs) are built
# only where the system has none outside ros_ws: a full ROS 2 install's own package wins
# (docs/install.md).
colcon_skip=()
system_interfaces=""
IFS=: read -r -a _prefixes <<< "${AMENT_PREFIX_PATH:-}:$VENV"
for _dir in interfaces/*/; do
  _pkg="$(basename "$_dir")"
  for _p in "${_prefixes[@]}"; do
    case "$_p" in "" | "$ROOT/ros_ws"/*) continue ;; esac
    if [ -e "$_p/share/ament_index/resource_index/packages/$_pkg" ]; then
      say "$_pkg found in $_p: not building interfaces/$_pkg"
      colcon_skip+=("$_pkg")
      system_interfaces+="$_pkg from $_p; "
      rm -rf "ros_ws/build/$_pkg" "ros_ws/install/$_pkg"
      break
    fi
  done
done
if [ ${#colcon_skip[@]} -gt 0 ]; then colcon_skip=(--packages-ignore "${colcon_skip[@]}"); fi
build_inputs=$(find tmkit_msgs tmkit_planner tmkit_executor tmkit_cli interfaces \
  \( -name package.xml -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt \
     -o -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -path '*/launch/*' \
     -o -path '*/resource/*' \) -type f | LC_ALL=C sort)
# and which top-level Python packages each ROS package has (tmkit_planner also ships tmkit_ros):
# a build links them into the build tree
python_packages=$(find tmkit_planner tmkit_executor tmkit_cli -mindepth 2 -maxdepth 2 -name __init__.py | LC_ALL=C sort)
build_sum="$( (cat $build_inputs; echo $python_packages; echo "system interfaces: $system_interfaces") | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$COLCON_STAMP" 2>/dev/null || true)" != "$build_sum" ] || [ ! -f ros_ws/install/setup.bash ]; then
  say "colcon build of ros_ws ..."
  (
    # shellcheck disable=SC1091
    source "$VENV/bin/activate"
    # physical paths: a workspace or venv reached through a link (a clone that links a
    # checkout's) is built where it really is, so the build never names the link's path
    venv="$(cd -P "$VENV" && pwd)"
    export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv"
    export PYTHONWARNINGS="ignore::DeprecationWarning,ignore::UserWarning"
    cd -P ros_ws && mkdir -p log
    colcon --log-base log build --symlink-install --base-paths src "${colcon_skip[@]}" \
      --event-handlers console_cohesion- console_direct- summary+ status- \
      --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF \
      > log/last_build.txt 2>&1 || { tail -n 60 log/last_build.txt >&2; say "colcon build FAILED (full log: ros_ws/log/last_build.txt)"; exit 1; }
    tail -n 3 log/last_build.txt
  )
  echo "$build_sum" > "$COLCON_STAMP"
else
  say "ros_ws build up to date"
fi
# 5. the checker's kernels, compiled ahead of time (a process then loads them without numba:
#    0.3 s less per start); keyed by their source, so this is a no-op when nothing changed.
#    Without a C compiler tmkit uses numba's just-in-time compilation of the same kernels.
if ! out="$(bash -c 'source ./env.sh && tmkit kernels build' 2>&1)"; then
  printf '%s\n' "$out" >&2
  say "warning: the checker's kernels were not compiled ahead of time; tmkit uses numba's JIT (0.3 s more per process start)"
else
  case "$out" in *" s)"*) say "$out" ;; esac
fi
say "done. Use: source env.sh"
