#!/usr/bin/env bash
# The README's run command: installs lavapipe if needed, then runs the demo on
# built-in data.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ensure-lavapipe.sh
cargo run --release --features cli -- demo "$@"
