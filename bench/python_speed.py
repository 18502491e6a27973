#!/usr/bin/env python3
"""Python module against the C++ tools on the same batch work (docs/benchmarks.md, docs/python.md).

Times ``Model.simulate`` and ``Compensator.plan`` (singularity-free, preview) on 10^6
samples of the Section III-D model and runs ``bench_tools`` (Google Benchmark:
io::simulate_model and io::plan_trajectory, the functions ``pihyst simulate``/``plan`` call,
without their file I/O) on the same input, and prints the medians and the ratios
Python / C++ (target: at most 1.5). Reported, never asserted; compare within one run.

    .venv/bin/python bench/python_speed.py [--bench build/bench/bench_tools] [--repetitions 5]
"""

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import pihyst

ROOT = Path(__file__).resolve().parents[1]
N = 1_000_000


def python_times(repetitions):
    model = pihyst.Model.from_toml(str(ROOT / "configs" / "models" / "tan2009-sec3d.toml"))
    k = np.arange(N, dtype=float)
    two_pi = 6.283185307179586
    x = 5.0 + 4.5 * np.sin(two_pi * k / 20011.0) * np.cos(two_pi * k / 1000003.0)  # as bench_tools.cpp
    z = model.simulate(x)
    work = {
        "BM_Tools_SimulateModel": lambda: model.simulate(x),
        "BM_Tools_PlanTrajectory/singularity_free": lambda c=pihyst.Compensator(model, "singularity-free"): c.plan(z),
        "BM_Tools_PlanTrajectory/preview": lambda c=pihyst.Compensator(model, "preview"): c.plan(z),
    }
    out = {}
    for name, f in work.items():
        f()  # warm up
        ts, cs = [], []
        for _ in range(repetitions):
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
        out[name] = (statistics.median(ts) * 1e3, statistics.median(cs) * 1e3)
    return out


def cxx_times(bench, repetitions):
    p = subprocess.run([str(bench), "--benchmark_format=json", f"--benchmark_repetitions={repetitions}",
                        "--benchmark_report_aggregates_only=true"], capture_output=True, text=True, check=True)
    out = {}
    for b in json.loads(p.stdout)["benchmarks"]:
        if b.get("aggregate_name") == "median":
            out[b["run_name"]] = (b["real_time"], b["cpu_time"])  # ms (Unit(kMillisecond))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", default=str(ROOT / "build" / "bench" / "bench_tools"))
    ap.add_argument("--repetitions", type=int, default=5)
    a = ap.parse_args()
    if not Path(a.bench).is_file():
        sys.exit(f"python_speed: {a.bench} is not built (ninja -C build bench_tools)")
    # alternate the two sides so that a change of machine load touches both
    py1 = python_times(a.repetitions)
    cxx = cxx_times(a.bench, a.repetitions)
    py2 = python_times(a.repetitions)
    # wall time, and CPU time (less disturbed by other processes on a shared machine)
    print(f"{'work (10^6 samples), median ms':44s} {'C++':>7s} {'Python':>7s} {'ratio':>6s}"
          f" {'C++ cpu':>8s} {'Py cpu':>7s} {'ratio':>6s}")
    for name, (c, c_cpu) in cxx.items():
        p = 0.5 * (py1[name][0] + py2[name][0])  # the medians before and after the C++ run
        p_cpu = 0.5 * (py1[name][1] + py2[name][1])
        print(f"{name:44s} {c:7.1f} {p:7.1f} {p / c:6.2f} {c_cpu:8.1f} {p_cpu:7.1f} {p_cpu / c_cpu:6.2f}")


if __name__ == "__main__":
    main()
