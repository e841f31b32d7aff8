#!/usr/bin/env python3
"""The height fit a user would otherwise write in Python, timed beside quadid's.

Fits the free 2-pole model b0/(s^2 + a1 s + a0) plus an output offset to the same window of
the same sample log as `cargo bench --bench fits -- height_free_no_delay` (data/height_kp1.0.csv,
4.8 s to 24.935 s, held samples left out), with scipy.optimize.least_squares on
scipy.signal.lsim (zero-order hold), then runs that benchmark and prints the speed ratio.

    pip install numpy scipy && python3 benches/scipy_height.py
"""
import json
import os
import statistics
import re
import subprocess
import sys
import timeit

import numpy as np
from scipy import optimize, signal

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data", "height_kp1.0.csv")
WINDOW = (4.8, 24.935)


def load():
    d = np.genfromtxt(DATA, delimiter=",", names=True)
    t, r, h = d["t"], d["h_ref"], d["h"]
    keep = (t >= WINDOW[0]) & (t <= WINDOW[1])
    t, r, h = t[keep], r[keep], h[keep]
    # A held sample repeats the previous value exactly: it is not a measurement.
    used = np.ones_like(h, dtype=bool)
    used[1:] = h[1:] != h[:-1]
    return t, r, h, used


def fit(t, r, h, used):
    u = r - r[0]

    def residuals(th):
        b0, a1, a0, y0 = th
        _, y, _ = signal.lsim(([b0], [1.0, a1, a0]), u, t - t[0], interp=False)
        return (y + y0 - h)[used]

    sol = optimize.least_squares(residuals, [1.0, 2.0, 1.0, h[0]], bounds=([-np.inf, 0, 0, -np.inf], np.inf))
    return sol


def quadid_median_ms():
    out = subprocess.run(
        ["cargo", "bench", "--bench", "fits", "--", "height_free_no_delay"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout
    line = next(l for l in out.splitlines() if "height_free_no_delay" in l)
    cols = [c.strip() for c in line.split("│")]
    value, unit = re.match(r"([\d.]+)\s*(\S+)", cols[2]).groups()
    return float(value) * {"ns": 1e-6, "µs": 1e-3, "us": 1e-3, "ms": 1.0, "s": 1e3}[unit]


def quadid_model():
    out = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--", "fit", "height", DATA, "--kp", "1.0",
         "--structure", "free", "--delay", "none", "--window", f"{WINDOW[0]},{WINDOW[1]}", "--json"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout
    fit = json.loads(out.splitlines()[0])
    return fit["num"][0], fit["den"][1], fit["den"][2]


def main():
    t, r, h, used = load()
    sol = fit(t, r, h, used)
    b0, a1, a0, _ = sol.x
    n = 20
    secs = statistics.median(timeit.repeat(lambda: fit(t, r, h, used), number=1, repeat=n))
    print(f"scipy: {b0:.4f}/(s^2 + {a1:.4f}s + {a0:.4f}) on {used.sum()} samples, median of {n}: {secs * 1e3:.2f} ms")
    if "--no-cargo" in sys.argv:
        return
    q_model = quadid_model()
    print("quadid: {:.4f}/(s^2 + {:.4f}s + {:.4f})".format(*q_model))
    # Both minimise the same output error on the same samples: the optima must agree.
    if any(abs(a - b) > 1e-3 * abs(b) for a, b in zip(q_model, (b0, a1, a0))):
        sys.exit("the two fits disagree by more than 0.1 %")
    q = quadid_median_ms()
    print(f"quadid (cargo bench, median): {q:.3f} ms")
    print(f"speed ratio scipy/quadid: {secs * 1e3 / q:.1f}x")


if __name__ == "__main__":
    main()
