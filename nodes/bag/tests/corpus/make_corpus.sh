#!/usr/bin/env bash
# The fuzz corpus's bag files, written by the independent rosbags package
# (tests/peers/bag_peer.py): one camera frame each, MCAP and sqlite3, and
# their metadata.yaml. Run from the repo root with the peers' venv:
#   nodes/bag/tests/corpus/make_corpus.sh
set -euo pipefail
here=nodes/bag/tests/corpus
py="${SCOOP_PYTHON:-$HOME/.cache/scoop/venv/bin/python}"
tmp=$(mktemp -d)
"$py" tests/peers/bag_peer.py write-camera --out "$tmp/m" --storage mcap --colour rgb8 --depth 16UC1 --frames 1 >/dev/null
"$py" tests/peers/bag_peer.py write-camera --out "$tmp/s" --storage sqlite3 --colour bgr8 --depth 32FC1 --frames 1 >/dev/null
cp "$tmp/m/m.mcap" "$here/camera_rosbags.mcap"
cp "$tmp/m/metadata.yaml" "$here/camera_rosbags_mcap.metadata.yaml"
cp "$tmp/s/s.db3" "$here/camera_rosbags.db3"
cp "$tmp/s/metadata.yaml" "$here/camera_rosbags_sqlite3.metadata.yaml"
rm -rf "$tmp"
