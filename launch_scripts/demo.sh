#!/usr/bin/env bash
# The main job. Until the closed-loop adaptive-scooping demo exists (planner
# and controller issues), this runs what the suite can do today:
#   1. validates config/scoop.yaml and prints the 11,520-action grid,
#   2. starts a node publishing the grid (latched) on /scoop/action_grid and
#      receives it with `scoop echo` as a separate process over DDS, inside
#      a private network namespace, as a ROS 2 user would with
#      `ros2 topic echo`,
#   3. starts the simulator node (the tray as a RealSense camera, the UR5e
#      as ros2_control exposes it) and the controller node, receives the
#      camera_info and a depth frame over DDS,
#   4. resets the simulator to a test terrain and runs one grid action
#      through the controller on it (ExecuteScoop, as the planner will:
#      the surface from the camera, feedback, result), printing what the
#      scoop holds and what the terrain lost (the simulator's truth),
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

echo "--- simulator node + controller node: the simulated UR5e and RealSense over DDS"
platform=config/platforms/uiuc_ur5e.yaml
"$SCOOP_BIN/scoop_sim_node" --platform "$platform" &
sim=$!
"$SCOOP_BIN/scoop_controller" --platform "$platform" &
controller=$!
trap 'kill "$sim" "$controller" 2>/dev/null || true; wait "$sim" "$controller" 2>/dev/null || true' EXIT
"$scoop" echo /camera/color/camera_info --type sensor_msgs/msg/CameraInfo --count 1 --timeout 30
"$scoop" echo /camera/aligned_depth_to_color/image_raw --type sensor_msgs/msg/Image --count 1 --timeout 30
echo "--- one planned grid action on the test terrain layers_bedding+sand (ExecuteScoop, surface from the camera)"
"$scoop" sim reset --split test --name layers_bedding+sand
"$scoop" execute --platform "$platform" --index 5698 --surface-from-camera --timeout 60
kill "$sim" "$controller" 2>/dev/null || true
wait "$sim" "$controller" 2>/dev/null || true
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
