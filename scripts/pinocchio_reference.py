#!/usr/bin/env python3
"""Pinocchio reference numbers for dmoc's URDF systems (tests/urdf_pinocchio.rs).

For every robot in tests/data/urdf/ at 20 random configurations (seeded per robot): the
joint-space mass matrix (`crba`, symmetrized), the generalized gravity torque
(`computeGeneralizedGravity`, gravity (0, 0, -9.81)) and the world position of every link
frame (`framesForwardKinematics`). Mimic joints are read as Pinocchio's mimic joints
(`buildModelFromUrdf(..., mimic=True)`, Pinocchio >= 3.4): no coordinates of their own,
`q_mimic = multiplier * q_leader + offset`.

For the robots with mimic joints the mass matrix is taken from Pinocchio's `rnea` on the
mimic model, column by column (`M e_k = rnea(q, 0, e_k)` with gravity switched off), not from `crba`:
in Pinocchio 4.1.0 `crba` on a mimic model whose mimic joint has movable joints below it
(the wrist of mimic_gripper.urdf) disagrees with its own `rnea` by up to ~5e-2 relative,
while `rnea` agrees with the reduction written out here, `M = G^T M_full G` and
`g = G^T g_full` from the model without mimic joints at `q_full = G q + offset`. The script
stops if `rnea`'s M or the gravity torque differ from the reduction by more than 1e-12, and
records crba's largest difference as `crba_mimic_difference`.
Writes tests/data/urdf/pinocchio_reference.json.

    python3 -m venv /work/venv-pin && /work/venv-pin/bin/pip install pin numpy
    /work/venv-pin/bin/python scripts/pinocchio_reference.py
"""
import json
import os
import sys

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "tests", "data", "urdf")
ROBOTS = [
    "double_pendulum.urdf",
    "ur5_robot.urdf",
    "ur5_arm3.urdf",
    "panda.urdf",
    "panda_arm7.urdf",
    "so101.urdf",
    "finger_edu.urdf",
    "mimic_gripper.urdf",
]
CONFIGS = 20
SEED = 12


def is_prismatic(j):
    short = j.shortname()
    return "Prismatic" in short or short.startswith("JointModelP")


def random_q(model, rng):
    """A configuration and its coordinates (angles for continuous joints)."""
    q = pin.neutral(model)
    coords = []
    for j in model.joints[1:]:
        if j.nq == 0:  # a mimic joint: no coordinate
            continue
        if is_prismatic(j):
            x = rng.uniform(-0.05, 0.05)
            q[j.idx_q] = x
        elif j.nq == 1:
            x = rng.uniform(-np.pi, np.pi)
            q[j.idx_q] = x
        else:  # continuous: (cos, sin)
            x = rng.uniform(-np.pi, np.pi)
            q[j.idx_q] = np.cos(x)
            q[j.idx_q + 1] = np.sin(x)
        coords.append(x)
    return q, coords


def rnea_mass_matrix(model, data, q):
    """M by columns of the inverse dynamics at rest with gravity switched off (M e_k)."""
    z = np.zeros(model.nv)
    gravity = model.gravity.copy()
    model.gravity = pin.Motion.Zero()
    cols = [pin.rnea(model, data, q, z, np.eye(model.nv)[k]) for k in range(model.nv)]
    model.gravity = gravity
    m = np.column_stack(cols)
    return 0.5 * (m + m.T)


def check_mimic_reduction(path, model, data, q):
    """Pinocchio's mimic model (rnea's M, gravity) against G^T M_full G (revolute and
    prismatic joints only); returns (that difference, crba's difference to rnea)."""
    full = pin.buildModelFromUrdf(path)
    fdata = full.createData()
    mimics = {}  # name -> (leader, multiplier, offset) from the mimic model
    for j, name in zip(model.joints[1:], list(model.names)[1:]):
        if j.nq == 0:
            mimics[name] = j
    g = np.zeros((full.nv, model.nv))
    qf = pin.neutral(full)
    for j, name in zip(full.joints[1:], list(full.names)[1:]):
        assert j.nq == 1, "the reduction check handles one-coordinate joints"
        mj = model.joints[model.getJointId(name)]
        if name in mimics:
            a, b = mj.extract().scaling, mj.extract().offset  # idx_q, idx_v: the leader's
            k = mj.idx_v
        else:
            a, b, k = 1.0, 0.0, mj.idx_v
        g[j.idx_v, k] = a
        qf[j.idx_q] = a * q[mj.idx_q] + b
    mf = pin.crba(full, fdata, qf)
    mf = np.triu(mf) + np.triu(mf, 1).T
    gf = pin.computeGeneralizedGravity(full, fdata, qf)
    m = rnea_mass_matrix(model, data, q)
    grav = pin.computeGeneralizedGravity(model, data, q)
    e = max(
        np.abs(g.T @ mf @ g - m).max() / max(1e-12, np.abs(m).max()),
        np.abs(g.T @ gf - grav).max() / max(1e-12, np.abs(grav).max()),
    )
    if e > 1e-12:
        sys.exit(f"{path}: Pinocchio's mimic model differs from G^T M G by {e:e}")
    mc = pin.crba(model, data, q)
    mc = np.triu(mc) + np.triu(mc, 1).T
    return e, np.abs(mc - m).max() / np.abs(m).max()


def main():
    out = {"pinocchio": pin.__version__, "configs": CONFIGS, "robots": {}}
    for index, file in enumerate(ROBOTS):
        rng = np.random.default_rng(SEED + index)
        path = os.path.join(DATA, file)
        model = pin.buildModelFromUrdf(path, mimic=True)
        data = model.createData()
        has_mimic = any(j.nq == 0 for j in model.joints[1:])
        joints = [n for j, n in zip(model.joints[1:], list(model.names)[1:]) if j.nq > 0]
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        rows = []
        worst, crba = 0.0, 0.0
        for _ in range(CONFIGS):
            q, coords = random_q(model, rng)
            if has_mimic:
                e, c = check_mimic_reduction(path, model, data, q)
                worst, crba = max(worst, e), max(crba, c)
                m = rnea_mass_matrix(model, data, q)
            else:
                m = pin.crba(model, data, q)
                m = np.triu(m) + np.triu(m, 1).T
            g = pin.computeGeneralizedGravity(model, data, q)
            pin.framesForwardKinematics(model, data, q)
            frames = {
                name: data.oMf[model.getFrameId(name, pin.FrameType.BODY)].translation.tolist()
                for name in links
            }
            rows.append(
                {"q": coords, "mass_matrix": m.tolist(), "gravity": g.tolist(), "frames": frames}
            )
        out["robots"][file] = {"joints": joints, "samples": rows}
        if has_mimic:
            print(
                f"{file}: rnea's M and g = G^T M G, G^T g to {worst:.1e}; crba differs by {crba:.1e}",
                file=sys.stderr,
            )
            out["robots"][file]["mass_matrix_from"] = "rnea"
            out["robots"][file]["crba_mimic_difference"] = crba
    path = os.path.join(DATA, "pinocchio_reference.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
