#!/usr/bin/env python3
"""02: records as a real actuator gives them, identified as recorded and validated.

A real record carries a sensor offset and starts wherever the actuator was (mid-range, on
whatever branch its history left it). Here the simulated plant (pihyst.sim.Plant, with its
sensor noise) stands in for the actuator: its readings get an offset of -100 um and the
record starts at 5 V after the actuator went 0 -> 10 -> 5 V. `pihyst.identify` takes it as
it is (the input range from the record, the offset kept as the model's output.offset, the
start-up left out until the plays have forgotten it) and the model is then validated on
another record of the same actuator, against a straight line.

    python3 examples/python/02_records_as_recorded.py
"""

import numpy as np

import pihyst

OFFSET_UM = -100.0
STEP_V = 1e-3  # a sample


def legs(points):
    """Linear legs through `points` (V), STEP_V a sample."""
    return np.concatenate([np.linspace(a, b, int(round(abs(b - a) / STEP_V)) + 1)[1:] for a, b in zip(points, points[1:])])


def record(plant, extrema):
    """The plant driven 0 -> 10 -> 5 V, then through `extrema`; the record starts at the 5 V turn."""
    plant.reset()
    history = legs([0.0, 10.0, 5.0])
    x = np.concatenate([history, legs([5.0] + extrema)])
    r = plant.record(x)
    keep = slice(len(history) - 1, None)
    return {"t": r["t"][keep] - r["t"][keep][0], "x": r["x"][keep], "z": r["z"][keep] + OFFSET_UM}


def main():
    plant = pihyst.sim.Plant(seed=2)
    train = record(plant, [10.0, 0.0, 10.0, 2.0, 8.0, 0.0, 10.0])
    model, report = pihyst.identify(train, plays=12, dead_zones=1)
    start = report.record_starts[0]
    print(f"input range {report.input_range['min']:g}..{report.input_range['max']:g} V (from the {report.input_range['from']}), "
          f"offset {report.output_offset:.3f} um ({report.output_offset_from}), "
          f"start-up left out: {start['skipped_s']:.3f} s ({start['rule']})")
    print(f"fit: rms {report.rms_error:.4f} um")
    test = record(plant, [10.0, 0.0, 7.0, 3.0, 10.0, 1.0, 6.0, 0.0, 8.0])
    v = model.validate(test["t"], test["x"], test["z"])
    print(f"validation on another record: rms {v['rms_error']:.4f} um, straight line {v['straight_line_rms_error']:.4f} um")
    return 0 if v["rms_error"] < v["straight_line_rms_error"] / 5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
