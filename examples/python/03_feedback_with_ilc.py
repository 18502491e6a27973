#!/usr/bin/env python3
"""03: feed-forward, PID and iterative learning on the simulated plant, through the real loop.

The plant has a 1 kHz resonance, one sample of sensor delay and creep (configs/scan-ilc.toml);
the model was identified from its records (configs/models/feedback-identified-creep.toml).
`Plant.run_loop` runs ffctl's loop unpaced (simulated time) with the settings under ffctl's
keys: 31 periods of a 20 Hz raster line, the ILC learning a correction period by period
(docs/feedback.md). The C++ version is examples/cpp/04_feedback_with_ilc.cpp.

    python3 examples/python/03_feedback_with_ilc.py
"""

import pathlib
import sys

import numpy as np

import pihyst

ROOT = pathlib.Path(__file__).resolve().parents[2]
RATE_HZ, LINE_HZ = 10000.0, 20.0
PERIOD = int(RATE_HZ / LINE_HZ)  # 500 samples


def period_rms(run, n):
    """rms of the true error (true displacement - set-point) over the tracking samples of period n."""
    tracking = (run.flags & pihyst.sim.TRACE_FLAGS["tracking"]) != 0
    sel = (run.index >= n * PERIOD) & (run.index < (n + 1) * PERIOD) & tracking
    return float(np.sqrt(np.mean((run.true_um[sel] - run.desired_um[sel]) ** 2)))


def main() -> int:
    model = pihyst.Model.from_toml(ROOT / "configs" / "models" / "feedback-identified-creep.toml")
    plant = pihyst.sim.Plant(dynamics=True, natural_frequency_hz=1000.0, damping_ratio=0.05, sensor_delay_samples=1,
                             creep=True)
    line = {"kind": "triangle", "frequency_hz": LINE_HZ, "z_min_um": 2.1601, "z_max_um": 14.1601, "turnaround": 0.8}
    control = {
        "mode": "both",  # the inverse plus the PID, injected in displacement before it
        "sensor_delay_samples": 1,
        "pid": {"ki": 100.0, "kp": 100.0 / 15000.0, "derivative_filter_s": 1e-4, "output_min": -3.0, "output_max": 3.0,
                "back_calculation": 1000.0},
        "notch": {"frequencies_hz": [1000.0], "depths_db": [20.0], "widths_hz": [500.0]},
        "ilc": {"enabled": True, "period_samples": PERIOD, "gain": 0.3},
    }
    seconds = 31 / LINE_HZ
    ff = plant.run_loop(model, line, seconds)
    learnt = plant.run_loop(model, line, seconds, control=control)
    rms_ff, rms_first, rms_30 = period_rms(ff, 30), period_rms(learnt, 1), period_rms(learnt, 30)
    print(f"true rms over one line (um): feed-forward alone {rms_ff:.4f}; with PID + ILC: "
          f"period 1 {rms_first:.4f}, period 30 {rms_30:.4f}")
    c = learnt.stats["control"]
    print(f"ILC: {c['ilc_iterations']} periods learnt, {c['ilc_holds']} holds")
    # what the example shows: learning takes the error well below the feed-forward's
    return 0 if rms_30 < rms_ff / 3 and rms_30 < rms_first else 1


if __name__ == "__main__":
    sys.exit(main())
