#!/usr/bin/env python3
"""Peer comparison: pathvel's MPC problem solved with CasADi + IPOPT.

The nonlinear OCP of one MPC cycle on the `wall_2link` task (docs/mathematics.md §7), written out
independently here: the two-link arm's dynamics in closed form (uniform bars, Spong et al.
§7.4.2 — the `two_link_planar` URDF), the Cartesian impedance law along the line in the path
frame, the wall's spring–damper contact and the force sensor's low-pass, discretised exactly as
pathvel does (σ exactly, the joints with the constant-acceleration rule, the filter exactly);
the same normalised objective, the same soft torque limits (σ̈ slack, exact penalty), the same
speed caps and path end — but the torques along the horizon as the nonlinear functions of the
inputs they are (pathvel bounds each stage at its predicted state and re-linearises). IPOPT (exact Hessian by CasADi's AD) solves it from the same measured
states and the same initial guess as pathvel's warm start; we compare the solve times and the
first inputs.

Usage (the states come from a closed-loop run of pathvel's MPC):

    cargo run --release --example mpc_states -- models/tasks/wall_2link.toml 100 > out/mpc_states.json
    pip install casadi numpy
    python3 benches/casadi_mpc.py out/mpc_states.json

Not part of CI (CI needs no Python); the numbers are reported in the README.
"""

import json
import sys
import time

import casadi as ca
import numpy as np

# two_link_planar.urdf: uniform bars, l = 1 m, m = 10 kg, CoM at l/2, Izz about the CoM.
L1, LC, M, IZ = 1.0, 0.5, 10.0, 0.835416666667
# wall_2link.toml
K_IMP = np.array([750.0, 30.0])
M_IMP = np.array([1.0, 1.0])
D_IMP = 2.0 * np.sqrt(K_IMP * M_IMP)
WALL_X, WALL_K, WALL_D = 1.1533333333333333, 5.0, 1.0
T_FILTER = 0.005
START = np.array([1.2, -0.4])
TANGENT = np.array([0.0, 1.0])
NORMAL = np.array([-1.0, 0.0])  # sign irrelevant: the impedance is diagonal in (t, n)


def arm(q, qd):
    """M(q), C(q, q̇) q̇, tool x, J, J̇ q̇ of the planar 2R arm (horizontal: no gravity)."""
    c2, s2 = ca.cos(q[1]), ca.sin(q[1])
    m11 = 2 * IZ + M * LC**2 + M * (L1**2 + LC**2 + 2 * L1 * LC * c2)
    m12 = IZ + M * (LC**2 + L1 * LC * c2)
    m22 = IZ + M * LC**2
    mass = ca.vertcat(ca.horzcat(m11, m12), ca.horzcat(m12, m22))
    h = M * L1 * LC * s2
    cqd = ca.vertcat(-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2)
    a1, a12 = q[0], q[0] + q[1]
    x = ca.vertcat(L1 * ca.cos(a1) + L1 * ca.cos(a12), L1 * ca.sin(a1) + L1 * ca.sin(a12))
    jac = ca.vertcat(
        ca.horzcat(-L1 * ca.sin(a1) - L1 * ca.sin(a12), -L1 * ca.sin(a12)),
        ca.horzcat(L1 * ca.cos(a1) + L1 * ca.cos(a12), L1 * ca.cos(a12)),
    )
    w1, w12 = qd[0], qd[0] + qd[1]
    jdqd = ca.vertcat(
        -L1 * ca.cos(a1) * w1**2 - L1 * ca.cos(a12) * w12**2,
        -L1 * ca.sin(a1) * w1**2 - L1 * ca.sin(a12) * w12**2,
    )
    return mass, cqd, x, jac, jdqd


def closed_loop(sigma, sigma_d, q, qd, force, u):
    """Torque of the impedance law and the model's joint accelerations under it."""
    mass, cqd, x, jac, jdqd = arm(q, qd)
    r = np.column_stack([TANGENT, NORMAL])
    e = x - (START + TANGENT * sigma)
    ed = jac @ qd - TANGENT * sigma_d
    e_d, ed_d, f_d = r.T @ e, r.T @ ed, r.T @ force
    edd_d = (f_d - D_IMP * ed_d - K_IMP * e_d) / M_IMP
    xdd = TANGENT * u + r @ edd_d
    qdd_star = ca.solve(jac, xdd - jdqd)
    tau = mass @ qdd_star + cqd - jac.T @ force
    p = x[0] - WALL_X
    pd = (jac @ qd)[0]
    f_env = ca.vertcat(-ca.fmax(0, WALL_K * p + WALL_D * pd) * (p > 0), 0)
    qdd = qdd_star + ca.solve(mass, jac.T @ (f_env - force))
    return tau, qdd, f_env


