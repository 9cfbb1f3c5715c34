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
# the NVIDIA driver's Vulkan manifest under /usr/local/nvidia (where the device
# machines keep the driver) when the loader's own folders have none; checks the
# adapter first (`COMPARE_ADAPTER_ONLY`, at most 60 s) and refuses a software
# one (llvmpipe: it would measure lavapipe again; ALLOW_SOFTWARE=1 runs anyway);
# then runs the bench with WGPU_BACKEND=vulkan. Into `$OUT` (the device tool's
# folder of files that come back; `target/real-gpu` where it is unset): the
# table `compare.md`, the rows `bench/compare.json` (rewritten after each
# workload, `"complete": false` until the end, so a run stopped early keeps what
# it measured), `adapter.txt`, `stderr.txt` and `nvidia-smi -L` as `gpu.txt`.
# The bench takes about 4.5 minutes on lavapipe on two cores; `run` stops it
# after RUN_SECONDS (default 500), inside a device call's 10 minutes.
# `COMPARE_QUICK=1` runs the small workloads only.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dir="$here/.gpu-bench"

prepare() {
    cd "$here"
    for tool in cargo python3 ldconfig; do
        command -v "$tool" >/dev/null || { echo "real-gpu-bench: $tool not found" >&2; exit 1; }
    done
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
    local loader
    loader="$(system_loader)"
    if [ -z "$loader" ]; then
        echo "real-gpu-bench: installing the Vulkan loader (libvulkan1)..." >&2
        apt-get update -qq || { echo "real-gpu-bench: apt-get update failed" >&2; exit 1; }
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libvulkan1 >/dev/null
        loader="$(system_loader)"
        [ -n "$loader" ] || { echo "real-gpu-bench: no libvulkan.so.1 after installing libvulkan1" >&2; exit 1; }
    fi
    # Gathered in a folder of its own, then moved into place: a failed prepare
    # leaves no half-made .gpu-bench/ that run would take.
    staging="$(mktemp -d)"
    trap 'rm -rf "${staging:-}"' EXIT
    chmod 755 "$staging"
    mkdir -p "$staging/lib"
    cp "$binary" "$staging/compare"
    cp -L "$loader" "$staging/lib/libvulkan.so.1"
    git describe --always --dirty --abbrev=12 >"$staging/commit"
    ldd --version 2>&1 | awk 'NR == 1' >"$staging/glibc"
    rm -rf "$dir"
    mv "$staging" "$dir"
    staging=""
    if [ -d .git ] && ! grep -qxF '/.gpu-bench/' .git/info/exclude 2>/dev/null; then
        mkdir -p .git/info && echo '/.gpu-bench/' >>.git/info/exclude
    fi
    echo "real-gpu-bench: prepared $(du -sh "$dir" | cut -f1) in .gpu-bench/ at $(cat "$dir/commit")"
    echo "real-gpu-bench: on the device, run 'bash scripts/real-gpu-bench.sh run' with carry [\".gpu-bench\"]"
}

# The x86-64 libvulkan.so.1 the dynamic linker knows of, or nothing (the whole
# listing read, so no pipe is cut short under pipefail).
system_loader() {
    ldconfig -p 2>/dev/null | awk '/libvulkan\.so\.1 .*x86-64/ { p = $NF } END { print p }'
}

run() {
    cd "$here"
    [ -x "$dir/compare" ] || { echo "real-gpu-bench: no .gpu-bench/compare: run 'prepare' here first, and carry .gpu-bench" >&2; exit 1; }
    local out="${OUT:-$here/target/real-gpu}"
    mkdir -p "$out"
    echo "real-gpu-bench: bench built at $(cat "$dir/commit" 2>/dev/null || echo '?') ($(cat "$dir/glibc" 2>/dev/null || echo 'glibc ?')), $(nproc) cores here"
    case "$(cat "$dir/commit" 2>/dev/null)" in
        *-dirty) echo "real-gpu-bench: warning: built from a tree with uncommitted changes" >&2 ;;
    esac
    if [ -z "$(system_loader)" ]; then
        export LD_LIBRARY_PATH="$dir/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    fi
    # The NVIDIA driver's Vulkan manifest, where the loader's own folders have
    # none (the device machines keep the driver under /usr/local/nvidia); its
    # library is named without a folder, so that folder goes on the search path.
    if [ -z "${VK_DRIVER_FILES:-}${VK_ICD_FILENAMES:-}" ] \
        && ! compgen -G '/usr/share/vulkan/icd.d/nvidia*' >/dev/null \
        && ! compgen -G '/etc/vulkan/icd.d/nvidia*' >/dev/null \
        && [ -d /usr/local/nvidia ]; then
        local manifest
        manifest="$(find /usr/local/nvidia -name 'nvidia_icd*.json' 2>/dev/null | sort | head -n 1 || true)"
        if [ -n "$manifest" ]; then
            export VK_DRIVER_FILES="$manifest" VK_ICD_FILENAMES="$manifest"
            echo "real-gpu-bench: Vulkan driver manifest $manifest"
        fi
        for lib in /usr/local/nvidia/lib64 /usr/local/nvidia/lib; do
            if [ -d "$lib" ]; then
                export LD_LIBRARY_PATH="$lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
            fi
        done
    fi
    if command -v nvidia-smi >/dev/null; then
        nvidia-smi -L >"$out/gpu.txt" 2>&1 || true
        cat "$out/gpu.txt"
    fi
    export WGPU_BACKEND=vulkan
    export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/casteljau-runtime-$(id -u)}"
    mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
    export CASTELJAU_DATA="$here/data" CARGO_TARGET_DIR="$out"
    # The adapter first: seconds, where a bench on the wrong one takes minutes.
    local adapter
    adapter="$(COMPARE_ADAPTER_ONLY=1 timeout 60 "$dir/compare" 2>"$out/stderr.txt")" || true
    printf '%s\n' "$adapter" >"$out/adapter.txt"
    cat "$out/adapter.txt"
    if ! grep -q '^adapter: ' <<<"$adapter" || grep -q '^adapter: none' <<<"$adapter"; then
        cat "$out/stderr.txt" >&2
        echo "real-gpu-bench: no adapter (is the driver's Vulkan manifest found? VK_DRIVER_FILES)" >&2
        exit 4
    fi
    if grep -qiE 'llvmpipe|lavapipe|swiftshader|^driver: Cpu' <<<"$adapter" && [ -z "${ALLOW_SOFTWARE:-}" ]; then
        echo "real-gpu-bench: a software adapter: the GPU's driver was not found (ALLOW_SOFTWARE=1 runs anyway)" >&2
        exit 3
    fi
    local status=0
    timeout "${RUN_SECONDS:-500}" "$dir/compare" >"$out/compare.md" 2>"$out/stderr.txt" || status=$?
    cat "$out/stderr.txt" >&2
    if [ "$status" -ne 0 ]; then
        echo "real-gpu-bench: the bench ended with status $status (124: stopped after ${RUN_SECONDS:-500} s; the rows so far are in $out/bench/compare.json)" >&2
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
