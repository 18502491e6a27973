#!/usr/bin/env python3
"""05: a deformable mirror: 3,368 piezo-stack actuators (PALM-3000's count), each with its own
model, compensated one frame at a time by `pihyst.Bank`.

The C++ version is examples/cpp/05_deformable_mirror.cpp, the C API one
examples/c/05_deformable_mirror.c: the three draw the same models and strokes (splitmix64,
seed 3368) and print the same error numbers (test Examples.DeformableMirrorVersionsAgree).
The models: the identified Section III-D model with a per-actuator spread of +-10 % in the
weights of plays 2-11. The set-points: a turbulence-like stroke per actuator (three
sinusoids of random period 15-300 frames and phase, in 35-85 % of its reachable stroke).
Each frame: `bank.step(z)` (timed; the GIL is released inside); then every actuator (its
model, `Model.simulate`) moves with the inputs applied. Printed: the per-frame latency
percentiles (Python's call overhead included) and the open-loop hysteresis error with the
bank and without it (z mapped linearly onto the input range).

    python3 examples/python/05_deformable_mirror.py [--frames N]
"""

import argparse
import math
import pathlib
import time

import numpy as np

import pihyst

ROOT = pathlib.Path(__file__).resolve().parents[2]
CHANNELS = 3368
MASK = (1 << 64) - 1


class SplitMix64:
    """splitmix64 (Steele, Lea, Flood 2014), as the C++ and C versions: uniform() in [0, 1)."""

    def __init__(self, seed: int) -> None:
        self.state = seed

    def uniform(self) -> float:
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        v = self.state
        v = ((v ^ (v >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        v = ((v ^ (v >> 27)) * 0x94D049BB133111EB) & MASK
        v ^= v >> 31
        return (v >> 11) * 2.0**-53


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2000, help="frames to step (> 100; default 2000)")
    frames = ap.parse_args().frames
    if frames <= 100:
        ap.error("--frames: more than 100")
    rng = SplitMix64(3368)

    # One identified model, spread per actuator.
    base = pihyst.Model.from_toml(ROOT / "configs" / "models" / "tan2009-sec3d.toml")
    models = []
    for _ in range(CHANNELS):
        w = np.array(base.weights)
        for k in range(2, len(w)):
            w[k] *= 0.9 + 0.2 * rng.uniform()
        models.append(pihyst.Model(base.thresholds, w, base.dz_thresholds, base.dz_weights, base.input_min,
                                   base.input_max))

    # Configuration (allocates, validates every channel once).
    bank = pihyst.Bank(models)
    reach = np.array([pihyst.Compensator(m).reachable_range for m in models])
    z_lo, z_hi = reach[:, 0], reach[:, 1]

    # The stroke of every actuator: a frames x channels array.
    draws = np.array([[rng.uniform() for _ in range(6)] for _ in range(CHANNELS)])
    period = 15 + 285 * draws[:, 0::2]
    phase = 6.283185307179586 * draws[:, 1::2]
    t = np.arange(frames, dtype=float)[:, None]
    s = np.zeros((frames, CHANNELS))
    for i in range(3):
        s = s + np.sin(6.283185307179586 * t / period[:, i] + phase[:, i])
    mid = z_lo + 0.6 * (z_hi - z_lo)
    amp = 0.25 * (z_hi - z_lo) / 3
    z = mid + amp * s

    x = np.empty_like(z)
    latency_us = np.empty(frames)
    flagged = 0
    for k in range(frames):
        t0 = time.perf_counter_ns()
        x[k] = bank.step(z[k])
        latency_us[k] = (time.perf_counter_ns() - t0) * 1e-3
        flagged += int(np.count_nonzero(bank.flags))

    # Every actuator with the inputs applied, and without the bank: z mapped linearly
    # onto the input range.
    x_lin = base.input_min + (base.input_max - base.input_min) * (z - z_lo) / (z_hi - z_lo)
    e_bank = np.empty_like(z)
    e_none = np.empty_like(z)
    for c, m in enumerate(models):
        e_bank[:, c] = m.simulate(x[:, c]) - z[:, c]
        e_none[:, c] = m.simulate(x_lin[:, c]) - z[:, c]
    e_bank, e_none = e_bank[100:], e_none[100:]  # after the first turns (both start from the virgin state)
    rms_bank = math.sqrt(float(np.sum(e_bank**2)) / e_bank.size)
    rms_none = math.sqrt(float(np.sum(e_none**2)) / e_none.size)

    lat = np.sort(latency_us)
    pct = lambda p: lat[min(frames - 1, int(p * frames))]  # noqa: E731 (as the C++ version)
    print(f"{CHANNELS} actuators, {frames} frames (Python, {'lane-parallel' if bank.lanes else 'per-channel'} path)")
    print(f"frame latency: p50 {pct(0.5):.1f} us, p99 {pct(0.99):.1f} us, max {lat[-1]:.1f} us "
          f"({1e3 * pct(0.5) / CHANNELS:.2f} ns per actuator at p50)")
    print(f"open-loop hysteresis error (um): with the bank rms {rms_bank:.9e} max {np.max(np.abs(e_bank)):.9e}; "
          f"without rms {rms_none:.9e} max {np.max(np.abs(e_none)):.9e}")
    print(f"flagged samples: {flagged}")
    # The example checks itself, as the C++ version: the bank's error a quarter of the uncompensated.
    return 0 if rms_bank < rms_none / 4 else 1


if __name__ == "__main__":
    raise SystemExit(main())
