#!/usr/bin/env python3
"""Reads an ffctl LCM log (pihyst_lcm trace batches and loop status) with LCM's own
Python package and plots desired vs measured displacement, the D/A command and the error.

    ffctl_plot.py LOG [--baseline LOG2] [--png OUT.png] [--types DIR] [--from S] [--to S]
                      [--label TEXT] [--baseline-label TEXT] [--zoom-width S]

Prints one JSON object: messages, samples, first/last sample, gaps (missing sample
indices between batches), rms/max error over tracking samples (the whole log), the same
over the plotted window ("window"), and the final status.

--baseline names a second log of the same motion run without hysteresis compensation
(the main job: configs/sim-linear.toml, the same plant and trajectory with a straight-line
model). The plot then draws both runs: their measured displacement against the desired
one, a zoom panel around the instant where the two measured curves differ most, both D/A
commands and both errors; the JSON gains "baseline" (its statistics, whole log and window)
and "zoom" (the zoom window, s). Every rms in the plot is over the window shown, and says so.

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


def read_log(path, trace_channel, status_channel, trace_batch_t, loop_status_t, lcm):
    """The log's samples in order (t relative to its first sample, s) and its counts."""
    r = {"t_ns": [], "sample": [], "desired": [], "measured": [], "error": [], "command": [], "flags": []}
    messages = gaps = statuses = 0
    expected = first = final_status = None
    log = lcm.EventLog(path, "r")
    for ev in log:
        if ev.channel == trace_channel:
            m = trace_batch_t.decode(ev.data)
            messages += 1
            if first is None:
                first = m.first_sample
            if expected is not None and m.first_sample != expected:
                gaps += abs(m.first_sample - expected)
            expected = m.first_sample + m.n
            r["t_ns"].extend(m.t_ns)
            r["sample"].extend(range(m.first_sample, m.first_sample + m.n))
            r["desired"].extend(m.desired_um)
            r["measured"].extend(m.measured_um)
            r["error"].extend(m.error_um)
            r["command"].extend(m.command_v)
            r["flags"].extend(m.flags)
        elif ev.channel == status_channel:
            s = loop_status_t.decode(ev.data)
            statuses += 1
            if s.final:
                final_status = {k: getattr(s, k) for k in s.__slots__}
    log.close()
    t0 = r["t_ns"][0] if r["t_ns"] else 0
    r["t"] = [(x - t0) * 1e-9 for x in r["t_ns"]]
    r["tracking"] = [bool(f & TRACE_TRACKING) and not math.isnan(e) for e, f in zip(r["error"], r["flags"])]
    r["counts"] = {
        "messages": messages,
        "samples": len(r["t"]),
        "first_sample": first,
        "last_sample": (expected - 1) if expected is not None else None,
        "gaps": gaps,
        "status_messages": statuses,
        "final_status": final_status,
    }
    return r


def error_stats(r, lo=-math.inf, hi=math.inf):
    """rms and max |error| over the tracking samples with lo <= t <= hi."""
    e = [x for x, t, ok in zip(r["error"], r["t"], r["tracking"]) if ok and lo <= t <= hi]
    return {
        "tracking_samples": len(e),
        "rmse_um": math.sqrt(sum(x * x for x in e) / len(e)) if e else None,
        "max_error_um": max((abs(x) for x in e), default=None),
    }


def zoom_window(main, base, lo, hi, width):
    """The zoom window of `width` s inside [lo, hi] centred where the two runs' measured
    displacement differ most (the largest |difference| over samples both logs hold,
    tracking in both)."""
    other = {s: (m, ok) for s, m, ok in zip(base["sample"], base["measured"], base["tracking"])}
    best, at = -1.0, None
    for s, t, m, ok in zip(main["sample"], main["t"], main["measured"], main["tracking"]):
        if not (ok and lo <= t <= hi) or s not in other or not other[s][1]:
            continue
        d = abs(m - other[s][0])
        if d > best:
            best, at = d, t
    if at is None:
        return None
    width = min(width, hi - lo)
    z0 = min(max(at - width / 2, lo), hi - width)
    return {"from_s": z0, "to_s": z0 + width, "at_s": at, "largest_difference_um": best}


