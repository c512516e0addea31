#!/usr/bin/env bash
# The main job:
#   1. validates config/scoop.yaml and prints the 11,520-action grid,
#   2. starts a node publishing the grid (latched) on /scoop/action_grid and
#      receives it with `scoop echo` as a separate process over DDS, inside
#      a private network namespace, as a ROS 2 user would with
#      `ros2 topic echo`,
#   3. starts the node suite, one process per node (launch_scripts/suite.sh:
#      simulator as camera + arm, controller, perception, model with the
#      shipped kCMD checkpoint, volume, planner), records the empty scoop,
#      resets the simulator to an out-of-distribution test terrain and runs
#      one adaptive episode through RunEpisode (`scoop episode`), printing
#      every attempt and the per-attempt table; score maps per attempt as
#      PNG and a summary in out/demo/,
#   4. renders the simulator gallery (reports/gallery/*.png),
#   5. collects a small simulated test set with the paper's protocol
#      (data/demo: only scoops the arm can plan) and prints its volume
#      statistics (reports/demo_dataset/),
#   6. generates the full simulated dataset if data/sim is missing (the
#      paper's protocol: ~4 min on 2 cores, the arm's planner checks ~33,000
#      drawn scoops to keep 6,800),
#      trains SL and kCMD (seed 0, ~1.5 min on 2 cores) unless models/ has
#      them, and runs the paper's simulated deployment with both
#      (reports/demo_eval/).
# Step 3 records the episode to an MCAP bag in out/demo/bags/ (--no-bag: not)
# and its Foxglove view (`scoop view`) to out/demo/episodes/<id>/view.mcap.
# --view also serves that view live on ws://localhost:8765 (config/view.yaml)
# for Foxglove (layout: docs/foxglove_layout.json); a viewer outside the
# private namespace cannot reach in, so --view runs on this machine's
# network as --host-network does.
# --platform owlat runs step 3 with the Barrett WAM on the OWLAT terrain.
# Pass --host-network to run steps 2-3 on this machine's network instead, so
# ROS 2 tools elsewhere can see the topics (respects ROS_DOMAIN_ID and
# ROS_LOCALHOST_ONLY / ROS_AUTOMATIC_DISCOVERY_RANGE).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cargo build --release --locked -p scoop_cli -p scoop_controller -p scoop_sim_node \
  -p scoop_perception -p scoop_model -p scoop_planner --bins

# --platform owlat: the same episode with the WAM on an OWLAT terrain.
demo_split=test
demo_terrain=layers_bedding+sand
demo_threshold=100
for arg in "$@"; do
  if [ "$arg" = owlat ]; then demo_split=owlat; demo_terrain=single_regolith+comet; demo_threshold=30; fi
done

host_network=0
view=0
for arg in "$@"; do
  [ "$arg" = --host-network ] && host_network=1
  if [ "$arg" = --view ]; then view=1; host_network=1; fi
done
# --no-bag: do not record the episode.
record_bag=1
for arg in "$@"; do [ "$arg" = --no-bag ] && record_bag=0; done
if [ "$host_network" != 1 ] && [ "${SCOOP_PRIVATE_NETNS:-}" != 1 ]; then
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

echo "--- the node suite: simulator (UR5e + RealSense), controller, perception, model (kCMD), volume, planner"
source launch_scripts/suite.sh
suite_parse "$@"
suite_out=out/demo
trap suite_stop EXIT
suite_start
"$scoop" echo /camera/color/camera_info --type sensor_msgs/msg/CameraInfo --count 1 --timeout 30 | head -3
echo "--- an adaptive episode on the out-of-distribution $demo_split terrain $demo_terrain (kCMD, UCB gamma 2, B = $demo_threshold cm^3)"
"$scoop" sim reset --split "$demo_split" --name "$demo_terrain"
episode_id="demo-$(date +%s)"
# The episode recorded to an MCAP bag (rosbag2 layout; ros2 bag play,
# Foxglove and `scoop dataset from-bag` read it), every topic but the raw
# camera streams and the patch batches (~15 MB/s together): the tray maps
# on /scoop/tray_map/* are what the patches were cropped from.
recorder=
if [ "$record_bag" = 1 ]; then
  bag_dir="$suite_out/bags/$episode_id"
  mkdir -p "$suite_out/bags"
  "$scoop" bag record -o "$bag_dir" \
    --exclude /camera/color/image_raw,/camera/aligned_depth_to_color/image_raw,/scoop/patches &
  recorder=$!
  suite_pids+=("$recorder")
  sleep 2
fi
# The episode's Foxglove view: recorded next to its summary, live with --view.
view_args=(--mcap-dir "$suite_out/episodes")
[ "$view" = 1 ] || view_args+=(--no-server)
"$scoop" view "${view_args[@]}" >"$suite_out/logs/view.log" 2>&1 &
viewer=$!
suite_pids+=("$viewer")
if [ "$view" = 1 ]; then
  sleep 1
  echo "--- Foxglove: open a Foxglove WebSocket connection to $(grep -m1 -o 'ws://[^ ]*' "$suite_out/logs/view.log" || echo ws://127.0.0.1:8765)"
  echo "    and import docs/foxglove_layout.json; the episode starts in 20 s"
  sleep 20
fi
if "$scoop" episode --episode-id "$episode_id" --threshold "$demo_threshold" --max-attempts 10 \
    --summary "$suite_out/summary.md"; then
  echo "--- the episode reached B"
else
  echo "--- the episode ended without reaching B (see $suite_out/summary.md)"
fi
if [ -n "$recorder" ]; then
  sleep 1
  kill -TERM "$recorder" 2>/dev/null || true
  wait "$recorder" || true
  suite_forget "$recorder"
  echo "--- the episode's bag ($bag_dir):"
  "$scoop" bag info "$bag_dir" | head -8
fi
kill -TERM "$viewer" 2>/dev/null || true
wait "$viewer" || true
suite_forget "$viewer"
echo "--- the episode's Foxglove view: $suite_out/episodes/$episode_id/view.mcap (open it in Foxglove with docs/foxglove_layout.json)"
echo "--- score maps per attempt: $suite_out/episodes/*/score_map_*.png; node logs: $suite_out/logs"
suite_stop
trap - EXIT

echo "--- simulator gallery"
"$scoop" sim gallery --out reports/gallery
echo "--- a small simulated test set (16 terrains x 10 scoops) and its statistics"
"$scoop" dataset generate --splits test --scoops 10 --out data/demo
"$scoop" dataset stats --data data/demo --out reports/demo_dataset | grep -E '^\|( group|---| test/)'
echo "--- kCMD vs SL: simulated deployment on the 15 scoopable test terrains (seed 0)"
[ -f data/sim/manifest.json ] || "$scoop" dataset generate --out data/sim --seed 0
if ! grep -q '"planned_by"' data/sim/manifest.json; then
  echo "note: data/sim was collected on every drawn scoop (--collection every-draw, the protocol before 2026-12-25);"
  echo "      the figures below are that protocol's. Move data/sim and models/ aside to collect the planned one."
fi
"$scoop" eval deployment --data data/sim --models models --methods sl,kcmd --seeds 0 --train-missing --out reports/demo_eval | sed -n '1,12p'
echo "--- demo finished: images in reports/gallery, datasets in data/, models in models/, reports in reports/demo_dataset and reports/demo_eval"
