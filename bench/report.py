#!/usr/bin/env python3
"""Runs bench_core and prints per-sample cost and the issue's target ratios, all from one run.

usage: bench/report.py [BUILD_DIR] [extra benchmark args...]
Per-sample ns = median over repetitions of (CPU time per iteration / batch of 256 samples).
"""
import json
import re
import subprocess
import sys

BATCH = 256


def run(build, extra):
    cmd = [f"{build}/bench/bench_core", "--benchmark_format=json", "--benchmark_repetitions=5",
           "--benchmark_report_aggregates_only=true", "--benchmark_min_time=0.1"] + extra
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    data = json.loads(out)
    per = {}
    for b in data["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        per[b["run_name"]] = b["cpu_time"] / BATCH  # ns (time_unit ns)
    return data["context"], per


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    ctx, per = run(build, sys.argv[2:])
    print(f"# {ctx.get('host_name')} {ctx.get('date')} cpus={ctx.get('num_cpus')} "
          f"mhz={ctx.get('mhz_per_cpu')} build={ctx.get('library_build_type')}")
    print(f"{'benchmark':72s} {'ns/sample':>10s}")
    for name, ns in per.items():
        print(f"{name:72s} {ns:10.2f}")

    def get(pattern):
        for name, ns in per.items():
            if re.fullmatch(pattern, name):
                return ns
        return None

    sf12 = get(r"BM_Compensator_Step<double, 12, Method::singularity_free>")
    sf128 = get(r"BM_Compensator_Step<double, 128, Method::singularity_free>")
    dyn12 = get(r"BM_Compensator_Step<double, dynamic_size, Method::singularity_free>/12")
    print()
    if sf12:
        print(f"target: N=12 M=3 double singularity-free <= 20 ns median: {sf12:.1f} ns "
              f"-> {'met' if sf12 <= 20 else 'MISSED'}")
    if sf12 and dyn12:
        print(f"target: fixed >= 3x faster than dynamic (N=12): {dyn12 / sf12:.2f}x "
              f"-> {'met' if dyn12 / sf12 >= 3 else 'MISSED'}")
    if sf12 and sf128:
        print(f"target: N=128 <= 12x N=12: {sf128 / sf12:.2f}x -> {'met' if sf128 / sf12 <= 12 else 'MISSED'}")


if __name__ == "__main__":
    main()
