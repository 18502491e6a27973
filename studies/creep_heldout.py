#!/usr/bin/env python3
"""Held-out test of creep identification on a plant whose structure differs from the model's.

Plant: a PI operator with 40 random thresholds (well-conditioned) plus a cubic output
nonlinearity, a logarithmic creep (dense time constants 1 ms ... 1000 s, 4 per decade, about
1 % of a step per decade, on a few thresholds), a sensor in volts with noise. Input: a
decaying sine 0..6 V at 10 kHz. Identify on the first half, simulate the whole input from
its start, rms over the second half.
"""
import numpy as np, subprocess, json, sys, os, argparse

ap = argparse.ArgumentParser()
ap.add_argument("--pihyst", default="build/apps/pihyst")
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--duration", type=float, default=10.0)
ap.add_argument("--freq", type=float, default=2.0)
ap.add_argument("--decay", type=float, default=4.0)
ap.add_argument("--start", default="zero")  # zero | mid
ap.add_argument("--noise", type=float, default=1e-3)
ap.add_argument("--creep-pct", type=float, default=1.0)  # % of a step per decade
ap.add_argument("--args", action="append", default=[])  # extra identify arg sets, ';'-separated
ap.add_argument("--dir", default="/tmp/pihyst-creep-heldout")
a = ap.parse_args()
os.makedirs(a.dir, exist_ok=True)
rng = np.random.default_rng(a.seed)
fs = 1e4; T = 1 / fs
n = int(a.duration * fs)
t = np.arange(n) * T
env = np.exp(-t / a.decay)
if a.start == "zero":
    x = 3 - 3 * env * np.cos(2 * np.pi * a.freq * t)
else:
    x = 3 + 3 * env * np.sin(2 * np.pi * a.freq * t)
x = np.clip(x, 0, 6)

# plant hysteresis: 40 thresholds in [0, 3.5], positive weights decreasing
r = np.sort(np.concatenate([[0.0], rng.uniform(0, 3.5, 39)]))
w = 0.6 * np.exp(-r / 1.5) * rng.uniform(0.5, 1.5, 40) / 10
w[0] = 0.5
# creep: thresholds 0, 0.3, 1.0 ; tau 1e-3..1e3, 4/decade
ctau = np.logspace(-3, 3, 25)
cr = np.array([0.0, 0.3, 1.0])
gain_static = w.sum()
u = np.zeros((3, 25))
per_decade = a.creep_pct / 100 * gain_static  # creep per decade of a unit step
u[0, :] = 0.6 * per_decade / 4
u[1, :] = 0.3 * per_decade / 4
u[2, :] = 0.1 * per_decade / 4
ca = 1 - np.exp(-T / ctau)
p = np.zeros(40)
c = np.zeros((3, 25))
# at rest at the first input, reached from 0
x0 = x[0]
c[:] = np.maximum(x0 - cr, np.minimum(x0 + cr, 0))[:, None]
y = np.empty(n)
for k in range(n):
    xi = x[k]
    p = np.maximum(xi - r, np.minimum(xi + r, p))
    yk = w @ p + (u * c).sum()
    d = xi - c
    c = c + ca * np.maximum(d - cr[:, None], np.minimum(d + cr[:, None], 0))
    y[k] = yk
# sensor: a mild cubic, volts, noise
zt = 0.1 * (y + 0.02 * y ** 2 - 0.001 * y ** 3)
z = zt + a.noise * rng.standard_normal(n)
h = n // 2
def write(path, cols, names):
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(names), comments="", fmt="%.10g")
write(f"{a.dir}/train.csv", [t[:h], x[:h], z[:h]], ["t", "x", "z"])
write(f"{a.dir}/input.csv", [t, x], ["t", "x"])
print(f"range z {z.min():.3f}..{z.max():.3f} V; hold creep check: noise {a.noise}")
sets = a.args or ["", "--creep 12"]
for s in sets:
    extra = s.split()
    m = f"{a.dir}/m.toml"
    cmd = [a.pihyst, "identify", "--data", f"{a.dir}/train.csv", "--plays", "12", "--dead-zones", "3",
           "--input-min", "0", "--input-max", "6", "--out", m] + extra
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        print(f"{s!r}: identify failed: {res.stderr.strip()}"); continue
    res2 = subprocess.run([a.pihyst, "simulate", "--model", m, "--input", f"{a.dir}/input.csv", "--out", f"{a.dir}/z.csv"],
                          capture_output=True, text=True)
    if res2.returncode != 0:
        print(f"{s!r}: simulate failed: {res2.stderr.strip()}"); continue
    zs = np.loadtxt(f"{a.dir}/z.csv", delimiter=",", skiprows=1)[:, 2]
    e2 = zs[h:] - z[h:]
    e1 = zs[:h] - z[:h]
    et = zs[h:] - zt[h:]
    print(f"{s!r:60s} train rms {np.sqrt(np.mean(e1**2)):.5f}  held-out rms {np.sqrt(np.mean(e2**2)):.5f} (vs truth {np.sqrt(np.mean(et**2)):.5f})")
