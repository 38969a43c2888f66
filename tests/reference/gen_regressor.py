#!/usr/bin/env python3
# Generator of tests/data/regressor_<model>.json — the joint-torque regressor from Pinocchio.
# The JSON files it writes are generated data: do not edit them by hand; rerun this script
# (`pip install pin numpy`; `python3 tests/reference/gen_regressor.py`) after changing a model.
#
# For every shipped model and 8 seeded random states it records, computed by Pinocchio alone:
#   regressor   computeJointTorqueRegressor(q, qd, qdd): n x 10n, rnea = W phi (gravity, no friction)
#   parameters  per joint, Inertia.toDynamicParameters(): [m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy,
#               Ixz, Iyz, Izz], first moment and inertia about the joint frame's origin
#   tau         rnea(q, qd, qdd)
import json
import os

import numpy as np
import pinocchio as pin

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
MODELS = ["two_link_planar", "two_link_vertical", "ur5", "panda"]
N_STATES = 8


def main():
    for name in MODELS:
        path = os.path.join(ROOT, "models", name + ".urdf")
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
        rng = np.random.default_rng(20261215 + sum(map(ord, name)))
        lo = np.maximum(model.lowerPositionLimit, -np.pi)
        hi = np.minimum(model.upperPositionLimit, np.pi)
        params = [model.inertias[i].toDynamicParameters().tolist() for i in range(1, model.njoints)]
        states = []
        for _ in range(N_STATES):
            q = rng.uniform(lo, hi)
            qd = rng.uniform(-2.0, 2.0, model.nv)
            qdd = rng.uniform(-5.0, 5.0, model.nv)
            w = pin.computeJointTorqueRegressor(model, data, q, qd, qdd)
            tau = pin.rnea(model, data, q, qd, qdd)
            states.append({"q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(),
                           "regressor": np.asarray(w).tolist(), "tau": tau.tolist()})
        out = {
            "generated_by": "tests/reference/gen_regressor.py (Pinocchio %s) - generated data, do not edit" % pin.__version__,
            "model": "models/%s.urdf" % name,
            "parameter_order": ["m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"],
            "parameters": params,
            "states": states,
        }
        dst = os.path.join(ROOT, "tests", "data", "regressor_%s.json" % name)
        with open(dst, "w") as f:
            json.dump(out, f, indent=1)
            f.write("\n")
        print("wrote", dst, len(states), "states")


if __name__ == "__main__":
    main()
