#!/usr/bin/env python3
# Generator of tests/data/spline_scipy.json — reference values from scipy.interpolate.CubicSpline.
# The JSON file it writes is generated data: do not edit it by hand; rerun this script
# (`pip install scipy numpy`; `python3 tests/reference/gen_spline.py`).
#
# Cases: vector-valued waypoints on non-uniform knots with bc_type 'natural', 'not-a-knot'
# and 'clamped', including the 2- and 3-point special cases of not-a-knot; each case records
# the value and first three derivatives at points inside, at the knots and just outside.
import json
import os

import numpy as np
import scipy
from scipy.interpolate import CubicSpline

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")


def case(name, x, y, bc):
    cs = CubicSpline(x, y, bc_type=bc)
    xs = np.concatenate([np.linspace(x[0] - 0.05, x[-1] + 0.05, 37), x])
    return {
        "name": name, "bc": bc, "x": list(map(float, x)), "y": np.asarray(y).tolist(),
        "eval_x": xs.tolist(),
        "value": cs(xs).tolist(), "d1": cs(xs, 1).tolist(), "d2": cs(xs, 2).tolist(), "d3": cs(xs, 3).tolist(),
    }


def main():
    rng = np.random.default_rng(7)
    x = np.cumsum(rng.uniform(0.05, 0.3, 9)); x -= x[0]
    y = rng.uniform(-2, 2, (9, 3))
    cases = []
    for bc in ["natural", "not-a-knot", "clamped"]:
        cases.append(case("nine points, 3 joints, " + bc, x, y, bc))
    cases.append(case("three points not-a-knot (parabola)", x[:3], y[:3], "not-a-knot"))
    cases.append(case("two points not-a-knot (line)", x[:2], y[:2], "not-a-knot"))
    cases.append(case("four points natural", x[:4], y[:4], "natural"))
    cases.append(case("four points not-a-knot", x[:4], y[:4], "not-a-knot"))
    out = {"generated_by": "tests/reference/gen_spline.py (scipy %s) - generated data, do not edit" % scipy.__version__,
           "cases": cases}
    dst = os.path.join(ROOT, "tests", "data", "spline_scipy.json")
    with open(dst, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print("wrote", dst)


if __name__ == "__main__":
    main()
