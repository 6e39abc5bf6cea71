#!/usr/bin/env bash
# Distributed evaluation benchmark (issue 13), one run, written to bench/results/mpi.md:
#  1. the four-parameter arm (problems/two_link_masses.toml) on an 8^4 = 4096-sample tensor
#     grid: one evaluation of F, grad F and the Gauss-Newton matrix with 1 rank x 1 thread,
#     2 ranks x 1 thread and 1 rank x 2 threads (rounds interleaved, best round kept);
#  2. weak scaling: 1024 samples per rank, up to 4 ranks (this machine has 2 cores: more
#     ranks than cores are oversubscribed, shown as such);
#  3. the cost model T = S c / (R t) + lambda log2 R with c and lambda measured here, and its
#     prediction for 64 ranks on the paper's grid in four parameters, 34^4 samples.
# Needs `make build` (the mpi feature) and mpirun.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/dmoc}
OUT=${OUT:-bench/results/mpi.md}
EVALS=${EVALS:-20}
ROUNDS=${ROUNDS:-2}
FILE=problems/two_link_masses.toml
MPIRUN=(mpirun --allow-run-as-root --oversubscribe --bind-to none)
command -v mpirun >/dev/null || { echo "bench/mpi.sh: mpirun not found (scripts/deps.sh)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# one configuration: RANKS THREADS NODES... -> one JSON line appended to $tmp/NAME
run() {
  local name=$1 ranks=$2 threads=$3; shift 3
  local grid=(--nodes "$(IFS=,; echo "$*")")
  if [ "$ranks" = 1 ]; then
    RAYON_NUM_THREADS=$threads "$BIN" bench eval "$FILE" "${grid[@]}" --evals "$EVALS" --json >> "$tmp/$name"
  else
    RAYON_NUM_THREADS=$threads "${MPIRUN[@]}" -n "$ranks" "$BIN" bench eval "$FILE" "${grid[@]}" --evals "$EVALS" --json >> "$tmp/$name"
  fi
}

for r in $(seq "$ROUNDS"); do
  run r1t1 1 1 8 8 8 8
  run r2t1 2 1 8 8 8 8
  run r1t2 1 2 8 8 8 8
done
for r in $(seq "$ROUNDS"); do
  run w1 1 1 4 4 8 8
  run w2 2 1 4 8 8 8
  run w4 4 1 8 8 8 8
done

python3 - "$tmp" "$OUT" "$EVALS" "$ROUNDS" <<'PY'
import json, math, os, sys, platform, subprocess
tmp, out, evals, rounds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
def best(name):
    rows = [json.loads(l) for l in open(os.path.join(tmp, name)) if l.strip()]
    return min(rows, key=lambda r: r["eval_s"])
a, b, c = best("r1t1"), best("r2t1"), best("r1t2")
w = [best(n) for n in ("w1", "w2", "w4")]
cores = os.cpu_count()
S = a["samples"]
cost = a["eval_s"] / S                      # c: s per sample on one thread
lam = b["comm_s"] / math.log2(b["ranks"])   # lambda: s per tree level (measured at R = 2)
def model(S, R, t): return S * cost / (R * t) + lam * math.log2(R) if R > 1 else S * cost / t
S64 = 34 ** 4
L = []
L.append("# Distributed evaluation (MPI): speed-ups, weak scaling, cost model\n")
L.append(f"Made by `bash bench/mpi.sh` (EVALS={evals}, ROUNDS={rounds}: each figure is the best "
         f"round's median of {evals} evaluations) on {platform.node()}, {cores} cores, "
         "OpenMPI 4.1 (`mpirun --bind-to none`), one machine. One evaluation = F, ∇F and the "
         "Gauss–Newton matrix over every sample at the deterministic controls "
         "(`dmoc bench eval`). Communication = wall time on rank 0 beyond the slowest rank's "
         "own sweep (broadcasts, reductions, waiting).\n")
L.append(f"## Four-parameter arm, 8^4 = {S} samples (`{a['problem']}`)\n")
L.append("| configuration | s per evaluation | speed-up vs 1 × 1 | communication per evaluation | share |")
L.append("|---|---|---|---|---|")
for name, r in (("1 rank × 1 thread", a), ("2 ranks × 1 thread", b), ("1 rank × 2 threads", c)):
    L.append(f"| {name} | {r['eval_s']:.4f} | {a['eval_s'] / r['eval_s']:.2f} | "
             f"{r['comm_s'] * 1e3:.3f} ms | {100 * r['comm_s'] / r['eval_s']:.2f} % |")
L.append("")
L.append(f"Target for 2 ranks: speed-up ≥ 1.7; measured {a['eval_s'] / b['eval_s']:.2f}.\n")
L.append("## Weak scaling, 1024 samples per rank, 1 thread per rank\n")
L.append("| ranks | samples | s per evaluation | efficiency T(1)/T(R) | communication | note |")
L.append("|---|---|---|---|---|---|")
for r in w:
    note = "oversubscribed: more ranks than cores" if r["ranks"] > cores else ""
    L.append(f"| {r['ranks']} | {r['samples']} | {r['eval_s']:.4f} | {w[0]['eval_s'] / r['eval_s']:.2f} | "
             f"{r['comm_s'] * 1e3:.3f} ms | {note} |")
L.append("")
L.append("## Cost model\n")
L.append("`T(S, R, t) = S · c / (R · t) + λ · log2 R` (S samples, R ranks, t threads per rank).\n")
L.append(f"- c = {cost * 1e6:.2f} µs per sample and thread (1 × 1 above: {a['eval_s']:.4f} s / {S}).")
L.append(f"- λ = {lam * 1e3:.3f} ms per level of the reduction tree (the communication at 2 ranks; "
         "shared memory on one machine: between machines add the network's latency per level and "
         "the node sums, about 8 · (1 + n_u + n_u²) bytes per tree node).")
L.append(f"- check: the model gives {model(S, 2, 1):.4f} s for 2 × 1 (measured {b['eval_s']:.4f} s) "
         f"and {model(w[1]['samples'], 2, 1):.4f} s for the weak-scaling 2-rank case (measured {w[1]['eval_s']:.4f} s).")
L.append(f"- prediction, 64 ranks × 1 thread on 34^4 = {S64} samples: "
         f"{S64 * cost / 64:.3f} s of sweep + {lam * 6 * 1e3:.2f} ms of reduction = **{model(S64, 64, 1):.3f} s** "
         f"per evaluation (one process: {S64 * cost:.1f} s).")
open(out, "w").write("\n".join(L) + "\n")
print("\n".join(L))
PY
