#!/usr/bin/env python3
"""Reads an ffctl LCM log (pihyst_lcm trace batches and loop status) with LCM's own
Python package and plots desired vs measured displacement, the D/A command and the error.

    ffctl_plot.py LOG [--baseline LOG2] [--png OUT.png] [--types DIR] [--from S] [--to S]
                      [--label TEXT] [--baseline-label TEXT] [--zoom-width S] [--raster-png OUT.png]

Prints one JSON object: messages, samples, first/last sample, gaps (missing sample
indices between batches), rms/max error over tracking samples (the whole log), the same
over the plotted window ("window"), and the final status.

--baseline names a second log of the same motion run without hysteresis compensation
(the main job: configs/sim-linear.toml, the same plant and trajectory with a straight-line
model). The plot then draws both runs: their measured displacement against the desired
one, a zoom panel around the instant where the two measured curves differ most, both D/A
commands and both errors; the JSON gains "baseline" (its statistics, whole log and window)
and "zoom" (the zoom window, s). Every rms in the plot is over the window shown, and says so.

A log of a loop of more than one axis ([[axis]] tables) also holds every axis's trace
(axis_trace_batch_t on PIHYST_AXIS_TRACE): the JSON then has "axes" (each axis's name, samples
and rms/max error over its tracking samples) and the final per-axis status. --raster-png draws
a raster run as an AFM user looks at a scan: each axis's error as an image over the scanned
area (fast axis across, slow axis up), trace and retrace apart, binned from the set-points;
the JSON gains "raster" (which axis is fast and slow, the lines, each axis's rms per image).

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


def read_axis_log(path, trace_channel, status_channel, axis_trace_batch_t, axis_status_t, lcm):
    """Every axis's samples of a log of more than one axis (None without per-axis messages)."""
    names, rows, final = None, {"sample": [], "t_ns": []}, None
    per = None
    log = lcm.EventLog(path, "r")
    for ev in log:
        if ev.channel == trace_channel:
            m = axis_trace_batch_t.decode(ev.data)
            if names is None:
                names = list(m.axis_names)
                per = [{"desired": [], "measured": [], "error": [], "command": [], "flags": []} for _ in names]
            rows["sample"].extend(range(m.first_sample, m.first_sample + m.n))
            rows["t_ns"].extend(m.t_ns)
            for a in range(min(m.n_axes, len(per))):
                per[a]["desired"].extend(m.desired_um[a])
                per[a]["measured"].extend(m.measured_um[a])
                per[a]["error"].extend(m.error_um[a])
                per[a]["command"].extend(m.command_v[a])
                per[a]["flags"].extend(m.flags[a])
        elif ev.channel == status_channel:
            s = axis_status_t.decode(ev.data)
            if s.final:
                final = {k: (list(v) if isinstance(v, (list, tuple)) else v)
                         for k, v in ((k, getattr(s, k)) for k in s.__slots__)}
    log.close()
    if names is None:
        return None
    for p in per:
        p["tracking"] = [bool(f & TRACE_TRACKING) and not math.isnan(e) for e, f in zip(p["error"], p["flags"])]
    return {"names": names, "sample": rows["sample"], "t_ns": rows["t_ns"], "axes": per, "final_status": final}


def axis_stats(ax):
    e = [x for x, ok in zip(ax["error"], ax["tracking"]) if ok]
    return {
        "tracking_samples": len(e),
        "rmse_um": math.sqrt(sum(x * x for x in e) / len(e)) if e else None,
        "max_error_um": max((abs(x) for x in e), default=None),
    }


