#!/usr/bin/env bash
# Build the package at the repo root with colcon (as a ROS 2 workspace would) and check
# the installed ament_python layout.
#
# Usage: tools/check_colcon.sh [VENV]
#   VENV defaults to <repo>/.venv (run `make venv` first); it must contain colcon.
# Checks the default colcon mode (isolated install, files copied); with --symlink-install
# or --merge-install the layout differs.
# All colcon output (build/, install/, log/) goes to a mktemp dir outside the repo, which
# is removed afterwards unless KEEP=1 is set.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${1:-$repo/.venv}"
venv="$(cd "$venv" && pwd)"
colcon="$venv/bin/colcon"
[ -x "$colcon" ] || { echo "check_colcon: $colcon not found (run 'make venv')" >&2; exit 2; }

work="$(mktemp -d /tmp/puma560_colcon.XXXXXX)"
if [ "${KEEP:-0}" = 1 ]; then
    echo "check_colcon: keeping $work"
else
    trap 'rm -rf "$work"' EXIT
fi
build="$work/build"
install="$work/install"

# `--paths "$repo"` looks for a package in the repo root only (no recursive crawl), so
# colcon never descends into .venv/, build/ etc.  The COLCON_IGNORE marker in .venv (made by
# `make venv`) additionally protects a plain recursive `colcon build` run from the root.
[ -d "$repo/.venv" ] && [ ! -e "$repo/.venv/COLCON_IGNORE" ] && touch "$repo/.venv/COLCON_IGNORE"

cd "$work"
COLCON_HOME="$work/colcon_home" "$colcon" --log-base "$work/log" build \
    --paths "$repo" \
    --build-base "$build" \
    --install-base "$install" \
    --event-handlers console_direct+

pyver="$("$venv/bin/python" -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')"
pkg="$install/puma560_control"
fail=0
check() {
    if [ -e "$1" ]; then echo "ok       ${1#"$install"/}"; else echo "MISSING  ${1#"$install"/}"; fail=1; fi
}
check "$pkg/lib/$pyver/site-packages/puma560_dynamics/__init__.py"
check "$pkg/lib/$pyver/site-packages/puma560_control/__init__.py"
check "$pkg/share/puma560_control/package.xml"
check "$pkg/share/puma560_control/config/puma560.yaml"
check "$pkg/share/ament_index/resource_index/packages/puma560_control"
check "$pkg/share/puma560_control/package.bash"
check "$install/setup.bash"

# The sourced workspace must win over the venv's editable install, and ament_index must
# find the package's share dir.
# shellcheck disable=SC2016
if out="$(env -u AMENT_PREFIX_PATH -u PYTHONPATH bash -c '
        set -e; source "$1/setup.bash"
        "$2" -c "import puma560_dynamics, puma560_control
from ament_index_python.packages import get_package_share_directory as g
print(puma560_dynamics.__file__); print(puma560_control.__file__); print(g(\"puma560_control\"))"
    ' _ "$install" "$venv/bin/python")"; then
    echo "$out" | sed 's/^/import   /'
    case "$out" in
        *"$install"*"$install"*"$install"*) ;;
        *) echo "check_colcon: imports did not resolve inside $install" >&2; fail=1 ;;
    esac
else
    echo "check_colcon: importing from the sourced workspace failed" >&2; fail=1
fi

echo "--- installed layout (install base: $install)"
(cd "$install" && find . -path '*/__pycache__' -prune -o -print | LC_ALL=C sort)

if [ "$fail" != 0 ]; then
    echo "check_colcon: FAILED" >&2
    exit 1
fi
echo "check_colcon: OK"
