#!/usr/bin/env python3
# Generator of tests/data/toppra_reference.json: time-optimal path parameterisations computed by
# toppra (TOPPRA, reachability analysis), used as reference values for pathvel's planners.
# The JSON file it writes is generated data: do not edit it by hand; rerun this script
# (`pip install toppra pin scipy numpy`; `python3 tests/reference/gen_toppra.py`).
#
# Every case is a joint-space path q(s), s in [0, 1], given by
#   scipy.interpolate.CubicSpline(knots, waypoints, bc_type="not-a-knot")
# (toppra.SplineInterpolator wraps exactly that), with symmetric joint torque limits
# |tau_j| <= torque_limit[j], optionally symmetric joint velocity limits, rest to rest
# (sd(0) = sd(1) = 0). The dynamics are Pinocchio's RNEA on the URDF named in the case, with
# Pinocchio's default gravity (0, 0, -9.81) m/s^2 in the URDF root frame and no friction (all
# friction/damping entries of these URDFs are zero). Everything needed to rebuild the problem is
# in the JSON: model, knots, waypoints (full double precision), bc, limits, sd_start/sd_end.
#
# For N in GRID_SIZES the grid is numpy.linspace(0, 1, N + 1) and toppra's TOPPRA algorithm
# (seidel solver wrapper) returns the path velocity sd_k at each gridpoint. We record
#   durations[N]                   T = sum_k 2 (s_{k+1} - s_k) / (sd_k + sd_{k+1})
#                                  (exact duration for piecewise-constant sdd on each interval)
#   toppra_trajectory_duration[N]  duration of toppra's own trajectory (ParametrizeConstAccel)
#   durations_collocation[N]       the same T with toppra's Collocation discretisation
# The main scheme is toppra's Interpolation discretisation (each interval's constraints are also
# imposed at its end point). converged_duration is the N = 4000 value;
# richardson_extrapolated_duration = 2 T(4000) - T(2000) assumes first-order convergence in 1/N.
import importlib.metadata
import json
import os
import sys

import numpy as np
import pinocchio as pin
import scipy
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint
from toppra.parametrizer import ParametrizeConstAccel

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
GRID_SIZES = [250, 500, 1000, 2000, 4000]
PROFILE_N = 1000
CONVERGED_N = 4000


