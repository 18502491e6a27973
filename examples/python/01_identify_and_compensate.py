#!/usr/bin/env python3
"""Identify a model of the simulated ill-conditioned plant, then compensate it three ways.

1. Record: the simulated plant (pihyst.sim.Plant: the paper's Section III-D actuator at
   the speed of a full-range 8 Hz triangle, where S_0 < 0) driven by a 0-10-0 V triangle.
2. Identify: an unconstrained least-squares fit (it keeps the negative slope) and a
   Kuhnen-constrained one (well-conditioned by construction, less accurate).
3. Compensate an 8 Hz desired triangle on the plant with the classical inverse (eq 9,
   which needs the constrained model), the singularity-free inverse and the preview inverse
   (both on the unconstrained model); print the rms errors and save a figure.

    python3 examples/python/01_identify_and_compensate.py [out.png]
"""

import sys

import numpy as np

import pihyst

RATE_HZ = 10_000.0
THRESHOLDS = [0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5]  # dense near 0 V: where S_0 turns negative


def triangle(hz, periods, lo, hi):
    phase = np.arange(int(round(periods * RATE_HZ / hz))) / RATE_HZ * hz % 1.0
    return lo + (hi - lo) * np.where(phase < 0.5, 2 * phase, 2 - 2 * phase)


def main(out="identify_and_compensate.png"):
    plant = pihyst.sim.Plant(seed=1, rate_hz=RATE_HZ)
    record = plant.record(triangle(8.0, 3, 0.0, 10.0))  # {"t", "x", "z"}

    model, report = pihyst.identify(record, thresholds=THRESHOLDS, dead_zones=3)
    kuhnen, kreport = pihyst.identify(record, thresholds=THRESHOLDS, dead_zones=3, method="constrained",
                                      constraints="kuhnen")
    print(f"least squares: rms {report.rms_error:.4f} um, signs {report.sign_pattern}")
    print(f"kuhnen:        rms {kreport.rms_error:.4f} um, signs {kreport.sign_pattern}")
    try:
        pihyst.Compensator(model, "classical")
    except pihyst.Error as e:
        print(f"classical on the least-squares model is refused: {e.field}[{e.index}] = {e.value:.4g}")

    lo, hi = pihyst.Compensator(model).reachable_range
    z_desired = triangle(8.0, 4, lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
    results = {}
    for label, m, method in (("classical (Kuhnen model)", kuhnen, "classical"),
                             ("singularity-free", model, "singularity-free"),
                             ("preview", model, "preview")):
        plant.reset()
        track = plant.track(z_desired, pihyst.Compensator(m, method))
        steady = slice(len(z_desired) // 4, None)  # after the first period
        rms = np.sqrt(np.mean(track.error[steady] ** 2))
        print(f"{label:26s} rms error {rms:.4f} um, max {np.max(np.abs(track.error[steady])):.4f} um")
        results[label] = track.z
    fig = pihyst.plot.tracking(z_desired, results, path=out, t=np.arange(len(z_desired)) / RATE_HZ,
                               title="8 Hz triangle on the simulated plant")
    print(f"figure: {out}")
    return fig


if __name__ == "__main__":
    main(*sys.argv[1:2])
