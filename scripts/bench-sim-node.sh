#!/usr/bin/env bash
# The simulator node's speed on this machine (issue #11's benchmark):
#   1. `scoop bench sim-node`: its work per control step and camera frame
#      over whole scoops in process, and the real-time factor that allows;
#   2. over DDS, in a private network namespace: scoop_sim_node asked for
#      20x real time with the camera at 10 Hz, the controller node on
#      /clock, three grid scoops through `scoop execute`; the factor the
#      node achieved (its own log) is appended to the report.
#
#   scripts/bench-sim-node.sh [report]   (default reports/bench_sim_node.md)
set -euo pipefail
cd "$(dirname "$0")/.."
report=${1:-reports/bench_sim_node.md}
if [ "${SCOOP_PRIVATE_NETNS:-}" != 1 ]; then
  scripts/setup.sh
  source scripts/env.sh
  cargo build --release --locked -p scoop_cli -p scoop_controller -p scoop_sim_node --bins
  exec scripts/netns-run "$0" "$@"
fi
source scripts/env.sh
"$SCOOP_BIN/scoop" bench sim-node --out "$report"

work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$work"' EXIT
sed -e 's/^\(      real_time_factor:\).*/\1 20.0/' config/sim_node.yaml > "$work/sim_node.yaml"
# On /clock at 20x the controller's 0.1 s joint-state watchdog is 5 ms of
# wall time: relaxed, as the DDS tests do.
sed -e 's/joint_state_timeout: 0.1 /joint_state_timeout: 0.5 /' config/platforms/uiuc_ur5e.yaml > "$work/ur5e.yaml"
export ROS_DOMAIN_ID=77
RUST_LOG=info "$SCOOP_BIN/scoop_sim_node" --params "$work/sim_node.yaml" 2> "$work/sim.log" &
"$SCOOP_BIN/scoop_controller" --platform "$work/ur5e.yaml" --use-sim-time 2> "$work/controller.log" &
"$SCOOP_BIN/scoop" sim reset --split test --name layers_bedding+sand
for index in 5698 5762 5826; do
  "$SCOOP_BIN/scoop" execute --platform "$work/ur5e.yaml" --index "$index" --surface-from-camera --timeout 60 | grep -E '^(status|simulator)' || true
done
sleep 11   # the node reports its achieved factor every 10 s of wall time
{
  echo
  echo "## Over DDS"
  echo
  echo "scoop_sim_node asked for 20x real time (camera 10 Hz, control 100 Hz), scoop_controller on /clock, three grid scoops on layers_bedding+sand through \`scoop execute\` (scripts/bench-sim-node.sh), in a private network namespace on this machine. The node's own reports:"
  echo
  grep -E 'real-time factor achieved|scoop ended' "$work/sim.log" | sed -e 's/^\[[^]]*\] */    /'
} >> "$report"
tail -n 12 "$report"
