#!/usr/bin/env python3
# Generator of tests/data/planner_cases.json: random joint-spline planning problems (UR5, Panda,
# vertical two-link arm) with torque, joint velocity and joint acceleration limits, each solved
# by toppra (TOPPRA, Interpolation scheme), together with Pinocchio's path dynamics at check
# points so that a planner's *executed* profile can be checked without Python.
# The JSON file it writes is generated data: do not edit it by hand; rerun this script
# (`pip install toppra pin scipy numpy`; `python3 tests/reference/gen_planner_cases.py`).
#
# Path: q(s) = scipy.interpolate.CubicSpline(knots, waypoints, bc_type="not-a-knot"), s in [0, 1],
# knots = linspace(0, 1, len(waypoints)); waypoints a seeded random walk inside the URDF's joint
# position limits (the dense spline is checked to stay inside them, with a margin). Dynamics:
# Pinocchio's RNEA on the URDF, default gravity (0, 0, -9.81) m/s^2, plus Coulomb friction
# f_j sign(q_j') with f_j = the URDF's <dynamics friction> (nonzero on the Panda only; toppra's
# fs_coef). Limits: |tau_j| <= torque_limit_j, |qd_j| <= velocity_limit_j, |qdd_j| <=
# acceleration_limit_j (null: none); rest to rest.
#
# Recorded per case:
#   durations[N]   toppra (seidel) on numpy.linspace(0, 1, N + 1), Interpolation scheme,
#                  T = sum_k 2 ds / (sd_k + sd_{k+1}) (piecewise-constant sdd), N in GRID_SIZES
#   richardson_extrapolated_duration = 2 T(4000) - T(2000)
#   zero_inertia_points  where a joint's path inertia (M(q) q')_j changes sign: joint (0-based),
#                  s (bisection to 1e-12), and whether that joint's torque bound is active there in
#                  toppra's N = 4000 profile (sd^2 within 1 % of the joint's own bound
#                  x <= (tau_lim - g) / b, b = (M q'' + C q')_j)
#   check          Pinocchio at check points s (sorted; uniform random plus clusters around every
#                  zero-inertia point): dq = q', ddq = q'', m = M q', c = M q'' + C(q, q') q',
#                  g = gravity + Coulomb friction f sign(q'), so that along the path
#                  tau = m sdd + c sd^2 + g and qdd = dq sdd + ddq sd^2
#   toppra_executed_excess_N1000 / _N4000  the same check applied to toppra's own profile (constant
#                  sdd per interval, evaluated at the check points): max relative torque and
#                  acceleration excess
import importlib.metadata
import json
import os

import numpy as np
import pinocchio as pin
import scipy
import scipy.interpolate
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
GRID_SIZES = [500, 1000, 2000, 4000]
SEED = 20261216
N_CHECK = 500
CLUSTER = 30

# name, model, waypoints, start configuration, random-walk step [rad], torque scale,
# velocity scale (of the URDF's <limit velocity>, None: none), acceleration limit [rad/s^2] (None)
SPECS = [
    ("ur5_tv", "models/ur5.urdf", 6, [0.0, -1.5, 1.5, -1.5, -1.57, 0.0], 0.5, 1.0, 1.0, None),
    ("ur5_ta", "models/ur5.urdf", 5, [0.5, -1.2, 1.2, -1.8, -1.3, 0.4], 0.6, 0.4, None, 12.0),
    ("panda_tva", "models/panda.urdf", 6, [0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8], 0.45, 1.0, 1.0, 15.0),
    ("panda_t", "models/panda.urdf", 5, [0.3, 0.2, -0.3, -1.6, 0.4, 2.0, 0.2], 0.5, 0.6, None, None),
    ("vertical_t", "models/two_link_vertical.urdf", 6, [-1.0, 0.8], 0.7, 1.0, None, None),
    ("vertical_ta", "models/two_link_vertical.urdf", 5, [0.6, -0.9], 0.8, 1.0, None, 60.0),
]


