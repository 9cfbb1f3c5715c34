#!/usr/bin/env bash
# Installs Mesa's lavapipe (software Vulkan) when it is missing, and checks that a
# Rust toolchain is there. Sourced by the other scripts; safe to run twice.
set -euo pipefail

if ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1; then
    echo "casteljau: installing lavapipe (mesa-vulkan-drivers)..." >&2
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq mesa-vulkan-drivers >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
    echo "casteljau: cargo not found; install Rust (https://rustup.rs), then run this again" >&2
    exit 1
fi

# Vulkan only: the GL backend would list llvmpipe a second time.
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}"
# Mesa warns when this is unset.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/casteljau-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
