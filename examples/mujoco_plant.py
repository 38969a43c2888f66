#!/usr/bin/env python3
"""A MuJoCo plant for the pathvel service, written from the public documentation only.

The task's *true* robot (the URDF's masses and inertias x `model.mass_scale`, the plant's joint
friction `model.plant_viscous` / `model.plant_coulomb`, else the URDF's) is built as an MJCF from
the URDF's inertial data and integrated with classical RK4 (`rates.sim_substeps` steps per control
period, MuJoCo's forward dynamics in every stage, the torque held over the period, the contact
surfaces' spring-dampers - walls, spheres, cylinders, with regularised Coulomb friction (docs §8) -
and the smoothed joint friction F_s tanh(qd / 0.01) evaluated in every stage).
The robot side runs the law the session's `robot_side` names on a second MuJoCo model (the
controller's: the URDF's x `model_mass_scale`), saturates it at the torque limits, measures the
contact force through the force sensor's first-order low-pass, and closes the loop with `pathvel
serve` over Zenoh in lock-step: task query on `pathvel/{robot}/task` (model.urdf reduced to its
file name), the session's secret kept, every state tagged (HMAC-SHA256), each state waiting for the
authentic command with its `seq`, sigma integrated exactly for the constant commanded sigma_ddot,
the session released at the end.

Every task `serve` runs. Cartesian paths (kinds line, arc, helix, polyline - with a sphere
`path.surface` great circles with small-circle blends, docs §2): planar arms in their
`arm_plane` (horizontal or vertical, the force as [F.e1, F.e2]) and spatial arms (the force in
world axes). The impedance law (docs/mathematics.md §5) runs in the path
frame R = [t n b], transported along the curve from a start frame set by the plane normal, or on
a `path.surface` the surface frame (n the outward normal; see `Path`); a three-axis impedance
regulates the position, and on six or more joints holds the start orientation (k_r, critically
damped) - on a sphere or cylinder the start's kept in the path frame, with the frame's turning rate
as feed-forward (`robot_side.orientation_follows_frame`); a two-axis impedance on a spatial arm is
a planar task in the start frame's (t, n) plane, its binormal not regulated. q''* uses the
minimum-norm pseudo-inverse; redundant arms add the null-space posture along the joint path (the
IK of docs §2 with the task's `task_space` and `lock_joints`, on the curve itself, holding the
orientation the law holds). The model friction F_v qd + F_s sgn(qd) is compensated.
`robot_side.law = "computed_torque"` (controller robust) runs computed torque along that joint path.
Joint-space paths (kinds joint_spline - scipy's CubicSpline, not-a-knot, natural or clamped - and
joint_linear; knots by default uniform on [0, 1]): computed torque along the spline itself under
every controller (docs §9 (12), the session's `kp`, `kv`), the errors measured against the tool
point along the joint path in world axes (see `JointTask`).

    pathvel serve --listen tcp/127.0.0.1:7447 &
    python3 examples/mujoco_plant.py --task models/tasks/line_panda.toml \
        [--connect tcp/127.0.0.1:7447] [--robot ID] [--json] [--controller mpc|pvc|nominal|robust] \
        [--compare [--pathvel PATH]]

`--compare` also runs `pathvel simulate --task T --json --controller <the session's controller>
--out <tmp>` (binary from `--pathvel`; the controller is passed because `simulate` defaults to pvc
while `serve` runs the task's `controller.kind`, default mpc; the torque peaks come from its
sim.csv) and prints relative and absolute differences (exit status 1 when the duration, the mean
contact force, its normal part or the largest joint error differ by more than 0.5 %, or the torque limits are
exceeded by more than the embedded run's + 1e-6 of the largest limit: `failed` names them). `duration_s` is the `t`
of the state the service answers `finished` (the embedded summary's definition: cycles = duration
/ period + 1). Needs: python3 >= 3.11, mujoco, numpy, eclipse-zenoh.
"""

import argparse
import csv
import hashlib
import hmac
import json
import math
import os
import queue
import re
import subprocess
import sys
import tempfile
import time
import tomllib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import zenoh

GRAVITY = 9.81  # m/s^2, world -z (README: 19.620 N m = 2 kg * g * 1 m)
COULOMB_SMOOTHING = 0.01  # rad/s: the plant's F_s tanh(qd / 0.01) (docs §8)


# --------------------------------------------------------------------------------------------
# URDF -> MJCF
# --------------------------------------------------------------------------------------------

def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx  # URDF: fixed axes x, y, z


def matrix_quat(r):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(r, dtype=float).reshape(9))
    return q


def vec(text, default="0 0 0"):
    return [float(v) for v in (text if text is not None else default).split()]


def fmt(values):
    return " ".join(repr(float(v)) for v in values)


class Urdf:
    """The serial chain from the URDF's root to the tool link."""

    def __init__(self, path, tool_link=None):
        root = ET.parse(path).getroot()
        self.name = root.get("name")
        self.links = {l.get("name"): l for l in root.findall("link")}
        joints = root.findall("joint")
        self.child_joint = {j.find("child").get("link"): j for j in joints}
        parents = {j.find("parent").get("link") for j in joints}
        leaves = [l for l in self.links if l not in parents]
        if tool_link is None:
            if len(leaves) != 1:
                raise SystemExit(f"{path}: not a serial chain (leaves {leaves}); set model.tool_link")
            tool_link = leaves[0]
        chain = [tool_link]
        while chain[-1] in self.child_joint:
            chain.append(self.child_joint[chain[-1]].find("parent").get("link"))
        self.chain = chain[::-1]  # root first
        self.tool = tool_link
        self.joints = []  # moving joints in chain order: (name, type, effort, damping, friction)
        for link in self.chain[1:]:
            j = self.child_joint[link]
            if j.get("type") != "fixed":
                lim, dyn = j.find("limit"), j.find("dynamics")
                self.joints.append({
                    "name": j.get("name"), "type": j.get("type"),
                    "effort": float(lim.get("effort")) if lim is not None and lim.get("effort") else math.inf,
                    # position limits (continuous joints: none)
                    "lower": float(lim.get("lower", 0)) if lim is not None and j.get("type") != "continuous" else -math.inf,
                    "upper": float(lim.get("upper", 0)) if lim is not None and j.get("type") != "continuous" else math.inf,
                    "damping": float(dyn.get("damping", 0)) if dyn is not None else 0.0,
                    "friction": float(dyn.get("friction", 0)) if dyn is not None else 0.0,
                })

    def mjcf(self, mass_scale, damping, timestep):
        """MJCF of the chain: masses and inertias x mass_scale, joint damping (viscous), no limits,
        no contacts, a site `tool` at the tool link's origin."""
        out = [f'<mujoco model="{self.name}">',
               '<compiler angle="radian" autolimits="false"/>',
               f'<option timestep="{timestep!r}" gravity="0 0 {-GRAVITY!r}" integrator="RK4">'
               '<flag contact="disable" constraint="disable"/></option>',
               '<worldbody>']
        depth, k = 0, 0
        for link in self.chain[1:]:
            j = self.child_joint[link]
            o = j.find("origin")
            xyz = vec(o.get("xyz") if o is not None else None)
            rpy = vec(o.get("rpy") if o is not None else None)
            out.append(f'<body name="{link}" pos="{fmt(xyz)}" quat="{fmt(matrix_quat(rpy_matrix(rpy)))}">')
            depth += 1
            inertial = self.links[link].find("inertial")
            if inertial is not None:
                io = inertial.find("origin")
                ixyz = vec(io.get("xyz") if io is not None else None)
                irpy = vec(io.get("rpy") if io is not None else None)
                m = float(inertial.find("mass").get("value")) * mass_scale
                i = inertial.find("inertia")
                g = {a: float(i.get(a, 0)) * mass_scale for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
                if m > 0:
                    ri = rpy_matrix(irpy)
                    ii = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]],
                                   [g["ixz"], g["iyz"], g["izz"]]])
                    ib = ri @ ii @ ri.T  # the inertia in the link frame
                    out.append(f'<inertial pos="{fmt(ixyz)}" mass="{m!r}" '
                               f'fullinertia="{fmt([ib[0, 0], ib[1, 1], ib[2, 2], ib[0, 1], ib[0, 2], ib[1, 2]])}"/>')
            if j.get("type") != "fixed":
                axis = vec(j.find("axis").get("xyz") if j.find("axis") is not None else None, "1 0 0")
                kind = "slide" if j.get("type") == "prismatic" else "hinge"
                out.append(f'<joint name="{j.get("name")}" type="{kind}" axis="{fmt(axis)}" limited="false" '
                           f'damping="{damping[k]!r}" armature="0" frictionloss="0"/>')
                k += 1
            if link == self.tool:
                out.append('<site name="tool" pos="0 0 0"/>')
        out.append("</body>" * depth)
        out.append("</worldbody></mujoco>")
        return "\n".join(out)


