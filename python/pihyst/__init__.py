"""pihyst: Prandtl-Ishlinskii hysteresis models, their identification and their inverses.

The same C++ code as the ``pihyst`` command-line tool (docs/python.md): ``Model``,
``identify``, ``Compensator`` (classical, singularity-free, preview), ``sim.Plant`` (the
simulated plant of the paper's Section IV experiment, and the real loop on it), ``control`` (the
loop's PID, notch and ILC) and ``repro`` (the paper's numbers).
Arrays in and out are float64 numpy arrays; batch work releases the GIL. Bad input raises
``pihyst.Error`` (a ``ValueError``) with the tool's message and ``.field``, ``.index``,
``.value``.
"""

from __future__ import annotations

import dataclasses
import operator
import os
from collections.abc import Mapping, Sequence
from typing import Any, Callable, List, Optional, Tuple, Union

from . import _pihyst
from ._pihyst import (
    STEP_CLAMPED_HIGH,
    STEP_CLAMPED_LOW,
    STEP_OK,
    STEP_REJECTED,
    STEP_UNREACHABLE,
    STEP_WEIGHTS_HELD,
    MAX_BANK_CHANNELS,
    Bank,
    Compensator,
    Error,
    Model,
    Plan,
)

__all__ = [
    "Model",
    "Compensator",
    "Bank",
    "Plan",
    "FitReport",
    "Error",
    "identify",
    "sim",
    "repro",
    "plot",
    "control",
    "STEP_OK",
    "STEP_CLAMPED_LOW",
    "STEP_CLAMPED_HIGH",
    "STEP_REJECTED",
    "STEP_UNREACHABLE",
    "STEP_WEIGHTS_HELD",
    "MAX_BANK_CHANNELS",
]
__version__ = "0.1.0"


@dataclasses.dataclass(frozen=True)
class FitReport:
    """What ``pihyst identify`` prints about a fit (its keys and numbers), as a dataclass.

    Errors are in µm: ``rms_error``/``max_error`` of the fitted model simulated on the
    records, ``equation_error_rms``/``equation_error_max`` of eq (6)'s residual.
    ``rate_slopes``, ``record_velocities`` and ``sign_change_velocity`` are set for rate
    fits only (None otherwise; ``sign_change_velocity`` is also None when S never changes
    sign); the ``creep_*`` fields for fits with ``creep`` (None otherwise). ``warnings``:
    what ``pihyst identify`` prints as warnings (e.g. a creep time constant longer than every
    record).
    """

    samples: int
    records: int
    method: str
    rms_error: float
    max_error: float
    equation_error_rms: float
    equation_error_max: float
    well_conditioned: bool
    sign_pattern: str
    cumulative_sums: List[float]
    condition_number: float
    rank: int
    parameters: int
    solver: str
    play_thresholds: List[float]
    play_weights: List[float]
    dead_zone_thresholds: List[float]
    dead_zone_weights: List[float]
    rate_slopes: Optional[List[float]]
    record_velocities: Optional[List[float]]
    sign_change_velocity: Optional[float]
    creep_thresholds: Optional[List[float]] = None
    creep_time_constants: Optional[List[float]] = None
    creep_weights: Optional[List[float]] = None
    creep_weight_form: Optional[str] = None
    creep_source: Optional[str] = None
    creep_holds: Optional[int] = None
    creep_hold_seconds: Optional[float] = None
    warnings: List[str] = dataclasses.field(default_factory=list)
    units: str = "um"
    # records as recorded (docs/cli.md): the input range used and where it came from, the
    # sensor offset kept as the model's output.offset, how each record's start was treated,
    # and the dead zones the model has
    input_range: Optional[dict] = None
    output_offset: float = 0.0
    output_offset_from: str = "none"
    output_offsets_tried: List[str] = dataclasses.field(default_factory=list)
    record_starts: List[dict] = dataclasses.field(default_factory=list)
    dead_zones: Optional[int] = None
    # dynamics=True (None otherwise): the linear dynamics' fit, `pihyst identify --dynamics`'s
    # `dynamics` (natural_frequency_hz, damping_ratio, delay_samples, ...; docs/cli.md)
    dynamics: Optional[dict] = None
    # structure="auto" (None otherwise): each candidate structure with its training and
    # validation rms, whether it is usable (and why not), the index of the one chosen and why,
    # and how the records were split (docs/cli.md "identify --auto")
    candidates: Optional[List[dict]] = None
    chosen: Optional[int] = None
    chosen_because: Optional[str] = None
    validation: Optional[dict] = None
    # the index of the default structure the others were compared with, and the start
    # search (chosen: "zero state" | "unknown" | "records' rule" | "given", because,
    # validation_from per record)
    default: Optional[int] = None
    start_handling: Optional[dict] = None

    def to_dict(self) -> dict:
        """The report as a plain dict (``pihyst identify``'s JSON keys)."""
        return dataclasses.asdict(self)


