#!/usr/bin/env bash
# Writes bench/results/robot_arm.md: the output of the main job (`make run`, i.e. `dmoc ocp`
# and `dmoc pareto --out out/robot-arm`). The README's robot-arm numbers come from this file.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --features mpi   # the features of `make run`
bin=./target/release/dmoc
out=bench/results/robot_arm.md
commit="$(git rev-parse --short HEAD)"
git diff --quiet HEAD -- src problems Cargo.toml Cargo.lock || commit="$commit + uncommitted changes"
{
  echo "# Robot arm: deterministic DMOC and the Pareto front"
  echo
  echo "Made by \`bash scripts/robot_arm_results.sh\` (the commands of \`make run\`) at commit"
  echo "$commit on $(date -u +%Y-%m-%d), $(nproc) cores, load average $(cut -d' ' -f1 /proc/loadavg)"
  echo "before the run (the machine is shared: times are indicative)."
  echo
  echo '```'
  echo '$ dmoc ocp'
  "$bin" ocp
  echo
  echo '$ dmoc pareto --out out/robot-arm --force'
  "$bin" pareto --out out/robot-arm --force
  echo '```'
} > "$out.tmp"
mv "$out.tmp" "$out"
echo "wrote $out"