def raster_images(axes, bins_fast=160):
    """A raster's error images, binned from the set-points: the fast axis is the one whose
    set-point reverses most often, the slow one the one that reverses least. Each half-line
    between two fast-axis reversals is a trace (fast axis rising) or a retrace; an image's
    cell is the mean tracking error of the samples whose set-points fall in it."""
    import numpy as np

    def reversals(d):
        v = np.diff(np.asarray(d))
        s = np.sign(v[np.abs(v) > 1e-12])
        return int(np.count_nonzero(s[1:] != s[:-1])) if s.size > 1 else 0

    rev = [reversals(a["desired"]) for a in axes["axes"]]
    fast = int(np.argmax(rev))
    slow = int(np.argmin([r if i != fast else math.inf for i, r in enumerate(rev)]))
    f = np.asarray(axes["axes"][fast]["desired"])
    sl = np.asarray(axes["axes"][slow]["desired"])
    v = np.diff(f, prepend=f[0])
    rising = np.zeros(f.size, dtype=bool)
    last = 0.0
    for i, dv in enumerate(v):  # the direction the fast set-point is moving in (held through flats)
        if abs(dv) > 1e-12:
            last = dv
        rising[i] = last > 0
    half_lines = int(np.count_nonzero(rising[1:] != rising[:-1])) + 1
    # the slow axis's levels: one row per distinct level (staircase), else one per line
    levels = np.unique(np.round(sl, 4))
    fe = np.linspace(f.min(), f.max(), bins_fast + 1)
    if 2 <= levels.size <= max(2, half_lines):  # a staircase: a row centred on each level
        mid = (levels[1:] + levels[:-1]) / 2
        se = np.concatenate([[levels[0] - (mid[0] - levels[0])], mid, [levels[-1] + (levels[-1] - mid[-1])]])
    else:  # a ramp: a row per line
        se = np.linspace(sl.min(), sl.max() + 1e-9, int(min(256, max(2, half_lines // 2))) + 1)
    out = {"fast": fast, "slow": slow, "half_lines": half_lines, "fast_edges": fe, "slow_edges": se, "images": []}
    for ax in axes["axes"]:
        e = np.asarray(ax["error"], dtype=float)
        ok = np.asarray(ax["tracking"], dtype=bool)
        imgs = {}
        for name, sel in (("trace", ok & rising), ("retrace", ok & ~rising)):
            s_, _, _ = np.histogram2d(sl[sel], f[sel], bins=[se, fe], weights=e[sel])
            n_, _, _ = np.histogram2d(sl[sel], f[sel], bins=[se, fe])
            with np.errstate(invalid="ignore", divide="ignore"):
                img = np.where(n_ > 0, s_ / np.maximum(n_, 1), np.nan)
            rms = float(np.sqrt(np.mean(e[sel] ** 2))) if sel.any() else None
            imgs[name] = (img, rms, int(sel.sum()))
        out["images"].append(imgs)
    return out


def plot_raster(png, axes, ras):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = axes["names"]
    n = len(names)
    fig, ax = plt.subplots(n, 2, figsize=(11, 4.2 * n), squeeze=False)
    fe, se = ras["fast_edges"], ras["slow_edges"]
    for a in range(n):
        both = np.concatenate([im[0][np.isfinite(im[0])] for im in ras["images"][a].values()] or [np.zeros(1)])
        vmax = float(np.percentile(np.abs(both), 99)) if both.size else 1.0
        vmax = vmax if vmax > 0 else 1.0
        for c, part in enumerate(("trace", "retrace")):
            img, rms, cnt = ras["images"][a][part]
            x = ax[a][c]
            m = x.pcolormesh(fe, se, img, cmap="RdBu_r", vmin=-vmax, vmax=vmax, shading="flat")
            x.set_title(f"axis {names[a]}: error over the scan, {part} "
                        f"(rms {fmt_um(rms)}, {cnt} tracking samples)", fontsize=9)
            x.set_xlabel(f"fast axis {names[ras['fast']]} set-point (µm)")
            x.set_ylabel(f"slow axis {names[ras['slow']]} set-point (µm)")
            fig.colorbar(m, ax=x, label=f"axis {names[a]} error = measured − desired (µm)")
    fig.suptitle("ffctl raster: each axis's tracking error over the scanned area (binned from the set-points)",
                 fontsize=11)
    fig.tight_layout()
    tmp = png + ".tmp.png"
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, png)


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
    ap.add_argument("--axis-trace-channel", default="PIHYST_AXIS_TRACE")
    ap.add_argument("--axis-status-channel", default="PIHYST_AXIS_STATUS")
    ap.add_argument("--raster-png", help="a raster run of more than one axis: each axis's error as an image over the scan")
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
    axes = None
    try:
        from pihyst_lcm import axis_trace_batch_t, axis_status_t
    except ImportError:  # types built before the per-axis messages: a one-axis log
        axis_trace_batch_t = None
    if axis_trace_batch_t is not None:
        axes = read_axis_log(a.log, a.axis_trace_channel, a.axis_status_channel, axis_trace_batch_t, axis_status_t, lcm)
    if axes is not None:
        out["axes"] = [dict(axis=i, name=nm, samples=len(axes["axes"][i]["error"]), **axis_stats(axes["axes"][i]))
                       for i, nm in enumerate(axes["names"])]
        out["axes_final_status"] = axes["final_status"]
    ras = None
    if a.raster_png:
        if axes is None or len(axes["names"]) < 2:
            sys.exit(f"ffctl_plot: --raster-png: {a.log} holds no per-axis trace (a loop of more than one axis, "
                     f"[[axis]] tables, writes one on {a.axis_trace_channel})")
        ras = raster_images(axes)
        out["raster"] = {
            "fast_axis": axes["names"][ras["fast"]],
            "slow_axis": axes["names"][ras["slow"]],
            "half_lines": ras["half_lines"],
            "image_bins": [len(ras["fast_edges"]) - 1, len(ras["slow_edges"]) - 1],
            "axes": [{"name": nm, "trace_rmse_um": ras["images"][i]["trace"][1],
                      "retrace_rmse_um": ras["images"][i]["retrace"][1]} for i, nm in enumerate(axes["names"])],
            "png": a.raster_png,
        }
    print(json.dumps(out, indent=2, default=str))
    if ras is not None:
        plot_raster(a.raster_png, axes, ras)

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