def build(doc):
    """The OCP as a CasADi NLP with parameters for the measured state and the data."""
    k, h = doc["horizon"], doc["step"]
    tau_max = np.array(doc["tau_max"])
    decay = np.exp(-h / T_FILTER)
    u_hat, s_hat = ca.SX.sym("u", k), ca.SX.sym("s", k)
    par = ca.SX.sym("p", 2 + 2 + 2 + 2 + 1 + 1 + 1 + 2 * k)
    sigma, sigma_d, q, qd, force = par[0], par[1], par[2:4], par[4:6], par[6:8]
    u_prev, u_scale, sigma_f = par[8], par[9], par[10]
    v_ref, cap = (par[11 + j * k : 11 + (j + 1) * k] for j in range(2))
    w_v, w_u, w_r = doc["w_speed"], doc["w_input"], doc["w_rate"]
    rho, rho2 = doc["slack_penalty"], doc["slack_quadratic"]
    mu = doc["inertia_margin"]
    obj, g, lbg, ubg = 0, [], [], []
    prev = u_prev / u_scale
    for j in range(k):
        u = u_hat[j] * u_scale
        tau, qdd, f_env = closed_loop(sigma, sigma_d, q, qd, force, u)
        # τ is affine in this stage's input: β1 = τ(1) − τ(0) at the stage's state.
        tau0, _, _ = closed_loop(sigma, sigma_d, q, qd, force, 0.0)
        tau1, _, _ = closed_loop(sigma, sigma_d, q, qd, force, 1.0)
        beta1 = tau1 - tau0
        if j > 0 and mu != 0.0:
            tau = tau0 + (1.0 + mu) * (tau - tau0)
            beta1 = (1.0 + mu) * beta1
        # The soft σ̈ bounds of pathvel's QP, per joint: |τ_i| ≤ τ_max,i + |β1_i| U ŝ.
        for i in range(2):
            g += [tau[i] - tau_max[i] - ca.fabs(beta1[i]) * u_scale * s_hat[j], -tau_max[i] - tau[i] - ca.fabs(beta1[i]) * u_scale * s_hat[j]]
            lbg += [-ca.inf, -ca.inf]
            ubg += [0.0, 0.0]
        q = q + h * qd + 0.5 * h * h * qdd
        qd = qd + h * qdd
        force = f_env + (force - f_env) * decay
        sigma, sigma_d = sigma + h * sigma_d + 0.5 * h * h * u, sigma_d + h * u
        g += [sigma_d, sigma_d - cap[j], sigma - sigma_f]
        lbg += [0.0, -ca.inf, -ca.inf]
        ubg += [ca.inf, 0.0, 0.0]
        obj += w_v * ((sigma_d - v_ref[j]) / (h * u_scale)) ** 2 + w_u * u_hat[j] ** 2
        obj += w_r * (u_hat[j] - prev) ** 2 + rho * s_hat[j] + rho2 * s_hat[j] ** 2
        prev = u_hat[j]
    nlp = {"x": ca.vertcat(u_hat, s_hat), "p": par, "f": obj, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-8, "ipopt.max_iter": 500}
    return ca.nlpsol("mpc", "ipopt", nlp, opts), lbg, ubg, k


def main():
    doc = json.load(open(sys.argv[1]))
    solver, lbg, ubg, k = build(doc)
    rows = []
    for st in doc["states"]:
        f = st["force"]
        par = [st["sigma"], st["sigma_dot"], *st["q"], *st["q_dot"], f[0], f[1], st["u_prev"], st["u_scale"], st["sigma_f"]]
        par += st["v_ref"] + [c if c is not None and np.isfinite(c) else 1e3 for c in st["cap"]]
        x0 = np.concatenate([np.array(st["warm_start"]) / st["u_scale"], np.zeros(k)])
        lbx = np.concatenate([-np.inf * np.ones(k), np.zeros(k)])
        t0 = time.perf_counter()
        sol = solver(x0=x0, p=par, lbg=lbg, ubg=ubg, lbx=lbx, ubx=np.inf)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        u0 = float(sol["x"][0]) * st["u_scale"]
        lo, hi = st["bounds"]
        u0_proj = min(max(u0, lo), hi)
        ipopt_us = stats["t_wall_total"] * 1e6 if "t_wall_total" in stats else wall * 1e6
        rows.append((st["t"], st["u0"], u0, u0_proj, st["solve_us"], ipopt_us, stats["return_status"], stats["iter_count"]))
    print(f"{'t':>6} {'pathvel u0':>11} {'ipopt u0':>10} {'ipopt proj':>11} {'pathvel us':>11} {'ipopt us':>10} {'ratio':>7}  status")
    for t, ours, theirs, proj, us, ius, status, it in rows:
        print(f"{t:6.3f} {ours:11.5f} {theirs:10.5f} {proj:11.5f} {us:11.1f} {ius:10.0f} {ius / us:7.0f}  {status} ({it} it)")
    ours = np.array([r[1] for r in rows])
    proj = np.array([r[3] for r in rows])
    ratio = np.array([r[5] / r[4] for r in rows])
    scale = max(1e-9, float(np.max(np.abs(proj))))
    summary = {
        "task": doc["task"],
        "states": len(rows),
        "time_ratio_median": float(np.median(ratio)),
        "time_ratio_min": float(np.min(ratio)),
        "pathvel_us_median": float(np.median([r[4] for r in rows])),
        "ipopt_us_median": float(np.median([r[5] for r in rows])),
        "first_input_max_abs_diff": float(np.max(np.abs(ours - proj))),
        "first_input_max_rel_diff": float(np.max(np.abs(ours - proj))) / scale,
        "ipopt_all_solved": all(r[6] == "Solve_Succeeded" for r in rows),
    }
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
