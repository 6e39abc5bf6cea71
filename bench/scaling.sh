#!/usr/bin/env bash
# Issue 18, item 4: how one evaluation (F + grad F + Gauss-Newton over all samples, at the
# deterministic controls, 2 threads) grows with the number of samples, of intervals and of
# degrees of freedom. Writes Markdown to stdout (committed as bench/results/scaling.md):
#
#   bash bench/scaling.sh > bench/results/scaling.md
#
# Every figure is `dmoc bench eval --json` (median of --evals timed evaluations after one
# untimed), at `--level gradient` (F + grad F) and at the default level (+ Gauss-Newton);
# "per S·K" divides by samples x intervals, the unit in which F + grad F should be constant
# (the Gauss-Newton matrix is K·m x K·m: its sum over the samples grows as S·K²). Run on a
# quiet machine: the cpu-wait column says how long the threads waited for a core.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${DMOC:-target/release/dmoc}
[ -x "$bin" ] || cargo build --release --quiet
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

intervals_of() { grep -m1 '^intervals' "$1" | sed 's/[^0-9]*\([0-9]*\).*/\1/'; }

# one table row: label, problem file, extra bench-eval arguments, evals
row() {
  local label=$1 file=$2 args=$3 evals=$4
  local k grad gn
  k=$(intervals_of "$file")
  # shellcheck disable=SC2086
  grad=$(RAYON_NUM_THREADS=2 "$bin" bench eval "$file" $args --evals "$evals" --level gradient --json)
  # shellcheck disable=SC2086
  gn=$(RAYON_NUM_THREADS=2 "$bin" bench eval "$file" $args --evals "$evals" --json)
  python3 - "$label" "$k" "$grad" "$gn" <<'EOF'
import json, sys
label, k = sys.argv[1], int(sys.argv[2])
g, h = json.loads(sys.argv[3]), json.loads(sys.argv[4])
n = g["samples"]
tg, th = g["eval_s"], h["eval_s"]
wait = max(g.get("cpu_wait_share") or 0.0, h.get("cpu_wait_share") or 0.0)
print(f"| {label} | {n} | {k} | {tg * 1e3:.3f} | {tg / (n * k) * 1e9:.0f} | {th * 1e3:.3f} "
      f"| {th / (n * k) * 1e9:.0f} | {h['newton_per_step']:.2f} | {100 * wait:.0f} % |")
EOF
}

header() {
  echo
  echo "| $1 | samples S | intervals K | F + ∇F [ms] | per S·K [ns] | F + ∇F + GN [ms] | per S·K [ns] | Newton it/step | cpu wait |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
}

echo "# Scaling of one evaluation (issue 18, item 4)"
echo
echo "Made by \`bash bench/scaling.sh\` on $(date -u +%Y-%m-%d), $(nproc) cores (shared), 2 threads;"
echo "$("$bin" --version 2>/dev/null || echo dmoc). One evaluation at the deterministic DMOC controls"
echo "(\`dmoc bench eval\`, median): F + ∇F (\`--level gradient\`) and F + ∇F + Gauss–Newton (what a"
echo "front's solve asks for). \"per S·K\" is the time divided by samples × intervals: constant where"
echo "the work is linear. The Gauss–Newton matrix is (K·m) × (K·m), so its sum over the samples grows"
echo "as S·K²·m² and its column grows with K."

echo
echo "## Samples (robot arm, 19 intervals, tensor grid n × n)"
header "grid"
for n in 10 32 100 317; do
  evals=20
  [ "$n" -ge 100 ] && evals=5
  row "$n × $n" problems/two_link.toml "--grid $n" $evals
done

echo
echo "## Intervals (robot arm, 34 × 34 = 1156 samples, t_f fixed)"
header "intervals"
for k in 19 50 100 200 500; do
  sed "s/^intervals = [0-9]*/intervals = $k/" problems/two_link.toml > "$tmp/two_link_$k.toml"
  row "K = $k" "$tmp/two_link_$k.toml" "" 10
done

echo
echo "## Degrees of freedom (each problem's own intervals; about 1000 samples)"
header "system (DOF)"
row "pendulum (1)" problems/pendulum.toml "--grid 1024" 10
row "two_link arm (2)" problems/two_link.toml "--grid 32" 20
row "three_link arm (3)" problems/three_link.toml "--grid 10" 10
row "ur5_arm3, URDF (3)" problems/ur5_arm3_reach.toml "--grid 32" 5
row "ur5, URDF (6)" problems/ur5_reach.toml "--grid 32" 3
row "panda_arm7, URDF (7)" problems/panda_reach.toml "--grid 32" 3