Record = Union[Mapping, Tuple[Any, Any, Any]]


def _records(records: Union[Record, Sequence[Record]]) -> Tuple[list, list]:
    """Normalises records to ([(t or None, x, z)], [source names])."""
    single_tuple = isinstance(records, tuple) and len(records) == 3 and all(
        e is None or hasattr(e, "ndim") for e in records)
    if isinstance(records, Mapping) or single_tuple:
        records = [records]
    out, names = [], []
    for i, r in enumerate(records):
        if isinstance(r, Mapping):
            missing = [k for k in ("x", "z") if k not in r]
            if missing:
                raise Error(f"records[{i}]: missing column {missing[0]} (a record has t, x, z)")
            out.append((r.get("t"), r["x"], r["z"]))
        elif isinstance(r, (tuple, list)) and len(r) == 3:
            out.append(tuple(r))
        else:
            raise TypeError(f"records[{i}]: expected a mapping with keys t, x, z or a (t, x, z) tuple, "
                            f"got {type(r).__name__}")
        names.append(f"records[{i}]")
    return out, names


def _record_axes(records: Any) -> int:
    """A (the axis count) when the records are mappings with columns x0/z0 (records of many
    axes, as ``pihyst identify`` reads t, x0..x{A-1}, z0..z{A-1}), else 0."""
    rs = [records] if isinstance(records, Mapping) else records
    if not isinstance(rs, (list, tuple)) or not rs or not isinstance(rs[0], Mapping):
        return 0
    idx = [int(k[1:]) for k in rs[0] if isinstance(k, str) and len(k) > 1 and k[0] in "xz" and k[1:].isdigit()]
    return max(idx) + 1 if idx else 0


def _axes_records(records: Any, axes: int) -> Tuple[list, list]:
    """Records of many axes to ([(t or None, [x0..], [z0..])], [source names]); a missing
    column is refused naming it, as the tool does."""
    rs = [records] if isinstance(records, Mapping) else records
    out, names = [], []
    for i, r in enumerate(rs):
        for c in "xz":
            for a in range(axes):
                if f"{c}{a}" not in r:
                    err = Error(f"records[{i}]: missing column {c}{a} (axis {a}'s "
                                f"{'input, V' if c == 'x' else 'reading, um'}): a record of {axes} axes has the "
                                f"columns t, x0..x{axes - 1}, z0..z{axes - 1}")
                    err.field = f"{c}{a}"
                    raise err
        out.append((r.get("t"), [r[f"x{a}"] for a in range(axes)], [r[f"z{a}"] for a in range(axes)]))
        names.append(f"records[{i}]")
    return out, names