def fmt_um(v):
    return "n/a" if v is None else (f"{v:.3f} µm" if v >= 0.01 else f"{v:.4f} µm")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--baseline", help="a log of the same motion without compensation, drawn beside it")
    ap.add_argument("--png", help="write the plot here")
    ap.add_argument("--types", default=os.environ.get("PIHYST_LCM_PY"))
    ap.add_argument("--trace-channel", default="PIHYST_TRACE")
    ap.add_argument("--status-channel", default="PIHYST_STATUS")
    ap.add_argument("--from", dest="t_from", type=float, default=None, help="plot from this time (s)")
    ap.add_argument("--to", dest="t_to", type=float, default=None, help="plot up to this time (s)")
    ap.add_argument("--label", default="compensated (singularity-free inverse)", help="the log's legend entry")
    ap.add_argument("--baseline-label", default="uncompensated (straight-line inverse)",
                    help="the baseline's legend entry")
    ap.add_argument("--zoom-width", type=float, default=None,
                    help="width of the zoom panel (s); default: a 12th of the window")
    a = ap.parse_args(argv)
    if a.zoom_width is not None and not a.zoom_width > 0:
        ap.error("--zoom-width must be > 0")

    types = a.types or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build", "lcm_gen", "python")
    sys.path.insert(0, os.path.abspath(types))
    try:
        import lcm
        from pihyst_lcm import trace_batch_t, loop_status_t
    except ImportError as e:
        sys.exit(f"ffctl_plot: {e} (LCM's Python package: .venv from scripts/setup.sh; types: --types {types})")

    rd = lambda p: read_log(p, a.trace_channel, a.status_channel, trace_batch_t, loop_status_t, lcm)
    run = rd(a.log)
    base = rd(a.baseline) if a.baseline else None
    ts = run["t"]
    lo = a.t_from if a.t_from is not None else (ts[0] if ts else 0.0)
    hi = a.t_to if a.t_to is not None else (ts[-1] if ts else 0.0)
    if ts:
        hi = min(hi, ts[-1])
    if ts and not hi > lo:
        sys.exit(f"ffctl_plot: empty window [{lo}, {hi}] s (the log spans 0 to {ts[-1]:.4f} s)")

    c = run["counts"]
    whole = error_stats(run)
    out = {
        "messages": c["messages"],
        "samples": c["samples"],
        "first_sample": c["first_sample"],
        "last_sample": c["last_sample"],
        "gaps": c["gaps"],
        "tracking_samples": whole["tracking_samples"],
        "rmse_um": whole["rmse_um"],
        "max_error_um": whole["max_error_um"],
        "status_messages": c["status_messages"],
        "final_status": c["final_status"],
        "window": dict(from_s=lo, to_s=hi, **error_stats(run, lo, hi)),
    }
    zoom = None
    if base is not None:
        bw = error_stats(base)
        out["baseline"] = {
            "log": a.baseline,
            "samples": base["counts"]["samples"],
            "gaps": base["counts"]["gaps"],
            "tracking_samples": bw["tracking_samples"],
            "rmse_um": bw["rmse_um"],
            "max_error_um": bw["max_error_um"],
            "window": dict(from_s=lo, to_s=hi, **error_stats(base, lo, hi)),
        }
        zoom = zoom_window(run, base, lo, hi, a.zoom_width or (hi - lo) / 12) if ts else None
        out["zoom"] = zoom
    print(json.dumps(out, indent=2, default=str))

    if a.png and ts:
        plot(a, run, base, lo, hi, out, zoom)
    return 0