class Kin:
    """The tool and the dynamics at one state: x, R (tool rotation), Jp / Jr (linear / angular rows,
    world axes, at the tool point), Jp_dot qd / Jr_dot qd, M, bias = C qd + G."""

    __slots__ = ("x", "R", "Jp", "Jr", "jdp", "jdr", "M", "bias")


class Robot:
    """One MuJoCo model of the chain with the quantities the law and the plant need."""

    def __init__(self, urdf, mass_scale, viscous, coulomb, timestep):
        self.m = mujoco.MjModel.from_xml_string(urdf.mjcf(mass_scale, viscous, timestep))
        self.d = mujoco.MjData(self.m)
        self.n = self.m.nv
        self.site = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self.coulomb = np.asarray(coulomb, dtype=float)
        self.jp = np.zeros((3, self.n))
        self.jr = np.zeros((3, self.n))
        self.jpd = np.zeros((3, self.n))
        self.jrd = np.zeros((3, self.n))
        self.M = np.zeros((self.n, self.n))

    def at(self, q, qd):
        d = self.d
        d.qpos[:] = q
        d.qvel[:] = qd
        d.qfrc_applied[:] = 0
        mujoco.mj_forward(self.m, d)
        mujoco.mj_jacSite(self.m, d, self.jp, self.jr, self.site)
        mujoco.mj_jacDot(self.m, d, self.jpd, self.jrd, d.site_xpos[self.site], self.m.site_bodyid[self.site])
        mujoco.mj_fullM(self.m, d, self.M)
        k = Kin()
        k.x, k.R = d.site_xpos[self.site].copy(), d.site_xmat[self.site].reshape(3, 3).copy()
        k.Jp, k.Jr = self.jp.copy(), self.jr.copy()
        k.jdp, k.jdr = self.jpd @ np.asarray(qd), self.jrd @ np.asarray(qd)
        # qfrc_bias: C qd + G (MuJoCo's damping is in qfrc_passive, not here)
        k.M, k.bias = self.M.copy(), d.qfrc_bias.copy()
        return k


def rotation_log(r):
    """log(R) as a rotation vector (the axis in the frame R acts in, times the angle)."""
    quat, v = np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(r).reshape(9))
    mujoco.mju_quat2Vel(v, quat, 1.0)
    return v


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def axis_rotation(axis, angle):
    k = skew(axis)
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


def vee(a):
    """The vector of a matrix's skew part: vee([w]x) = w."""
    return 0.5 * np.array([a[2, 1] - a[1, 2], a[0, 2] - a[2, 0], a[1, 0] - a[0, 1]])


# --------------------------------------------------------------------------------------------
# Paths (Cartesian, by arc length): line, polyline with circular blends, arc, helix; the path frame
# --------------------------------------------------------------------------------------------

class Surface:
    """`path.surface` (docs §5): the outward unit normal n at a curve point c and its derivatives
    along the curve - a plane's constant normal; a sphere's n = (c - o)/r; a cylinder's
    n = P (c - a)/r, P = I - w w^T - so n' = P c'/r, n'' = P c''/r (P = I on the sphere)."""

    def __init__(self, spec):
        self.kind = spec["kind"]
        if self.kind == "plane":
            self.n = unit(spec["normal"])
        elif self.kind in ("sphere", "cylinder"):
            self.o = np.array(spec["center" if self.kind == "sphere" else "point"], float)
            self.r = float(spec["radius"])
            w = unit(spec["axis"]) if self.kind == "cylinder" else np.zeros(3)
            self.P = np.eye(3) - np.outer(w, w)
        else:
            raise SystemExit(f"path.surface.kind = {self.kind!r}: this plant knows plane, sphere and cylinder")
        self.curved = self.kind != "plane"

    def normal(self, c, c1, c2):
        """n, n', n'' at the curve point c (c', c'' its derivatives by arc length)."""
        if not self.curved:
            return self.n.copy(), np.zeros(3), np.zeros(3)
        return self.P @ (c - self.o) / self.r, self.P @ c1 / self.r, self.P @ c2 / self.r


