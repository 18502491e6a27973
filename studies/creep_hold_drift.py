#!/usr/bin/env python3
"""Creep compensation on the simulated plant (configs/creep.toml, docs/math.md §8.6): the hold
drift of a step, the 8 Hz triangle and the non-periodic motion, with models identified from
the plant's records, with and without --creep, and the same on today's plant (no creep).

For each plant (creep on, as configs/creep.toml; creep off, as configs/sim.toml's plant):
1. Records: ffctl on the plant (feed-forward with the shipped model) follows a staircase
   (2 um steps held 2 s, up to 14.5 um and back) then triangles 0.5..15 um at 1, 4 and 2 Hz,
   34 s; its LCM log gives t, x (the D/A volts of sample k-1) and z (the reading of sample k).
2. `pihyst identify --plays 12 --dead-zones 3 --input-min 0 --input-max 10` on them, and on the
   creep plant also with `--creep 12` (the creep fitted with H, the default) and with
   `--creep 12 --creep-source holds` (the creep from the staircase's holds, math.md §8.5).
3. ffctl on the same plant with each model (singularity-free): configs/creep.toml's step
   (0 -> 10 um held 10 s: the summary's hold_drift_um, and the error over the hold from 10 ms
   on, mean and rms, from the log), the 8 Hz triangle 0.5..15 um (0.5 s) and the non-periodic
   ramps (seed 1, 0.5..15 um, 50..232 um/s, 0.2 s): the summary's rmse_um (desired - measured,
   sensor noise included, as table2's loop rmse).
Runs in real time (ffctl paces the loop): about two minutes. Needs .venv (numpy, lcm) and
build/lcm_gen/python (ninja -C build pihyst_lcm_gen).
"""
import argparse, json, os, re, subprocess, sys

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("--build", default="build")
ap.add_argument("--dir", default="/tmp/pihyst-creep-hold")
ap.add_argument("--only", action="append", default=[], help="run only this fit (its table name); repeatable")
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


def config(name, model=None, trajectory=None, creep=True):
    s = base
    if not creep:
        s = s.replace("[backend.sim.creep]\nenabled = true", "[backend.sim.creep]\nenabled = false")
        assert "enabled = false" in s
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


TRIANGLE = '[trajectory]\nkind = "triangle"\nfrequency_hz = 8.0\nz_min_um = 0.5\nz_max_um = 15.0\n'
RAMPS = ('[trajectory]\nkind = "ramps"\nseed = 1\nz_min_um = 0.5\nz_max_um = 15.0\n'
         'velocity_min_um_s = 50.0\nvelocity_max_um_s = 232.0\n')  # up to the triangle's 2 x 14.5 x 8 um/s

# 1. record trajectory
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

result = []
for plant, creep in (("creep", True), ("no creep", False)):
    tag = "creep" if creep else "nocreep"
    # 1. records
    ffctl_run(config("rec.toml", trajectory='[trajectory]\nkind = "csv"\nfile = "%s"\n' % P("rec_traj.csv"), creep=creep),
              t + 0.1, P("rec-%s.lcmlog" % tag))
    x, z, _ = trace(P("rec-%s.lcmlog" % tag))
    X, Z = x[:-1], z[1:]  # the reading of sample k answers the D/A value of sample k-1
    rec = P("rec-%s.csv" % tag)
    with open(rec, "w") as fh:
        fh.write("t,x,z\n")
        fh.writelines("%.4f,%.6f,%.6f\n" % (k * 1e-4, X[k], Z[k]) for k in range(len(X)))
    # 2. identification, 3. the step held 10 s, the triangle, the non-periodic motion
    fits = [("no creep", ["--plays", "12"]), ("--creep 12", ["--plays", "12", "--creep", "12"]),
            ("--creep 12 --creep-source holds", ["--plays", "12", "--creep", "12", "--creep-source", "holds"]),
            ("--plays 48 --creep 48 --creep-source holds",
             ["--plays", "48", "--creep", "48", "--creep-source", "holds"])]
    if a.only:
        fits = [f for f in fits if f[0] in a.only]
    for i, (name, extra) in enumerate(fits if creep else fits[:1]):
        model = P("m-%s-%d.toml" % (tag, i))
        fit = json.loads(subprocess.run([pihyst, "identify", "--data", rec, "--dead-zones", "3",
                                         "--input-min", "0", "--input-max", "10", "--out", model] + extra,
                                        check=True, capture_output=True, text=True).stdout)
        s = ffctl_run(config("hold.toml", model=model, creep=creep), 10.5, P("hold.lcmlog"))
        _, _, e = trace(P("hold.lcmlog"))
        tt = np.arange(len(e)) * 1e-4
        h = e[(tt >= 0.51) & (tt < 10.5)]
        h = h[np.isfinite(h)]
        tri = ffctl_run(config("tri.toml", model=model, trajectory=TRIANGLE, creep=creep), 0.5, P("tri.lcmlog"))
        ramps = ffctl_run(config("ramps.toml", model=model, trajectory=RAMPS, creep=creep), 0.2, P("ramps.lcmlog"))
        result.append({"plant": plant, "model": name, "fit_rms_um": fit["rms_error"], "hold_drift_um": s["hold_drift_um"][1],
                       "hold_mean_error_um": float(h.mean()), "hold_rms_error_um": float(np.sqrt((h ** 2).mean())),
                       "triangle_rmse_um": tri["rmse_um"], "nonperiodic_rmse_um": ramps["rmse_um"]})
print(json.dumps(result, indent=1))
print("| plant | model | fit rms | hold drift | hold mean error | hold rms | 8 Hz triangle rms | non-periodic rms |")
print("|---|---|---|---|---|---|---|---|")
for r in result:
    print("| %s | %s | %.4f | %.3f | %.3f | %.3f | %.4f | %.4f |" % (
        r["plant"], r["model"], r["fit_rms_um"], r["hold_drift_um"], r["hold_mean_error_um"], r["hold_rms_error_um"],
        r["triangle_rmse_um"], r["nonperiodic_rmse_um"]))
