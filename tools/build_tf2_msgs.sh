#!/usr/bin/env bash
# Give a virtual environment a real tf2_msgs (tf2_msgs/msg/TFMessage) when it has none.
#
# ROS 2 Jazzy from PyPI wheels has common_interfaces (geometry_msgs, sensor_msgs, ...) but no
# tf2_msgs, and no registry serves it. This builds the vendored definition in
# third_party/tf2_msgs/ with the ROS tool chain that pip installed (ament_cmake, the rosidl
# generators and type supports, cmake from requirements-dev.txt) and the system C/C++ compiler,
# and installs it into the environment's prefix the way the wheels lay out geometry_msgs:
# libtf2_msgs__*.so in <venv>/lib, the Python package with its type-support modules in
# site-packages, the interface files and the ament index in <venv>/share.
#
# Nothing is built when `import tf2_msgs.msg` already works (a sourced ROS 2 installation, or
# an earlier build). Any failure exits non-zero with the build log's tail, so `make venv` stops.
#
# Usage: tools/build_tf2_msgs.sh [VENV]   (default: .venv of the repository root)
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$(cd "${1:-$root/.venv}" && pwd)"
py="$venv/bin/python"
source_dir="$root/third_party/tf2_msgs"

if "$py" -c "import tf2_msgs.msg" 2>/dev/null; then
    echo "tf2_msgs: already importable, not built ($("$py" -c 'import tf2_msgs; print(tf2_msgs.__path__[0])'))"
    exit 0
fi

if [ ! -x "$venv/bin/cmake" ]; then
    echo "tf2_msgs: $venv/bin/cmake missing (pip install -r requirements-dev.txt first)" >&2
    exit 1
fi

build_dir="$(mktemp -d "${TMPDIR:-/tmp}/cipm_tf2_msgs.XXXXXX")"
log="$build_dir/build.log"
fail() {
    echo "tf2_msgs: $1 failed; the errors in $log:" >&2
    grep -i -m 20 -B 2 -A 3 "error" "$log" >&2 || tail -n 40 "$log" >&2 || true
    echo "tf2_msgs: build directory kept for inspection: $build_dir" >&2
    exit 1
}

# Only the environment's own prefix: a half-sourced ROS installation must not leak into the
# build (this script only runs when no tf2_msgs is importable).
export PATH="$venv/bin:$PATH"
export AMENT_PREFIX_PATH="$venv"
export CMAKE_PREFIX_PATH="$venv"
unset PYTHONPATH COLCON_PREFIX_PATH

start="$(date +%s)"
echo "tf2_msgs: building third_party/tf2_msgs into $venv (log: $log)"
"$venv/bin/cmake" -S "$source_dir" -B "$build_dir/build" \
    -DCMAKE_BUILD_TYPE=Release \
    -DBUILD_TESTING=OFF \
    -DCMAKE_INSTALL_PREFIX="$venv" \
    -DPython3_EXECUTABLE="$py" \
    -DPython3_FIND_VIRTUALENV=ONLY \
    >"$log" 2>&1 || fail "cmake configure"
"$venv/bin/cmake" --build "$build_dir/build" --parallel "$(nproc 2>/dev/null || echo 2)" \
    >>"$log" 2>&1 || fail "cmake build"
"$venv/bin/cmake" --install "$build_dir/build" >>"$log" 2>&1 || fail "cmake install"

# The check that matters: the message class and its C type support load in a fresh interpreter.
if ! "$py" -c "
from rclpy.type_support import check_for_type_support
from tf2_msgs.msg import TFMessage
check_for_type_support(TFMessage)
" >>"$log" 2>&1; then
    fail "import check (tf2_msgs.msg.TFMessage with its type support)"
fi
rm -rf "$build_dir"
echo "tf2_msgs: built and installed in $(( $(date +%s) - start )) s"