class Path:
    """Pieces: ("line", p0, t, length), ("arc", centre, u, d_in, radius, angle, axis) or ("helix",
    a_0, u, v, radius, angle, w, h, l, w_hat, torsion) (docs §2: c = a_0 + r (cos phi u + sin phi v)
    + h phi w, phi = s / l), with the path frame R = [t n b] transported along them
    (rotation-minimising: constant on a line, turned about the arc's axis on an arc, along a helix
    the screw's turn about w_hat = u x v at 1/l untwisted by the torsion about the tangent:
    R(s) = Rot(w_hat, s/l) R_0 Rot_x(-torsion s), docs §5 "Which frame"). The start frame from the
    plane normal p and the first tangent t: b = p, n = p x t when t lies in the plane (every planar
    curve); otherwise, for a three-axis impedance, n = p x t normalised and b = t x n (docs §5: when
    |p x t| < 0.42 the world axis least aligned with t - the first of x, y, z on a tie - replaces
    p), and for a two-axis one b = p's part normal to t, normalised (n then lies in the plane).
    A curve on a surface (`path.surface`) has the surface frame instead: n the outward surface
    normal, b = t x n, R' and R'' from the curve's derivatives (docs §5)."""

    def __init__(self, spec, p, e1, axes):
        kind = spec.get("kind", "line")
        self.pieces = []
        self.surface = Surface(spec["surface"]) if spec.get("surface") else None
        if kind == "line":
            self._line(np.array(spec["start"], float), np.array(spec["end"], float))
        elif kind == "polyline" and self.surface is not None and self.surface.kind == "sphere":
            self._sphere_polyline([np.array(v, float) for v in spec["points"]],
                                  float(spec.get("blend_radius", 0.0)))
        elif kind == "polyline":
            pts = [np.array(v, float) for v in spec["points"]]
            r = float(spec.get("blend_radius", 0.0))
            cur = pts[0]
            for i in range(1, len(pts) - 1):
                din, dout = unit(pts[i] - pts[i - 1]), unit(pts[i + 1] - pts[i])
                theta = math.acos(max(-1.0, min(1.0, float(din @ dout))))
                if r <= 0 or theta < 1e-12:
                    self._line(cur, pts[i])
                    cur = pts[i]
                    continue
                dt = r * math.tan(theta / 2)  # tangent length: the arc's radius is blend_radius
                a = pts[i] - dt * din
                self._line(cur, a)
                self._arc(a + r * unit(dout - (dout @ din) * din), a, din, theta)
                cur = pts[i] + dt * dout
            self._line(cur, pts[-1])
        elif kind == "arc":
            c, s = np.array(spec["center"], float), np.array(spec["start"], float)
            sweep = math.radians(float(spec["sweep_deg"]))
            din = np.cross(unit(spec.get("normal", [0, 0, 1])), unit(s - c)) * (1 if sweep > 0 else -1)
            self._arc(c, s, din, abs(sweep))
        elif kind == "helix":
            self._helix(spec)
        else:
            raise SystemExit(f"path.kind = {kind!r}: this plant knows line, polyline, arc and helix "
                             "(and the joint-space joint_spline and joint_linear)")
        self.lengths = [v[3] if v[0] == "line" else v[4] * v[5] if v[0] == "arc" else v[8] * v[5]
                        for v in self.pieces]
        self.starts = np.concatenate([[0.0], np.cumsum(self.lengths)])
        self.length = float(self.starts[-1])
        t0 = self._tangent(self.pieces[0])
        p, e1 = unit(p), unit(e1)
        if abs(t0 @ p) < 1e-9:
            b0 = p
            R = np.column_stack([t0, np.cross(b0, t0), b0])
        elif axes == 3:
            # docs §5 "Which frame": n_0 = p x t_0 normalised, the world axis least aligned with
            # t_0 replacing p when |p x t_0| < 0.42 (t_0 within 25 degrees of p); b_0 = t_0 x n_0
            if np.linalg.norm(np.cross(p, t0)) < 0.42:
                p = np.eye(3)[int(np.argmin(np.abs(t0)))]
            n0 = unit(np.cross(p, t0))
            R = np.column_stack([t0, n0, np.cross(t0, n0)])
        else:
            b0 = e1 if np.linalg.norm(np.cross(p, t0)) < 1e-9 else unit(p - (p @ t0) * t0)
            R = np.column_stack([t0, np.cross(b0, t0), b0])
        self.frames = []  # the frame at each piece's start
        for v in self.pieces:
            t = self._tangent(v)
            axis = np.cross(R[:, 0], t)  # a corner without a blend: the smallest rotation onto t
            if np.linalg.norm(axis) > 1e-12:
                R = axis_rotation(unit(axis), math.atan2(np.linalg.norm(axis), float(R[:, 0] @ t))) @ R
            self.frames.append(R)
            if v[0] == "arc":
                R = axis_rotation(v[6], v[5]) @ R
            elif v[0] == "helix":
                L = v[8] * v[5]
                R = axis_rotation(v[9], v[5]) @ R @ axis_rotation(np.array([1.0, 0.0, 0.0]), -v[10] * L)
        if self.surface is not None:
            self.frames = [self.eval(s)[3] for s in self.starts[:-1]]

    def _line(self, p0, p1):
        L = float(np.linalg.norm(p1 - p0))
        if L > 1e-15:
            self.pieces.append(("line", p0.copy(), (p1 - p0) / L, L))

    def _arc(self, centre, start, din, angle):
        r = float(np.linalg.norm(start - centre))
        u = (centre - start) / r  # towards the centre
        self.pieces.append(("arc", centre, u, din, r, angle, np.cross(din, u)))

    def _circle(self, centre, start, axis, angle):
        """An arc about the unit `axis` (right-handed) through `centre`, from `start`, over `angle`."""
        r = float(np.linalg.norm(start - centre))
        u = (centre - start) / r
        din = np.cross(u, axis)  # axis x (start - centre) / r: the direction it starts in
        self.pieces.append(("arc", centre.copy(), u, din, r, angle, np.cross(din, u)))

    def _sphere_polyline(self, pts, rb):
        """A polyline on the sphere `path.surface` (docs §2): the points projected radially onto it
        (unit directions P from the centre o), joined by great circles; at a corner P turning by phi
        between the unit tangents t_in, t_out the blend is the small circle of radius r_b tangent
        to both: angular radius rho = asin(r_b/R), interior half-angle beta/2 = (pi - phi)/2, pole
        C = P cos d + m sin d (m the unit of t_out - t_in, sin d = sin rho / sin(beta/2)), tangent
        points P cos x -+ t_in/out sin x (tan x = tan d cos(beta/2)), centre o + R cos rho C; each
        great circle is cut by x at both ends."""
        o, R = self.surface.o, self.surface.r
        P = [unit(p - o) for p in pts]
        if len(P) < 2:
            raise SystemExit("path.points: at least two points")
        g = []  # each great circle's unit axis (right-handed from P_i towards P_i+1) and angle
        for a, b in zip(P[:-1], P[1:]):
            c = np.cross(a, b)
            if np.linalg.norm(c) < 1e-12:
                raise SystemExit("path.points: consecutive points on the sphere coincide or are antipodal")
            g.append((unit(c), math.atan2(float(np.linalg.norm(c)), float(a @ b))))
        cut = [0.0] * len(P)  # the angle x each great circle is cut by at that point
        blends = [None] * len(P)
        rho = math.asin(rb / R) if 0 < rb < R else None
        if rb >= R:
            raise SystemExit(f"path.blend_radius {rb} >= the sphere's radius {R}")
        for i in range(1, len(P) - 1):
            t_in, t_out = np.cross(g[i - 1][0], P[i]), np.cross(g[i][0], P[i])
            phi = math.atan2(float(np.linalg.norm(np.cross(t_in, t_out))), float(t_in @ t_out))
            if rho is None or phi < 1e-12:
                continue
            half = 0.5 * (math.pi - phi)  # beta / 2
            d = math.asin(min(1.0, math.sin(rho) / math.sin(half)))
            x = math.atan(math.tan(d) * math.cos(half))
            m = unit(t_out - t_in)
            C = P[i] * math.cos(d) + m * math.sin(d)
            T1 = P[i] * math.cos(x) - t_in * math.sin(x)
            T2 = P[i] * math.cos(x) + t_out * math.sin(x)
            cut[i] = x
            blends[i] = (C, T1, T2)
        for i in range(len(P) - 1):
            axis, theta = g[i]
            span = theta - cut[i] - cut[i + 1]
            if span < -1e-12:
                raise SystemExit(f"path: the blends at points {i} and {i + 1} overlap on the great circle between them")
            if span > 1e-15:
                self._circle(o, o + R * (axis_rotation(axis, cut[i]) @ P[i]), axis, span)
            if i + 1 < len(P) - 1 and blends[i + 1] is not None:
                C, T1, T2 = blends[i + 1]
                centre = o + R * math.cos(rho) * C
                v1, v2 = o + R * T1 - centre, o + R * T2 - centre
                # turn about +-C, the sense that continues the incoming great circle at T1
                a = C if float(np.cross(C, v1) @ np.cross(axis, T1)) > 0 else -C
                ang = math.atan2(float(np.cross(v1, v2) @ a), float(v1 @ v2)) % (2 * math.pi)
                self._circle(centre, o + R * T1, a, ang)

    def _helix(self, spec):
        """docs §2: about the unit axis w (`normal`, default z) through `center`, from `start`; r the
        start's distance from the axis, u the unit radial at the start, v = +-w x u the direction
        it turns (the sign of sweep_deg), h = pitch / 2 pi the advance along w per radian
        travelled, l = sqrt(r^2 + h^2); w_hat = u x v, the torsion h (w . w_hat) / l^2."""
        a = np.array(spec["center"], float)
        w = unit(spec.get("normal", [0, 0, 1]))
        s = np.array(spec["start"], float)
        sweep = math.radians(float(spec["sweep_deg"]))
        h = float(spec.get("pitch", 0.0)) / (2 * math.pi)
        a0 = a + float((s - a) @ w) * w  # the axis point at the start's height
        r = float(np.linalg.norm(s - a0))
        u = (s - a0) / r
        v = np.cross(w, u) * (1 if sweep > 0 else -1)
        ell = math.sqrt(r * r + h * h)
        what = np.cross(u, v)
        self.pieces.append(("helix", a0, u, v, r, abs(sweep), w, h, ell, what, h * float(w @ what) / (ell * ell)))

    @staticmethod
    def _tangent(v):
        """The unit tangent at a piece's start."""
        if v[0] == "line":
            return v[2]
        if v[0] == "arc":
            return v[3]
        return (v[4] * v[3] + v[7] * v[6]) / v[8]

    def eval(self, s):
        """c(s), c'(s), c''(s), R(s), R'(s), R''(s)."""
        s = min(max(s, 0.0), self.length)
        i = int(np.searchsorted(self.starts, s, side="right")) - 1
        i = min(max(i, 0), len(self.pieces) - 1)
        v, ls = self.pieces[i], s - self.starts[i]
        if v[0] == "line":
            x, d1, d2, d3 = v[1] + ls * v[2], v[2].copy(), np.zeros(3), np.zeros(3)
        elif v[0] == "arc":
            _, c, u, din, r, _, axis = v
            ph = ls / r
            x = c + r * (-u * math.cos(ph) + din * math.sin(ph))
            d1 = u * math.sin(ph) + din * math.cos(ph)
            d2 = (u * math.cos(ph) - din * math.sin(ph)) / r
            d3 = -d1 / (r * r)
        else:
            _, a0, u, hv, r, _, w, h, ell, what, tor = v
            ph = ls / ell
            cp, sp = math.cos(ph), math.sin(ph)
            x = a0 + r * (cp * u + sp * hv) + h * ph * w
            d1 = (r * (-sp * u + cp * hv) + h * w) / ell
            d2 = -r * (cp * u + sp * hv) / (ell * ell)
            d3 = r * (sp * u - cp * hv) / ell ** 3
        if self.surface is not None:
            # t = c', n the outward normal, b = t x n; b' = t' x n + t x n',
            # b'' = t'' x n + 2 t' x n' + t x n''
            n, n1, n2 = self.surface.normal(x, d1, d2)
            b = np.cross(d1, n)
            b1 = np.cross(d2, n) + np.cross(d1, n1)
            b2 = np.cross(d3, n) + 2 * np.cross(d2, n1) + np.cross(d1, n2)
            return x, d1, d2, np.column_stack([d1, n, b]), np.column_stack([d2, n1, b1]), \
                np.column_stack([d3, n2, b2])
        R = self.frames[i]
        if v[0] == "line":
            z = np.zeros((3, 3))
            return x, d1, d2, R, z, z
        if v[0] == "helix":
            # R = Rot(w_hat, s/l) R_0 Rot_x(-tau s); R' = A R - tau R B,
            # R'' = A^2 R - 2 tau A R B + tau^2 R B^2, A = [w_hat]x / l, B = [e_x]x
            A, B = skew(what) / ell, skew(np.array([1.0, 0.0, 0.0]))
            R = axis_rotation(what, ph) @ R @ axis_rotation(np.array([1.0, 0.0, 0.0]), -tor * ls)
            return x, d1, d2, R, A @ R - tor * R @ B, A @ A @ R - 2 * tor * A @ R @ B + tor * tor * R @ B @ B
        k = skew(axis) / r
        R = axis_rotation(axis, ph) @ R
        return x, d1, d2, R, k @ R, k @ k @ R


