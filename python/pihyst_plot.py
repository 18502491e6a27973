#!/usr/bin/env python3
"""Draws the paper's figures from the CSV data that `pihyst repro` writes, and the
identification report of `pihyst identify --report` and the validation report of
`pihyst validate --report`.

usage: pihyst_plot.py {eq9|fig5|fig11|nonperiodic|identify|validate|holdout|table2} DATA.csv OUT.png
(identify, validate: the data `pihyst identify --report` and `pihyst validate --report` write:
 record,t,x,z,z_fit,error,used (used 0: a record's start-up, not counted); holdout: the same
 from `pihyst identify --auto --report`, the model fitted on the training parts, used 1 on
 the held-out parts only;
 table2: `pihyst repro table2 --csv`: motion,method,t,desired,measured)
Needs numpy and matplotlib (Debian: python3-numpy python3-matplotlib).
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    if data.size == 0:
        raise SystemExit(f"{path}: no data")
    return data


def plot_fig5(d, out, title):
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    ax1.plot(d["x"], d["y"], color="tab:blue")
    ax1.set_xlabel("input x (V)")
    ax1.set_ylabel("output y")
    ax1.set_title("Fig. 4: loading curve with negative slopes\nw = [-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], r = [0..5]")
    ax1.grid(True, alpha=0.3)
    ax2.plot(d["y"], d["x"], color="tab:blue", label="true inverse (reflection about 45°)")
    ax2.plot(d["y"], d["x_recovered"], color="tab:red", linestyle="--", label="eq (9) inverse")
    err = np.max(np.abs(d["x_recovered"] - d["x"]))
    ax2.set_xlabel("output y")
    ax2.set_ylabel("input x (V)")
    ax2.set_title(f"Fig. 5: eq (9) fails on negative slopes\nmax |Γ⁻¹(Γ(x)) − x| = {err:.4f} V")
    ax2.legend(loc="best")
    ax2.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_fig11(d, out):
    fig, axes = plt.subplots(1, 3, figsize=(17, 5))
    s = d["sample"]
    ax = axes[0]
    ax.plot(s, d["z_desired"], color="black", linewidth=2.5, label="desired")
    ax.plot(s, d["z_with"], color="tab:green", linestyle="--", label="output, with mapping")
    ax.plot(s, d["z_without"], color="tab:red", linewidth=0.8, label="output, without mapping")
    ax.set_xlabel("sample (input path step 1 mV)")
    ax.set_ylabel("displacement z (µm)")
    ax.set_title("Fig. 11: feed-forward linearisation (Section III-D plant)")
    ax.legend(loc="upper right")
    ax.grid(True, alpha=0.3)

    ax = axes[1]
    e_with = d["z_with"] - d["z_desired"]
    e_without = d["z_without"] - d["z_desired"]
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    ax.plot(s, e_without, color="tab:red", label=f"without mapping (rms {rms(e_without):.4f} µm)")
    ax.plot(s, e_with, color="tab:green", label=f"with mapping (rms {rms(e_with):.1e} µm)")
    ax.set_xlabel("sample (input path step 1 mV)")
    ax.set_ylabel("error z − z_desired (µm)")
    ax.set_title("Tracking error")
    ax.legend(loc="upper right")
    ax.grid(True, alpha=0.3)

    ax = axes[2]
    ax.plot(d["z_desired"], d["z_without"], color="tab:red", linewidth=0.8, label="without mapping")
    ax.plot(d["z_desired"], d["z_with"], color="tab:green", linestyle="--", label="with mapping")
    ax.set_xlabel("desired displacement (µm)")
    ax.set_ylabel("output displacement (µm)")
    ax.set_title("Fig. 12: input-output linearisation")
    ax.legend(loc="upper left")
    ax.grid(True, alpha=0.3)
    ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_identify(d, out, validate=False, holdout=False):
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.5))
    records = np.unique(d["record"]).astype(int)
    e = d["error"]
    # "used": 0 on a record's start-up, whose error neither the fit nor the validation counts
    used = d["used"] > 0.5 if "used" in (d.dtype.names or ()) else np.ones(len(e), dtype=bool)
    rms = float(np.sqrt(np.mean(e[used] ** 2)))
    emax = float(np.max(np.abs(e[used])))
    for r in records:
        m = d["record"] == r
        ax1.plot(d["x"][m], d["z"][m], color="0.55", linewidth=1.6, label="measured" if r == records[0] else None)
        ax1.plot(d["x"][m], d["z_fit"][m], linestyle="--", linewidth=0.9,
                 label=f"{'model' if validate else 'fitted'}, record {r}")
        ax2.plot(d["t"][m], e[m], linewidth=0.7, label=f"record {r}")
        # each run of samples not counted, shaded (the start-up; with holdout the training blocks)
        idx = np.flatnonzero(m)
        skipped = ~used[idx]
        edges = np.flatnonzero(np.diff(np.r_[0, skipped.astype(int), 0]))
        for n, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax2.axvspan(float(d["t"][idx[a]]), float(d["t"][idx[b - 1]]), color="0.85",
                        label=("training part, not counted" if holdout else "start-up, not counted")
                        if r == records[0] and n == 0 else None)
    ax1.set_xlabel("input x (V)")
    ax1.set_ylabel("displacement z (µm)")
    ax1.set_title("--auto's chosen structure, fitted on the training parts, against the held-out parts" if holdout
                  else "Measured and model-predicted loops (validation)" if validate else "Measured and fitted hysteresis loops")
    ax1.legend(loc="upper left", fontsize=8)
    ax1.grid(True, alpha=0.3)
    ax2.set_xlabel("time t (s)")
    ax2.set_ylabel("z_model − z (µm)" if validate else "z_fit − z (µm)")
    ax2.set_title(f"{'Validation' if validate else 'Model'} error (counted samples): rms {rms:.4f} µm, max {emax:.4f} µm")
    ax2.legend(loc="upper right", fontsize=8)
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_nonperiodic(d, out):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(14, 8), sharex=True)
    s = d["sample"]
    ax1.plot(s, d["z_desired"], color="black", linewidth=2.5, label="desired")
    ax1.plot(s, d["z_classical"], color="tab:red", linewidth=0.8, label="classical (eq 9 as is)")
    ax1.plot(s, d["z_singularity_free"], color="tab:orange", linewidth=0.8, label="singularity-free (Table I)")
    ax1.plot(s, d["z_preview"], color="tab:green", linestyle="--", label="preview inverse")
    ax1.set_ylabel("displacement z (µm)")
    ax1.set_title("Non-periodic ramps between random extrema, Section III-D plant")
    ax1.legend(loc="upper right")
    ax1.grid(True, alpha=0.3)
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    for key, color, name in (("z_classical", "tab:red", "classical"),
                             ("z_singularity_free", "tab:orange", "singularity-free"),
                             ("z_preview", "tab:green", "preview")):
        e = d[key] - d["z_desired"]
        ax2.plot(s, e, color=color, linewidth=0.8, label=f"{name} (rms {rms(e):.2e} µm)")
    ax2.set_xlabel("sample")
    ax2.set_ylabel("error z − z_desired (µm)")
    ax2.legend(loc="upper right")
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


TABLE2_MOTIONS = ("8 Hz triangle", "non-periodic ramps", "sum of sinusoids")
TABLE2_METHODS = (("without mapping (classical)", "tab:red"), ("with mapping (singularity-free)", "tab:blue"),
                  ("preview inverse", "tab:green"))


def plot_table2(d, out):
    fig, axes = plt.subplots(3, 2, figsize=(15, 11), gridspec_kw={"width_ratios": [3, 2]})
    rms = lambda e: float(np.sqrt(np.nanmean(e**2)))  # noqa: E731
    for m, motion in enumerate(TABLE2_MOTIONS):
        ax_z, ax_e = axes[m]
        sel = d["motion"] == m
        first = sel & (d["method"] == 0)
        ax_z.plot(d["t"][first], d["desired"][first], color="black", linewidth=2.0, label="desired")
        for k, (name, color) in enumerate(TABLE2_METHODS):
            rows = sel & (d["method"] == k)
            e = d["measured"][rows] - d["desired"][rows]
            ax_z.plot(d["t"][rows], d["measured"][rows], color=color, linewidth=0.6, label=name)
            ax_e.plot(d["t"][rows], e, color=color, linewidth=0.6, label=f"{name}: rms {rms(e):.4f} µm")
        ax_z.set_ylabel("z (µm)")
        ax_z.set_title(f"{motion}: desired and measured")
        ax_e.set_ylabel("measured − desired (µm)")
        ax_e.set_title(f"{motion}: error")
        for ax in (ax_z, ax_e):
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("t (s)")
        ax_z.legend(loc="upper right", fontsize=7)
        ax_e.legend(loc="upper right", fontsize=7)
    fig.suptitle("Table II, simulated plant: model identified from the plant's records")
    fig.tight_layout()
    fig.savefig(out, dpi=100)


def main(argv):
    if len(argv) != 4 or argv[1] not in ("eq9", "fig5", "fig11", "nonperiodic", "identify", "validate", "holdout", "table2"):
        print(__doc__, file=sys.stderr)
        return 2
    kind, data_path, out = argv[1], argv[2], argv[3]
    d = load(data_path)
    if kind == "fig11":
        plot_fig11(d, out)
    elif kind in ("identify", "validate", "holdout"):
        plot_identify(d, out, validate=kind in ("validate", "holdout"), holdout=kind == "holdout")
    elif kind == "nonperiodic":
        plot_nonperiodic(d, out)
    elif kind == "table2":
        plot_table2(d, out)
    else:
        plot_fig5(d, out, "Section II example, eq (9)" if kind == "eq9" else "")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
