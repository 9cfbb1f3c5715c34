#!/usr/bin/env bash
# The comparison bench on a machine with a real GPU (issue 10), as one prepared
# run: built here, where cargo and the registries are, and run there, where
# neither is.
#
#   bash scripts/real-gpu-bench.sh prepare   # here: build, gather into .gpu-bench/
#   bash scripts/real-gpu-bench.sh run       # there, from the repository's root
#
# `prepare` builds the bench (`cargo bench --features svg --bench compare
# --no-run`) and puts its binary and the Vulkan loader (libvulkan.so.1, for a
# machine that has the driver but no loader) into `.gpu-bench/`, which it adds to
# `.git/info/exclude`; that folder travels with the working tree when it is named
# in the device tool's `carry` (about 9 MB). The drawings are the repository's
# `data/`, which travels anyway.
#
# `run` uses the loader there if the machine has one, else the carried one; finds
# the NVIDIA driver's Vulkan manifest where the device machines keep it
# (/usr/local/nvidia) when the loader's own folders have none; refuses to
# measure a software adapter (llvmpipe) by mistake; and runs the bench with
# WGPU_BACKEND=vulkan, its table to `$OUT/compare.md` and its rows to
# `$OUT/bench/compare.json` ($OUT: the device tool's folder of files that come
# back; `target/real-gpu` where it is unset), `nvidia-smi -L` to `$OUT/gpu.txt`.
# The bench takes about 4.5 minutes on lavapipe on two cores; `run` stops it
# after RUN_SECONDS (default 540) so that a device call's 10 minutes are not
# outrun. `COMPARE_QUICK=1` runs the small workloads only.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dir="$here/.gpu-bench"

prepare() {
    cd "$here"
    command -v cargo >/dev/null || { echo "real-gpu-bench: cargo not found" >&2; exit 1; }
    local json binary
    json="$(cargo bench --features svg --bench compare --no-run --message-format=json)"
    binary="$(printf '%s\n' "$json" | python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "compare" and m.get("executable"):
        print(m["executable"])
' | tail -n 1)"
    [ -n "$binary" ] || { echo "real-gpu-bench: cargo named no bench binary" >&2; exit 1; }
    rm -rf "$dir"
    mkdir -p "$dir/lib"
    cp "$binary" "$dir/compare"
    local loader
    loader="$(ldconfig -p | awk '/libvulkan\.so\.1 .*x86-64/ { print $NF; exit }')"
    if [ -z "$loader" ]; then
        echo "real-gpu-bench: installing the Vulkan loader (libvulkan1)..." >&2
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libvulkan1 >/dev/null
        loader="$(ldconfig -p | awk '/libvulkan\.so\.1 .*x86-64/ { print $NF; exit }')"
    fi
    cp -L "$loader" "$dir/lib/libvulkan.so.1"
    git describe --always --dirty --abbrev=12 >"$dir/commit"
    if [ -d .git ] && ! grep -qxF '/.gpu-bench/' .git/info/exclude 2>/dev/null; then
        mkdir -p .git/info && echo '/.gpu-bench/' >>.git/info/exclude
    fi
    echo "real-gpu-bench: prepared $(du -sh "$dir" | cut -f1) in .gpu-bench/ at $(cat "$dir/commit")"
    echo "real-gpu-bench: on the device, run 'bash scripts/real-gpu-bench.sh run' with carry [\".gpu-bench\"]"
}

run() {
    cd "$here"
    [ -x "$dir/compare" ] || { echo "real-gpu-bench: no .gpu-bench/compare: run 'prepare' here first, and carry .gpu-bench" >&2; exit 1; }
    local out="${OUT:-$here/target/real-gpu}"
    mkdir -p "$out"
    if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1 '; then
        export LD_LIBRARY_PATH="$dir/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    fi
    local manifest=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    if ! ls /usr/share/vulkan/icd.d/nvidia* /etc/vulkan/icd.d/nvidia* >/dev/null 2>&1 \
        && [ -z "${VK_DRIVER_FILES:-}${VK_ICD_FILENAMES:-}" ] && [ -f "$manifest" ]; then
        export VK_DRIVER_FILES="$manifest" VK_ICD_FILENAMES="$manifest"
    fi
    if command -v nvidia-smi >/dev/null; then
        nvidia-smi -L | tee "$out/gpu.txt"
    fi
    export WGPU_BACKEND=vulkan
    export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/casteljau-runtime-$(id -u)}"
    mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
    export CASTELJAU_DATA="$here/data" CARGO_TARGET_DIR="$out"
    echo "real-gpu-bench: bench built at $(cat "$dir/commit" 2>/dev/null || echo '?'), $(nproc) cores"
    # The adapter first: seconds, where a bench on the wrong one takes minutes.
    local adapter
    adapter="$(COMPARE_ADAPTER_ONLY=1 "$dir/compare" 2>"$out/stderr.txt")" || true
    echo "$adapter" | tee "$out/adapter.txt"
    if ! echo "$adapter" | grep -q '^adapter: ' || echo "$adapter" | grep -q '^adapter: none'; then
        cat "$out/stderr.txt" >&2
        echo "real-gpu-bench: no adapter (is the driver's Vulkan manifest found? VK_DRIVER_FILES)" >&2
        exit 4
    fi
    if echo "$adapter" | grep -qiE 'llvmpipe|lavapipe|swiftshader|^driver: Cpu' && [ -z "${ALLOW_SOFTWARE:-}" ]; then
        echo "real-gpu-bench: a software adapter: the GPU's driver was not found (ALLOW_SOFTWARE=1 runs anyway)" >&2
        exit 3
    fi
    local status=0
    timeout "${RUN_SECONDS:-540}" "$dir/compare" >"$out/compare.md" 2>"$out/stderr.txt" || status=$?
    cat "$out/stderr.txt" >&2
    if [ "$status" -ne 0 ]; then
        echo "real-gpu-bench: the bench ended with status $status (124: stopped after ${RUN_SECONDS:-540} s)" >&2
        exit "$status"
    fi
    echo "real-gpu-bench: table in $out/compare.md, rows in $out/bench/compare.json"
}

case "${1:-}" in
    prepare) prepare ;;
    run) run ;;
    *)
        echo "usage: bash scripts/real-gpu-bench.sh prepare|run" >&2
        exit 2
        ;;
esac