# --------------------------------------------------------------------------------------------
# The robot side: the impedance law of docs/mathematics.md §5 and computed torque
# --------------------------------------------------------------------------------------------

class Task:
    """What the law, the joint path and the plant share: the path and its frame, the task rows, the
    force axes and the held orientation.

    Planar tasks (`robot_side.arm_plane` set): the in-plane rows P = [e1; e2] of the position
    Jacobian, the force as [F.e1, F.e2]. Spatial tasks: the force in world axes; with a three-axis
    impedance the position rows, and the orientation rows too on six or more joints (the start
    orientation held; on a sphere or cylinder, `robot_side.orientation_follows_frame`, the start's
    kept in the path frame: R_d = R(sigma) R(sigma_0)^T R_0); with a two-axis impedance the rows of
    the plane of the start frame's tangent and normal, P = [t0; n0], and no orientation - a planar
    task in that plane."""

    def __init__(self, model, spec, rs, n):
        self.model = model
        plane = rs.get("arm_plane")
        self.planar = plane is not None
        if self.planar:
            e1, e2 = (np.array(v, float) for v in plane)
        else:
            pl = spec.get("plane", {})
            e1, e2 = np.array(pl.get("e1", [1, 0, 0]), float), np.array(pl.get("e2", [0, 1, 0]), float)
        self.axes = len(rs["stiffness"])  # impedance axes: 2 (tangent, normal) or 3 (+ binormal)
        self.path = Path(spec, np.cross(e1, e2), e1, self.axes)
        self.Pf = np.vstack([e1, e2]) if self.planar else np.eye(3)  # world -> wire force / IK position
        self.P = self.path.frames[0][:, :2].T if self.axes == 2 and not self.planar else self.Pf  # task rows
        self.orientation = not self.planar and n >= 6 and self.axes == 3
        q_start = np.array(rs["q_start"], float)
        self.R0 = model.at(q_start, np.zeros(n)).R  # the start orientation
        self.delta = float(rs.get("normal_offset", 0.0))
        self.s0 = float(rs["path_range"][0])
        self.follow = bool(rs.get("orientation_follows_frame", False)) and self.orientation
        self.Rs0 = self.path.eval(self.s0)[3]  # R(sigma_0)
        surface = self.path.surface
        if surface is not None and self.orientation:
            # docs §5: the start orientation is q_init's turned by the smallest rotation taking its
            # z axis onto -n(sigma_0); q_start (the service's IK) should carry it
            Ri = model.at(np.array(spec["q_init"], float), np.zeros(n)).R
            z, target = Ri[:, 2], -self.Rs0[:, 1]
            axis = np.cross(z, target)
            turned = Ri
            if np.linalg.norm(axis) > 1e-15:
                turned = axis_rotation(unit(axis), math.atan2(np.linalg.norm(axis), float(z @ target))) @ Ri
            off = float(np.linalg.norm(rotation_log(self.R0 @ turned.T)))
            if off > 1e-6:
                sys.stderr.write(f"warning: q_start's tool orientation is {off:.3e} rad from q_init's "
                                 "turned onto the inward normal\n")
        if surface is not None and surface.curved and self.orientation and not self.follow:
            sys.stderr.write("warning: a pose task on a sphere or cylinder without "
                             "robot_side.orientation_follows_frame: holding the start orientation\n")

    def reference(self, s):
        """x_r, x_r', x_r'' (the curve offset by delta along the frame normal) and R, R', R''; for a
        two-axis impedance the binormal columns of R', R'' are zero (the binormal entry of e_ddot
        is not regulated: none at all, frame terms included)."""
        c, c1, c2, R, R1, R2 = self.path.eval(s)
        if self.axes == 2:
            R1, R2 = R1.copy(), R2.copy()
            R1[:, 2] = R2[:, 2] = 0.0
        d = self.delta
        return c + d * R[:, 1], c1 + d * R1[:, 1], c2 + d * R2[:, 1], R, R1, R2

    def held(self, s):
        """The held orientation R_d(sigma) and its turning rates per arc length w, w' (R' R^T =
        [w]x, [w']x = the skew part of R'' R^T + R' R'^T; both 0 for a fixed orientation)."""
        if not self.follow:
            return self.R0, np.zeros(3), np.zeros(3)
        _, _, _, R, R1, R2 = self.path.eval(s)
        return R @ self.Rs0.T @ self.R0, vee(R1 @ R.T), vee(R2 @ R.T + R1 @ R1.T)

    def rows(self, k):
        """The task Jacobian and J_dot qd: [P Jp (; Jr)], [P Jp_dot qd (; Jr_dot qd)]."""
        if self.orientation:
            return np.vstack([k.Jp, k.Jr]), np.concatenate([k.jdp, k.jdr])
        return self.P @ k.Jp, self.P @ k.jdp


class JointPath:
    """f(sigma): the IK of docs §2 on the model - the task coordinates on the path's curve c(sigma)
    (the planar position, the position, or the position and the held orientation R_d(sigma) for
    task_space = "pose"), the remaining joints locked at q_start's values - by Newton from the
    previous solution (q_start's branch); A f' = [c'; w; 0], A f'' = [c''; w'; 0] - [J_dot(f, f') f';
    0] (w = w' = 0 for a fixed orientation). The curve, not the reference c + delta n of the law:
    q_start, the service's IK at sigma_0, stands on c(sigma_0) (docs §2 calls the curve x_r)."""

    def __init__(self, model, task, spec, q_start):
        self.model, self.task = model, task
        q_start = np.array(q_start, float)
        n = len(q_start)
        space = spec.get("task_space", "planar" if n == 2 else "pose")
        self.pose = space == "pose"
        dims = 2 if space == "planar" else 6 if self.pose else 3
        lock = spec.get("lock_joints", list(range(dims, n)))
        self.L = np.eye(n)[lock]
        self.locked = q_start[lock]
        self.q_last = q_start
        self.cache = (None, None)

    def rows(self, k):
        """A (the task rows and the locked joints' unit rows) and the task rows' J_dot qd."""
        P = self.task.Pf
        if self.pose:
            return np.vstack([P @ k.Jp, k.Jr, self.L]), np.concatenate([P @ k.jdp, k.jdr])
        return np.vstack([P @ k.Jp, self.L]), P @ k.jdp

    def rhs(self, v, w, jd=0.0):
        """[P v (; w for the orientation) - jd; 0 for the locked joints]."""
        task = np.concatenate([self.task.Pf @ v, w]) if self.pose else self.task.Pf @ v
        return np.concatenate([task - jd, np.zeros(len(self.locked))])

    def eval(self, s):
        if self.cache[0] == s:
            return self.cache[1]
        P = self.task.Pf
        Rd, w, w1 = self.task.held(s)
        xr, xr1, xr2, *_ = self.task.path.eval(s)  # the curve itself: normal_offset is the law's
        q = self.q_last.copy()
        zero = np.zeros_like(q)
        for _ in range(50):
            k = self.model.at(q, zero)
            r = [P @ (xr - k.x)] + ([-rotation_log(k.R @ Rd.T)] if self.pose else []) + [self.locked - self.L @ q]
            r = np.concatenate(r)
            if np.linalg.norm(r) < 1e-13:
                break
            q = q + np.linalg.solve(self.rows(k)[0], r)
        self.q_last = q
        A = self.rows(self.model.at(q, zero))[0]
        f1 = np.linalg.solve(A, self.rhs(xr1, w))
        f2 = np.linalg.solve(A, self.rhs(xr2, w1, self.rows(self.model.at(q, f1))[1]))
        self.cache = (s, (q, f1, f2))
        return q, f1, f2


