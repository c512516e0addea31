#!/usr/bin/env bash
# The Foxglove view must not slow the loop (#15): decision latency (frame
# to chosen action, per attempt) with the view off and on, alternating, in
# process and over DDS, into reports/bench_view.md.
#   scripts/bench-view.sh [rounds]   (default 3; ~4 min a round)
# In process: `scoop bench loop` (30 attempts on five terrains) off; on
# (server + MCAP, nobody watching); on with a Foxglove client subscribed to
# every channel (tests/peers/foxglove_peer.py). Over DDS: the six nodes
# (launch_scripts/suite.sh), the same terrain reset before each episode of
# 5 attempts, without and with `scoop view` (server + MCAP) beside them;
# decisions from the planner's log. Inside a private network namespace.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
if [ "${SCOOP_PRIVATE_NETNS:-}" != 1 ]; then exec scripts/netns-run "$0" "$@"; fi
rounds="${1:-3}"
report=reports/bench_view.md
out=out/bench_view
rm -rf "$out"
mkdir -p "$out"
scoop="$SCOOP_BIN/scoop"
py="$SCOOP_PYTHON"

wait_for_url() {
  local log="$1" url=""
  for _ in $(seq 600); do
    url=$(grep -m1 -o 'ws://[^ ]*' "$log" 2>/dev/null || true)
    [ -n "$url" ] && { echo "$url"; return; }
    sleep 0.1
  done
  echo "no view address in $log" >&2
  return 1
}

for r in $(seq "$rounds"); do
  echo "--- round $r in process"
  "$scoop" bench loop --out "$out/inproc_off_$r.md" >/dev/null 2>&1
  "$scoop" bench loop --view --view-port 0 --view-mcap "$out/mcap_$r" --out "$out/inproc_on_$r.md" >/dev/null 2>&1
  "$scoop" bench loop --view --view-port 0 --view-wait 60 --out "$out/inproc_client_$r.md" >"$out/client_$r.log" 2>&1 &
  bench=$!
  "$py" tests/peers/foxglove_peer.py listen --url "$(wait_for_url "$out/client_$r.log")" --seconds 900 >"$out/client_$r.json" &
  client=$!
  wait "$bench"
  wait "$client"
done

echo "--- over DDS"
source launch_scripts/suite.sh
suite_out="$out/suite"
trap suite_stop EXIT
suite_start
"$scoop" echo /camera/color/camera_info --type sensor_msgs/msg/CameraInfo --count 1 --timeout 30 >/dev/null
for r in $(seq "$rounds"); do
  for mode in off on; do
    viewer=
    if [ "$mode" = on ]; then
      "$scoop" view --port 0 --mcap-dir "$out/dds_mcap" >"$out/dds_view_$r.log" 2>&1 &
      viewer=$!
      wait_for_url "$out/dds_view_$r.log" >/dev/null
      sleep 1
    fi
    "$scoop" sim reset --split test --name layers_bedding+sand >/dev/null
    "$scoop" episode --episode-id "bench-$mode-$r" --threshold 1e9 --max-attempts 5 >/dev/null 2>&1 || true
    if [ -n "$viewer" ]; then kill -TERM "$viewer"; wait "$viewer" || true; fi
  done
done
suite_stop
trap - EXIT

"$py" - "$out" "$rounds" "$report" "$(git rev-parse --short HEAD)" <<'PY'
import json, re, statistics, sys
out, rounds, report, rev = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]

def bench_rows(path):
    rows = {}
    for line in open(path):
        m = re.match(r"\| (first on a terrain|later|all) \| (\d+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|", line)
        if m:
            rows[m.group(1)] = [float(v) for v in m.groups()[2:]]
    dropped = re.search(r"Foxglove view: on \((\d+) updates dropped\)", open(path).read())
    return rows, (int(dropped.group(1)) if dropped else None)

lines = ["# The Foxglove view and the loop's decision latency", "",
         f"`scripts/bench-view.sh {rounds}` at {rev}: decision latency (frame to chosen action: capture + predict + plan) with the view off and on, alternating, on this {__import__('os').cpu_count()}-core machine. The view's work runs on a thread scheduled only on idle CPU time (SCHED_IDLE), in process it is handed the observation after the decision, and `scoop view` follows only the latched per-observation topics and /tf.", "",
         "## In process (`scoop bench loop`: 30 attempts, five terrains; medians of the later attempts, ms)", "",
         "| round | view | capture | predict | plan | decision | dropped |", "|---|---|---|---|---|---|---|"]
med = {"off": [], "on": [], "client": []}
for r in range(1, rounds + 1):
    for mode, name in [("off", "off"), ("on", "on: server + MCAP"), ("client", "on: a client subscribed to all")]:
        rows, dropped = bench_rows(f"{out}/inproc_{mode}_{r}.md")
        later = rows["later"]
        med[mode].append(later[4])
        lines.append(f"| {r} | {name} | {later[1]:.1f} | {later[2]:.1f} | {later[3]:.1f} | {later[4]:.1f} | {'-' if dropped is None else dropped} |")
lines += ["", "Median over rounds of the later attempts' median decision: " + ", ".join(
    f"{k} {statistics.median(v):.1f} ms" for k, v in med.items()) + ".", ""]
for r in range(1, rounds + 1):
    try:
        got = [json.loads(l) for l in open(f"{out}/client_{r}.json")]
        received = next(g["received"] for g in got if "received" in g)
        lines.append(f"Round {r}'s client received {sum(received.values())} messages on {len(received)} channels.")
    except Exception as e:
        lines.append(f"Round {r}'s client: {e}")
lines += ["", "## Over DDS (six nodes, layers_bedding+sand, 5 attempts an episode; the planner's log, ms)", "",
          "| episode | view | decisions (ms) | median |", "|---|---|---|---|"]
log = open(f"{out}/suite/logs/scoop_planner.log").read()
dds = {"off": [], "on": []}
for block in re.split(r'(?=episode "bench-)', log):
    m = re.match(r'episode "bench-(off|on)-(\d+)"', block)
    if not m:
        continue
    d = [float(x) for x in re.findall(r"decided in (\d+) ms from the frame", block)]
    if d:
        dds[m.group(1)] += d
        lines.append(f"| bench-{m.group(1)}-{m.group(2)} | {m.group(1)} | {', '.join(f'{x:.0f}' for x in d)} | {statistics.median(d):.0f} |")
lines += ["", "All attempts: " + ", ".join(f"view {k}: median {statistics.median(v):.0f} ms over {len(v)}" for k, v in dds.items() if v) + ".", ""]
open(report, "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
