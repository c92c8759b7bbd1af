# shellcheck shell=bash
# Source me: the HAQL runtime environment (venv + colcon install space + ROS settings).
# Used by ./haql exec/shell/test/main; safe to source more than once.
HAQL_ROOT="${HAQL_ROOT:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}"
export HAQL_ROOT

_haql_prepend() {  # _haql_prepend VAR DIR: put DIR first in the colon list VAR, without duplicates
  local var="$1" dir="$2" cur
  cur=":${!var:-}:"
  cur="${cur//:$dir:/:}"
  cur="${cur#:}"; cur="${cur%:}"
  printf -v "$var" '%s' "$dir${cur:+:$cur}"
  export "${var?}"
}

export VIRTUAL_ENV="$HAQL_ROOT/.venv"
unset PYTHONHOME
_haql_prepend PATH "$VIRTUAL_ENV/bin"
# The ROS wheels install their ament prefix into the venv itself.
_haql_prepend AMENT_PREFIX_PATH "$VIRTUAL_ENV"
_haql_prepend CMAKE_PREFIX_PATH "$VIRTUAL_ENV"
export ROS_VERSION=2 ROS_PYTHON_VERSION=3 ROS_DISTRO=jazzy
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp          # the only RMW the wheels ship
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

if [ -f "$HAQL_ROOT/install/setup.bash" ]; then
  # colcon's scripts reference unset variables; tolerate that even under `set -u`.
  case $- in *u*) _haql_u=1; set +u ;; *) _haql_u=0 ;; esac
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$HAQL_ROOT/install" source "$HAQL_ROOT/install/setup.bash"
  [ "$_haql_u" = 1 ] && set -u
  unset _haql_u
  # Console scripts live in install/<pkg>/lib/<pkg> (ros2 run layout); make them callable by name.
  for _haql_d in "$HAQL_ROOT"/install/*/lib/*/; do
    [ -d "$_haql_d" ] || continue
    case "$_haql_d" in */python3*) continue ;; esac
    _haql_prepend PATH "${_haql_d%/}"
  done
  unset _haql_d
fi