JOINT_PATHS = ("joint_spline", "joint_linear")


class JointSpline:
    """A joint-space path q_r(sigma) (docs §2): `joint_spline` - per joint the cubic spline of
    scipy's CubicSpline through the waypoints at the knots (default uniform on [0, 1]), with its
    end conditions `not-a-knot` (default; two points: the straight line, three: the parabola, as
    scipy), `natural` (q'' = 0 at both ends) or `clamped` (q' = 0 at both ends) - or `joint_linear`,
    straight segments (q'' = 0). A knot belongs to the piece it starts (scipy's PPoly), sigma outside
    the knots is clamped to them."""

    def __init__(self, spec):
        self.kind = spec["kind"]
        y = np.array(spec["waypoints"], float)
        if y.ndim != 2 or len(y) < 2:
            raise SystemExit("path.waypoints: at least two waypoints of the joints")
        x = np.array(spec["knots"], float) if spec.get("knots") is not None else np.linspace(0.0, 1.0, len(y))
        if len(x) != len(y) or np.any(np.diff(x) <= 0):
            raise SystemExit("path.knots: one per waypoint, strictly increasing")
        self.x, self.y = x, y
        self.length = float(x[-1] - x[0])  # the path range sigma_f - sigma_0
        h = np.diff(x)[:, None]
        slope = np.diff(y, axis=0) / h
        if self.kind == "joint_linear":
            self.c = np.stack([np.zeros_like(slope), np.zeros_like(slope), slope, y[:-1]])
            return
        bc = spec.get("end_condition", "not-a-knot")
        if bc not in ("not-a-knot", "natural", "clamped"):
            raise SystemExit(f"path.end_condition = {bc!r}: not-a-knot, natural or clamped")
        m = len(x)
        if bc == "not-a-knot" and m == 2:  # scipy: the straight line
            d = np.vstack([slope, slope])
        elif bc == "not-a-knot" and m == 3:  # scipy: the parabola through the three points
            A = np.array([[1.0, 1.0, 0.0], [h[1, 0], 2 * (h[0, 0] + h[1, 0]), h[0, 0]], [0.0, 1.0, 1.0]])
            b = np.vstack([2 * slope[0], 3 * (h[1] * slope[0] + h[0] * slope[1]), 2 * slope[1]])
            d = np.linalg.solve(A, b)
        else:
            # the first derivatives d at the knots: C2 at the interior knots plus the end rows
            A, b = np.zeros((m, m)), np.zeros((m, y.shape[1]))
            for i in range(1, m - 1):
                A[i, i - 1:i + 2] = h[i, 0], 2 * (h[i - 1, 0] + h[i, 0]), h[i - 1, 0]
                b[i] = 3 * (h[i] * slope[i - 1] + h[i - 1] * slope[i])
            if bc == "clamped":
                A[0, 0] = A[-1, -1] = 1.0  # q' = 0
            elif bc == "natural":
                A[0, :2], b[0] = (2.0, 1.0), 3 * slope[0]  # q'' = 0
                A[-1, -2:], b[-1] = (1.0, 2.0), 3 * slope[-1]
            else:  # not-a-knot: q''' continuous at the second and the last but one knot
                h0, h1, hl, hm = h[0, 0], h[1, 0], h[-1, 0], h[-2, 0]
                A[0, :2] = h1, h0 + h1
                b[0] = ((h0 + 2 * (h0 + h1)) * h1 * slope[0] + h0 * h0 * slope[1]) / (h0 + h1)
                A[-1, -2:] = hl + hm, hm
                b[-1] = (hl * hl * slope[-2] + (2 * (hm + hl) + hl) * hm * slope[-1]) / (hm + hl)
            d = np.linalg.solve(A, b)
        t = (d[:-1] + d[1:] - 2 * slope) / h
        # per piece: q = c0 u^3 + c1 u^2 + c2 u + c3, u = sigma - x_i
        self.c = np.stack([t / h, (slope - d[:-1]) / h - t, d[:-1], y[:-1]])

    def eval(self, s):
        """q_r, q_r', q_r'' at sigma."""
        s = min(max(s, self.x[0]), self.x[-1])
        i = min(max(int(np.searchsorted(self.x, s, side="right")) - 1, 0), len(self.x) - 2)
        u = s - self.x[i]
        c0, c1, c2, c3 = self.c[:, i]
        return ((c0 * u + c1) * u + c2) * u + c3, (3 * c0 * u + 2 * c1) * u + c2, 6 * c0 * u + 2 * c1


class JointTask:
    """What the run shares on a joint-space path (free motion: computed torque along q_r, no path
    frame, no held orientation): the reference is the tool point along the joint path, x_r(sigma) =
    x(q_r(sigma)), and the deviation is measured in world axes (R = I: the summary's tangential,
    normal and binormal errors are its x, y, z components). The force on the wire: [F.e1, F.e2]
    with `robot_side.arm_plane` set, else world axes (F = 0 here: no contact surfaces)."""

    axes = 3
    orientation = False

    def __init__(self, model, spline, rs):
        self.model, self.path = model, spline
        plane = rs.get("arm_plane")
        self.planar = plane is not None
        self.Pf = np.vstack([np.array(v, float) for v in plane]) if self.planar else np.eye(3)
        self.zero = np.zeros(len(rs["q_start"]))

    def reference(self, s):
        """x_r = the tool point at q_r(sigma) and the world axes as its frame (R = I)."""
        x = self.model.at(self.path.eval(s)[0], self.zero).x
        return x, None, None, np.eye(3), None, None


class ImpedanceLaw:
    """tau = M^ q''* + C^ qd + G^ + F^(qd) - J^T F (docs §5), q''* = J+ (a* - J_dot qd) with the
    minimum-norm J+ = J^T (J J^T)^-1, on redundant arms plus the null-space posture
    (I - J+ J)(f' sdd + f'' sd^2 + k_n (f' sd - qd) + k_s (f - q) - k_l (q - sat(q))) along the joint
    path f, sat clamping q to joint_limit_margin x range inside each position limit; the
    orientation rows of a* are w sdd + w' sd^2 - k_r log(R_tool R_d^T) - 2 sqrt(k_r) (omega - w sd)."""

    def __init__(self, model, task, joint_path, rs, joints):
        self.model, self.task, self.jp = model, task, joint_path
        lower = np.array([j["lower"] for j in joints], float)
        upper = np.array([j["upper"] for j in joints], float)
        band = float(rs.get("joint_limit_margin", 0.1)) * (upper - lower)
        finite = np.isfinite(band) & (band > 0)
        self.guard_lo = np.where(finite, lower + np.where(finite, band, 0), -np.inf)
        self.guard_hi = np.where(finite, upper - np.where(finite, band, 0), np.inf)
        self.kl = float(rs.get("joint_limit_stiffness", 100.0))
        self.K = np.array(rs["stiffness"], float)
        self.D = np.array(rs["damping"], float)
        self.Mv = np.array(rs["mass"], float)
        self.kr = float(rs["rotational_stiffness"])
        self.kn, self.ks = float(rs["null_damping"]), float(rs["null_stiffness"])
        self.fv = np.array(rs["friction_viscous"], float)
        self.fs = np.array(rs["friction_coulomb"], float)

    def torque(self, s, sd, sdd, q, qd, F):
        t, k = self.task, self.model.at(q, qd)
        xr, xr1, xr2, R, R1, R2 = t.reference(s)
        e = k.x - xr
        ed = k.Jp @ qd - xr1 * sd
        Rd, Rdd = R1 * sd, R1 * sdd + R2 * sd * sd
        eD, edD, fD = R.T @ e, Rd.T @ e + R.T @ ed, R.T @ (t.Pf.T @ np.asarray(F, float))
        m = t.axes
        eddD = np.zeros(3)  # the binormal entry of a two-axis impedance is not regulated
        eddD[:m] = (fD[:m] - self.D * edD[:m] - self.K * eD[:m]) / self.Mv
        a = xr1 * sdd + xr2 * sd * sd + R @ (eddD - Rdd.T @ e - 2 * Rd.T @ ed)
        a = t.P @ a
        if t.orientation:
            # w_dot* = w sdd + w' sd^2 - k_r log(R_tool R_d^T) - 2 sqrt(k_r) (omega - w sd)
            Rd, w, w1 = t.held(s)
            om = k.Jr @ qd
            a = np.concatenate([a, w * sdd + w1 * sd * sd - self.kr * rotation_log(k.R @ Rd.T)
                                - 2 * math.sqrt(self.kr) * (om - w * sd)])
        J, jd = t.rows(k)
        Jpinv = J.T @ np.linalg.inv(J @ J.T)
        qdd = Jpinv @ (a - jd)
        if J.shape[0] < len(q):
            f, f1, f2 = self.jp.eval(s)
            posture = f1 * sdd + f2 * sd * sd + self.kn * (f1 * sd - qd) + self.ks * (f - q)
            posture = posture - self.kl * (q - np.clip(q, self.guard_lo, self.guard_hi))
            qdd = qdd + posture - Jpinv @ (J @ posture)
        fric = self.fv * qd + self.fs * np.sign(qd)
        return k.M @ qdd + k.bias + fric - (t.Pf @ k.Jp).T @ np.asarray(F, float), k


