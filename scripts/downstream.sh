#!/usr/bin/env bash
# A new cargo project outside the checkout that depends on dmoc by path, built with plain
# `cargo build --release` (no environment variable, no .cargo/config.toml), runs the code of
# the README's Library section (examples/crane.rs) and must print a front.
#
# It shares this checkout's target folder (CARGO_TARGET_DIR), so the dependencies built for
# the tests are reused; DMOC_DOWNSTREAM_TARGET=fresh builds everything in a new folder (what
# a user's first build does, about 5 minutes on 2 cores). DMOC_DOWNSTREAM_FEATURES (for
# example `mpi`) turns on dmoc's features: `make test` passes the features of its own build, so
# that dmoc itself is not compiled a second time.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/dmoc-downstream.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
if [ "${DMOC_DOWNSTREAM_TARGET:-}" = fresh ]; then
  target="$tmp/target"
else
  target="$root/target"
fi
features=""
for f in ${DMOC_DOWNSTREAM_FEATURES:-}; do features="$features${features:+, }\"$f\""; done
mkdir -p "$tmp/crane/src"
cat > "$tmp/crane/Cargo.toml" <<TOML
[package]
name = "crane"
version = "0.1.0"
edition = "2021"

[dependencies]
dmoc = { path = "$root", features = [$features] }
TOML
# the README's Library section is this file
cp "$root/examples/crane.rs" "$tmp/crane/src/main.rs"
# dmoc's lock file as the starting point (cargo adds the crane package to it), so that the
# dependencies resolve to the versions this checkout was tested with and, with the shared
# target folder, are not compiled again
cp "$root/Cargo.lock" "$tmp/crane/Cargo.lock"
cd "$tmp/crane"
echo "downstream: cargo build --release in $tmp/crane (target $target)"
env -u IPOPT_NO_PKG_CONFIG -u RUSTFLAGS CARGO_TARGET_DIR="$target" cargo build --release
out=$("$target/release/crane")
echo "$out"
grep -q "^DMOC: optimal" <<<"$out" || { echo "downstream: the DMOC solve did not end optimal" >&2; exit 1; }
n=$(grep -c "^J1 = " <<<"$out" || true)
[ "$n" -ge 1 ] || { echo "downstream: no Pareto point printed" >&2; exit 1; }
echo "downstream: built outside the checkout and ran ($n Pareto points)"
