"""pihyst.Model: model files (round trip, the bad-input table's model-file rows through
Python, with the tool's message), models from arrays, views without copies."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import pihyst
from conftest import SEC3D

# tests/process/test_bad_input.cpp's kModel (the Section III-D model, one statement a line)
MODEL = (
    'name = "sec3d"\n'
    "[play]\n"
    "thresholds = [0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0]\n"
    "weights = [-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845, 0.2283, 0.3222, 0.3515, 0.2176, 0.1358, -0.3989]\n"
    "[dead_zone]\n"
    "thresholds = [0.0, 8.0, 12.0]\n"
    "weights = [0.48538, -0.02548, -0.01384]\n"
    "[input]\n"
    "min = 0.0\n"
    "max = 10.0\n"
    "[singularity_free]\n"
    "c = 1.0\n"
)
RATE = "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n[dead_zone]"

# The bad-input table's model-file rows (name, replace, by, extra text appended) and the
# field/index/value pihyst.Error must carry (None: only the message is known).
ROWS = [
    ("ModelMissingKey", "max = 10.0\n", "", "", None),
    ("ModelMissingSection", "[dead_zone]\nthresholds = [0.0, 8.0, 12.0]\nweights = [0.48538, -0.02548, -0.01384]\n", "", "", None),
    ("ModelWrongTypeString", "min = 0.0", 'min = "zero"', "", ("input.min", None, None)),
    ("ModelWrongTypeScalarForArray", "thresholds = [0.0, 8.0, 12.0]", "thresholds = 8.0", "", None),
    ("ModelWrongTypeElement", "[0.48538,", "[true,", "", ("dead_zone.weights[0]", None, None)),
    ("ModelNaN", "0.48538", "nan", "", ("dead_zone.weights", 0, "nan")),
    ("ModelNegativeFirstThreshold", "[0.0, 0.05,", "[-0.5, 0.05,", "", ("play.thresholds", 0, -0.5)),
    ("ModelNegativeThreshold", "0.05, 0.1, 0.2", "0.05, -0.1, 0.2", "", ("play.thresholds", 2, -0.1)),
    ("ModelUnsortedThresholds", "0.05, 0.1, 0.2", "0.1, 0.05, 0.2", "", ("play.thresholds", 2, 0.05)),
    ("ModelSizeMismatch", "weights = [-1.6030, 2.1478, 4.3923,", "weights = [-1.6030, 2.1478, ", "", ("play.weights", 12, 11.0)),
    ("ModelUnknownKey", "c = 1.0\n", "c = 1.0\ngain = 3.0\n", "", None),
    ("ModelTomlSyntax", "[input]", "[input", "", None),
    ("ModelEmptyInputRange", "max = 10.0", "max = -1.0", "", ("input.max", None, -1.0)),
    ("ModelRateSlopesWithoutRate", "[dead_zone]", RATE, "", None),
    ("ModelBadConstantC", "c = 1.0", "c = 0.0", "", ("singularity_free.c", None, 0.0)),
    ("ModelUnknownSectionInfo", "", "", "[plant]\ngain = 2\n", None),
    ("ModelLoopTopNaN", "c = 1.0\n", "c = 1.0\nloop_top = nan\n", "", None),
    ("ModelRateSamplePeriodZero", "[dead_zone]", RATE, "[rate]\nsample_period = 0\n", None),
]


@pytest.mark.parametrize("name,old,new,extra,detail", ROWS, ids=[r[0] for r in ROWS])
def test_bad_model_file_gives_the_cli_message(cli, tmp_path, monkeypatch, name, old, new, extra, detail):
    assert old in MODEL
    (tmp_path / "m.toml").write_text(MODEL.replace(old, new, 1) + extra)
    monkeypatch.chdir(tmp_path)
    p = subprocess.run([str(cli), "info", "--model", "m.toml"], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.startswith("pihyst: ")
    with pytest.raises(pihyst.Error) as info:
        pihyst.Model.from_toml("m.toml")
    e = info.value
    assert isinstance(e, ValueError)
    assert str(e) == p.stderr[len("pihyst: "):].rstrip("\n")
    with pytest.raises(pihyst.Error) as info_text:
        pihyst.Model.from_toml_text((tmp_path / "m.toml").read_text(), "m.toml")
    assert str(info_text.value) == str(e)
    if detail is None:
        assert e.index is None
    else:
        field, index, value = detail
        assert e.field == field and e.index == index
        if value == "nan":
            assert np.isnan(e.value)
        elif value is not None:
            assert e.value == value


def test_classical_refused_like_the_cli(cli, tmp_path, monkeypatch):
    (tmp_path / "m.toml").write_text(MODEL)
    (tmp_path / "t.csv").write_text("t,z\n0,1\n0.001,2\n0.002,3\n")
    monkeypatch.chdir(tmp_path)
    p = subprocess.run([str(cli), "plan", "--model", "m.toml", "--trajectory", "t.csv", "--method", "classical",
                        "--out", "o.csv"], capture_output=True, text=True)
    assert p.returncode == 2
    with pytest.raises(pihyst.Error) as info:
        pihyst.Compensator(pihyst.Model.from_toml("m.toml"), "classical")
    assert str(info.value) == p.stderr[len("pihyst: "):].rstrip("\n")
    assert (info.value.field, info.value.index, info.value.value) == ("play.weights (S_k)", 0, pytest.approx(-1.603))


def test_toml_round_trip(tmp_path):
    for path in sorted(SEC3D.parent.glob("*.toml")):
        m = pihyst.Model.from_toml(str(path))
        out = tmp_path / path.name
        text = m.to_toml(str(out))
        assert out.read_text() == text
        back = pihyst.Model.from_toml(str(out))
        assert back.to_toml() == text
        for field in ("thresholds", "weights", "initial", "dz_thresholds", "dz_weights", "rate_slopes"):
            np.testing.assert_array_equal(getattr(back, field), getattr(m, field))
        assert (back.input_min, back.input_max, back.name, back.rate, back.singularity_free) == (
            m.input_min, m.input_max, m.name, m.rate, m.singularity_free)


def test_round_trip_keeps_every_bit(tmp_path):
    rng = np.random.default_rng(3)
    w = rng.normal(size=8)
    w[0] = 1.0 + abs(w[0])
    m = pihyst.Model(np.cumsum(np.r_[0, rng.uniform(0.1, 1, 7)]), w, input_max=7.25)
    back = pihyst.Model.from_toml_text(m.to_toml())
    assert back.weights.tobytes() == m.weights.tobytes()
    assert back.thresholds.tobytes() == m.thresholds.tobytes()


def test_model_from_arrays_equals_the_file():
    f = pihyst.Model.from_toml(str(SEC3D))
    m = pihyst.Model(f.thresholds, f.weights, f.dz_thresholds, f.dz_weights, 0.0, 10.0, name=f.name)
    x = np.abs(np.sin(np.linspace(0, 7, 5000))) * 10
    np.testing.assert_array_equal(m.simulate(x), f.simulate(x))
    assert m.conditioning() == f.conditioning()


def test_rate_model_from_arrays():
    m = pihyst.Model([0, 1, 2], [1, 0.5, 0.25], rate_slopes=[0.001, 0, 0], sample_period=1e-4, time_constant=1e-3)
    assert m.rate_dependent and m.rate == {"source": "desired_output", "sample_period": 1e-4, "time_constant": 1e-3,
                                           "initial": 0.0}
    back = pihyst.Model.from_toml_text(m.to_toml())
    np.testing.assert_array_equal(back.rate_slopes, [0.001, 0, 0])
    with pytest.raises(pihyst.Error, match="rate.sample_period = nan"):
        pihyst.Model([0, 1], [1, 1], rate_slopes=[0, 0])
    with pytest.raises(pihyst.Error, match="rate.source"):
        pihyst.Model([0, 1], [1, 1], rate_slopes=[0, 0], sample_period=1e-4, rate_source="speed")


def test_bad_arrays_name_the_field():
    with pytest.raises(pihyst.Error) as e:
        pihyst.Model([0, 0.5, 0.4], [1, 1, 1])
    assert (e.value.field, e.value.index, e.value.value) == ("play.thresholds", 2, 0.4)
    assert str(e.value) == "Model: play.thresholds[2] = 0.4: thresholds must be strictly increasing"
    with pytest.raises(TypeError):
        pihyst.Model("abc", [1])  # not numbers


def test_parameter_views_are_not_copies():
    m = pihyst.Model.from_toml(str(SEC3D))
    a, b = m.weights, m.weights
    assert np.shares_memory(a, b)  # both views of the model's own vector
    assert not a.flags.writeable  # the model was validated: it cannot be changed behind its back
    with pytest.raises(ValueError):
        a[0] = 1.0
    del m
    assert a[0] == -1.603  # the view keeps the model alive


def test_simulate_refuses_bad_arrays():
    m = pihyst.Model.from_toml(str(SEC3D))
    with pytest.raises(TypeError, match="float64"):
        m.simulate(np.arange(5, dtype=np.float32))
    with pytest.raises(TypeError, match="float64"):
        m.simulate([1.0, 2.0])
    with pytest.raises(TypeError, match="float64"):
        m.simulate(np.arange(5))  # int64
    with pytest.raises(ValueError, match="1-D"):
        m.simulate(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="length"):
        m.simulate(np.zeros(3), np.arange(4.0))
    with pytest.raises(pihyst.Error) as e:
        m.simulate(np.zeros(3), np.array([0.0, 1.0, 1.0]))
    assert (e.value.field, e.value.index) == ("t", 2)
    with pytest.raises(pihyst.Error) as e:
        m.simulate(np.array([0.0, 5.0, np.nan]))
    assert (e.value.field, e.value.index) == ("x", 2) and np.isnan(e.value.value)
    with pytest.raises(pihyst.Error) as e:
        m.simulate(np.array([0.0, 10.5]))
    assert str(e.value).startswith("x sample 1, column x: 10.5 V is outside the model's input range [0, 10]")
    # strided input is read as it is
    x = np.linspace(0, 10, 101)
    np.testing.assert_array_equal(m.simulate(x[::2]), m.simulate(np.ascontiguousarray(x[::2])))
    assert m.simulate(np.zeros(0)).shape == (0,)


def test_sample_periods_must_agree():
    """every contradiction between a run's periods is refused, naming both values."""
    f = pihyst.Model.from_toml(str(SEC3D))  # no rate law, no creep: no period needed, but a given one must be valid
    x = np.linspace(0, 5, 50)
    for bad in (float("nan"), -1.0, 0.0, float("inf")):
        with pytest.raises(pihyst.Error, match="sample_period = .*: must be a finite number > 0") as e:
            f.simulate(x, sample_period=bad)
        assert e.value.field == "sample_period"
    with pytest.raises(pihyst.Error, match=r"sample_period = 0\.0001 s contradicts the time column of t \(sample period 0\.001 s\)"):
        f.simulate(x, t=np.arange(50) * 1e-3, sample_period=1e-4)
    np.testing.assert_array_equal(f.simulate(x, t=np.arange(50) * 1e-3, sample_period=1e-3), f.simulate(x))
    # a rate law on |dx/dt| at 0.1 ms: a t sampled at 1 ms would give rates 10x too high
    m = pihyst.Model([0, 1, 2], [1, 0.5, 0.25], rate_slopes=[0.001, 0, 0], sample_period=1e-4, rate_source="input")
    with pytest.raises(pihyst.Error, match=r"rate.sample_period = 0\.0001 s contradicts the sample period of t's time "
                                           r"column, 0\.001 s") as e:
        m.simulate(x, t=np.arange(50) * 1e-3)
    assert e.value.field == "rate.sample_period"
    with pytest.raises(pihyst.Error, match=r"rate.sample_period = 0\.0001 s contradicts sample_period = 0\.002 s"):
        m.simulate(x, sample_period=2e-3)
    np.testing.assert_array_equal(m.simulate(x, t=np.arange(50) * 1e-4), m.simulate(x))


