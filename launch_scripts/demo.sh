#!/usr/bin/env bash
# The main job. Until the closed-loop adaptive-scooping demo exists (planner
# and controller issues), this runs what the suite can do today:
#   1. validates config/scoop.yaml and prints the 11,520-action grid,
#   2. starts a node publishing the grid (latched) on /scoop/action_grid and
#      receives it with `scoop echo` as a separate process over DDS, inside
#      a private network namespace, as a ROS 2 user would with
#      `ros2 topic echo`,
#   3. starts the controller node and the mock arm driver and runs one
#      planned scoop through them over DDS (ExecuteScoop, as the planner
#      will: feedback, result, the arm at the measurement pose),
#   4. starts the simulator node (the tray as a RealSense camera) and
#      receives its camera_info and a depth frame over DDS,
#   5. renders the simulator gallery (reports/gallery/*.png: every terrain
#      composition before and after three scoops),
#   6. collects a small simulated test set with the paper's protocol
#      (data/demo, 16 novel-material terrains x 10 scoops) and prints its
#      volume statistics (reports/demo_dataset/),
#   7. generates the full simulated dataset if data/sim is missing (~90 s),
#      trains SL and kCMD (seed 0, ~3 min on 2 cores) unless models/ has
#      them, and runs the paper's simulated deployment with both
#      (reports/demo_eval/).
# Pass --host-network to run steps 2-4 on this machine's network instead, so
# ROS 2 tools elsewhere can see the topics (respects ROS_DOMAIN_ID and
# ROS_LOCALHOST_ONLY / ROS_AUTOMATIC_DISCOVERY_RANGE).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cargo build --release --locked -p scoop_cli -p scoop_controller -p scoop_sim_node --bins

if [ "${1:-}" != --host-network ] && [ "${SCOOP_PRIVATE_NETNS:-}" != 1 ]; then
  exec scripts/netns-run "$0" "$@"
fi

scoop="$SCOOP_BIN/scoop"
"$scoop" config --params config/scoop.yaml
"$scoop" publish-grid --params config/scoop.yaml --seconds 30 &
publisher=$!
trap 'kill "$publisher" 2>/dev/null || true; wait "$publisher" 2>/dev/null || true' EXIT
echo "--- scoop echo /scoop/action_grid (from a second process over DDS):"
"$scoop" echo /scoop/action_grid --type scoop_msgs/msg/ActionGrid --qos latched --count 1 --timeout 20
echo "--- the suite's interfaces work end to end over DDS"
kill "$publisher" 2>/dev/null || true
wait "$publisher" 2>/dev/null || true
trap - EXIT

echo "--- controller node + mock UR5e driver: one planned scoop over DDS (ExecuteScoop)"
platform=config/platforms/uiuc_ur5e.yaml
"$SCOOP_BIN/scoop_mock_arm" --platform "$platform" --soil-surface 0.10 &
arm=$!
"$SCOOP_BIN/scoop_controller" --platform "$platform" &
controller=$!
trap 'kill "$arm" "$controller" 2>/dev/null || true; wait "$arm" "$controller" 2>/dev/null || true' EXIT
"$scoop" execute --platform "$platform" --index 5000 --timeout 60
kill "$arm" "$controller" 2>/dev/null || true
wait "$arm" "$controller" 2>/dev/null || true
trap - EXIT

echo "--- simulator node: the test terrain layers_rock+paper_balls as a RealSense camera over DDS"
"$SCOOP_BIN/scoop_sim_node" &
sim=$!
trap 'kill "$sim" 2>/dev/null || true; wait "$sim" 2>/dev/null || true' EXIT
"$scoop" echo /camera/color/camera_info --type sensor_msgs/msg/CameraInfo --count 1 --timeout 30
"$scoop" echo /camera/aligned_depth_to_color/image_raw --type sensor_msgs/msg/Image --count 1 --timeout 30
kill "$sim" 2>/dev/null || true
wait "$sim" 2>/dev/null || true
trap - EXIT

echo "--- simulator gallery"
"$scoop" sim gallery --out reports/gallery
echo "--- a small simulated test set (16 terrains x 10 scoops) and its statistics"
"$scoop" dataset generate --splits test --scoops 10 --out data/demo
"$scoop" dataset stats --data data/demo --out reports/demo_dataset | grep -E '^\|( group|---| test/)'
echo "--- kCMD vs SL: simulated deployment on the 15 scoopable test terrains (seed 0)"
[ -f data/sim/manifest.json ] || "$scoop" dataset generate --out data/sim --seed 0
"$scoop" eval deployment --data data/sim --models models --methods sl,kcmd --seeds 0 --train-missing --out reports/demo_eval | sed -n '1,12p'
echo "--- demo finished: images in reports/gallery, datasets in data/, models in models/, reports in reports/demo_dataset and reports/demo_eval"
