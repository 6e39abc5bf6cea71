#!/usr/bin/env python3
"""Pinocchio reference numbers for dmoc's URDF systems (tests/urdf_pinocchio.rs).

For every robot in tests/data/urdf/ at 20 random configurations (seeded): the joint-space
mass matrix (`crba`, symmetrized), the generalized gravity torque (`computeGeneralizedGravity`,
gravity (0, 0, -9.81)) and the world position of every link frame (`framesForwardKinematics`).
Writes tests/data/urdf/pinocchio_reference.json.

    python3 -m venv /tmp/pin && /tmp/pin/bin/pip install pin numpy
    /tmp/pin/bin/python scripts/pinocchio_reference.py
"""
import json
import os
import sys

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "tests", "data", "urdf")
ROBOTS = ["double_pendulum.urdf", "ur5_robot.urdf", "ur5_arm3.urdf", "panda.urdf", "panda_arm7.urdf"]
CONFIGS = 20


def main():
    rng = np.random.default_rng(12)
    out = {"pinocchio": pin.__version__, "configs": CONFIGS, "robots": {}}
    for file in ROBOTS:
        model = pin.buildModelFromUrdf(os.path.join(DATA, file))
        data = model.createData()
        joints = list(model.names)[1:]
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        rows = []
        for _ in range(CONFIGS):
            q = pin.neutral(model)
            coords = []
            for j in model.joints[1:]:
                short = j.shortname()
                if "Prismatic" in short or short.startswith("JointModelP"):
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
    path = os.path.join(DATA, "pinocchio_reference.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
