#!/usr/bin/env bash
# The README's test command: installs lavapipe if needed, then runs every test
# (unit, integration, doc tests) in release mode.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ensure-lavapipe.sh
cargo test --release --features cli "$@"
