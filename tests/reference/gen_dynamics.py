#!/usr/bin/env python3
# Generator of tests/data/dynamics_<model>.json — reference values from Pinocchio.
# The JSON files it writes are generated data: do not edit them by hand; rerun this script
# (`pip install pin numpy`; `python3 tests/reference/gen_dynamics.py`) after changing a model.
#
# For every shipped model and 24 seeded random states (q within the joint limits, qd, qdd,
# an external force + moment on the tool) it records, computed by Pinocchio alone:
#   tau          rnea(q, qd, qdd) - J^T f_ext     (rigid body, with gravity, no friction)
#   mass_matrix  crba(q) (symmetrised)
#   bias         nonLinearEffects(q, qd) = C qd + G
#   gravity      computeGeneralizedGravity(q)
#   tool_position, tool_rotation   pose of the tool frame (row-major rotation)
#   jacobian     getFrameJacobian(tool, LOCAL_WORLD_ALIGNED), rows [v; w]
#   jdot_qdot    classical acceleration of the tool frame at qdd = 0 (LOCAL_WORLD_ALIGNED)
#   friction     damping * qd + friction * sign(qd) from the URDF <dynamics> elements
import json
import os
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
MODELS = {
    "two_link_planar": "tool",
    "two_link_vertical": "tool",
    "ur5": "tool0",
    "panda": "panda_link8",
}
N_STATES = 24


def friction_params(urdf_path, joint_names):
    tree = ET.parse(urdf_path)
    out = {}
    for j in tree.getroot().iter("joint"):
        d = j.find("dynamics")
        out[j.get("name")] = (
            float(d.get("damping", 0.0)) if d is not None else 0.0,
            float(d.get("friction", 0.0)) if d is not None else 0.0,
        )
    return np.array([out[n][0] for n in joint_names]), np.array([out[n][1] for n in joint_names])


def main():
    for name, tool in MODELS.items():
        path = os.path.join(ROOT, "models", name + ".urdf")
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
        fid = model.getFrameId(tool)
        names = [model.names[i] for i in range(1, model.njoints)]
        fv, fs = friction_params(path, names)
        rng = np.random.default_rng(20261214 + sum(map(ord, name)))
        lo = np.maximum(model.lowerPositionLimit, -np.pi)
        hi = np.minimum(model.upperPositionLimit, np.pi)
        states = []
        for k in range(N_STATES):
            q = rng.uniform(lo, hi)
            qd = rng.uniform(-2.0, 2.0, model.nv)
            qdd = rng.uniform(-5.0, 5.0, model.nv)
            if k == 0:  # one state at rest without external force
                qd[:] = 0.0
                qdd[:] = 0.0
            f_ext = rng.uniform(-20.0, 20.0, 6) if k % 2 == 1 else np.zeros(6)
            pin.forwardKinematics(model, data, q, qd, np.zeros(model.nv))
            pin.updateFramePlacements(model, data)
            pin.computeJointJacobians(model, data, q)
            J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            jdot_qdot = np.concatenate([acc.linear, acc.angular])
            pose = data.oMf[fid]
            tau = pin.rnea(model, data, q, qd, qdd) - J.T @ f_ext
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            bias = pin.nonLinearEffects(model, data, q, qd)
            g = pin.computeGeneralizedGravity(model, data, q)
            fr = fv * qd + fs * np.sign(qd)
            states.append({
                "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(),
                "f_ext": f_ext.tolist(),
                "tau": tau.tolist(), "mass_matrix": M.tolist(), "bias": bias.tolist(),
                "gravity": g.tolist(), "friction": fr.tolist(),
                "tool_position": pose.translation.tolist(),
                "tool_rotation": pose.rotation.tolist(),
                "jacobian": J.tolist(), "jdot_qdot": jdot_qdot.tolist(),
            })
        out = {
            "generated_by": "tests/reference/gen_dynamics.py (Pinocchio %s) - generated data, do not edit" % pin.__version__,
            "model": "models/%s.urdf" % name,
            "tool_link": tool,
            "n_dof": model.nv,
            "states": states,
        }
        dst = os.path.join(ROOT, "tests", "data", "dynamics_%s.json" % name)
        with open(dst, "w") as f:
            json.dump(out, f, indent=1)
            f.write("\n")
        print("wrote", dst, len(states), "states")


if __name__ == "__main__":
    main()
