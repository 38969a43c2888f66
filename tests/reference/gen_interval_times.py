#!/usr/bin/env python3
# Generator of tests/data/interval_times.json: the time to cross (a fraction of) one planning
# interval of the linear profile, T = ds * ∫_0^f dt / sqrt(P(t)) with the quadratic Bézier
# P(t) = b0 (1-t)^2 + 2 m t (1-t) + b1 t^2 (b = σ̇², σ̈ linear over the interval), by mpmath's
# tanh-sinh quadrature at 40 digits on a range split geometrically towards both ends.
# The JSON file it writes is generated data: do not edit it by hand; rerun this script
# (`pip install mpmath`; `python3 tests/reference/gen_interval_times.py`).
#
# Cases: ordinary accelerating/decelerating intervals, starts and stops at rest, and near-stops
# (b at one end 1e-6 ... 1e-20 of the other end's), where a fixed quadrature rule errs by up to
# 10 %; plus seeded random ones over 14 decades.
import json
import random
import mpmath
from mpmath import mp, mpf, quad, sqrt

mp.dps = 40


def time(b0, m, b1, ds, f):
    P = lambda t: mpf(b0) * (1 - t) ** 2 + 2 * mpf(m) * t * (1 - t) + mpf(b1) * t * t
    f = mpf(f)
    pts = [mpf(0)] + [f * mpf(10) ** (-k) for k in range(30, 0, -1)]
    pts += [f - f * mpf(10) ** (-k) for k in range(1, 31)] + [f]
    pts = sorted(set(pts))
    # (A node may round onto an end where P = 0: a set of measure zero.)
    g = lambda t: 1 / sqrt(P(t)) if P(t) > 0 else mpf(0)
    return float(mpf(ds) * quad(g, pts))


cases = [
    (0.5, 0.6, 0.9), (0.5, 0.8, 0.9), (0.0, 0.02, 0.03), (0.04, 0.03, 0.0), (1.0, 0.7, 0.6),
    (1e-6, 0.01, 0.03), (0.03, 0.0, 1e-6), (0.0, 1e-6, 0.03), (1e-10, 0.015, 0.03),
    (0.03, 0.015, 1e-10), (0.0, 1e-12, 0.03), (0.03, 1e-10, 0.0), (0.03, 1e-12, 0.0), (0.03, 0.0, 1e-20),
]
rng = random.Random(7)
for _ in range(30):
    cases.append(tuple(10 ** rng.uniform(-14, 0) * rng.choice([1.0, rng.random()]) for _ in range(3)))
out = []
ds = 0.01
for b0, m, b1 in cases:
    for f in [0.3, 0.75, 0.999, 1.0]:
        out.append({"b0": b0, "m": m, "b1": b1, "ds": ds, "frac": f, "time": time(b0, m, b1, ds, f)})
with open("tests/data/interval_times.json", "w") as fh:
    header = f"tests/reference/gen_interval_times.py (mpmath {mpmath.__version__}, 40 digits, seed 7) - generated data, do not edit"
    json.dump({"generated_by": header, "cases": out}, fh, indent=1)
print(len(out), "cases")