class ComputedTorqueLaw:
    """tau = M(q)(f' sdd + f'' sd^2 + kv e_dot + kp e) + n(q, qd) + friction, e = f(sigma) - q,
    e_dot = f' sd - qd (docs §9 (12)): `robust` along a Cartesian path's joint path, and every
    controller along a joint-space path (`[joint_impedance]`'s gains; the measured force is not
    compensated). The friction is the model's F_v qd + F_s sgn(qd) of `robot_side`."""

    def __init__(self, model, joint_path, rs):
        self.model, self.jp = model, joint_path
        self.kp = np.array(rs["kp"], float)
        self.kv = np.array(rs["kv"], float)
        self.fv = np.array(rs["friction_viscous"], float)
        self.fs = np.array(rs["friction_coulomb"], float)

    def torque(self, s, sd, sdd, q, qd, F):
        f, f1, f2 = self.jp.eval(s)
        k = self.model.at(q, qd)
        e, ed = f - q, f1 * sd - qd
        fric = self.fv * qd + self.fs * np.sign(qd)
        return k.M @ (f1 * sdd + f2 * sd * sd + self.kv * ed + self.kp * e) + k.bias + fric, k


# --------------------------------------------------------------------------------------------
# The plant: RK4 on MuJoCo's forward dynamics, contact surfaces, force sensor, encoders
# --------------------------------------------------------------------------------------------

SLIP_SPEED = 1e-3  # m/s: v_s of the regularised Coulomb friction (docs §8)


def contact_surfaces(env):
    """`[environment]` walls, spheres and cylinders as (kind, point, direction, radius, K_w, D_w, mu):
    a wall's normal, a cylinder's unit axis."""
    out = []
    for w in env.get("walls", []):
        out.append(("wall", np.array(w["point"], float), unit(w["normal"]), 0.0,
                    float(w["stiffness"]), float(w.get("damping", 0.0)), float(w.get("friction", 0.0))))
    for b in env.get("spheres", []):
        out.append(("sphere", np.array(b["center"], float), np.zeros(3), float(b["radius"]),
                    float(b["stiffness"]), float(b.get("damping", 0.0)), float(b.get("friction", 0.0))))
    for c in env.get("cylinders", []):
        out.append(("cylinder", np.array(c["point"], float), unit(c["axis"]), float(c["radius"]),
                    float(c["stiffness"]), float(c.get("damping", 0.0)), float(c.get("friction", 0.0))))
    return out


class Plant:
    def __init__(self, robot, surfaces, force_filter_s, force_noise_n, encoder_resolution, seed, task):
        self.r = robot
        self.surfaces = surfaces
        self.tf = float(force_filter_s)
        self.noise = float(force_noise_n)
        self.res = float(encoder_resolution)
        self.rng = np.random.default_rng(seed)
        self.task = task
        self.F = np.zeros(3)  # sensor state (world)
        self.q_meas_prev = None

    def contact_force(self, x, xd):
        """The force the surfaces apply at the tool point and its normal part (docs §8): outward
        normal n and penetration p (positive inside) per surface, for p > 0 f_n = max(0, K_w p +
        D_w p_dot), p_dot = -xd.n, and f = f_n n - mu f_n v_t / sqrt(|v_t|^2 + v_s^2), v_t = xd -
        (xd.n) n; the surfaces add (the normal part: the sum of their f_n)."""
        f, fn = np.zeros(3), 0.0
        for kind, a, u, r, kw, dw, mu in self.surfaces:
            if kind == "wall":
                n, pen = u, float((a - x) @ u)
            else:
                d = x - a if kind == "sphere" else (x - a) - float((x - a) @ u) * u
                dist = float(np.linalg.norm(d))
                if dist >= r or dist == 0.0:
                    continue
                n, pen = d / dist, r - dist
            if pen <= 0:
                continue
            vn = float(xd @ n)
            mag = max(0.0, kw * pen - dw * vn)
            fn += mag
            f += mag * n
            if mu > 0 and mag > 0:
                vt = xd - vn * n
                f -= mu * mag * vt / math.sqrt(float(vt @ vt) + SLIP_SPEED * SLIP_SPEED)
        return f, fn

    def accel(self, q, qd, tau):
        r = self.r
        d = r.d
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_kinematics(r.m, d)
        mujoco.mj_comPos(r.m, d)
        mujoco.mj_jacSite(r.m, d, r.jp, r.jr, r.site)
        x = d.site_xpos[r.site]
        f = self.contact_force(x, r.jp @ qd)[0] if self.surfaces else np.zeros(3)
        fric = r.coulomb * np.tanh(np.asarray(qd) / COULOMB_SMOOTHING)
        d.qfrc_applied[:] = tau - fric + r.jp.T @ f  # joint damping: MuJoCo's passive force
        mujoco.mj_forward(r.m, d)
        return d.qacc.copy(), f

    def tool(self, q, qd):
        k = self.r.at(q, qd)
        return k.x, k.Jp @ qd, k.R

    def step(self, q, qd, tau, period, substeps):
        h = period / substeps
        a = math.exp(-h / self.tf) if self.tf > 0 else 0.0
        for _ in range(substeps):
            k1, _ = self.accel(q, qd, tau)
            k2, _ = self.accel(q + 0.5 * h * qd, qd + 0.5 * h * k1, tau)
            k3, _ = self.accel(q + 0.5 * h * (qd + 0.5 * h * k1), qd + 0.5 * h * k2, tau)
            k4, _ = self.accel(q + h * (qd + 0.5 * h * k2), qd + h * k3, tau)
            q = q + h * qd + h * h / 6 * (k1 + k2 + k3)
            qd = qd + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if self.surfaces:
                x, xd, _ = self.tool(q, qd)
                f, _ = self.contact_force(x, xd)
                self.F = a * self.F + (1 - a) * f  # first-order low-pass, exact for f held over the step
        return q, qd

    def measure(self, q, qd, period):
        """q, q_dot and the force as the wire carries it: [F.e1, F.e2] (planar) or F (world)."""
        qm, qdm = q.copy(), qd.copy()
        if self.res > 0:
            qm = np.round(q / self.res) * self.res
            if self.q_meas_prev is not None:
                qdm = (qm - self.q_meas_prev) / period
            self.q_meas_prev = qm
        F = self.F + (self.rng.normal(0, self.noise, 3) if self.noise > 0 else 0.0)
        return qm, qdm, self.task.Pf @ F


# --------------------------------------------------------------------------------------------
# Zenoh: the wire contract
# --------------------------------------------------------------------------------------------

def tag(secret, payload):
    return hmac.new(secret.encode(), payload, hashlib.sha256).hexdigest()


def authentic(secret, sample):
    att = sample.attachment
    return att is not None and hmac.compare_digest(att.to_bytes().decode(errors="replace"),
                                                   tag(secret, sample.payload.to_bytes()))


