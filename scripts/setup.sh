#!/usr/bin/env bash
# One idempotent set-up step for the dock suite, used by ./dock, make and CI.
#
#   bash scripts/setup.sh [-q|-v]     (from any directory)
#
# Phases (each skipped when already up to date, so a second run takes seconds):
#   1. venv      create .venv with python3 -m venv if it is missing or broken
#   2. packages  uv pip install (pip as the fallback) -r requirements.txt when the file's hash changed
#                since the last successful install (stamp: .venv/.dock-requirements.sha256)
#   3. cmake     point the exported CMake files of the ROS wheels at this
#                interpreter's include folders (they name the wheel builder's paths)
#   4. build     colcon build --symlink-install of ros2_ws when a hash of ros2_ws/src
#                changed since the last successful build (stamp: ros2_ws/install/.dock-build.sha256)
#   5. compile   the numba kernels into their on-disk cache
#   6. ros2      .venv/bin/ros2, the suite's own subset of ros2cli (dock_ros2cli), unless
#                an upstream ros2cli is importable (a full ROS 2 install keeps its own)
#
# Output: one line per phase on stderr; everything else goes to .venv/setup.log
# (latest run only), whose path and last lines are printed on failure.
#   -q  print nothing unless a phase has work to do or fails (used by ./dock)
#   -v  stream the full log to the terminal as well
# Environment: DOCK_PYTHON = interpreter that creates the venv (default python3; must be 3.11).
set -Eeuo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
WS="$ROOT/ros2_ws"
REQ="$ROOT/requirements.txt"
LOG="$VENV/setup.log"
REQ_STAMP="$VENV/.dock-requirements.sha256"
BUILD_STAMP="$WS/install/.dock-build.sha256"
BASE_PYTHON="${DOCK_PYTHON:-python3}"
# Paths of the machine the ROS wheels were built on, named by their exported CMake files.
WHEEL_PY_INCLUDE="/opt/python/cp311-cp311/include/python3.11"
WHEEL_NUMPY_INCLUDE="/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"

quiet=0
verbose=0
for arg in "$@"; do
  case "$arg" in
    -q|--quiet) quiet=1 ;;
    -v|--verbose) verbose=1 ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "setup: unknown option '$arg' (try -h)" >&2; exit 2 ;;
  esac
done

phase="start"
say() {  # say MESSAGE: one status line (suppressed by -q for no-op phases)
  echo "setup: $*" >&2
}
note() {  # note MESSAGE: a no-op status line
  [ "$quiet" = 1 ] || say "$@"
}
log_cmd() {  # log_cmd CMD...: run CMD with its output in the log (and on the terminal with -v)
  echo "+ $*" >>"$LOG"
  if [ "$verbose" = 1 ]; then
    "$@" 2>&1 | tee -a "$LOG"
  else
    "$@" >>"$LOG" 2>&1
  fi
}
on_error() {
  local rc=$?
  trap - ERR
  # In a subshell (command substitution) just pass the status up: the main shell reports.
  [ "$BASHPID" = "$$" ] || exit "$rc"
  echo "setup: FAILED in phase '$phase' (exit $rc); full log: $LOG" >&2
  if [ -f "$LOG" ] && [ "$verbose" = 0 ]; then
    echo "setup: last lines of the log:" >&2
    tail -n 40 "$LOG" | sed 's/^/  | /' >&2
  fi
  exit "$rc"
}
trap on_error ERR

sha256_of_stdin() { sha256sum | cut -d' ' -f1; }

# One set-up at a time per checkout (make, ./dock and CI may start it together):
# an advisory lock on the repo's folder, released when this script and its children end.
phase="lock"
if command -v flock >/dev/null 2>&1; then
  exec 9<"$ROOT"
  if ! flock -n 9; then
    say "waiting for another scripts/setup.sh in $ROOT to finish"
    flock -w 3600 9
  fi
fi

