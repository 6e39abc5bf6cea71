#!/usr/bin/env python3
"""Pinocchio timings for `cargo bench --bench urdf` (benches/urdf.rs), which runs this script
as a child process so that both sides are measured in one run, alternating.

    python3 scripts/pinocchio_timing.py ROBOT.urdf

Protocol (one line each way, whitespace-separated numbers):
  in:  `REPS q_1 .. q_n v_1 .. v_n`      (one state; n = model.nv, revolute/prismatic joints)
  out: `T_ALL T_CRBA T_EMPTY`            seconds per call, each the best of 5 batches of REPS
                                         calls: pin.computeAllTerms(model, data, q, v),
                                         pin.crba(model, data, q), and an empty Python call
                                         (the interpreter's share of a call)
The first line out is `ready NV VERSION`. An empty line or end of input ends the script.
"""
import sys
import time

import numpy as np
import pinocchio as pin


def best_of(fn, reps, batches=5):
    best = float("inf")
    for _ in range(batches):
        t = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t) / reps)
    return best


def main():
    model = pin.buildModelFromUrdf(sys.argv[1])
    data = model.createData()
    nv = model.nv
    print(f"ready {nv} {pin.__version__}", flush=True)
    for line in sys.stdin:
        parts = line.split()
        if not parts:
            break
        reps = int(parts[0])
        x = np.array([float(s) for s in parts[1:]])
        q, v = x[:nv].copy(), x[nv : 2 * nv].copy()
        t_all = best_of(lambda: pin.computeAllTerms(model, data, q, v), reps)
        t_crba = best_of(lambda: pin.crba(model, data, q), reps)
        t_empty = best_of(lambda: None, reps)
        print(f"{t_all:.6e} {t_crba:.6e} {t_empty:.6e}", flush=True)


if __name__ == "__main__":
    main()