def remote_task_text(text, controller=None):
    """model.urdf by file name; optionally controller.kind set."""
    text = re.sub(r'(?m)^(\s*urdf\s*=\s*")(?:[^"]*/)?([^"/]+)"', r'\1\2"', text, count=1)
    if controller:
        lines = text.splitlines()
        out, in_ctrl, done = [], False, False
        for ln in lines:
            hdr = re.match(r"\s*\[([^\]]+)\]", ln)
            if hdr:
                in_ctrl = hdr.group(1).strip() == "controller"
                out.append(ln)
                if in_ctrl:
                    out.append(f'kind = "{controller}"')
                    done = True
                continue
            if in_ctrl and re.match(r"\s*kind\s*=", ln):
                continue
            out.append(ln)
        if not done:
            out += ["", "[controller]", f'kind = "{controller}"']
        text = "\n".join(out) + "\n"
    return text


class Link:
    def __init__(self, connect, robot):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
        self.z = zenoh.open(conf)
        self.base = f"pathvel/{robot}"
        self.inbox = queue.Queue()
        self.secret = self.session = None
        self.forged = 0
        self.errors = []

        def receive(kind):
            def on(sample):
                if self.secret is None:
                    return
                if not authentic(self.secret, sample):
                    self.forged += 1
                    return
                self.inbox.put((kind, json.loads(sample.payload.to_string())))
            return on
        self.subs = [self.z.declare_subscriber(f"{self.base}/command", receive("command")),
                     self.z.declare_subscriber(f"{self.base}/error", receive("error"))]
        self.pub = self.z.declare_publisher(f"{self.base}/state", express=True)

    def open_session(self, task_text, timeout=30.0):
        deadline = time.time() + timeout
        while True:
            answers, errors = [], []
            for reply in self.z.get(f"{self.base}/task", payload=task_text, timeout=timeout):
                if reply.ok is not None:
                    answers.append(json.loads(reply.ok.payload.to_string()))
                else:
                    errors.append(reply.err.payload.to_string())
            if len(answers) > 1:
                raise SystemExit("more than one answer to the task query: refusing both secrets")
            if answers:
                a = answers[0]
                self.secret, self.session = a["secret"], a["session"]
                return a
            if errors and not all('"claimed"' in e for e in errors):
                raise SystemExit(f"the service refused the task: {errors}")
            if time.time() > deadline:
                raise SystemExit("no pathvel service answers (is `pathvel serve` running, --connect right?)")
            time.sleep(0.1)

    def exchange(self, state, timeout=30.0):
        payload = json.dumps(state).encode()
        self.pub.put(payload, attachment=tag(self.secret, payload))
        deadline = time.time() + timeout
        while True:
            try:
                kind, msg = self.inbox.get(timeout=max(0.01, deadline - time.time()))
            except queue.Empty:
                raise SystemExit(f"no command for seq {state['seq']} within {timeout} s")
            if kind == "error":
                self.errors.append(msg)
                if msg.get("seq") == state["seq"]:
                    raise SystemExit(f"the service refused state {state['seq']}: {msg}")
                continue
            if msg.get("seq") == state["seq"] and msg.get("session") == self.session:
                return msg

    def release(self):
        payload = json.dumps({"session": self.session}).encode()
        ok = False
        for reply in self.z.get(f"{self.base}/release", payload=payload, attachment=tag(self.secret, payload),
                                timeout=5.0):
            if reply.ok is not None and authentic(self.secret, reply.ok):
                # Exactly {"robot", "session"}: another tagged message (the session announcement
                # names both too) is not a release's answer.
                answer = json.loads(reply.ok.payload.to_string())
                ok = ok or (set(answer) == {"robot", "session"} and answer["session"] == self.session)
            elif reply.ok is None:
                sys.stderr.write(f"release refused: {reply.err.payload.to_string()}\n")
        return ok

    def close(self):
        for s in self.subs:
            s.undeclare()
        self.pub.undeclare()
        self.z.close()


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------

def run(args):
    task_path = os.path.abspath(args.task)
    text = open(task_path, encoding="utf-8").read()
    task = tomllib.loads(text)
    mdl, env, rates = task.get("model", {}), task.get("environment", {}), task.get("rates", {})
    urdf = Urdf(os.path.join(os.path.dirname(task_path), mdl["urdf"]), mdl.get("tool_link"))
    n = len(urdf.joints)
    hz = float(rates.get("control_hz", 1000))
    dt = 1.0 / hz
    substeps = int(rates.get("sim_substeps", 4))
    max_time = float(rates.get("max_time_s", 20))
    mass_scale = float(mdl.get("mass_scale", 1.0))
    viscous = mdl.get("plant_viscous", [j["damping"] for j in urdf.joints])
    coulomb = mdl.get("plant_coulomb", [j["friction"] for j in urdf.joints])

    link = Link(args.connect, args.robot)
    try:
        answer = link.open_session(remote_task_text(text, args.controller))
        rs = answer.get("robot_side")
        if rs is None:
            raise SystemExit("the session answer carries no robot_side")
        controller = answer.get("controller")
        if float(rs["control_hz"]) != hz:
            hz = float(rs["control_hz"])
            dt = 1.0 / hz
        settle_s = float(rs.get("settle_s", rates.get("settle_s", 0.0)))
        s0, sf = (float(v) for v in rs["path_range"])
        limits = np.array(rs["torque_limit"], float)

        # the true robot and the controller's model (unscaled, or the identified scale)
        plant_robot = Robot(urdf, mass_scale, viscous, coulomb, dt / substeps)
        model_scale = float(rs.get("model_mass_scale", 1.0))
        model = Robot(urdf, model_scale, [0.0] * n, [0.0] * n, dt / substeps)
        if task["path"].get("kind") in JOINT_PATHS:
            # a joint-space path: computed torque along the joint path itself, whatever the controller
            jpath = JointSpline(task["path"])
            tk = JointTask(model, jpath, rs)
            if rs.get("law") != "computed_torque":
                raise SystemExit(f"robot_side.law = {rs.get('law')!r} on a joint-space path: this plant "
                                 "runs computed_torque there")
            off = float(np.max(np.abs(jpath.eval(s0)[0] - np.array(rs["q_start"], float))))
            if off > 1e-9:
                sys.stderr.write(f"warning: q_start is {off:.3e} rad from the joint path at sigma_0\n")
        else:
            tk = Task(model, task["path"], rs, n)
            jpath = JointPath(model, tk, task["path"], rs["q_start"])
        if abs(tk.path.length - (sf - s0)) > 1e-6:
            sys.stderr.write(f"warning: path length {tk.path.length:.9f} here, the service's {sf - s0:.9f}\n")
        law = ComputedTorqueLaw(model, jpath, rs) if rs.get("law") == "computed_torque" \
            else ImpedanceLaw(model, tk, jpath, rs, urdf.joints)
        plant = Plant(plant_robot, contact_surfaces(env), env.get("force_filter_s", 0.0),
                      env.get("force_noise_n", 0.0), env.get("encoder_resolution", 0.0), env.get("seed", 0), tk)

        q = np.array(rs["q_start"], float)
        qd = np.zeros(n)

        def saturate(tau):
            return np.clip(tau, -limits, limits)

        def touching(q, qd):
            x, xd, _ = plant.tool(q, qd)
            return bool(plant.surfaces) and np.linalg.norm(plant.contact_force(x, xd)[0]) > 0

        # settle phase: the law holds the reference at sigma_0 (sigma_dot = sigma_ddot = 0), no service;
        # the contact history counts from here on
        contact_run = 0.0  # uninterrupted contact time [s]
        for _ in range(int(round(settle_s * hz))):
            contact_run = contact_run + dt if touching(q, qd) else 0.0
            qm, qdm, Fm = plant.measure(q, qd, dt)
            tau, _ = law.torque(s0, 0.0, 0.0, qm, qdm, Fm)
            q, qd = plant.step(q, qd, saturate(tau), dt, substeps)

        sigma, sigma_dot = s0, 0.0
        seq, k = 0, 0
        applied = None
        statuses = {}
        peak_req = np.zeros(n)
        peak_app = np.zeros(n)
        viol = viol_adm = 0.0
        viol_cycles = 0
        jerr = 0.0
        et = en = eb = 0.0
        epath = 0.0
        eorient = 0.0
        steady_true, steady_normal, steady_meas = [], [], []
        finished = False
        duration = None
        t0 = time.perf_counter()
        while True:
            t = k * dt
            seq += 1
            qm, qdm, Fm = plant.measure(q, qd, dt)
            state = {"seq": seq, "t": t, "sigma": sigma, "sigma_dot": sigma_dot, "q": qm.tolist(),
                     "q_dot": qdm.tolist(), "force": Fm.tolist(), "session": link.session}
            if applied is not None:
                state["sigma_ddot_applied"] = applied
            cmd = link.exchange(state)
            st = cmd["status"]
            statuses[st] = statuses.get(st, 0) + 1
            sdd = float(cmd["sigma_ddot"])
            tau_req, _ = law.torque(sigma, sigma_dot, sdd, qm, qdm, Fm)
            # metrics of this cycle
            peak_req = np.maximum(peak_req, np.abs(tau_req))
            over = float(np.max(np.abs(tau_req) - limits))
            if over > 1e-9:
                viol_cycles += 1
            viol = max(viol, over, 0.0)
            if st != "inadmissible":
                viol_adm = max(viol_adm, over, 0.0)
            tau = saturate(tau_req)
            peak_app = np.maximum(peak_app, np.abs(tau))
            xt, xdt, Rt = plant.tool(q, qd)
            xr, _, _, R, _, _ = tk.reference(sigma)
            eD = R.T @ (xt - xr)
            et, en = max(et, abs(eD[0])), max(en, abs(eD[1]))
            if tk.axes == 3:
                eb = max(eb, abs(eD[2]))
            epath = max(epath, float(np.linalg.norm(xt - xr)))
            if tk.orientation:
                zd = tk.held(sigma)[0][:, 2]  # the axis the law holds at sigma
                eorient = max(eorient, math.degrees(math.acos(min(1.0, float(Rt[:, 2] @ zd)))))
            fq, _, _ = jpath.eval(sigma)
            jerr = max(jerr, float(np.max(np.abs(fq - qm))))
            if plant.surfaces:
                ftrue, fnormal = plant.contact_force(xt, xdt)
                if np.linalg.norm(ftrue) > 0:
                    if contact_run >= 0.5:
                        steady_true.append(float(np.linalg.norm(ftrue)))
                        steady_normal.append(float(fnormal))
                        steady_meas.append(float(np.linalg.norm(Fm)))
                    contact_run += dt
                else:
                    contact_run = 0.0
            if st == "finished":
                finished = True
                duration = t
                break
            if t >= max_time:
                break
            # the plant advances one period under the held torque; sigma exactly for constant sdd
            q, qd = plant.step(q, qd, tau, dt, substeps)
            v1 = sigma_dot + sdd * dt
            if v1 < 0.0:  # the reference stops inside the period
                ts = sigma_dot / -sdd
                sigma += 0.5 * sigma_dot * ts
                v1 = 0.0
            else:
                sigma += sigma_dot * dt + 0.5 * sdd * dt * dt
            sigma_dot = v1
            if sigma >= sf:
                sigma = sf
            applied = sdd
            k += 1
        wall_s = time.perf_counter() - t0
        released = link.release()
    finally:
        link.close()

    def mean_std(v):
        if not v:
            return None, None
        a = np.array(v)
        return float(a.mean()), float(a.std())

    fmean, fstd = mean_std(steady_true)
    nmean, nstd = mean_std(steady_normal)
    mmean, _ = mean_std(steady_meas)
    return {
        "task": task.get("name", os.path.splitext(os.path.basename(task_path))[0]),
        "controller": controller,
        "law": rs.get("law"),
        "finished": finished,
        "duration_s": duration,
        "cycles": seq,
        "max_torque_nm": peak_req.tolist(),
        "max_torque_applied_nm": peak_app.tolist(),
        "torque_limit_nm": limits.tolist(),
        "max_torque_violation_nm": viol,
        "max_torque_violation_admissible_nm": viol_adm,
        "torque_violation_cycles": viol_cycles,
        "inadmissible_cycles": statuses.get("inadmissible", 0),
        "limited_cycles": statuses.get("limited", 0),
        "fallback_cycles": statuses.get("fallback", 0),
        "statuses": statuses,
        "contact_force_mean_n": fmean,
        "contact_force_std_n": fstd,
        "contact_normal_force_mean_n": nmean,
        "contact_normal_force_std_n": nstd,
        "measured_contact_force_mean_n": mmean,
        "steady_contact_cycles": len(steady_true),
        "max_joint_error_rad": jerr,
        "max_tangential_error_mm": et * 1e3,
        "max_normal_error_mm": en * 1e3,
        "max_binormal_error_mm": eb * 1e3,
        "max_path_error_mm": epath * 1e3,
        "max_orientation_error_deg": eorient if tk.orientation else None,
        "settle_s": settle_s,
        "released": released,
        "forged": link.forged,
        "service_errors": len(link.errors),
        "wall_time_s": wall_s,
    }


