#!/usr/bin/env bash
# Wake-up latency of ffctl's loop against cyclictest with the same period and priority,
# run one after the other on this machine: ffctl on the simulated plant at 10 kHz for
# DURATION s (SCHED_FIFO 50 + mlockall when permitted; loop.cpu_dma_latency_us then
# defaults to 0, as cyclictest holds /dev/cpu_dma_latency), then cyclictest -i 100 -p 50.
# Catch-up samples after a VM stall are in ffctl's catch_up, not in its latency.
# This VM has multi-millisecond spikes of its own; the ratios are the figure.
# usage: bench/loop_latency.sh [BUILD_DIR] [DURATION_S]
set -euo pipefail
BUILD=${1:-build}
DUR=${2:-20}
FFCTL="$BUILD/apps/ffctl"
[ -x "$FFCTL" ] || { echo "loop_latency: build first ($FFCTL missing)" >&2; exit 1; }
command -v cyclictest >/dev/null || { echo "loop_latency: needs cyclictest (Debian: rt-tests)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

rt=true
if ! chrt -f 50 true 2>/dev/null; then
  rt=false
  echo "loop_latency: SCHED_FIFO not permitted here; both run SCHED_OTHER" >&2
fi
"$FFCTL" --print-default-config |
  sed -e "s/^realtime = .*/realtime = $rt/" -e "s/^lock_memory = .*/lock_memory = $rt/" \
      -e "s|^file = \"models/|file = \"$PWD/configs/models/|" >"$tmp/latency.toml"
"$FFCTL" --config "$tmp/latency.toml" --duration "$DUR" --summary json --lcm-url "" >"$tmp/ffctl.json"

prio=()
$rt && prio=(-p 50 -m)
cyclictest -q -i 100 -D "${DUR}s" -h 20000 "${prio[@]}" -t 1 >"$tmp/cyclictest.txt"

/usr/bin/python3 - "$tmp/ffctl.json" "$tmp/cyclictest.txt" "$DUR" "$rt" <<'PY'
import json, sys
summary = json.load(open(sys.argv[1]))
ff = summary["latency_us"]
hist, overflow, max_us = [], 0, 0.0
for line in open(sys.argv[2]):
    if line.startswith("# Histogram Overflows"):
        overflow = int(line.split()[-1])
    elif line.startswith("# Max Latencies"):
        max_us = float(line.split()[-1])
    elif line[:1].isdigit():
        us, n = line.split()[:2]
        hist.append((int(us), int(n)))
total = sum(n for _, n in hist) + overflow
def pct(p):
    need, acc = p * total, 0
    for us, n in hist:
        acc += n
        if acc >= need:
            return float(us)
    return max_us
ct = {"p50": pct(0.5), "p99": pct(0.99), "p999": pct(0.999), "max": max_us}
print(f"# {sys.argv[3]} s at 10 kHz, SCHED_FIFO {'50' if sys.argv[4] == 'true' else 'off'}; wake-up latency in us")
print(f"{'':10s} {'p50':>9s} {'p99':>9s} {'p99.9':>9s} {'max':>9s}")
print(f"{'ffctl':10s} " + " ".join(f"{ff[k]:9.1f}" for k in ("p50", "p99", "p999", "max")))
print(f"{'cyclictest':10s} " + " ".join(f"{ct[k]:9.1f}" for k in ("p50", "p99", "p999", "max")))
print(f"{'ratio':10s} " + " ".join(f"{(ff[k] / ct[k] if ct[k] else float('nan')):9.2f}" for k in ("p50", "p99", "p999", "max")))
cu = summary.get("catch_up", {})
print(f"# ffctl: cpu_dma_latency_us = {summary.get('cpu_dma_latency_us')}, catch_up count = {cu.get('count')}, "
      f"max = {cu.get('max_us', 0):.1f} us, overruns = {summary.get('overruns')}, samples = {summary.get('samples')}")
if "cpu_dma_latency_warning" in summary:
    print("# ffctl: " + summary["cpu_dma_latency_warning"])
PY
