#!/usr/bin/env python3
"""Reads an ffctl LCM log (pihyst_lcm trace batches and loop status) with LCM's own
Python package and plots desired vs measured displacement and the tracking error.

    ffctl_plot.py LOG [--png OUT.png] [--types DIR] [--from S] [--to S]

Prints one JSON object: messages, samples, first/last sample, gaps (missing sample
indices between batches), rms/max error over tracking samples, and the final status.
--types names the directory holding the lcm-gen Python types (package pihyst_lcm);
default: $PIHYST_LCM_PY, else build/lcm_gen/python next to this script's repository.
"""
import argparse
import json
import math
import os
import sys

TRACE_TRACKING = 1 << 0
TRACE_STOPPING = 1 << 3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--png", help="write the plot here")
    ap.add_argument("--types", default=os.environ.get("PIHYST_LCM_PY"))
    ap.add_argument("--trace-channel", default="PIHYST_TRACE")
    ap.add_argument("--status-channel", default="PIHYST_STATUS")
    ap.add_argument("--from", dest="t_from", type=float, default=None, help="plot from this time (s)")
    ap.add_argument("--to", dest="t_to", type=float, default=None, help="plot up to this time (s)")
    a = ap.parse_args(argv)

    types = a.types or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build", "lcm_gen", "python")
    sys.path.insert(0, os.path.abspath(types))
    try:
        import lcm
        from pihyst_lcm import trace_batch_t, loop_status_t
    except ImportError as e:
        sys.exit(f"ffctl_plot: {e} (LCM's Python package: .venv from scripts/setup.sh; types: --types {types})")

    t, desired, measured, error, command, flags = [], [], [], [], [], []
    messages = 0
    gaps = 0
    expected = None
    first = None
    final_status = None
    statuses = 0
    log = lcm.EventLog(a.log, "r")
    for ev in log:
        if ev.channel == a.trace_channel:
            m = trace_batch_t.decode(ev.data)
            messages += 1
            if first is None:
                first = m.first_sample
            if expected is not None and m.first_sample != expected:
                gaps += abs(m.first_sample - expected)
            expected = m.first_sample + m.n
            t.extend(m.t_ns)
            desired.extend(m.desired_um)
            measured.extend(m.measured_um)
            error.extend(m.error_um)
            command.extend(m.command_v)
            flags.extend(m.flags)
        elif ev.channel == a.status_channel:
            s = loop_status_t.decode(ev.data)
            statuses += 1
            if s.final:
                final_status = {k: getattr(s, k) for k in s.__slots__}
    log.close()

    track = [e for e, f in zip(error, flags) if f & TRACE_TRACKING and not math.isnan(e)]
    rms = math.sqrt(sum(e * e for e in track) / len(track)) if track else None
    out = {
        "messages": messages,
        "samples": len(t),
        "first_sample": first,
        "last_sample": (expected - 1) if expected is not None else None,
        "gaps": gaps,
        "tracking_samples": len(track),
        "rmse_um": rms,
        "max_error_um": max((abs(e) for e in track), default=None),
        "status_messages": statuses,
        "final_status": final_status,
    }
    print(json.dumps(out, indent=2, default=str))

    if a.png and t:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        t0 = t[0]
        ts = [(x - t0) * 1e-9 for x in t]
        lo = a.t_from if a.t_from is not None else ts[0]
        hi = a.t_to if a.t_to is not None else ts[-1]
        idx = [i for i, x in enumerate(ts) if lo <= x <= hi]
        sel = lambda v: [v[i] for i in idx]
        fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True, gridspec_kw={"height_ratios": [3, 1.2, 2]})
        ax[0].plot(sel(ts), sel(desired), lw=1.0, label="desired")
        ax[0].plot(sel(ts), sel(measured), lw=0.8, alpha=0.8, label="measured (interferometer)")
        ax[0].set_ylabel("displacement (µm)")
        ax[0].legend(loc="upper right")
        ax[0].set_title("ffctl feed-forward tracking" + (f" — rms {rms:.4f} µm" if rms is not None else ""))
        ax[1].plot(sel(ts), sel(command), lw=0.8, color="tab:green")
        ax[1].set_ylabel("D/A (V)")
        # the error panel shows tracking samples only (not the stop/disarm ramp or faults)
        err_track = [e if f & TRACE_TRACKING else float("nan") for e, f in zip(error, flags)]
        ax[2].plot(sel(ts), sel(err_track), lw=0.6, color="tab:red")
        ax[2].set_ylabel("error (µm), tracking")
        stop = next((x for x, f in zip(ts, flags) if f & TRACE_STOPPING), None)
        if stop is not None and stop <= hi:
            for x in ax:
                x.axvspan(max(stop, lo), hi, color="0.9", zorder=0)
            ax[0].text(max(stop, lo), ax[0].get_ylim()[0], " ramp to\n safe output", va="bottom", fontsize=8)
        ax[2].set_xlabel("time (s)")
        for x in ax:
            x.grid(alpha=0.3)
        fig.tight_layout()
        tmp = a.png + ".tmp.png"
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, a.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