# ---------------------------------------------------------------- 1. venv
phase="venv"
venv_ok() {
  [ -x "$VENV/bin/python" ] \
    && [ "$(cat "$VENV/.dock-venv-path" 2>/dev/null)" = "$VENV" ] \
    && "$VENV/bin/python" -c 'import sys; assert sys.version_info[:2] == (3, 11)' 2>/dev/null
}
if venv_ok; then
  : >"$LOG"  # the log holds the latest run only
  note "venv: up to date ($VENV)"
else
  if ! command -v "$BASE_PYTHON" >/dev/null 2>&1; then
    echo "setup: '$BASE_PYTHON' not found; install Python 3.11 or set DOCK_PYTHON" >&2
    exit 1
  fi
  if ! "$BASE_PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    echo "setup: $BASE_PYTHON is $("$BASE_PYTHON" -V 2>&1); the ROS 2 Jazzy wheels need CPython 3.11 (set DOCK_PYTHON)" >&2
    exit 1
  fi
  say "venv: creating $VENV"
  # A venv that is broken or was moved (its scripts name the old path) is rebuilt whole.
  rm -rf "$VENV"
  mkdir -p "$VENV"
  : >"$LOG"
  log_cmd "$BASE_PYTHON" -m venv "$VENV"
  echo "$VENV" >"$VENV/.dock-venv-path"
fi
echo "=== setup.sh $(date -u +%Y-%m-%dT%H:%M:%SZ) ===" >>"$LOG"
PY="$VENV/bin/python"

# ---------------------------------------------------------------- 2. packages
phase="packages"
req_hash="$(sha256_of_stdin <"$REQ")"
if [ "$(cat "$REQ_STAMP" 2>/dev/null)" = "$req_hash" ]; then
  note "packages: up to date (requirements.txt unchanged)"
else
  say "packages: installing requirements.txt (a few minutes on a fresh machine)"
  rm -f "$REQ_STAMP"
  t0=$SECONDS
  # requirements.txt is a full lock: --no-deps skips the resolver (pip check below still
  # checks every dependency); nothing is byte-compiled (Python compiles the modules it
  # imports when it first imports them). pip spends 80 s of CPU on the 266 wheels (138 s
  # with byte-compiling); uv, pinned in the lock and installed first by pip, installs
  # them in 9 s of CPU (downloads in parallel; from its cache, ~/.cache/uv, 2 s). uv does
  # not read pip's settings: the PIP_* ones used here are passed on. pip is the fallback.
  pipenv=(env PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_INPUT=1 PIP_PROGRESS_BAR=off)
  uv_pin="$(grep -m1 -E '^uv==' "$REQ" || true)"
  uv_args=(--python "$PY" --no-deps --no-progress)
  for links in ${PIP_FIND_LINKS:-}; do uv_args+=(--find-links "$links"); done
  [ -z "${PIP_INDEX_URL:-}" ] || uv_args+=(--index-url "$PIP_INDEX_URL")
  for extra in ${PIP_EXTRA_INDEX_URL:-}; do uv_args+=(--extra-index-url "$extra"); done
  if [ -n "$uv_pin" ] \
    && log_cmd "${pipenv[@]}" "$PY" -m pip install --no-deps --no-compile "$uv_pin" \
    && log_cmd env ${PIP_CERT:+SSL_CERT_FILE="$PIP_CERT"} "$VENV/bin/uv" pip install "${uv_args[@]}" -r "$REQ"; then
    installer="uv"
  else
    installer="pip"
    say "packages: uv failed (see $LOG); installing with pip"
    log_cmd "${pipenv[@]}" "$PY" -m pip install --no-deps --no-compile -r "$REQ"
  fi
  log_cmd "$PY" -m pip check
  echo "$req_hash" >"$REQ_STAMP"
  say "packages: installed in $((SECONDS - t0)) s ($installer)"
fi

# ---------------------------------------------------------------- 3. cmake
phase="cmake"
mapfile -d '' stale < <(grep -rlZ --include='*.cmake' -e '/opt/python/cp311-cp311/' "$VENV/share" 2>/dev/null || true)
if [ "${#stale[@]}" -eq 0 ]; then
  note "cmake: include paths ok"
