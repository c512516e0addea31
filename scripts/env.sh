# Environment shared by the project's scripts; source it, do not run it.
#
# Everything installed lives in one per-user cache folder with a stable
# absolute path, so fresh clones reuse libtorch, the Python venv and the
# cargo target folder (torch-sys rebuilds only when the LIBTORCH string
# changes). Override with SCOOP_CACHE.
SCOOP_CACHE="${SCOOP_CACHE:-$HOME/.cache/scoop}"
SCOOP_TORCH_VERSION=2.11.0
export SCOOP_CACHE SCOOP_TORCH_VERSION
export LIBTORCH="$SCOOP_CACHE/libtorch-$SCOOP_TORCH_VERSION/torch"
# Binaries carry an rpath to $LIBTORCH/lib (build/libtorch_rpath.rs); this
# also covers tools that were built some other way.
export LD_LIBRARY_PATH="$LIBTORCH/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$SCOOP_CACHE/target}"
export SCOOP_PYTHON="$SCOOP_CACHE/venv/bin/python"
# No RUST_LOG default here: the binaries start from
# scoop_ros::DEFAULT_LOG_FILTER (RustDDS' per-datagram warnings quietened).
SCOOP_BIN="$CARGO_TARGET_DIR/release"
export SCOOP_BIN
# The suite speaks ROS 2 Jazzy; ros2-client warns when ROS_DISTRO is unset.
export ROS_DISTRO="${ROS_DISTRO:-jazzy}"
# ROS 2 Jazzy from the Python registry (scripts/setup.sh --with-jazzy): a venv
# and a colcon workspace holding msgs/ built as the ROS 2 package scoop_msgs.
export SCOOP_JAZZY="$SCOOP_CACHE/jazzy"
