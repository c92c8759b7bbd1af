#!/usr/bin/env bash
# Idempotent bootstrap: venv (pinned requirements), CMake-export patch, colcon build.
# Each step runs only when its inputs changed (hash stamps), so a no-change run takes seconds.
set -euo pipefail
HAQL_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$HAQL_ROOT"
VENV="$HAQL_ROOT/.venv"
PYTHON_BIN="${HAQL_PYTHON:-python3.11}"
say() { printf 'haql setup: %s\n' "$*"; }
die() { printf 'haql setup: error: %s\n' "$*" >&2; exit 2; }
t0=$SECONDS

# 1. virtual environment ------------------------------------------------------------------------
if [ ! -x "$VENV/bin/python" ]; then
  command -v "$PYTHON_BIN" >/dev/null || die "$PYTHON_BIN not found (set HAQL_PYTHON to a Python 3.11 interpreter)"
  say "creating $VENV with $PYTHON_BIN"
  "$PYTHON_BIN" -m venv "$VENV"
fi
"$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
  || die "$VENV/bin/python is not Python 3.11 (remove .venv and rerun)"

# 2. pinned requirements, only when requirements.txt changed -------------------------------------
req_hash="$(sha256sum requirements.txt | cut -d' ' -f1)"
req_stamp="$VENV/.haql-requirements.sha256"
if [ "$(cat "$req_stamp" 2>/dev/null || true)" != "$req_hash" ]; then
  say "installing pinned requirements.txt into .venv"
  t1=$SECONDS
  pip_log="$VENV/.haql-pip.log"
  if ! "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r requirements.txt >"$pip_log" 2>&1; then
    grep -v "^WARNING: Location '.*' is ignored" "$pip_log" >&2 || true
    die "pip install -r requirements.txt failed (log: $pip_log)"
  fi
  echo "$req_hash" > "$req_stamp"
  say "requirements installed in $((SECONDS - t1)) s"
else
  say "requirements.txt unchanged (stamp $req_stamp)"
fi

# 3. the wheels' exported CMake files name manylinux include dirs: patch and verify ---------------
"$VENV/bin/python" "$HAQL_ROOT/scripts/patch_cmake_exports.py" \
  || die "CMake export files still name /opt/python paths (see above)"

# 4. colcon build, only the packages whose sources changed ---------------------------------------
# shellcheck source=scripts/env.sh
source "$HAQL_ROOT/scripts/env.sh"
stamp_dir="$HAQL_ROOT/install/.haql-stamps"
# src/tf2_msgs defines the standard tf2_msgs messages for environments without them (the PyPI wheels have none).
# Build it only when the ament index has no tf2_msgs outside this workspace: on a full ROS 2 install the
# install's own package wins (a COLCON_IGNORE written here keeps a plain `colcon build` off it too; README "TF").
tf2_ignore="$HAQL_ROOT/src/tf2_msgs/COLCON_IGNORE"
if "$VENV/bin/python" - "$HAQL_ROOT/install" <<'PY'
import sys
from pathlib import Path
from ament_index_python import get_search_paths
ours = Path(sys.argv[1]).resolve()
others = [Path(p).resolve() for p in get_search_paths()]
others = [p for p in others if p != ours and ours not in p.parents]
sys.exit(0 if any((p / "share/ament_index/resource_index/packages/tf2_msgs").is_file() for p in others) else 1)
PY
then
  if [ ! -f "$tf2_ignore" ]; then
    say "tf2_msgs found outside the workspace: using it, not building src/tf2_msgs"
    echo "written by scripts/bootstrap.sh: tf2_msgs is installed outside this workspace" > "$tf2_ignore"
  fi
  rm -rf install/tf2_msgs build/tf2_msgs "$stamp_dir/tf2_msgs"
elif grep -qs "written by scripts/bootstrap.sh" "$tf2_ignore"; then
  rm -f "$tf2_ignore"
fi
pkg_hash() {  # content hash of one package source tree (+ requirements, since msgs link the wheels)
  { echo "$req_hash"
    find "$1" -type f ! -path '*/__pycache__/*' ! -name '*.pyc' ! -path '*.egg-info/*' -print0 \
      | LC_ALL=C sort -z | xargs -0 sha256sum; } | sha256sum | cut -d' ' -f1
}
changed=()
declare -A hashes=()
for xml in src/*/package.xml; do
  dir="$(dirname "$xml")"
  [ -f "$dir/COLCON_IGNORE" ] && continue
  pkg="$(sed -n 's:.*<name>\(.*\)</name>.*:\1:p' "$xml" | head -n1)"
  [ -n "$pkg" ] || die "$xml: no <name> element"
  hashes[$pkg]="$(pkg_hash "$dir")"
  if [ ! -d "install/$pkg" ] || [ "$(cat "$stamp_dir/$pkg" 2>/dev/null || true)" != "${hashes[$pkg]}" ]; then
    changed+=("$pkg")
  fi
done
if [ "${#changed[@]}" -gt 0 ]; then
  say "colcon build: ${changed[*]}"
  t1=$SECONDS
  for pkg in "${changed[@]}"; do
    rm -f "build/$pkg/colcon_build.rc"
    # A python package's build and install copies keep modules that were moved or deleted in src: rebuild clean.
    if [ -f "src/$pkg/setup.py" ]; then rm -rf "build/$pkg/build" install/"$pkg"/lib/python3*/site-packages/"$pkg"; fi
  done
  set +e
  env -u PYTHONDONTWRITEBYTECODE colcon build --base-paths src --build-base build --install-base install \
      --parallel-workers "${HAQL_BUILD_WORKERS:-2}" --packages-select "${changed[@]}" \
      --event-handlers console_cohesion- summary+ status- \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF
  build_rc=$?
  set -e
  # Stamp every package that built (colcon writes build/<pkg>/colcon_build.rc), even if another failed.
  mkdir -p "$stamp_dir"
  for pkg in "${changed[@]}"; do
    if [ "$(cat "build/$pkg/colcon_build.rc" 2>/dev/null || true)" = 0 ]; then
      echo "${hashes[$pkg]}" > "$stamp_dir/$pkg"
    else
      rm -f "$stamp_dir/$pkg"
    fi
  done
  [ "$build_rc" -eq 0 ] || die "colcon build failed (details above and in log/latest_build)"
  say "built in $((SECONDS - t1)) s"
else
  say "sources unchanged, install/ is up to date"
fi
say "done in $((SECONDS - t0)) s"
