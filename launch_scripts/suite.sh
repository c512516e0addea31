#!/usr/bin/env bash
# The node suite as `ros2 launch` would start it, one process per node, on
# the simulator: scoop_sim_node (camera + arm), scoop_controller,
# scoop_perception_node, scoop_model_node, scoop_volume_node, scoop_planner.
# Sourced by the main job (launch_scripts/demo.sh); on its own:
#
#   launch_scripts/suite.sh [--platform owlat] [--checkpoint DIR] [--out DIR]
#
# starts the nodes, calibrates the empty scoop, and waits (Ctrl-C stops
# all). Run episodes from another shell with `scoop episode --threshold B`.
# Logs go to $out/logs/<node>.log.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

suite_platform=config/platforms/uiuc_ur5e.yaml
suite_checkpoint=checkpoints/kcmd-seed0
suite_out=out/suite
suite_sim_params=config/sim_node.yaml
suite_pids=()

suite_parse() {
  while [ $# -gt 0 ]; do
    case "$1" in
      --platform)
        case "$2" in
          owlat) suite_platform=config/platforms/owlat_wam.yaml ;;
          ur5e|uiuc) suite_platform=config/platforms/uiuc_ur5e.yaml ;;
          *) suite_platform="$2" ;;
        esac
        shift 2 ;;
      --checkpoint) suite_checkpoint="$2"; shift 2 ;;
      --out) suite_out="$2"; shift 2 ;;
      --sim-params) suite_sim_params="$2"; shift 2 ;;
      *) shift ;;
    esac
  done
}

suite_stop() {
  for pid in "${suite_pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${suite_pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  suite_pids=()
}

# A process that ended and was reaped: suite_stop must not signal its pid.
suite_forget() {
  local keep=() pid
  for pid in "${suite_pids[@]}"; do [ "$pid" = "$1" ] || keep+=("$pid"); done
  suite_pids=("${keep[@]}")
}

suite_start_node() {
  local name="$1"; shift
  "$SCOOP_BIN/$name" "$@" >"$suite_out/logs/$name.log" 2>&1 &
  suite_pids+=($!)
}

# Starts every node; the empty scoop is calibrated before the volume node.
suite_start() {
  mkdir -p "$suite_out/logs"
  rm -f "$suite_out/model_journal.jsonl"
  suite_start_node scoop_sim_node --platform "$suite_platform" --params "$suite_sim_params"
  suite_start_node scoop_controller --platform "$suite_platform"
  suite_start_node scoop_perception_node
  suite_start_node scoop_model_node --checkpoint "$suite_checkpoint" --journal "$suite_out/model_journal.jsonl"
  suite_start_node scoop_planner --platform "$suite_platform" --out-dir "$suite_out/episodes"
  "$SCOOP_BIN/scoop" volume calibrate --platform "$suite_platform" --out "$suite_out/empty_scoop.json"
  suite_start_node scoop_volume_node --calibration "$suite_out/empty_scoop.json"
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  source scripts/env.sh
  suite_parse "$@"
  trap suite_stop EXIT
  suite_start
  echo "--- the suite is up (logs in $suite_out/logs); Ctrl-C stops it"
  wait
fi