def embedded(args, controller):
    """`pathvel simulate --json` on the same task, plus its torque peaks from sim.csv."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [args.pathvel, "simulate", "--task", args.task, "--json", "--out", out]
        if controller:
            cmd += ["--controller", controller]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed: {res.stderr}")
        summary = json.loads(res.stdout)
        csvp = os.path.join(out, "sim.csv")
        if os.path.exists(csvp):
            with open(csvp, newline="") as fh:
                rows = list(csv.DictReader(fh))
            req = sorted(c for c in rows[0] if re.fullmatch(r"tau_req(uested)?_?\d+", c))
            app = sorted(c for c in rows[0] if re.fullmatch(r"tau_(app(lied)?)_?\d+", c))
            if req:
                summary["max_torque_nm"] = [max(abs(float(r[c])) for r in rows) for c in req]
            if app:
                summary["max_torque_applied_nm"] = [max(abs(float(r[c])) for r in rows) for c in app]
            summary["csv_columns"] = list(rows[0].keys())
    return cmd, summary


def rel(a, b):
    if a is None or b is None:
        return None
    if isinstance(a, list):
        return [rel(x, y) for x, y in zip(a, b)]
    return (a - b) / abs(b) if b != 0 else (0.0 if a == b else math.inf)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", required=True)
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--robot", default="mujoco")
    ap.add_argument("--controller", default=None, help="set controller.kind in the task sent (mpc|pvc|nominal|robust)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare", action="store_true")
    ap.add_argument("--pathvel", default="pathvel")
    args = ap.parse_args()
    ours = run(args)
    report = {"mujoco": ours}
    status = 0
    if args.compare:
        cmd, emb = embedded(args, ours["controller"])
        keys = ["duration_s", "cycles", "max_torque_violation_nm", "contact_force_mean_n", "contact_force_std_n",
                "contact_normal_force_mean_n", "contact_normal_force_std_n", "max_joint_error_rad", "max_torque_nm",
                "max_torque_applied_nm", "inadmissible_cycles", "limited_cycles", "max_tangential_error_mm",
                "max_normal_error_mm", "max_binormal_error_mm", "max_path_error_mm", "max_orientation_error_deg"]
        report["embedded"] = {k: emb.get(k) for k in keys}
        report["embedded_command"] = " ".join(cmd)
        both = [k for k in keys if emb.get(k) is not None and ours.get(k) is not None]
        report["relative_difference"] = {k: rel(ours[k], emb[k]) for k in both}
        report["absolute_difference"] = {k: (np.subtract(ours[k], emb[k]).tolist()) for k in both}
        d = report["relative_difference"].get("duration_s")
        report["duration_within_0_5_percent"] = d is not None and abs(d) <= 0.005
        # The whole check (`--compare`'s exit status): duration, contact force and joint error
        # within 0.5 %, the torque limits kept as well as the embedded run keeps them, to 1e-6 of
        # the largest limit (the service plans on its tabulated joint path, this plant's law runs
        # on exact inverse kinematics: on the Panda its requests differ by ~3e-8 of a limit).
        failed = [] if report["duration_within_0_5_percent"] else ["duration_s"]
        for k in ["contact_force_mean_n", "contact_normal_force_mean_n", "max_joint_error_rad"]:
            r = report["relative_difference"].get(k)
            if r is not None and abs(r) > 0.005:
                failed.append(k)
        slack = 1e-6 * max(ours["torque_limit_nm"])
        if ours["max_torque_violation_nm"] > (emb.get("max_torque_violation_nm") or 0.0) + slack:
            failed.append("max_torque_violation_nm")
        report["failed"] = failed
        status = 1 if failed else 0
    if args.json or args.compare:
        print(json.dumps(report if args.compare else ours, indent=2))
    else:
        for k, v in ours.items():
            print(f"{k:40s} {v}")
    sys.exit(status)


if __name__ == "__main__":
    main()
