#!/usr/bin/env python3
"""Why a --creep 12 model identified from the creep plant's records holds a step low
(docs/math.md §8.6, issue 14): the same fit on plants without creep, and what the
compensator does at the step. Unpaced (pihyst.sim.Plant), a few seconds.

Records as studies/creep_hold_drift.py takes them (feed-forward with the shipped model:
a 2 um staircase held 2 s per level, then 0.5..15 um triangles at 1, 4 and 2 Hz, 34 s),
on three plants: the Section III-D actuator without rate dependence and without creep
("static"), the default plant (rate-dependent, no creep: "rate"), and the plant with creep
("creep", configs/creep.toml). `pihyst.identify(plays=12, dead_zones=3, input 0..10)` with
each option set, then a 0 -> 10 um step held 10 s through the singularity-free compensator:
the hold's drift (mean error of the last 10 ms minus that of 10..20 ms after the step), mean
and rms error (desired - measured, from 10 ms after the step). Second table: open-loop input
records as table2 takes them (0-10-0 V triangles at 1, 2, 4, 6, 8 Hz, 3 periods each), alone
and with two steps from rest (3 V and 8 V held 10 s). Needs the pihyst package (.venv, or
PYTHONPATH to a build of it).
"""
import os

import numpy as np

import pihyst

T = 1e-4
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the checkout (studies/..)
SHIPPED = pihyst.Model.from_toml(ROOT + "/configs/models/sim-identified-rate.toml")
STATIC = pihyst.Model.from_toml(ROOT + "/configs/models/tan2009-sec3d.toml")


def record_trajectory():
    rows, t = [(0.0, 0.5)], 0.0
    for lv in list(np.arange(2.5, 15, 2.0)) + list(np.arange(12.5, 0, -2.0)):
        rows += [(t + 1e-3, lv), (t + 2.001, lv)]
        t += 2.001
    for f, n in ((1, 3), (4, 4), (2, 3)):
        for _ in range(n):
            rows += [(t + 0.5 / f, 15.0), (t + 1.0 / f, 0.5)]
            t += 1.0 / f
    rows.append((t + 0.5, 0.5))
    tt, zz = np.array(rows).T
    return np.interp(np.arange(int(round(tt[-1] / T))) * T, tt, zz)


def record(plant_kw, z_desired, seed=7):
    tr = pihyst.sim.Plant(seed=seed, **plant_kw).track(z_desired, pihyst.Compensator(SHIPPED, sample_period=T))
    return {"t": np.arange(len(z_desired)) * T, "x": tr.x, "z": tr.z}


def hold(plant_kw, model, level=10.0, pre=0.5, seconds=10.0):
    zd = np.r_[np.zeros(int(pre / T)), np.full(int(seconds / T), level)]
    tr = pihyst.sim.Plant(seed=1, **plant_kw).track(zd, pihyst.Compensator(model, sample_period=T))
    k0 = int((pre + 0.01) / T)
    e = zd[k0:] - tr.z[k0:]
    return {"drift": e[-100:].mean() - e[:100].mean(), "mean": e.mean(), "rms": np.sqrt((e ** 2).mean())}, tr


PLANTS = {"static": dict(model=STATIC), "rate": dict(), "creep": dict(creep=True)}
OPTIONS = [("no creep", {}), ("--creep 12", {"creep": 12}), ("ridge 1", {"creep": 12, "creep_ridge": 1.0}),
           ("averaged", {"creep": 12, "creep_weights": "averaged"}),
           ("constrained", {"creep": 12, "method": "constrained"}),
           ("tau 0.01..10 s", {"creep": 12, "creep_time_constants": [0.01, 0.1, 1.0, 10.0]}),
           ("tau 0.1..100 s", {"creep": 12, "creep_time_constants": [0.1, 1.0, 10.0, 100.0]}),
           ("--creep 1", {"creep": 1}),
           ("--creep-source holds", {"creep": 12, "creep_source": "holds"})]

# open-loop records as table2 takes them
def triangle_input(hz, periods=3):
    phase = (np.arange(int(round(periods / hz / T))) * T * hz) % 1.0
    return 10 * np.where(phase < 0.5, 2 * phase, 2 - 2 * phase)


def open_loop_record(plant_kw, x, seed):
    r = pihyst.sim.Plant(seed=seed, **plant_kw).run(x)
    return {"t": np.arange(len(x)) * T, "x": r.x_applied, "z": r.z}


