#!/usr/bin/env python3
"""Peer comparison: pathvel's MPC problem solved as a nonlinear program with CasADi + IPOPT.

The OCP of one MPC cycle on the `wall_2link` task (docs/mathematics.md §7) with the torques along
the horizon as the nonlinear functions of the inputs they are: the two-link arm's dynamics in
closed form, written out independently here (uniform bars, Spong et al. §7.4.2 — the
`two_link_planar` URDF), the Cartesian impedance law along the line in the path frame, the wall's
spring–damper contact and the force sensor's low-pass, the model corrected as pathvel's estimate
says (`κ M q̈ + κ n + w + b q̇ = τ + Jᵀ f`), rolled out on pathvel's graded stages exactly as
pathvel discretises (σ exactly, the joints with the constant-acceleration rule, the filter
exactly). Every joint's torque at every stage is bounded (soft, the same exact penalty in
fractions of the limits) — pathvel linearises them along its rollout and keeps the tightest joint
per side. The rest is pathvel's QP as exported by `examples/mpc_states.rs`: the same scaled state
and input, the same quadratic objective (progress reward, input and rate penalties), the same
speed, cap and position rows. IPOPT (exact Hessian by CasADi's AD) solves it from the same
measured states, starting at pathvel's linearisation inputs; we compare the first inputs
(projected onto the same instantaneous bounds), the objectives (the NLP's objective at pathvel's
plan against IPOPT's optimum) and the solve times.

Usage (the states come from a closed-loop run of pathvel's MPC):

    cargo run --release --example mpc_states -- models/tasks/wall_2link.toml 20 > out/mpc_states.json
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
START = np.array([1.2, -0.4])
TANGENT = np.array([0.0, 1.0])
NORMAL = np.array([-1.0, 0.0])  # sign irrelevant: the impedance is diagonal in (t, n)


def arm(q, qd):
    """M(q), n(q, q̇) = C(q, q̇) q̇, tool x, J, J̇ q̇ of the planar 2R arm (horizontal: no gravity)."""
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


def closed_loop(sigma, sigma_d, q, qd, force, u, kappa, w_eff):
    """Torque of the impedance law (on the model, compensating the measured force) and the
    joint accelerations of the corrected robot under it, with the wall's force."""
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
    # κ M q̈ + κ n + w_eff = τ + Jᵀ f_env  ⇔  q̈ = (q̈* + M⁻¹((1 − κ) n − w_eff + Jᵀ(f_env − F))) / κ
    qdd = (qdd_star + ca.solve(mass, (1 - kappa) * cqd - w_eff + jac.T @ (f_env - force))) / kappa
    return tau, qdd, f_env


def build(doc, st):
    """The NLP of one state: variables (û, torque slacks, soft-row slacks); also the objective
    as a function of û alone (every slack at its least value) to score pathvel's plan."""
    stages = st["stages"]
    steps = st["stage_lengths"]
    k = len(steps)
    h, us = doc["step"], st["u_scale"]
    tau_max = np.array(doc["tau_max"])
    t_f = doc["force_filter_s"]
    rho, rho2 = doc["slack_penalty"], 2.0 * doc["slack_quadratic"]
    kappa = st["kappa"]
    w, b = np.array(st["w"]), np.array(st["viscous"])
    u_hat = ca.SX.sym("u", k)
    s_tau = ca.SX.sym("st", 2 * k)
    soft_rows = [(j, r) for j, sg in enumerate(stages) for r in sg["rows"] if not r["torque"] and r["soft"]]
    s_row = ca.SX.sym("sr", len(soft_rows))
    x = ca.DM(st["x0"])
    q, qd = ca.DM(st["q"]), ca.DM(st["q_dot"])
    force = ca.DM(st["force"][:2])
    sigma0 = st["sigma"]
    obj_q, pen, pen_least, excess = 0, 0, 0, -1.0
    g, lbg, ubg = [], [], []
    si = 0
    for j in range(k + 1):
        sg = stages[j]
        hxx = np.array(sg["hxx"]).reshape(3, 3)
        uj = u_hat[j] if j < k else 0
        obj_q += 0.5 * ca.mtimes([x.T, hxx, x]) + ca.dot(ca.DM(sg["gx"]), x)
        if j < k:
            obj_q += 0.5 * sg["huu"] * uj**2 + uj * ca.dot(ca.DM(sg["hux"]), x) + sg["gu"] * uj
        for r in sg["rows"]:
            if r["torque"]:
                continue
            val = ca.dot(ca.DM(r["cx"]), x) + r["cu"] * uj - r["b"]
            if r["soft"]:
                lin, quad = r["soft"]
                s = s_row[si]
                si += 1
                g.append(val - s)
                pen += lin * s + 0.5 * quad * s**2
                v = ca.fmax(val, 0)
                pen_least += lin * v + 0.5 * quad * v**2
            else:
                g.append(val)
            lbg.append(-ca.inf)
            ubg.append(0.0)
        if j == k:
            break
        # The nonlinear closed loop of stage j.
        sigma = sigma0 + x[0] * h * h * us
        sigma_d = x[1] * h * us
        u = uj * us
        tau, qdd, f_env = closed_loop(sigma, sigma_d, q, qd, force, u, kappa, w + b * qd)
        for i in range(2):
            s = s_tau[2 * j + i]
            ratio = tau[i] / tau_max[i]
            g += [ratio - 1 - s, -ratio - 1 - s]
            lbg += [-ca.inf, -ca.inf]
            ubg += [0.0, 0.0]
            pen += rho * s + 0.5 * rho2 * s**2
            v = ca.fmax(ca.fabs(ratio) - 1, 0)
            pen_least += rho * v + 0.5 * rho2 * v**2
            excess = ca.fmax(excess, ca.fabs(ratio) - 1)
        hj = steps[j]
        q = q + hj * qd + 0.5 * hj * hj * qdd
        qd = qd + hj * qdd
        decay = np.exp(-hj / t_f) if t_f > 0 else 0.0
        force = f_env + (force - f_env) * decay
        a = np.array(sg["a"]).reshape(3, 3)
        x = ca.mtimes(ca.DM(a), x) + ca.DM(sg["b"]) * uj + ca.DM(sg["c"])
    z = ca.vertcat(u_hat, s_tau, s_row)
    nlp = {"x": z, "f": obj_q + pen, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10, "ipopt.max_iter": 1000}
    solver = ca.nlpsol("mpc", "ipopt", nlp, opts)
    score = ca.Function("score", [u_hat], [obj_q + pen_least, pen_least, excess])
    return solver, score, lbg, ubg, k, 2 * k + len(soft_rows)