def identify(
    records: Union[Record, Sequence[Record]],
    plays: Optional[int] = None,
    dead_zones: Optional[int] = None,
    method: str = "ls",
    *,
    layout: str = "one-sided",
    thresholds: Optional[Sequence[float]] = None,
    dz_thresholds: Optional[Sequence[float]] = None,
    constraints: str = "invertibility",
    dead_zone_weight: float = 1.0,
    free_thresholds: bool = False,
    rate_signal: str = "output",
    input_min: Optional[float] = None,
    input_max: Optional[float] = None,
    z_offset: Optional[float] = None,
    skip_start: Optional[float] = None,
    max_evaluations: int = 3000,
    name: str = "",
    creep: int = 0,
    creep_time_constants: Optional[Sequence[float]] = None,
    creep_weights: str = "per-tau",
    creep_ridge: float = 1e-4,
    creep_source: str = "joint",
    creep_hold_settle: float = 0.01,
    progress: Optional[Callable[[float], None]] = None,
    structure: str = "given",
    dynamics: bool = False,
) -> Tuple[Model, FitReport]:
    """Fit a model to measured records, as ``pihyst identify`` does (docs/cli.md).

    ``records``: one record or a list of them, each a mapping with keys ``t``, ``x``, ``z``
    (s, V, µm; ``t`` may be omitted except for ``method="rate"``) or a ``(t, x, z)`` tuple,
    of 1-D float64 arrays. Every option of ``pihyst identify``: ``plays`` (default 12) and
    ``dead_zones`` (default 3), or explicit ``thresholds`` / ``dz_thresholds`` (given with
    plays/dead_zones, the counts must agree); ``method`` ls | constrained | output-error |
    rate; ``layout`` one-sided | uniform; ``constraints`` invertibility | kuhnen | none;
    ``dead_zone_weight`` (the normalisation ws_0); ``free_thresholds``; ``rate_signal``
    output | input; ``input_min``/``input_max`` (V; None: the records' own range); ``z_offset``
    (µm, the sensor's reading at the model's zero; None: found from the records);
    ``skip_start`` (s left out of the fit at each record's start; None: none from x = 0,
    else until the plays' memory is wiped); ``max_evaluations``; ``name``; ``creep``
    (N creep thresholds, 0: none; needs uniform ``t``), ``creep_time_constants`` (s),
    ``creep_weights`` per-tau | averaged, ``creep_ridge``, ``creep_source`` joint | holds, ``creep_hold_settle`` (s).
    ``dynamics=True`` is ``pihyst identify --dynamics``: the report's ``dynamics`` gives the
    resonance, damping and delay fitted to the residual of the model (needs uniform ``t``).
    ``progress(fraction)`` is called from the fit (with the GIL taken for it).
    ``structure="auto"`` is ``pihyst identify --auto``: the plays, dead zones, layout and
    creep are chosen by validation on held-out blocks (25 %) of each record (leave plays, dead_zones,
    thresholds, dz_thresholds, layout, creep and creep_source unset); the report's
    ``candidates``, ``chosen``, ``chosen_because`` and ``validation`` say what was tried.

    Records of many coupled axes are mappings with keys ``t``, ``x0``..``x{A-1}``,
    ``z0``..``z{A-1}`` (docs/cli.md "Records of many axes"): each axis's model and the coupling
    K of z = K Γ(x) (diag(K) = 1, math.md §9.6) are fitted, and ``identify`` returns
    ``([Model per axis], report)``, the report a dict with the tool's keys
    (``coupling_matrix``, ``coupling_condition_number``, ``axes`` with each axis's fit errors).

    Returns ``(Model, FitReport)``; the model is what ``pihyst identify --out`` writes.
    Bad data or options raise ``pihyst.Error`` with the tool's message; a failed solve
    raises ``RuntimeError``.
    """
    axes = _record_axes(records)
    recs, names = _records(records) if axes == 0 else _axes_records(records, axes)
    s = _pihyst._IdentifySettings()
    s.plays = 12 if plays is None else _integer("--plays", plays, 1, 200)
    s.dead_zones = 3 if dead_zones is None else _integer("--dead-zones", dead_zones, 1, 50)
    s.plays_given = plays is not None
    s.dead_zones_given = dead_zones is not None
    s.method = method
    s.layout = layout
    s.thresholds = [] if thresholds is None else [float(v) for v in thresholds]
    s.dz_thresholds = [] if dz_thresholds is None else [float(v) for v in dz_thresholds]
    s.constraints = constraints
    s.dead_zone_weight = float(dead_zone_weight)
    s.free_thresholds = bool(free_thresholds)
    s.rate_signal = rate_signal
    s.input_min = float("nan") if input_min is None else float(input_min)
    s.input_max = float("nan") if input_max is None else float(input_max)
    s.z_offset = float("nan") if z_offset is None else float(z_offset)
    s.skip_start = float("nan") if skip_start is None else float(skip_start)
    s.max_evaluations = _integer("--max-evaluations", max_evaluations, 1, 1000000)
    s.name = name
    s.creep = _integer("--creep", creep, 0, 200)
    s.creep_time_constants = [] if creep_time_constants is None else [float(v) for v in creep_time_constants]
    s.creep_weights = creep_weights
    s.creep_ridge = float(creep_ridge)
    s.creep_source = creep_source
    s.creep_hold_settle = float(creep_hold_settle)
    if structure not in ("given", "auto"):
        err = Error(f"structure: {structure!r} is not one of given, auto")
        err.field = "structure"
        raise err
    s.auto_structure = structure == "auto"
    s.dynamics = bool(dynamics)
    if axes > 0:
        return _pihyst._identify_axes(recs, names, s)
    model, report = _pihyst._identify(recs, names, s, progress)
    fields = {f.name for f in dataclasses.fields(FitReport)}
    return model, FitReport(**{k: v for k, v in report.items() if k in fields})


def _integer(name: str, value: Any, lo: int, hi: int) -> int:
    """``value`` as an int in [lo, hi] (an int or a numpy integer; not a bool or a float),
    else ``pihyst.Error`` naming the argument (``name``: the tool's option for identify's, as
    every identify message names them), never nanobind's TypeError about the binding."""
    try:
        if isinstance(value, bool):
            raise TypeError
        v = operator.index(value)
    except TypeError:
        err = Error(f"{name}: {value!r} is not an integer")
        err.field = name
        raise err from None
    if not lo <= v <= hi:
        err = Error(f"{name}: {v} is outside [{lo}, {hi}]")
        err.field, err.value = name, float(v)
        raise err
    return v


def _lazy(name: str) -> Any:
    import importlib

    return importlib.import_module(f".{name}", __name__)


def __getattr__(name: str) -> Any:  # sim, repro, plot and control load on first use
    if name in ("sim", "repro", "plot", "control"):
        return _lazy(name)
    raise AttributeError(f"module 'pihyst' has no attribute {name!r}")
