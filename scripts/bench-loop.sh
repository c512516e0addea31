#!/usr/bin/env bash
# The adaptive loop's decision latency on this machine (issue #12's
# benchmark): per attempt, camera frame to chosen action, split into
# capture (perception), predict (model), plan (scores + feasibility):
#   1. `scoop bench loop`: in process, the nodes' libraries on the simulator;
#   2. over DDS, in a private network namespace: the six nodes
#      (launch_scripts/suite.sh), one episode on gravel; the planner's
#      per-attempt timings (its episode summary) are appended to the report.
#
#   scripts/bench-loop.sh [report]   (default reports/bench_loop.md)
set -euo pipefail
cd "$(dirname "$0")/.."
report=${1:-reports/bench_loop.md}
if [ "${SCOOP_PRIVATE_NETNS:-}" != 1 ]; then
  scripts/setup.sh
  source scripts/env.sh
  cargo build --release --locked -p scoop_cli -p scoop_controller -p scoop_sim_node \
    -p scoop_perception -p scoop_model -p scoop_planner --bins
  exec scripts/netns-run "$0" "$@"
fi
source scripts/env.sh
"$SCOOP_BIN/scoop" bench loop --out "$report"

source launch_scripts/suite.sh
suite_out=$(mktemp -d)
trap 'suite_stop; rm -rf "$suite_out"' EXIT
export ROS_DOMAIN_ID=78
suite_start
"$SCOOP_BIN/scoop" sim reset --recipe single --materials gravel --seed 4
"$SCOOP_BIN/scoop" episode --episode-id bench --threshold 1000 --max-attempts 10 || true
{
  echo
  echo "## Over DDS: six processes, one episode on single gravel (seed 4), 10 attempts"
  echo
  echo "Frame: from the CaptureObservation request to the stamp of the first frame after it (the camera's rate, not the decision's); capture: the rest of the round trip (tray map, the patches over moved ground cropped again, PatchBatch + maps published) and the height map's delivery; predict: the PatchBatch to the model node (every patch, 7.4 MB, on the first attempt; after it only the patches cropped again, on top of the observation before), its CNN on the changed patches and prediction of 11,520 actions, the predictions back; plan: scores and feasibility from the arm's joints. Decision = capture + predict + plan."
  echo
  sed -n '/## Time per attempt/,$p' "$suite_out/episodes/bench/summary.md" | awk -F'|' '$2+0 > 1 {print $8+0}' | sort -n | awk '{v[NR]=$1} END {if (NR) printf "Attempts after the first: median decision %.0f ms over %d attempts (min %.0f, max %.0f; target <= 150 ms).\n", (NR%2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2), NR, v[1], v[NR]}'
  echo
  sed -n '/## Time per attempt/,$p' "$suite_out/episodes/bench/summary.md" | tail -n +3
} >> "$report"
cat "$report"
