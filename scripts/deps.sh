#!/usr/bin/env bash
# Install what dmoc needs on Debian 12 when it is missing (idempotent): the Debian packages
# for Ipopt and a C++ compiler (vendor/ipopt-sys compiles its small C wrapper with the `cc`
# crate; its bindings are committed), OpenMPI for the distributed sweeps (the `mpi` feature:
# its bindings are made by bindgen with libclang, found with pkg-config or mpicc), python3-venv
# for the Pyomo round trip, and a Rust toolchain check.
set -euo pipefail
packages=(coinor-libipopt-dev libclang-dev pkg-config g++ python3-venv libopenmpi-dev openmpi-bin)
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "deps: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "deps: cargo not found; install Rust (https://rustup.rs) and re-run" >&2
  exit 1
fi
# `make test` also runs rustfmt and clippy (both in rustup's default profile). Run the tools
# themselves, not `cargo fmt/clippy --version` (cargo may wait for a build lock), and not just
# `command -v`: rustup installs proxies for both even when the component is missing, and a
# proxy without its component fails when run.
for tool in rustfmt clippy; do
  if ! "${tool/clippy/cargo-clippy}" --version >/dev/null 2>&1; then
    echo "deps: $tool not found; install it with: rustup component add $tool" >&2
    exit 1
  fi
done
