#!/usr/bin/env bash
# The long fuzz run of #14: the suite's fuzz targets (CDR of every message
# type, MCAP and sqlite3 bag files, metadata.yaml, image and camera
# conversions) with SCOOP_FUZZ_CASES cases each (default 1,000,000), and a
# report of how many inputs each tried and whether any panicked.
#   scripts/fuzz-long.sh [cases] [report]   (default reports/fuzz_long.md)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
cases="${1:-1000000}"
report="${2:-reports/fuzz_long.md}"
log=$(mktemp)
start=$(date +%s)
status=0
SCOOP_FUZZ_CASES="$cases" cargo test --release --locked -p scoop_bag --test fuzz -- --nocapture >"$log" 2>&1 || status=$?
SCOOP_FUZZ_CASES="$cases" cargo test --release --locked -p scoop_ros --test image_fuzz -- --nocapture >>"$log" 2>&1 || status=$?
elapsed=$(( $(date +%s) - start ))
{
  echo "# Long fuzz run"
  echo
  echo "\`scripts/fuzz-long.sh $cases\` at $(git rev-parse --short HEAD), $(date -u +%Y-%m-%d), ${elapsed} s on $(nproc) cores."
  echo "Targets in nodes/bag/src/fuzz.rs (tests: nodes/bag/tests/fuzz.rs, corpus in nodes/bag/tests/corpus/) and nodes/ros/tests/image_fuzz.rs."
  echo
  echo "| target | inputs |"
  echo "|---|---|"
  grep '^fuzz-inputs ' "$log" | awk '{print "| " $2 " | " $3 " |"}'
  echo
  total=$(grep '^fuzz-inputs ' "$log" | awk '{s += $3} END {print s}')
  panics=$(grep -c "panicked" "$log" || true)
  echo "Total: $total inputs; panics: $panics; exit status $status."
} > "$report"
cat "$report"
rm -f "$log"
exit "$status"