def test_unstable_rate_feedback_is_refused_by_the_forward_run():
    """math.md §5.5: G = L B / T = 1 x (0.01 x 10) / 1e-3 = 100, tau_min = T / ln(1 + 1/G)."""
    m = pihyst.Model([0, 1, 2], [1, 0.5, 0.25], rate_slopes=[0.01, 0, 0], sample_period=1e-3, time_constant=0.0)
    x = np.linspace(0, 5, 50)
    tau_min = 1e-3 / np.log1p(1 / 100)
    with pytest.raises(pihyst.Error, match=r"G = 100 .* rate.time_constant >= 0\.1004991708 s") as e:
        m.simulate(x)
    assert e.value.field == "rate.time_constant"
    assert abs(tau_min - 0.1004991708) < 1e-9
    # at tau_min the sufficient condition a (1 + G) <= 1 holds: the run is accepted and finite
    ok = pihyst.Model([0, 1, 2], [1, 0.5, 0.25], rate_slopes=[0.01, 0, 0], sample_period=1e-3, time_constant=1.001 * tau_min)
    assert np.all(np.isfinite(ok.simulate(x)))
    # the compensator takes the rate of the desired output, outside any loop: it plans with the model
    assert np.all(np.isfinite(pihyst.Compensator(m).plan(ok.simulate(x)).x))