def main():
    zd = record_trajectory()
    recs = {k: record(kw, zd) for k, kw in PLANTS.items()}
    print("| fit | " + " | ".join("%s: drift / mean / rms (um)" % k for k in PLANTS) + " |")
    print("|---|" + "---|" * len(PLANTS))
    for name, o in OPTIONS:
        cells = []
        for k, kw in PLANTS.items():
            m, _ = pihyst.identify([recs[k]], plays=12, dead_zones=3, input_min=0, input_max=10, **o)
            r, _ = hold(kw, m)
            cells.append("%+.3f / %+.3f / %.3f" % (r["drift"], r["mean"], r["rms"]))
        print("| %s | %s |" % (name, " | ".join(cells)))

    # the compensator at the step with the --creep 12 model of the static plant
    m, _ = pihyst.identify([recs["static"]], plays=12, dead_zones=3, input_min=0, input_max=10, creep=12)
    u = np.array(m.creep_weights).reshape(len(m.creep_thresholds), len(m.creep_time_constants))
    print("creep weights of tau = %g s (per threshold): %s" % (m.creep_time_constants[0], np.round(u[:, 0], 3)))
    _, tr = hold(PLANTS["static"], m)
    k = int(0.5 / T)
    print("x at the step (V): %.3f, %.3f, %.3f ... after 1 ms %.3f, 10 ms %.3f, 1 s %.3f" % (
        tr.x[k], tr.x[k + 1], tr.x[k + 2], tr.x[k + 10], tr.x[k + 100], tr.x[k + 10000]))


    triangles = [triangle_input(hz) for hz in (1, 2, 4, 6, 8)]
    steps = [np.r_[np.zeros(5000), np.full(100000, v)] for v in (3.0, 8.0)]
    print()
    print("| records | fit | " + " | ".join("%s: drift / mean / rms (um)" % k for k in PLANTS) + " |")
    print("|---|---|" + "---|" * len(PLANTS))
    for rname, xs in (("triangles", triangles), ("triangles + 2 steps", triangles + steps)):
        recs = {k: [open_loop_record(kw, x, 11 + i) for i, x in enumerate(xs)] for k, kw in PLANTS.items()}
        for name, o in OPTIONS[:2] + [OPTIONS[3]]:
            cells = []
            for k, kw in PLANTS.items():
                m, _ = pihyst.identify(recs[k], plays=12, dead_zones=3, input_min=0, input_max=10, **o)
                r, _ = hold(kw, m)
                cells.append("%+.3f / %+.3f / %.3f" % (r["drift"], r["mean"], r["rms"]))
            print("| %s | %s | %s |" % (rname, name, " | ".join(cells)))


    # Third table: what H's layout does to the hold under creep compensation (creep plant only).
    # The compensator lowers x by ~0.3 V over the hold to cancel the creep, a small descent after
    # the step's ascent; the default 12-play layout (first threshold 0.45 V) moves one play there,
    # the plant's thresholds 0.05, 0.1, 0.2 V three. Its thresholds as the layout are a diagnostic,
    # not a way to identify (they are the plant's).
    PLANT_R = [0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0]
    open_recs = [open_loop_record(PLANTS["creep"], x, 11 + i) for i, x in enumerate(triangles + steps)]
    closed_recs = [record(PLANTS["creep"], zd)]
    print()
    print("| layout | fit | closed-loop records: drift / mean / rms (um) | open-loop triangles + 2 steps (um) |")
    print("|---|---|---|---|")
    for lname, lay in (("12 plays (default)", {"plays": 12}), ("the plant's thresholds", {"thresholds": PLANT_R})):
        for name, o in (("--creep 12", {"creep": 12}), ("--creep-source holds", {"creep": 12, "creep_source": "holds"})):
            cells = []
            for rs in (closed_recs, open_recs):
                m, _ = pihyst.identify(rs, dead_zones=3, input_min=0, input_max=10, **lay, **o)
                r, _ = hold(PLANTS["creep"], m)
                cells.append("%+.3f / %+.3f / %.3f" % (r["drift"], r["mean"], r["rms"]))
            print("| %s | %s | %s |" % (lname, name, " | ".join(cells)))


if __name__ == "__main__":
    main()
