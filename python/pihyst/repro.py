"""The paper's reproductions, as ``pihyst repro`` computes them (docs/numbers.md).

Each function returns the dict ``pihyst repro <figure>`` prints (same keys, same numbers)
plus ``"curves"``: the figure's data as float64 arrays (what ``--csv`` writes).
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence

from . import _pihyst

__all__ = ["eq9", "fig5", "fig11", "nonperiodic", "table2", "feedback", "feedback_plant", "xy"]


def eq9() -> Dict[str, Any]:
    """Section II, eq (9): the inverse parameters of the ill-conditioned weights (``w_inverse``,
    ``r_inverse``, ``cumulative_sums``) and the round trip's failure (``max_roundtrip_error``)."""
    return _pihyst._repro_eq9("eq9")


def fig5() -> Dict[str, Any]:
    """Fig. 4-5: G^-1(G(x)) over 0->10->0->10->0 fails (``max_roundtrip_error``)."""
    return _pihyst._repro_eq9("fig5")


def fig11() -> Dict[str, Any]:
    """Fig. 11-12: Section III-D feed-forward with and without the mapping (rms/max, µm)."""
    return _pihyst._repro_fig11()


def nonperiodic(seed: int = 1) -> Dict[str, Any]:
    """Ramps between 12 random extrema: classical, singularity-free and preview errors."""
    return _pihyst._repro_nonperiodic(int(seed))


def table2(seed: int = 1, thresholds: Optional[Sequence[float]] = None) -> Dict[str, Any]:
    """Table II on the simulated plant: identification, then the real loop (unpaced). The dict
    also holds ``"model"``, the identified rate-dependent ``pihyst.Model`` (``--write-model``).
    Takes a few seconds; the GIL is released."""
    return _pihyst._repro_table2(int(seed), None if thresholds is None else [float(v) for v in thresholds])


def feedback(seed: int = 1) -> Dict[str, Any]:
    """The feedback study (docs/feedback.md): PID, feed-forward, feed-forward + PID and ILC on
    the simulated plant with a 1 kHz resonance and a sensor delay, through the real loop
    (unpaced). The dict also holds ``"model"``, the model identified from that plant. The GIL is
    released."""
    return _pihyst._repro_feedback(int(seed))


def xy(seed: int = 1) -> Dict[str, Any]:
    """The coupled XY stage (docs/feedback.md "An XY stage"): two axes of the feedback study's
    plant coupled 3 % each way, K and the models identified from its records, then the real
    loop of two axes (unpaced) on a raster: ``rows`` per ``config`` and ``axis``,
    ``coupling_true`` and ``coupling_identified``. The dict also holds ``"models"``, the two
    identified ``pihyst.Model`` (x, y). The GIL is released."""
    return _pihyst._repro_xy(int(seed))


def feedback_plant(seed: int = 1):
    """The feedback study's plant (``pihyst.sim.Plant``, 10 kHz): the Section IV plant with a
    1 kHz resonance (damping 0.05), one sample of sensor delay and creep. With the study's
    model (``feedback(seed)["model"]``) and controllers (docs/feedback.md),
    ``Plant.run_loop`` reproduces its rows."""
    from .sim import Plant

    return Plant._from_config(_pihyst._feedback_plant_config(int(seed)))