def two_link_planar_waypoints():
    """IK of 7 equally spaced points on the tool line x = 1.2 m, y in [-0.2, 0.2] m, l1 = l2 = 1."""
    l1 = l2 = 1.0
    x = 1.2
    ys = np.linspace(-0.2, 0.2, 7)
    c2 = (x ** 2 + ys ** 2 - l1 ** 2 - l2 ** 2) / (2.0 * l1 * l2)
    q2 = -np.arccos(c2)
    q1 = np.arctan2(ys, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.column_stack([q1, q2])


CASES = [
    {
        "name": "two_link_planar",
        "model": "models/two_link_planar.urdf",
        "knots": np.linspace(0.0, 1.0, 7),
        "waypoints": two_link_planar_waypoints(),
        "velocity_scale": None,
        "description": "IK (q2 = -arccos(c2), q1 = atan2(y, x) - atan2(l2 sin q2, l1 + l2 cos q2)) of "
                       "7 points x = 1.2 m, y = linspace(-0.2, 0.2, 7) m, l1 = l2 = 1 m; torque limits only",
    },
    {
        "name": "two_link_vertical",
        "model": "models/two_link_vertical.urdf",
        "knots": np.linspace(0.0, 1.0, 5),
        "waypoints": np.array([
            [-1.2, 1.0],
            [-0.7, 1.6],
            [-0.1, 0.9],
            [0.3, 0.2],
            [0.4, 0.6],
        ]),
        "velocity_scale": None,
        "description": "vertical plane, gravity-loaded; hand-picked bends; torque limits only",
    },
    {
        "name": "ur5",
        "model": "models/ur5.urdf",
        "knots": np.linspace(0.0, 1.0, 6),
        "waypoints": np.array([
            [0.0, -1.5, 1.5, -1.5, -1.57, 0.0],
            [0.3, -1.7, 1.8, -1.2, -1.3, 0.3],
            [0.6, -1.3, 1.6, -1.6, -1.1, 0.1],
            [0.8, -1.0, 1.1, -2.2, -1.4, 0.5],
            [1.0, -0.7, 0.8, -1.8, -0.9, 0.9],
            [1.2, -0.8, 0.9, -2.0, -1.0, 0.8],
        ]),
        "velocity_scale": None,
        "description": "hand-picked spread configurations; torque limits only",
    },
]
CASES.append(dict(CASES[2], name="ur5_velocity", velocity_scale=0.5,
                  description="same path as ur5; torque limits plus joint velocity limits = "
                              "0.5 x URDF <limit velocity> (pi rad/s)"))


class Problem:
    def __init__(self, case):
        self.case = case
        self.model = pin.buildModelFromUrdf(os.path.join(ROOT, case["model"]))
        self.data = self.model.createData()
        self.knots = np.asarray(case["knots"], dtype=float)
        self.waypoints = np.asarray(case["waypoints"], dtype=float)
        assert self.waypoints.shape == (len(self.knots), self.model.nv)
        self.path = ta.SplineInterpolator(self.knots, self.waypoints, bc_type="not-a-knot")
        self.tau_lim = np.array(self.model.effortLimit, dtype=float)
        if case["velocity_scale"] is None:
            self.vel_lim = None
        else:
            self.vel_lim = case["velocity_scale"] * np.array(self.model.velocityLimit, dtype=float)

    def inv_dyn(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                        np.asarray(qdd, dtype=float)).copy()

    def constraints(self, scheme):
        tl = self.tau_lim
        cs = [constraint.JointTorqueConstraint(self.inv_dyn, np.column_stack([-tl, tl]),
                                               np.zeros(self.model.nv), discretization_scheme=scheme)]
        if self.vel_lim is not None:
            vl = self.vel_lim
            cs.append(constraint.JointVelocityConstraint(np.column_stack([-vl, vl])))
        return cs

    def solve(self, n, scheme):
        gp = np.linspace(0.0, 1.0, n + 1)
        inst = algo.TOPPRA(self.constraints(scheme), self.path, gridpoints=gp, solver_wrapper="seidel",
                           parametrizer="ParametrizeConstAccel")
        traj = inst.compute_trajectory(0.0, 0.0)
        pd = inst.problem_data
        if traj is None or pd.sd_vec is None or np.any(np.isnan(pd.sd_vec)):
            return None
        sd = np.asarray(pd.sd_vec, dtype=float)
        t = float(np.sum(2.0 * np.diff(gp) / (sd[:-1] + sd[1:])))
        return {"gp": gp, "sd": sd, "T": t, "T_toppra": float(traj.duration)}

    def gravity_ratio(self, n=2001):
        """max_j |g_j(q(s))| / tau_lim_j over a dense sampling of the path."""
        qs = self.path(np.linspace(0.0, 1.0, n))
        g = np.array([pin.computeGeneralizedGravity(self.model, self.data, q) for q in qs])
        return np.max(np.abs(g) / self.tau_lim, axis=0)

    def check_profile(self, sol):
        """Torque / velocity usage of a solved profile, with piecewise-constant sdd on each interval.

        On interval k (constant u_k = (sd_{k+1}^2 - sd_k^2) / (2 ds)), the torque is evaluated at
        both ends, so this is what the Interpolation scheme enforces."""
        gp, sd = sol["gp"], sol["sd"]
        x = sd ** 2
        u = np.diff(x) / (2.0 * np.diff(gp))
        q, qs, qss = self.path(gp), self.path(gp, 1), self.path(gp, 2)
        worst = np.zeros(self.model.nv)
        for k in range(len(gp) - 1):
            for i in (k, k + 1):
                tau = self.inv_dyn(q[i], qs[i] * sd[i], qss[i] * x[i] + qs[i] * u[k])
                worst = np.maximum(worst, np.abs(tau) / self.tau_lim)
        out = {"max_torque_ratio": worst.tolist()}
        if self.vel_lim is not None:
            out["max_velocity_ratio"] = np.max(np.abs(qs * sd[:, None]) / self.vel_lim, axis=0).tolist()
        return out


def run_case(case):
    pb = Problem(case)
    grav = pb.gravity_ratio()
    if np.any(grav >= 0.9):
        sys.exit("%s: gravity torque reaches %s of the limits at rest" % (case["name"], grav))
    durations, durations_tt, durations_col = {}, {}, {}
    failures = []
    profile = None
    checks = None
    for n in GRID_SIZES:
        sol = pb.solve(n, constraint.DiscretizationType.Interpolation)
        col = pb.solve(n, constraint.DiscretizationType.Collocation)
        if sol is None:
            failures.append("interpolation N=%d" % n)
            durations[str(n)] = durations_tt[str(n)] = None
        else:
            durations[str(n)] = sol["T"]
            durations_tt[str(n)] = sol["T_toppra"]
            if n == PROFILE_N:
                profile = {"s": sol["gp"].tolist(), "sd": sol["sd"].tolist()}
            if n == CONVERGED_N:
                checks = pb.check_profile(sol)
        if col is None:
            failures.append("collocation N=%d" % n)
            durations_col[str(n)] = None
        else:
            durations_col[str(n)] = col["T"]
    t_conv = durations[str(CONVERGED_N)]
    t_prev = durations[str(GRID_SIZES[-2])]
    rec = {
        "name": case["name"],
        "description": case["description"],
        "model": case["model"],
        "n_dof": pb.model.nv,
        "knots": pb.knots.tolist(),
        "waypoints": pb.waypoints.tolist(),
        "bc": "not-a-knot",
        "torque_limit": pb.tau_lim.tolist(),
        "velocity_limit": None if pb.vel_lim is None else pb.vel_lim.tolist(),
        "gravity": pb.model.gravity.linear.tolist(),
        "sd_start": 0.0,
        "sd_end": 0.0,
        "scheme": "interpolation",
        "gridpoints": "numpy.linspace(0, 1, N + 1)",
        "durations": durations,
        "toppra_trajectory_duration": durations_tt,
        "durations_collocation": durations_col,
        "converged_duration": t_conv,
        "relative_change_2000_to_4000": None if t_conv is None or t_prev is None else (t_prev - t_conv) / t_conv,
        "richardson_extrapolated_duration": None if t_conv is None or t_prev is None else 2.0 * t_conv - t_prev,
        "max_gravity_torque_ratio_at_rest": grav.tolist(),
        "profile_check_N4000": checks,
        "failures": failures,
        "sd_profile_N1000": profile,
    }
    return rec


def main():
    ta.setup_logging("WARNING")
    versions = {
        "toppra": importlib.metadata.version("toppra"),
        "pinocchio": pin.__version__,
        "scipy": scipy.__version__,
        "numpy": np.__version__,
    }
    cases = [run_case(c) for c in CASES]
    out = {
        "generated_by": "tests/reference/gen_toppra.py (toppra %s, pinocchio %s, scipy %s, numpy %s) - "
                        "generated data, do not edit" % (versions["toppra"], versions["pinocchio"],
                                                         versions["scipy"], versions["numpy"]),
        "versions": versions,
        "cases": cases,
    }
    dst = os.path.join(ROOT, "tests", "data", "toppra_reference.json")
    with open(dst, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")

    hdr = "%-18s %-13s" % ("case", "scheme") + "".join("%12s" % ("N=%d" % n) for n in GRID_SIZES)
    print(hdr + "%12s %12s" % ("rel 2k->4k", "richardson"))
    print("-" * len(hdr) + "-" * 26)
    fmt = lambda v: "%12s" % "fail" if v is None else "%12.7f" % v
    for c in cases:
        for label, key in (("interp", "durations"), ("interp/toppra", "toppra_trajectory_duration"),
                           ("collocation", "durations_collocation")):
            row = "%-18s %-13s" % (c["name"], label) + "".join(fmt(c[key][str(n)]) for n in GRID_SIZES)
            if key == "durations":
                row += "%12.2e %12.7f" % (c["relative_change_2000_to_4000"], c["richardson_extrapolated_duration"])
            print(row)
        extra = "  max gravity/limit at rest %s; N=4000 max |tau|/limit %s" % (
            np.round(c["max_gravity_torque_ratio_at_rest"], 3).tolist(),
            np.round(c["profile_check_N4000"]["max_torque_ratio"], 4).tolist())
        if "max_velocity_ratio" in c["profile_check_N4000"]:
            extra += "; max |qd|/limit %s" % np.round(c["profile_check_N4000"]["max_velocity_ratio"], 4).tolist()
        if c["failures"]:
            extra += "; FAILURES: %s" % ", ".join(c["failures"])
        print(extra)
    print("wrote", dst)


if __name__ == "__main__":
    main()
