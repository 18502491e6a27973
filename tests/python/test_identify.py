"""pihyst.identify: record forms, options, errors with the tool's fields, the report."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pihyst
from conftest import SEC3D

THRESHOLDS = [0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5]


@pytest.fixture(scope="module")
def record():
    m = pihyst.Model.from_toml(str(SEC3D))
    up = np.linspace(0, 10, 1001)
    x = np.concatenate([up, up[::-1][1:], up[1:]])
    return {"t": np.arange(len(x)) * 1e-3, "x": x, "z": m.simulate(x)}


def test_identify_recovers_the_plant_from_its_own_record(record):
    # the Section III-D model's own output, identified with its thresholds and dead-zone
    # layout: the equation-error fit is exact up to round-off (eq (6) is linear in w)
    model, report = pihyst.identify(record, thresholds=THRESHOLDS, dz_thresholds=[0, 3.88304, 5.72264],
                                    dead_zone_weight=0.48538)
    assert report.rms_error < 1e-3 and report.sign_pattern[0] == "-" and not report.well_conditioned
    np.testing.assert_allclose(model.weights, pihyst.Model.from_toml(str(SEC3D)).weights, atol=1e-3)
    assert dataclasses.is_dataclass(report) and report.to_dict()["rms_error"] == report.rms_error
    assert report.rate_slopes is None and report.records == 1 and report.samples == len(record["x"])


def test_record_forms_agree(record):
    a = pihyst.identify(record, plays=6, dead_zones=2)[1]
    b = pihyst.identify((record["t"], record["x"], record["z"]), plays=6, dead_zones=2)[1]
    c = pihyst.identify([record, record], plays=6, dead_zones=2)[1]
    d = pihyst.identify({"x": record["x"], "z": record["z"]}, plays=6, dead_zones=2)[1]
    assert a == b == d
    assert c.records == 2 and c.samples == 2 * a.samples


def test_progress_is_called(record):
    seen = []
    pihyst.identify(record, plays=6, dead_zones=2, method="output-error", max_evaluations=50, progress=seen.append)
    assert seen and all(0 <= f <= 1 for f in seen)


def test_an_exception_in_the_progress_callback_reaches_the_caller(record):
    calls = []

    def progress(f):
        calls.append(f)
        raise KeyboardInterrupt  # e.g. the user stops a long fit

    with pytest.raises(KeyboardInterrupt):
        pihyst.identify(record, plays=6, dead_zones=2, method="output-error", max_evaluations=50, progress=progress)
    assert len(calls) == 1  # not called again after it raised


def test_bad_options_are_refused_like_the_cli(record):
    with pytest.raises(pihyst.Error) as e:
        pihyst.identify(record, plays=5, thresholds=THRESHOLDS)
    assert str(e.value) == "--plays 5 disagrees with the 12 --thresholds given (give one or the other)"
    assert e.value.field == "--plays"
    with pytest.raises(pihyst.Error, match="--method: 'lsq' is not one of ls, constrained, output-error, rate"):
        pihyst.identify(record, method="lsq")
    with pytest.raises(pihyst.Error, match="--input-min 5 must be below --input-max 1"):
        pihyst.identify(record, input_min=5, input_max=1)
    with pytest.raises(pihyst.Error, match="--plays: 0 is outside"):
        pihyst.identify(record, plays=0)


def test_bad_data_names_the_record_and_sample(record):
    bad = dict(record, x=record["x"].copy())
    bad["x"][7] = 11.0
    with pytest.raises(pihyst.Error) as e:
        pihyst.identify([record, bad], input_min=0, input_max=10)
    assert str(e.value) == ("records[1] sample 7, column x: 11 V is outside the input range [0, 10] "
                            "(--input-min/--input-max)")
    assert (e.value.field, e.value.index, e.value.value) == ("x", 7, 11.0)
    t = record["t"].copy()
    t[3] = t[2]
    with pytest.raises(pihyst.Error, match="records\\[0\\] sample 3, column t: .* is not after the previous t"):
        pihyst.identify(dict(record, t=t))
    with pytest.raises(pihyst.Error, match="columns of different lengths"):
        pihyst.identify(dict(record, z=record["z"][:-1]))
    with pytest.raises(TypeError, match="float64"):
        pihyst.identify({"t": record["t"], "x": list(record["x"]), "z": record["z"]})
    with pytest.raises(pihyst.Error, match="missing column z"):
        pihyst.identify({"t": record["t"], "x": record["x"]})
    with pytest.raises(pihyst.Error, match="needs the time column"):
        pihyst.identify({"x": record["x"], "z": record["z"]}, method="rate")
    with pytest.raises(pihyst.Error, match="the records' x never moves"):
        pihyst.identify({"x": np.full(100, 5.0), "z": np.full(100, 1.0)}, plays=3, dead_zones=1)
    with pytest.raises(pihyst.Error, match="rank"):
        pihyst.identify({"x": np.full(100, 5.0), "z": np.full(100, 1.0)}, plays=3, dead_zones=1, input_min=0, input_max=10)


def test_rate_fit_on_the_simulated_plant():
    plant = pihyst.sim.Plant(seed=1)
    recs = []
    for hz in (1.0, 4.0, 8.0):
        n = int(round(2 * 1e4 / hz))
        phase = np.arange(n) * 1e-4 * hz % 1.0
        x = 10 * np.where(phase < 0.5, 2 * phase, 2 - 2 * phase)
        plant.reset()
        recs.append(plant.record(x))
    model, report = pihyst.identify(recs, thresholds=THRESHOLDS, method="rate")
    assert model.rate_dependent and len(report.record_velocities) == 3 and report.rate_slopes is not None
    assert report.rms_error < 0.2  # the plant's sensor noise (0.02 um) and quantisation (0.08 um) dominate


def _mid_range_record(offset, extrema, seed_plant):
    """A record of a well-conditioned plant that starts at 5 V on its unloading branch (the
    actuator went 0 -> 10 -> 5 V before), with a sensor offset added to z."""
    pts = [0.0, 10.0, 5.0] + extrema
    x = np.concatenate([np.linspace(a, b, int(abs(b - a) / 1e-3) + 1)[1:] for a, b in zip(pts, pts[1:])])
    x = x[15000 - 1:]  # from the 5 V turn on
    plant = pihyst.Model(THRESHOLDS, seed_plant)
    # the plant's states at the record's start: after 0 -> 10 -> 5 V
    x_full = np.concatenate([np.linspace(0, 10, 10001), np.linspace(10, 5, 5001)[1:-1], x])
    z = plant.simulate(x_full)[len(x_full) - len(x):] + offset
    return {"t": np.arange(len(x)) * 1e-4, "x": x, "z": z}


def test_records_as_recorded_offset_and_mid_range_start():
    w = [1.2, 0.3, 0.25, 0.2, 0.15, 0.12, 0.1, 0.08, 0.06, 0.05, 0.04, 0.03]
    rec = _mid_range_record(-100.0, [10.0, 0.0, 10.0, 2.0, 8.0, 0.0, 10.0], w)
    model, report = pihyst.identify(rec, thresholds=THRESHOLDS, dead_zones=1)
    assert report.input_range == {"min": 0.0, "max": 10.0, "from": "records"}
    assert report.output_offset_from == "lowest reading" and report.output_offset == float(np.min(rec["z"]))
    assert model.output_offset == report.output_offset
    assert report.record_starts[0]["rule"] == "memory wiped" and report.record_starts[0]["fit_from"] > 0
    assert report.rms_error < 1e-9  # the plant's own structure, after the start-up
    # the same record counted from its first sample: the start-up's unknown states cost
    _, all_samples = pihyst.identify(rec, thresholds=THRESHOLDS, dead_zones=1, skip_start=0.0)
    assert all_samples.rms_error > 1e-3
    # another motion of the same plant and sensor validates, in the sensor's coordinates
    other = _mid_range_record(-100.0, [10.0, 0.0, 7.0, 3.0, 10.0, 1.0, 6.0], w)
    v = model.validate(other["t"], other["x"], other["z"])
    assert v["records"][0]["rule"] == "memory wiped"
    assert v["rms_error"] < 1e-9 and v["straight_line_rms_error"] > 0.1
    assert len(v["z_model"]) == len(other["x"])
    # and agrees with the tool's simulate (the model's z in the sensor's coordinates)
    np.testing.assert_allclose(v["z_model"], model.simulate(other["x"]), rtol=0, atol=1e-12)


def test_validate_refuses_bad_records():
    model = pihyst.Model(THRESHOLDS, [1.0] + [0.1] * 11)
    with pytest.raises(pihyst.Error, match="the record is empty"):
        model.validate(None, np.array([]), np.array([]))
    with pytest.raises(pihyst.Error, match="outside the model's input range"):
        model.validate(None, np.array([0.0, 11.0]), np.array([0.0, 1.0]))
    with pytest.raises(pihyst.Error, match="columns of different lengths"):
        model.validate(None, np.array([0.0, 1.0]), np.array([0.0]))


@pytest.mark.parametrize("kwargs,name", [({"plays": -1}, "--plays"), ({"dead_zones": 0}, "--dead-zones"),
                                         ({"creep": -1}, "--creep"), ({"max_evaluations": 0}, "--max-evaluations"),
                                         ({"plays": 2.5}, "--plays"), ({"creep": True}, "--creep")])
def test_bad_integers_name_the_argument(record, kwargs, name):
    with pytest.raises(pihyst.Error) as e:
        pihyst.identify(record, **kwargs)
    assert str(e.value).startswith(name + ": ") and e.value.field == name


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5])
def test_plant_seed_out_of_range_names_the_argument(seed):
    with pytest.raises(pihyst.Error, match="^seed: ") as e:
        pihyst.sim.Plant(seed=seed)
    assert e.value.field == "seed"


def test_records_of_two_coupled_axes_give_each_axis_and_the_coupling():
    # two axes of the Section III-D model, each its own input; z = K g computed here with
    # K = [[1, 0.03], [-0.02, 1]]: the fit of the plant's own structure recovers K (diag 1,
    # math.md §9.6) to 1e-6 and each axis's weights
    # (the axes move independently: legs through different extrema at different speeds)
    def legs(extrema, step):
        x, at = [np.zeros(1)], 0.0
        for e in extrema:
            n = int(np.ceil(abs(e - at) / step - 1e-9))
            x.append(at + (e - at) * np.arange(1, n + 1) / n)
            at = e
        return np.concatenate(x)

    m = pihyst.Model.from_toml(str(SEC3D))
    x0 = legs([10, 0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0, 10, 4, 6, 0], 1e-2)
    x1 = legs([6, 1, 10, 3, 8, 0, 10, 2, 9, 0, 4, 10, 1, 7, 0], 1.3e-2)
    n = min(len(x0), len(x1))
    x0, x1 = x0[:n], x1[:n]
    g0, g1 = m.simulate(x0), m.simulate(x1)
    rec = {"t": np.arange(len(x0)) * 1e-3, "x0": x0, "x1": x1, "z0": g0 + 0.03 * g1, "z1": -0.02 * g0 + g1}
    models, report = pihyst.identify(rec, thresholds=THRESHOLDS, dz_thresholds=[0, 3.88304, 5.72264],
                                     dead_zone_weight=0.48538, z_offset=0.0)
    k = np.array(report["coupling_matrix"])
    np.testing.assert_allclose(k, [[1, 0.03], [-0.02, 1]], atol=1e-6)
    assert len(models) == 2 and report["axes_count"] == 2
    for model in models:
        np.testing.assert_allclose(model.weights, m.weights, atol=1e-3)


def test_records_of_many_axes_refuse_a_missing_column():
    x = np.linspace(0, 10, 100)
    with pytest.raises(pihyst.Error, match="missing column z1") as e:
        pihyst.identify({"t": x, "x0": x, "x1": x, "z0": x})
    assert e.value.field == "z1"
    # a column shorter than the others, and a NaN: refused naming that column, before any fit
    with pytest.raises(pihyst.Error, match="column z1 has 50 samples, x0 100") as e:
        pihyst.identify({"t": x, "x0": x, "x1": x, "z0": x, "z1": x[:50]})
    assert e.value.field == "z1"
    z1 = x.copy()
    z1[7] = np.nan
    with pytest.raises(pihyst.Error, match="column z1, sample 7 = nan") as e:
        pihyst.identify({"t": x, "x0": x, "x1": x, "z0": x, "z1": z1})
    assert e.value.field == "z1"


def _resonant_record(x, f0=400.0, zeta=0.05, delay=2, seed=1, T=1e-4):
    """z of a linear static map (1.5 x, one play at r = 0) through a resonance held each
    period (its closed-form free response), delayed, with 0.02 um noise (math.md §7.4)."""
    w = 2 * np.pi * f0
    wd, sg = w * np.sqrt(1 - zeta**2), zeta * w
    c, sn, ex = np.cos(wd * T), np.sin(wd * T), np.exp(-sg * T)
    s = 1.5 * np.asarray(x, dtype=float)
    y = np.empty_like(s)
    prev, de = s[0], 0.0
    for k, sk in enumerate(s):
        e = prev - sk
        e1 = ex * (e * (c + sg / wd * sn) + de / wd * sn)
        de = ex * (-e * w * w / wd * sn + de * (c - sg / wd * sn))
        prev = sk + e1
        y[k] = prev
    z = np.concatenate([np.full(delay, y[0]), y[:-delay]]) + np.random.default_rng(seed).normal(0, 0.02, len(y))
    return {"t": np.arange(len(s)) * T, "x": np.asarray(x, dtype=float), "z": z}


def test_dynamics_fit_finds_the_resonance_and_refuses_slow_records():
    rng = np.random.default_rng(3)
    x = np.concatenate([[0.0]] + [np.full(200, v) for v in rng.uniform(1, 9, 40)])
    _, rep = pihyst.identify(_resonant_record(x), thresholds=[0, 1, 2, 4], dead_zones=1, dynamics=True)
    d = rep.dynamics
    assert abs(d["natural_frequency_hz"] - 400.0) < 8.0, d
    assert abs(d["damping_ratio"] - 0.05) < 0.01, d
    assert d["delay_samples"] == 2, d
    _, plain = pihyst.identify(_resonant_record(x), thresholds=[0, 1, 2, 4], dead_zones=1)
    assert plain.dynamics is None
    slow = 5.0 - 4.0 * np.cos(2 * np.pi * 2.0 * np.arange(10000) * 1e-4)
    with pytest.raises(pihyst.Error, match="too slow to excite the resonance"):
        pihyst.identify(_resonant_record(slow), thresholds=[0, 1, 2, 4], dead_zones=1, dynamics=True)