class Problem:
    def __init__(self, name, model_file, waypoints, tau_scale, vel_scale, acc):
        self.name = name
        self.model_file = model_file
        self.model = pin.buildModelFromUrdf(os.path.join(ROOT, model_file))
        self.data = self.model.createData()
        self.nv = self.model.nv
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.knots = np.linspace(0.0, 1.0, len(self.waypoints))
        self.spline = scipy.interpolate.CubicSpline(self.knots, self.waypoints, bc_type="not-a-knot")
        self.path = ta.SplineInterpolator(self.knots, self.waypoints, bc_type="not-a-knot")
        self.friction = np.array(self.model.friction, dtype=float)
        self.tau_lim = tau_scale * np.array(self.model.effortLimit, dtype=float)
        self.vel_lim = None if vel_scale is None else vel_scale * np.array(self.model.velocityLimit, dtype=float)
        self.acc_lim = None if acc is None else np.full(self.nv, float(acc))

    def q(self, s, d=0):
        return self.spline(s, d)

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def dynamics(self, s):
        """m = M q', c = M q'' + C(q, q') q', g = gravity + friction sign(q') at one s."""
        q, dq, ddq = self.q(s), self.q(s, 1), self.q(s, 2)
        z = np.zeros(self.nv)
        g = self.gravity(q)
        m = pin.rnea(self.model, self.data, q, z, dq) - g
        c = pin.rnea(self.model, self.data, q, dq, ddq) - g
        return dq, ddq, m, c, g + self.friction * np.sign(dq)

    def inv_dyn(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                        np.asarray(qdd, dtype=float)).copy()

    def constraints(self):
        tl = self.tau_lim
        cs = [constraint.JointTorqueConstraint(self.inv_dyn, np.column_stack([-tl, tl]), self.friction,
                                               discretization_scheme=constraint.DiscretizationType.Interpolation)]
        if self.vel_lim is not None:
            cs.append(constraint.JointVelocityConstraint(np.column_stack([-self.vel_lim, self.vel_lim])))
        if self.acc_lim is not None:
            cs.append(constraint.JointAccelerationConstraint(
                np.column_stack([-self.acc_lim, self.acc_lim]),
                discretization_scheme=constraint.DiscretizationType.Interpolation))
        return cs

    def solve(self, n):
        gp = np.linspace(0.0, 1.0, n + 1)
        inst = algo.TOPPRA(self.constraints(), self.path, gridpoints=gp, solver_wrapper="seidel",
                           parametrizer="ParametrizeConstAccel")
        inst.compute_trajectory(0.0, 0.0)
        sd = inst.problem_data.sd_vec
        if sd is None or np.any(np.isnan(sd)):
            return None
        sd = np.asarray(sd, dtype=float)
        return gp, sd, float(np.sum(2.0 * np.diff(gp) / (sd[:-1] + sd[1:])))

    def admissible(self):
        """Reasons this random path is unusable, or an empty list."""
        why = []
        s = np.linspace(0.0, 1.0, 4001)
        qs = self.q(s)
        lo, hi = np.array(self.model.lowerPositionLimit), np.array(self.model.upperPositionLimit)
        margin = 0.02 * (hi - lo)
        if np.any(qs < lo + margin) or np.any(qs > hi - margin):
            why.append("leaves the joint position limits")
        g = np.array([np.abs(self.gravity(q)) + self.friction for q in qs[::10]])
        if np.any(g / self.tau_lim >= 0.8):
            why.append("static load beyond 80 % of a torque limit")
        return why

    def zero_inertia_points(self):
        s = np.linspace(0.0, 1.0, 20001)
        m = np.array([self.dynamics(x)[2] for x in s])
        out = []
        for j in range(self.nv):
            for k in np.nonzero(np.sign(m[:-1, j]) * np.sign(m[1:, j]) < 0)[0]:
                a, b = s[k], s[k + 1]
                fa = m[k, j]
                while b - a > 1e-12:
                    c = 0.5 * (a + b)
                    fc = self.dynamics(c)[2][j]
                    if np.sign(fc) == np.sign(fa):
                        a, fa = c, fc
                    else:
                        b = c
                out.append((j, 0.5 * (a + b)))
        return sorted(out, key=lambda p: p[1])

    def check_points(self, zips, rng):
        pts = list(rng.uniform(0.0, 1.0, N_CHECK))
        for _, s0 in zips:
            pts.extend(np.clip(s0 + np.linspace(-2e-3, 2e-3, CLUSTER), 0.0, 1.0))
        return np.unique(np.array(pts))

    def executed_excess(self, gp, sd, check):
        """Max relative torque and acceleration excess of the profile (constant sdd per interval)."""
        x = sd ** 2
        u = np.diff(x) / (2.0 * np.diff(gp))
        k = np.clip(np.searchsorted(gp, check["s"], side="right") - 1, 0, len(gp) - 2)
        xs = np.maximum(x[k] + 2.0 * u[k] * (check["s"] - gp[k]), 0.0)
        tau = check["m"] * u[k, None] + check["c"] * xs[:, None] + check["g"]
        t_ex = np.max(np.abs(tau) / self.tau_lim - 1.0)
        a_ex = None
        if self.acc_lim is not None:
            qdd = check["dq"] * u[k, None] + check["ddq"] * xs[:, None]
            a_ex = float(np.max(np.abs(qdd) / self.acc_lim - 1.0))
        return {"torque": float(t_ex), "acceleration": a_ex}


