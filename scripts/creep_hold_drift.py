#!/usr/bin/env python3
"""Hold drift on the simulated plant with creep (configs/creep.toml, docs/math.md §8.6).

1. Records: ffctl on the creep plant (feed-forward with the shipped model) follows a staircase
   (2 um steps held 2 s, up to 14.5 um and back) then triangles 0.5..15 um at 1, 4 and 2 Hz,
   34 s; its LCM log gives t, x (the D/A volts of sample k-1) and z (the reading of sample k).
2. `pihyst identify` on them, without and with `--creep 12`.
3. ffctl with configs/creep.toml (0 -> 10 um held 10 s) and each model: the summary's
   hold_drift_um, and the error over the 10 um hold from 10 ms on (mean, rms) from the log.
Runs in real time (ffctl paces the loop): about a minute. Needs .venv (numpy, lcm) and
build/lcm_gen/python (ninja -C build pihyst_lcm_gen).
"""
import argparse, json, os, re, subprocess, sys

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("--build", default="build")
ap.add_argument("--dir", default="/tmp/pihyst-creep-hold")
a = ap.parse_args()
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
build = os.path.abspath(a.build)
sys.path.insert(0, os.path.join(build, "lcm_gen", "python"))
import lcm  # noqa: E402
from pihyst_lcm import trace_batch_t  # noqa: E402

os.makedirs(a.dir, exist_ok=True)
ffctl, pihyst = os.path.join(build, "apps", "ffctl"), os.path.join(build, "apps", "pihyst")
base = open(os.path.join(root, "configs", "creep.toml")).read()
base = base.replace('file = "models/', 'file = "' + os.path.join(root, "configs", "models") + "/")
P = lambda name: os.path.join(a.dir, name)


def config(name, model=None, trajectory=None):
    s = base
    if model:
        s = re.sub(r'^file = ".*sim-identified-rate.toml"', 'file = "%s"' % model, s, flags=re.M)
    if trajectory:
        i, j = s.index("[trajectory]"), s.index("[loop]")
        s = s[:i] + trajectory + "\n" + s[j:]
    open(P(name), "w").write(s)
    return P(name)


def trace(log):
    idx, x, z, e = [], [], [], []
    for ev in lcm.EventLog(log, "r"):
        if ev.channel != "PIHYST_TRACE":
            continue
        b = trace_batch_t.decode(ev.data)
        idx += [b.first_sample + i for i in range(b.n)]
        x += list(b.command_v); z += list(b.measured_um); e += list(b.error_um)
    o = np.argsort(idx)
    assert np.all(np.diff(np.array(idx)[o]) == 1), "trace samples missing"
    return np.array(x)[o], np.array(z)[o], np.array(e)[o]


def ffctl_run(cfg, duration, log):
    out = subprocess.run([ffctl, "--config", cfg, "--duration", str(duration), "--summary", "json", "--lcm-log", log],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


# 1. records
rows, t = [(0.0, 0.5)], 0.0
def go(z, dt):
    global t
    t += dt
    rows.append((t, z))
for lv in list(np.arange(2.5, 15, 2.0)) + list(np.arange(12.5, 0, -2.0)):
    go(lv, 1e-3); go(lv, 2.0)
for f, n in ((1, 3), (4, 4), (2, 3)):
    for _ in range(n):
        go(15.0, 0.5 / f); go(0.5, 0.5 / f)
go(0.5, 0.5)
with open(P("rec_traj.csv"), "w") as fh:
    fh.write("t,z\n")
    fh.writelines("%.6f,%.6f\n" % r for r in rows)
ffctl_run(config("rec.toml", trajectory='[trajectory]\nkind = "csv"\nfile = "%s"\n' % P("rec_traj.csv")), t + 0.1, P("rec.lcmlog"))
x, z, _ = trace(P("rec.lcmlog"))
X, Z = x[:-1], z[1:]  # the reading of sample k answers the D/A value of sample k-1
with open(P("rec.csv"), "w") as fh:
    fh.write("t,x,z\n")
    fh.writelines("%.4f,%.6f,%.6f\n" % (k * 1e-4, X[k], Z[k]) for k in range(len(X)))

# 2. identification, 3. the step held 10 s
result = {}
for name, extra in (("no creep", []), ("--creep 12", ["--creep", "12"])):
    model = P("m-%s.toml" % ("creep" if extra else "nocreep"))
    fit = json.loads(subprocess.run([pihyst, "identify", "--data", P("rec.csv"), "--plays", "12", "--dead-zones", "3",
                                     "--input-min", "0", "--input-max", "10", "--out", model] + extra,
                                    check=True, capture_output=True, text=True).stdout)
    s = ffctl_run(config("hold.toml", model=model), 10.5, P("hold.lcmlog"))
    _, _, e = trace(P("hold.lcmlog"))
    tt = np.arange(len(e)) * 1e-4
    h = e[(tt >= 0.51) & (tt < 10.5)]
    h = h[np.isfinite(h)]
    result[name] = {"fit_rms_um": fit["rms_error"], "hold_drift_um": s["hold_drift_um"][1],
                    "hold_mean_error_um": float(h.mean()), "hold_rms_error_um": float(np.sqrt((h ** 2).mean()))}
print(json.dumps(result, indent=1))
