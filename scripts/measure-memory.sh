#!/usr/bin/env bash
# The bounded-memory measurement: generates a SIZE MB JSON input (default 500) of
# random cubics, tessellates it to --format bin on each backend under
# /usr/bin/time -v (apt-get install time), and a 50 MB one to JSON for the JSON
# writer's throughput (the `write` phase of --stats).
#
# usage: bash scripts/measure-memory.sh [SIZE_MB] [BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ensure-lavapipe.sh
size=${1:-500}
binary=${2:-target/release/casteljau}
[ -x "$binary" ] || cargo build --release --features cli
work=${TMPDIR:-/tmp}/casteljau-memory
mkdir -p "$work"
[ -s "$work/in-$size.json" ] || python3 scripts/large-json.py "$size" > "$work/in-$size.json"
[ -s "$work/in-50.json" ] || python3 scripts/large-json.py 50 > "$work/in-50.json"
for backend in cpu gpu; do
    echo "== $size MB JSON -> bin, --backend $backend"
    /usr/bin/time -v "$binary" tessellate "$work/in-$size.json" --backend "$backend" \
        --format bin -o "$work/out.bin" --stats 2>&1 |
        grep -E "^(segments|time|peak)|Elapsed|Maximum resident"
done
for backend in cpu gpu; do
    echo "== 50 MB JSON -> JSON, --backend $backend"
    "$binary" tessellate "$work/in-50.json" --backend "$backend" -o "$work/out.json" \
        --stats 2>&1 | grep -E "^time"
    echo "output: $(stat -c %s "$work/out.json") bytes"
done
rm -f "$work/out.bin" "$work/out.json"