def main():
    doc = json.load(open(sys.argv[1]))
    if doc["task"] != "wall_2link":
        sys.exit("this comparison writes out the wall_2link task's arm and law (got " + doc["task"] + ")")
    rows = []
    for st in doc["states"]:
        solver, score, lbg, ubg, k, ns = build(doc, st)
        us = st["u_scale"]
        z0 = np.concatenate([np.array(st["linearised_at"]) / us, np.zeros(ns)])
        lbx = np.concatenate([-np.inf * np.ones(k), np.zeros(ns)])
        t0 = time.perf_counter()
        sol = solver(x0=z0, lbg=lbg, ubg=ubg, lbx=lbx, ubx=np.inf)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        u_opt = np.array(sol["x"][:k]).ravel()
        lo, hi = st["bounds"]
        u0 = min(max(u_opt[0] * us, lo), hi)
        f_ipopt, p_ipopt, _ = (float(v) for v in score(u_opt))
        f_pathvel, p_pathvel, x_pathvel = (float(v) for v in score(np.array(st["plan"]) / us))
        ipopt_us = stats.get("t_wall_total", wall) * 1e6
        rows.append(dict(t=st["t"], ours=st["u0"], theirs=u0, f_ours=f_pathvel, f_theirs=f_ipopt, p_ours=p_pathvel, p_theirs=p_ipopt, excess=x_pathvel,
                         us=st["solve_us"], ius=ipopt_us, status=stats["return_status"], it=stats["iter_count"]))
    print(f"{'t':>6} {'pathvel u0':>11} {'ipopt u0':>10} {'f pathvel':>11} {'f ipopt':>11} {'pen pathvel':>12} {'pen ipopt':>10} {'pathvel us':>11} {'ipopt us':>10} {'ratio':>7}  status")
    for r in rows:
        print(f"{r['t']:6.3f} {r['ours']:11.5f} {r['theirs']:10.5f} {r['f_ours']:11.5f} {r['f_theirs']:11.5f} {r['p_ours']:12.5f} {r['p_theirs']:10.5f} "
              f"{r['us']:11.1f} {r['ius']:10.0f} {r['ius'] / r['us']:7.0f}  {r['status']} ({r['it']} it)")
    ours = np.array([r["ours"] for r in rows])
    theirs = np.array([r["theirs"] for r in rows])
    scale = max(1e-9, float(np.max(np.abs(theirs))))
    f_gap = np.array([(r["f_ours"] - r["f_theirs"]) / max(1.0, abs(r["f_theirs"])) for r in rows])
    # Without the penalty of the plan's predicted torque excess (the linearisation's error on
    # the later stages, weighted by the exact penalty): the QP's own objective terms.
    q_gap = np.array([((r["f_ours"] - r["p_ours"]) - (r["f_theirs"] - r["p_theirs"])) / max(1.0, abs(r["f_theirs"])) for r in rows])
    ratio = np.array([r["ius"] / r["us"] for r in rows])
    summary = {
        "task": doc["task"],
        "states": len(rows),
        "first_input_max_abs_diff": float(np.max(np.abs(ours - theirs))),
        "first_input_max_diff_of_largest_input": float(np.max(np.abs(ours - theirs))) / scale,
        "objective_max_rel_excess": float(np.max(f_gap)),
        "objective_min_rel_excess": float(np.min(f_gap)),
        "objective_without_penalty_max_rel_diff": float(np.max(np.abs(q_gap))),
        "plan_max_predicted_torque_excess": float(max(r["excess"] for r in rows)),
        "time_ratio_median": float(np.median(ratio)),
        "time_ratio_min": float(np.min(ratio)),
        "pathvel_us_median": float(np.median([r["us"] for r in rows])),
        "ipopt_us_median": float(np.median([r["ius"] for r in rows])),
        "ipopt_all_solved": all(r["status"] == "Solve_Succeeded" for r in rows),
    }
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
