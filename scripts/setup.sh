#!/usr/bin/env bash
# Installs what a fresh Debian 12 machine lacks to build and test
# translucentvr: a C toolchain, libclang (for the MPI bindings), OpenMPI,
# Vulkan on the CPU (lavapipe, for the GPU renderer's tests), python3 with
# venv (the Python package's tests) and Rust.
# Idempotent: installs only what is missing. Needs root or sudo for apt.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
sudo_=""
[ "$(id -u)" -eq 0 ] || sudo_="sudo"

need=()
command -v cc >/dev/null 2>&1 || need+=(build-essential)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
command -v mpicc >/dev/null 2>&1 || need+=(libopenmpi-dev)
command -v mpirun >/dev/null 2>&1 || need+=(openmpi-bin)
# libclang.so itself: libclang-cpp (which other packages pull in) does not serve bindgen.
compgen -G "/usr/lib/llvm-*/lib/libclang.so" >/dev/null || need+=(libclang-dev clang)
command -v python3 >/dev/null 2>&1 || need+=(python3)
# The Python package's tests make a venv (Debian splits ensurepip out).
if ! command -v python3 >/dev/null 2>&1 || ! python3 -c "import ensurepip, venv" >/dev/null 2>&1; then
    need+=(python3-venv)
fi
# The GPU renderer's tests run on lavapipe, Mesa's Vulkan on the CPU.
compgen -G "/usr/share/vulkan/icd.d/lvp_icd.*.json" >/dev/null || need+=(mesa-vulkan-drivers)
compgen -G "/usr/lib/*/libvulkan.so.1" >/dev/null || need+=(libvulkan1)
if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing ${need[*]}"
    $sudo_ apt-get update -qq
    $sudo_ apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

# Rust: the rustup toolchain if present, else Debian's as a last resort.
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
    echo "setup: installing Debian's cargo and rustc"
    $sudo_ apt-get install -y -qq cargo rustc
fi
cargo --version