else
  py_include="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_include="$("$PY" -c 'import numpy; print(numpy.get_include())')"
  for d in "$py_include" "$np_include"; do
    [ -d "$d" ] || { echo "include folder '$d' does not exist" >>"$LOG"; false; }
  done
  say "cmake: pointing ${#stale[@]} exported CMake files at $py_include and $np_include"
  # The numpy path starts with the same prefix: replace it first.
  sed -i -e "s|$WHEEL_NUMPY_INCLUDE|$np_include|g" -e "s|$WHEEL_PY_INCLUDE|$py_include|g" "${stale[@]}"
  printf '  patched %s\n' "${stale[@]}" >>"$LOG"
fi

# ---------------------------------------------------------------- 4. build
phase="build"
src_hash() {
  # Everything that decides the build: the sources (file list and contents, no
  # byte code), the lock that the venv was installed from, this script (its
  # build flags), and where things live.
  {
    echo "root=$ROOT req=$req_hash"
    sha256sum <"${BASH_SOURCE[0]}"
    cd "$WS/src"
    # Python modules are symlinked (--symlink-install): editing or adding one needs
    # no rebuild, so only setup.py stands for them in the hash.
    find . \( -name __pycache__ -o -name '*.pyc' \) -prune -o \
      \( \( -type f -o -type l \) \( -name setup.py -o ! -name '*.py' \) \) -print0 \
      | LC_ALL=C sort -z | xargs -0 -r sha256sum
  } | sha256_of_stdin
}
# tf2_msgs (the type of /tf) is not on PyPI: ros2_ws/interfaces/tf2_msgs is built only
# where no tf2_msgs is installed, so a full ROS 2 install keeps its own.
extra_pkgs=()
tf2_installed() {
  local p
  for p in "$VENV" ${AMENT_PREFIX_PATH:+${AMENT_PREFIX_PATH//:/ }}; do
    [ "$p" = "$WS/install" ] || [ "$p" = "$WS/install/tf2_msgs" ] && continue
    [ -e "$p/share/ament_index/resource_index/packages/tf2_msgs" ] && return 0
  done
  return 1
}
tf2_installed || extra_pkgs+=("$WS/interfaces/tf2_msgs")
build_hash="$( { src_hash; echo "extra=${extra_pkgs[*]:-}"; \
  find "$WS/interfaces" -type f -print0 | LC_ALL=C sort -z | xargs -0 -r sha256sum; } \
  | sha256_of_stdin)"
if [ "$(cat "$BUILD_STAMP" 2>/dev/null)" = "$build_hash" ]; then
  note "build: up to date (ros2_ws/src unchanged)"
else
  missing=()
  for tool in cmake make cc c++; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
  done
  if [ "${#missing[@]}" -gt 0 ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
      say "build: installing cmake and a C/C++ compiler with apt-get (missing: ${missing[*]})"
      log_cmd apt-get update
      log_cmd env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends cmake make gcc g++
    else
      echo "setup: missing build tools: ${missing[*]} (install cmake, make, gcc, g++)" >&2
      false
    fi
  fi
  say "build: colcon build of ros2_ws (sources changed; about a minute the first time)"
  rm -f "$BUILD_STAMP"
  t0=$SECONDS
  # A clean environment: the venv prefix only, nothing from a sourced workspace.
  # No CMAKE_BUILD_TYPE: the generated typesupport compiles ~30 % faster unoptimised,
  # and the messages are small.
  log_cmd env -C "$WS" -u COLCON_PREFIX_PATH -u PYTHONPATH \
    PATH="$VENV/bin:$PATH" VIRTUAL_ENV="$VENV" \
    AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" COLCON_LOG_PATH="$WS/log" \
    "$VENV/bin/colcon" build --symlink-install \
    --base-paths "$WS/src" ${extra_pkgs[@]+"${extra_pkgs[@]}"} --build-base "$WS/build" --install-base "$WS/install" \
    --event-handlers console_cohesion+ \
    --cmake-args -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF
  echo "$build_hash" >"$BUILD_STAMP"
  say "build: done in $((SECONDS - t0)) s"
fi
# ---------------------------------------------------------------- 5. compile
# The numba kernels (dock_sim, and every package in dock_sim.warmup.KERNEL_PACKAGES)
# are compiled once into their on-disk cache (__pycache__ beside the sources), so that
# nodes started later, by tests or by users, do not each spend the first minute compiling.
phase="compile"
# The packages of dock_sim.warmup.KERNEL_PACKAGES (tests/unit/test_warmup.py checks the two agree).
KERNEL_PACKAGES="dock_common dock_sim dock_controller"
kernel_hash="$( { echo "req=$req_hash"; for pkg in $KERNEL_PACKAGES; do
  find "$WS/src/$pkg/$pkg" -name __pycache__ -prune -o -name '*.py' -print0; done \
  | LC_ALL=C sort -z | xargs -0 -r sha256sum; } | sha256_of_stdin)"
KERNEL_STAMP="$WS/install/.dock-kernels.sha256"
if [ "$(cat "$KERNEL_STAMP" 2>/dev/null)" = "$kernel_hash" ] \
  && compgen -G "$WS/src/dock_sim/dock_sim/__pycache__/*.nbi" >/dev/null; then
  note "compile: numba kernels cached"
else
  say "compile: numba kernels (about a minute the first time; after an edit only the modules it touches)"
  t0=$SECONDS
  # numba checks only each cached function's own file, not the modules it calls:
  # dock_sim.warmup drops the cached entries of every kernel module whose source, or the
  # source of a module it imports, changed since its last run, and rebuilds those only,
  # its independent compile jobs in parallel processes (one per core).
  # dock_controller.warmup is dock_sim.warmup with the controller's stage after its own.
  log_cmd bash -c "source '$ROOT/scripts/env.sh' && python -m dock_controller.warmup"
  echo "$kernel_hash" >"$KERNEL_STAMP"
  say "compile: done in $((SECONDS - t0)) s"
fi

# ---------------------------------------------------------------- 6. ros2
# The pip wheels have no ros2cli: the suite's own `ros2` (dock_ros2cli) goes into the
# venv, as a small wrapper marked as ours, only where no upstream ros2cli is importable;
# where one is, a wrapper of ours is removed so that the upstream command is found.
phase="ros2"
ROS2_BIN="$VENV/bin/ros2"
ROS2_MARK="# dock-suite ros2 wrapper"
if "$PY" -c 'import importlib.util as u, sys; sys.exit(u.find_spec("ros2cli") is None)' 2>/dev/null; then
  if grep -qsF "$ROS2_MARK" "$ROS2_BIN"; then rm -f "$ROS2_BIN"; fi
  note "ros2: upstream ros2cli is importable; using it"
elif [ -e "$ROS2_BIN" ] && ! grep -qsF "$ROS2_MARK" "$ROS2_BIN"; then
  note "ros2: $ROS2_BIN is not ours; left alone"
else
  ros2_text="#!/usr/bin/env bash
$ROS2_MARK, written by scripts/setup.sh: the dock suite's own subset of
# ros2cli (python -m dock_ros2cli); 'ros2 --help' lists the verbs.
if [ \"\${DOCK_ROOT:-}\" != '$ROOT' ]; then
  . '$ROOT/scripts/env.sh' || exit 1
fi
exec '$PY' -m dock_ros2cli \"\$@\""
  if [ "$(cat "$ROS2_BIN" 2>/dev/null)" = "$ros2_text" ]; then
    note "ros2: $ROS2_BIN up to date"
  else
    printf '%s\n' "$ros2_text" >"$ROS2_BIN"
    chmod 755 "$ROS2_BIN"
    say "ros2: installed $ROS2_BIN (the suite's subset of ros2cli)"
  fi
fi

phase="done"
note "ready: source scripts/env.sh (log: $LOG)"
