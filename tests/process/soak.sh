#!/usr/bin/env bash
# Soak: ffctl at 10 kHz on the simulated plant for MINUTES, with a sensor dropout every
# 5 s (faults latch; the loop goes to its safe output) and command traffic over LCM udpm
# (arm every 0.5 s, a trajectory change every 7 s), inside a private network namespace.
# Reports samples, traces published/dropped, overruns, faults, commands, and resident
# memory 2 s after start and just before the end. Fails on any lost trace sample at the
# default ring size, on resident-memory growth beyond 64 KiB (16 pages of allocator
# slack), or if ffctl does not exit cleanly on SIGTERM; and when the traffic it exists to
# apply did not happen: the command sender died or failed to publish, ffctl accepted fewer
# than 90 % of the commands sent, or fewer faults (each one a recovery by an arm command
# after the previous) than the dropout schedule gives.
# The sender publishes every 0.5 s; when a publish fails it counts the failure, says so on
# stderr, and tries again at the next tick (it never stops on its own); any failure fails
# the soak. It writes "sent failed" to commands.txt after every tick.
# usage: tests/process/soak.sh MINUTES [BUILD_DIR]
set -euo pipefail
MINUTES=${1:?usage: tests/process/soak.sh MINUTES [BUILD_DIR]}
BUILD=${2:-build}
cd "$(dirname "$0")/../.."
if [ -z "${PIHYST_SOAK_IN_NETNS:-}" ]; then
  exec unshare -rn env PIHYST_SOAK_IN_NETNS=1 "$0" "$@"
fi
ip link set lo up
ip route add 224.0.0.0/4 dev lo
URL="udpm://239.255.76.67:7667?ttl=0"
FFCTL="$BUILD/apps/ffctl"
PY=${PIHYST_VENV:-.venv}/bin/python
SECS=$(awk "BEGIN {print int($MINUTES * 60)}")
[ "$SECS" -ge 10 ] || { echo "soak: at least 10 s (MINUTES >= 0.17)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'kill $CMD_PID 2>/dev/null || true; cat "$tmp/ffctl.err" >&2 2>/dev/null; rm -rf "$tmp"' EXIT

"$FFCTL" --print-default-config |
  sed -e 's/^commands = false/commands = true/' -e "s|^url = \"\"|url = \"$URL\"|" \
      -e 's/^kind = "none" .*/kind = "sensor_dropout"\nstart_s = 1.0\nduration_s = 0.002\nperiod_s = 5.0/' \
      -e "s|^file = \"models/|file = \"$PWD/configs/models/|" >"$tmp/soak.toml"

"$FFCTL" --config "$tmp/soak.toml" --summary json --lcm-url "$URL" >"$tmp/summary.json" 2>"$tmp/ffctl.err" &
FF_PID=$!

PYTHONPATH="$BUILD/lcm_gen/python" "$PY" - "$URL" "$tmp/commands.txt" <<'PY' &
import sys, time, lcm
from pihyst_lcm import command_t
bus = lcm.LCM(sys.argv[1])
sent, failed, t0, k = 0, 0, time.time(), 0
kinds = [dict(kind="triangle", frequency_hz=8.0, z_min_um=0.6, z_max_um=15.0),
         dict(kind="sines", offset_um=7.5, amplitudes_um=[3.0, 1.5], frequencies_hz=[4.0, 11.0], phases_rad=[0.0, 0.5]),
         dict(kind="ramps", z_min_um=1.0, z_max_um=14.0, velocity_min_um_s=40.0, velocity_max_um_s=240.0, seed=7)]
while True:
    c = command_t()
    c.sequence = sent
    c.action = "arm"
    if sent % 14 == 13:
        c.action = "trajectory"
        for key, v in kinds[k % 3].items(): setattr(c, key, v)
        c.n_components = len(c.amplitudes_um)
        k += 1
    try:
        bus.publish("PIHYST_COMMAND", c.encode())
        sent += 1
    except Exception as e:  # counted, reported, retried at the next tick
        failed += 1
        print(f"soak sender: publish failed ({e}); retrying", file=sys.stderr, flush=True)
    open(sys.argv[2], "w").write(f"{sent} {failed}")
    time.sleep(0.5)
PY
CMD_PID=$!

rss() { awk '/^VmRSS/ {print $2}' /proc/$FF_PID/status; }
sleep 2
rss_start=$(rss)
sleep $((SECS - 3))
rss_end=$(rss)
sleep 1
sender_alive=1
kill -0 $CMD_PID 2>/dev/null || sender_alive=0
kill -TERM $FF_PID
rc=0
wait $FF_PID || rc=$?
kill $CMD_PID 2>/dev/null || true

/usr/bin/python3 - "$tmp/summary.json" "$rss_start" "$rss_end" "$rc" "$(cat "$tmp/commands.txt" 2>/dev/null || echo 0 0)" \
  "$sender_alive" "$SECS" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
rss0, rss1, rc = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
sent, failed = (int(x) for x in sys.argv[5].split())
alive, secs = int(sys.argv[6]), int(sys.argv[7])
# dropouts at 1, 6, 11, ... s of loop time (period 5 s); the last second is the stop
scheduled = len(range(1, secs - 1, 5))
print(f"soak: samples {s['samples']}, traces published {s['trace_published']} / dropped {s['trace_dropped']}, "
      f"overruns {s['overruns']}, faults {s['faults']} (dropouts scheduled {scheduled}), commands sent {sent} "
      f"(publish failures {failed}, sender {'alive' if alive else 'DEAD'}) "
      f"(accepted {s.get('commands_accepted', '?')}, rejected {s.get('commands_rejected', '?')}), "
      f"RSS {rss0} kB -> {rss1} kB, exit {rc}")
bad = []
if rc != 0: bad.append(f"ffctl exited {rc} on SIGTERM")
if s["trace_dropped"] != 0: bad.append(f"{s['trace_dropped']} trace samples dropped")
if s["trace_published"] + s["trace_dropped"] != s["samples"]: bad.append("published + dropped != samples")
if rss1 - rss0 > 64: bad.append(f"resident memory grew by {rss1 - rss0} kB")
if s["faults"] < 1: bad.append("no fault was injected")
if not alive: bad.append("the command sender died before the end")
if failed: bad.append(f"the command sender failed to publish {failed} times")
if sent < 2 * (secs - 3): bad.append(f"only {sent} commands sent in {secs} s (one every 0.5 s expected)")
accepted = s.get("commands_accepted", 0)
if accepted < 0.9 * sent: bad.append(f"ffctl accepted {accepted} of {sent} commands sent (< 90 %)")
# a fault latches; a later one is counted only after an arm command recovered the loop
if s["faults"] < scheduled - 1:
    bad.append(f"{s['faults']} faults for {scheduled} scheduled dropouts: the loop did not recover between them")
for b in bad: print("soak: FAIL:", b)
sys.exit(1 if bad else 0)
PY