def random_problem(spec, rng):
    name, model_file, n_wp, start, step, tau_scale, vel_scale, acc = spec
    for attempt in range(500):
        wp = [np.asarray(start, dtype=float)]
        for _ in range(n_wp - 1):
            wp.append(wp[-1] + rng.uniform(-step, step, len(start)))
        pb = Problem(name, model_file, wp, tau_scale, vel_scale, acc)
        if not pb.admissible():
            return pb, attempt
    raise SystemExit("%s: no admissible random path in 500 draws" % name)


def run_case(spec, rng):
    pb, attempts = random_problem(spec, rng)
    durations = {}
    sols = {}
    for n in GRID_SIZES:
        sol = pb.solve(n)
        if sol is None:
            raise SystemExit("%s: toppra failed at N = %d" % (pb.name, n))
        sols[n] = sol
        durations[str(n)] = sol[2]
    zips = pb.zero_inertia_points()
    gp, sd, _ = sols[4000]
    zero_inertia = []
    for j, s0 in zips:
        _, _, m, c, g = pb.dynamics(s0)
        x_top = np.interp(s0, gp, sd ** 2)
        bound = np.inf
        for lim in (pb.tau_lim[j], -pb.tau_lim[j]):
            if c[j] != 0.0 and (lim - g[j]) / c[j] > 0.0:
                bound = min(bound, (lim - g[j]) / c[j])
        zero_inertia.append({"joint": j, "s": s0, "sd2_toppra": x_top, "joint_torque_bound_sd2": bound,
                             "active": bool(np.isfinite(bound) and x_top >= 0.99 * bound)})
    s_check = pb.check_points(zips, rng)
    cols = {"s": s_check, "dq": [], "ddq": [], "m": [], "c": [], "g": []}
    for s in s_check:
        dq, ddq, m, c, g = pb.dynamics(s)
        for key, v in (("dq", dq), ("ddq", ddq), ("m", m), ("c", c), ("g", g)):
            cols[key].append(v)
    check = {k: np.asarray(v) for k, v in cols.items()}
    t4, t2 = durations["4000"], durations["2000"]
    return {
        "name": pb.name,
        "model": pb.model_file,
        "n_dof": pb.nv,
        "random_draws_rejected": attempts,
        "knots": pb.knots.tolist(),
        "waypoints": pb.waypoints.tolist(),
        "bc": "not-a-knot",
        "torque_limit": pb.tau_lim.tolist(),
        "velocity_limit": None if pb.vel_lim is None else pb.vel_lim.tolist(),
        "acceleration_limit": None if pb.acc_lim is None else pb.acc_lim.tolist(),
        "coulomb_friction": pb.friction.tolist(),
        "durations": durations,
        "richardson_extrapolated_duration": 2.0 * t4 - t2,
        "zero_inertia_points": zero_inertia,
        "toppra_executed_excess_N1000": pb.executed_excess(sols[1000][0], sols[1000][1], check),
        "toppra_executed_excess_N4000": pb.executed_excess(gp, sd, check),
        "check": {k: np.round(v, 13).tolist() if k != "s" else v.tolist() for k, v in check.items()},
    }


def main():
    ta.setup_logging("WARNING")
    rng = np.random.default_rng(SEED)
    versions = {k: importlib.metadata.version(p) for k, p in
                (("toppra", "toppra"), ("pinocchio", "pin"), ("scipy", "scipy"), ("numpy", "numpy"))}
    cases = [run_case(spec, rng) for spec in SPECS]
    out = {
        "generated_by": "tests/reference/gen_planner_cases.py (toppra %s, pinocchio %s, scipy %s, numpy %s, "
                        "seed %d) - generated data, do not edit" % (versions["toppra"], versions["pinocchio"],
                                                                   versions["scipy"], versions["numpy"], SEED),
        "versions": versions,
        "cases": cases,
    }
    dst = os.path.join(ROOT, "tests", "data", "planner_cases.json")
    with open(dst, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    for c in cases:
        d = c["durations"]
        print("%-12s T(500..4000) %s  extrapolated %.7f" % (
            c["name"], " ".join("%.7f" % d[str(n)] for n in GRID_SIZES), c["richardson_extrapolated_duration"]))
        print("   zero-inertia: %s" % ", ".join(
            "j%d s=%.5f%s" % (z["joint"] + 1, z["s"], " ACTIVE" if z["active"] else "")
            for z in c["zero_inertia_points"]))
        print("   toppra executed excess N=1000 %s, N=4000 %s" % (
            c["toppra_executed_excess_N1000"], c["toppra_executed_excess_N4000"]))
    print("wrote", dst, os.path.getsize(dst), "bytes")


if __name__ == "__main__":
    main()
