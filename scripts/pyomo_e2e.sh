#!/usr/bin/env bash
# End-to-end test of the AMPL solver protocol with Pyomo from PyPI: creates .venv (python3 -m
# venv) and installs pyomo when missing, and runs tests/pyomo/roundtrip.py, which solves Pyomo
# models through `dmoc STUB -AMPL` and checks the solution loaded back. It builds nothing: it
# uses $DMOC, by default target/release/dmoc (the binary `cargo test --release` built in
# `make test`, with the same features; `make test-pyomo` builds it first).
# Exits non-zero if anything fails.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
venv="${DMOC_VENV:-$root/.venv}"
if [ ! -x "$venv/bin/python" ]; then
  echo "pyomo-e2e: creating $venv"
  python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import pyomo" 2>/dev/null; then
  echo "pyomo-e2e: installing pyomo from PyPI"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check pyomo
fi
dmoc="${DMOC:-$root/target/release/dmoc}"
if [ ! -x "$dmoc" ]; then
  echo "pyomo-e2e: $dmoc not found; build it first (make build, or make test-pyomo)" >&2
  exit 1
fi
DMOC="$dmoc" "$venv/bin/python" "$root/tests/pyomo/roundtrip.py"
