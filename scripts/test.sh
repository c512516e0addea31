#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what it needs
# (scripts/setup.sh), builds in release once (tch's C++ compiles once), then
# runs every test inside a private network namespace (scripts/netns-run), so
# no DDS packet leaves the machine.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --with-jazzy
source scripts/env.sh

# Building fetches crates, so it runs outside the namespace; the tests then
# run offline inside it.
cargo build --release --workspace --all-targets --locked
exec scripts/netns-run cargo test --release --workspace --locked --offline "$@"
