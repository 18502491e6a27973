#!/usr/bin/env python3
"""04: the compensator inside your own loop, one sample at a time.

Each period: the set-point, `Compensator.step` (the C++ step: no allocation, bounded work;
this sample's input window `lo`/`hi` keeps the input within the amplifier's slew limit and
the compensator follows the input actually applied), then your D/A and sensor. Here the
"DAQ" is the simulated plant, one sample per `Plant.run`; in a lab it is your driver, and the
loop runs on your timer (for 10 kHz in real time run ffctl or the C++ library:
docs/ffctl.md, examples/cpp/03_own_loop.cpp).

    python3 examples/python/04_own_loop.py
"""

import pathlib
import sys

import numpy as np

import pihyst

ROOT = pathlib.Path(__file__).resolve().parents[2]
RATE_HZ = 10000.0
SLEW_V_PER_S = 2000.0  # the amplifier's slew limit


def main() -> int:
    model = pihyst.Model.from_toml(ROOT / "configs" / "models" / "tan2009-sec3d.toml")  # S_0 < 0: ill-conditioned
    comp = pihyst.Compensator(model, "singularity-free")
    plant = pihyst.sim.Plant(model=model, sensor_noise_um=0.0)  # the model itself stands in for the actuator
    n = 8000  # 0.8 s of an 8 Hz motion over the major loop (the one Table I is built for)
    phase = np.arange(n) / RATE_HZ * 8.0 % 1.0
    desired = model.simulate(10.0 * np.where(phase < 0.5, 2 * phase, 2 - 2 * phase))  # um
    max_step = SLEW_V_PER_S / RATE_HZ
    x_last, worst, limited = 0.0, 0.0, 0
    for k in range(n):
        x, z_model, flags = comp.step(desired[k], lo=x_last - max_step, hi=x_last + max_step)
        slewed = bool(flags & (pihyst.STEP_CLAMPED_LOW | pihyst.STEP_CLAMPED_HIGH))
        limited += slewed
        run = plant.run(np.array([x]))  # your D/A write and sensor read
        if k > 100 and not slewed:  # a slew-limited sample lags; the next ones catch up
            worst = max(worst, abs(run.z_true[0] - desired[k]))
        x_last = x
    # the plant's 16-bit D/A quantises x (0.15 mV, about 2e-4 um here)
    print(f"own loop: {n} samples, {limited} slew-limited; max error after them {worst:.2e} um (the D/A's quantisation)")
    return 0 if worst < 1e-3 else 1


if __name__ == "__main__":
    sys.exit(main())