def plot(a, run, base, lo, hi, out, zoom):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def sel(r, key, t0=lo, t1=hi, tracking_only=False):
        return [(v if (r["tracking"][i] or not tracking_only) else float("nan"))
                for i, (t, v) in enumerate(zip(r["t"], r[key])) if t0 <= t <= t1]

    def times(r, t0=lo, t1=hi):
        return [t for t in r["t"] if t0 <= t <= t1]

    C_DES, C_RUN, C_BASE = "black", "tab:blue", "tab:orange"

    def headroom(x, frac):  # room above the curves for a legend
        y0, y1 = x.get_ylim()
        x.set_ylim(y0, y1 + frac * (y1 - y0))
    w = out["window"]
    span = f"{lo:g}–{hi:g} s"
    if base is None:
        fig, ax = plt.subplots(3, 1, figsize=(10, 8), gridspec_kw={"height_ratios": [3, 1.2, 2]})
        pos, cmd, err = ax
        zax = None
    else:
        fig, ax = plt.subplots(4, 1, figsize=(11, 12.5), gridspec_kw={"height_ratios": [3, 2.4, 1.2, 2]})
        pos, zax, cmd, err = ax

    if base is not None:
        pos.plot(times(base), sel(base, "measured"), lw=0.9, color=C_BASE, label="measured, " + a.baseline_label)
    pos.plot(times(run), sel(run, "measured"), lw=1.4, color=C_RUN, label="measured, " + a.label)
    # the desired path last, dashed, so it shows where the compensated run covers it
    pos.plot(times(run), sel(run, "desired"), lw=0.9, ls="--", color=C_DES, label="desired")
    pos.set_ylabel("displacement (µm)")
    headroom(pos, 0.3)
    pos.legend(loc="upper center", ncol=3, fontsize=8, framealpha=0.9)
    if base is None:
        title = f"ffctl feed-forward tracking — rms error {fmt_um(w['rmse_um'])} over {span}"
    else:
        bw = out["baseline"]["window"]
        gain = (f", {bw['rmse_um'] / w['rmse_um']:.0f}× smaller" if w["rmse_um"] and bw["rmse_um"] else "")
        title = (f"What the compensator gains: rms error over {span}\n"
                 f"{fmt_um(w['rmse_um'])} compensated vs {fmt_um(bw['rmse_um'])} uncompensated{gain}"
                 " (same simulated plant and trajectory)")
    pos.set_title(title, fontsize=11)

    if zax is not None and zoom is not None:
        z0, z1 = zoom["from_s"], zoom["to_s"]
        pos.axvspan(z0, z1, color="gold", alpha=0.25, zorder=0)
        pos.text(z0, 0.8, " zoom\n below", va="top", fontsize=8, transform=pos.get_xaxis_transform())
        zax.plot(times(base, z0, z1), sel(base, "measured", z0, z1), lw=1.0, color=C_BASE,
                 label="measured, uncompensated")
        zax.plot(times(run, z0, z1), sel(run, "measured", z0, z1), lw=1.4, color=C_RUN, label="measured, compensated")
        zax.plot(times(run, z0, z1), sel(run, "desired", z0, z1), lw=0.9, ls="--", color=C_DES, label="desired")
        zax.set_xlim(z0, z1)
        zax.set_ylabel("displacement (µm)")
        zax.set_title(f"zoom {z0:.4f}–{z1:.4f} s: where the two measured curves differ most "
                      f"({zoom['largest_difference_um']:.2f} µm at {zoom['at_s']:.4f} s)", fontsize=9)
        zax.legend(loc="best", fontsize=8, framealpha=0.9)
        zax.set_xlabel("time (s)", fontsize=8)
    elif zax is not None:
        zax.text(0.5, 0.5, "no tracking sample common to both logs in the window", ha="center", transform=zax.transAxes)

    if base is not None:
        cmd.plot(times(base), sel(base, "command"), lw=0.8, color=C_BASE, label="uncompensated")
    cmd.plot(times(run), sel(run, "command"), lw=0.8, color=C_RUN if base is not None else "tab:green",
             label="compensated")
    cmd.set_ylabel("D/A (V)")
    if base is not None:
        headroom(cmd, 0.45)
        cmd.legend(loc="upper center", ncol=2, fontsize=8, framealpha=0.9)

    # the error panel shows tracking samples only (not the stop/disarm ramp or faults)
    if base is not None:
        bw = out["baseline"]["window"]
        err.plot(times(base), sel(base, "error", tracking_only=True), lw=0.6, color=C_BASE,
                 label=f"uncompensated: rms {fmt_um(bw['rmse_um'])}, max {fmt_um(bw['max_error_um'])}")
    err.plot(times(run), sel(run, "error", tracking_only=True), lw=0.6, color=C_RUN if base is not None else "tab:red",
             label=f"compensated: rms {fmt_um(w['rmse_um'])}, max {fmt_um(w['max_error_um'])}")
    err.set_ylabel("error = measured − desired (µm)")
    headroom(err, 0.35)
    err.legend(loc="upper center", ncol=2, fontsize=8, framealpha=0.9, title=f"tracking samples, {span}",
               title_fontsize=8)
    err.set_xlabel("time (s)")

    stop = next((t for t, f in zip(run["t"], run["flags"]) if f & TRACE_STOPPING), None)
    for x in (pos, cmd, err):
        x.set_xlim(lo, hi)
        if stop is not None and stop <= hi:
            x.axvspan(max(stop, lo), hi, color="0.9", zorder=0)
    if stop is not None and stop <= hi:
        pos.text(max(stop, lo), pos.get_ylim()[0], " ramp to\n safe output", va="bottom", fontsize=8)
    for x in ax:
        x.grid(alpha=0.3)
    fig.tight_layout()
    tmp = a.png + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, a.png)


if __name__ == "__main__":
    sys.exit(main())
