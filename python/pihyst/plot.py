"""Plotting helpers (matplotlib, imported only when a function is called)."""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence

import numpy as np

__all__ = ["loops", "tracking"]


def _save(fig: Any, path: str) -> None:
    """The PNG through the project's one output rule (docs/cli.md, "Outputs"): a file or a
    link's target replaced atomically, a device or FIFO written in place, the rest refused;
    pihyst.Error names the path."""
    import io

    from . import _pihyst

    buf = io.BytesIO()
    fig.savefig(buf, dpi=120, format="png")
    _pihyst._write_output(os.fspath(path), buf.getvalue(), "path")


def _pyplot() -> Any:
    import matplotlib.pyplot as plt  # (headless: matplotlib picks Agg by itself)

    return plt


def loops(x: np.ndarray, curves: dict, ax: Optional[Any] = None, xlabel: str = "input x (V)",
          ylabel: str = "displacement z (um)") -> Any:
    """Hysteresis loops: each ``{label: z}`` of ``curves`` against ``x``. Returns the axes."""
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots()
    for label, z in curves.items():
        ax.plot(x, z, label=label, lw=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend()
    return ax


def tracking(z_desired: np.ndarray, results: dict, path: Optional[str] = None,
             t: Optional[Sequence[float]] = None, title: str = "") -> Any:
    """Desired vs achieved displacement and the error of each ``{label: z}`` of ``results``;
    saved to ``path`` (PNG) when given. Returns the figure."""
    plt = _pyplot()
    z_desired = np.asarray(z_desired)
    t = np.arange(len(z_desired)) if t is None else np.asarray(t)
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    a1.plot(t, z_desired, "k", lw=1.5, label="desired")
    for label, z in results.items():
        a1.plot(t, z, lw=1, label=label)
        a2.plot(t, np.asarray(z) - z_desired, lw=1, label=label)
    a1.set_ylabel("z (um)")
    a2.set_ylabel("error (um)")
    a2.set_xlabel("t (s)" if t is not None else "sample")
    a1.legend()
    a2.legend()
    if title:
        a1.set_title(title)
    fig.tight_layout()
    if path:
        _save(fig, path)
    return fig
