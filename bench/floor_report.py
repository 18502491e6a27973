#!/usr/bin/env python3
"""The library against the floor kernel, one run: bench_floor with repetitions in random
interleaved order (the shared machine's load hits every case alike), medians per case,
and each library case's ratio to the floor kernel of the same scalar type and N.

usage: bench/floor_report.py BENCH_FLOOR [REPETITIONS] [MIN_TIME_S]
"""
import json
import re
import statistics
import subprocess
import sys

exe = sys.argv[1]
reps = sys.argv[2] if len(sys.argv) > 2 else "9"
min_time = sys.argv[3] if len(sys.argv) > 3 else "0.05"
out = subprocess.run([exe, f"--benchmark_repetitions={reps}", "--benchmark_enable_random_interleaving=true",
                      f"--benchmark_min_time={min_time}", "--benchmark_format=json"],
                     check=True, capture_output=True, text=True).stdout
runs = {}
for b in json.loads(out)["benchmarks"]:
    if b.get("run_type") != "iteration":
        continue
    runs.setdefault(b["run_name"], []).append(1e9 / b["items_per_second"])  # ns per sample
def key(name):
    m = re.match(r"BM_(\w+)_Step<(\w+), (\w+)>(?:/(\d+))?", name)
    kind, t, n, arg = m.groups()
    dynamic = n in ("0", "dynamic_size")
    return kind, t, int(arg) if dynamic else int(n), dynamic
floor = {}
for name, v in runs.items():
    kind, t, n, dyn = key(name)
    if kind == "Floor":
        floor[(t, n)] = statistics.median(v)
print(f"{'case':42s} {'median ns':>10s} {'min ns':>8s} {'/ floor':>8s}")
for name, v in runs.items():
    kind, t, n, dyn = key(name)
    med = statistics.median(v)
    f = floor.get((t, n))
    ratio = f"{med / f:8.2f}" if f and kind != "Floor" else "       -"
    print(f"{name:42s} {med:10.1f} {min(v):8.1f} {ratio}")
