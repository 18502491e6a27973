"""pihyst.Bank: per-channel and shared models against pihyst.Compensator channel by channel,
plan against step, bad input, the GIL released (step from threads)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import pihyst
from conftest import ROOT, SEC3D


@pytest.fixture(scope="module")
def base():
    return pihyst.Model.from_toml(str(SEC3D))  # S_0 < 0: ill-conditioned, singularity-free needed


def spread(base, rng, plays=None):
    """The base model with +-10 % per-channel spread in the weights of plays 2.. (as
    examples/*/05_deformable_mirror); `plays`: thresholds resampled to that many plays."""
    r = np.asarray(base.thresholds, dtype=float)
    w = np.asarray(base.weights, dtype=float).copy()
    if plays is not None:
        r = np.linspace(0.0, r[-1], plays)
        w = np.r_[w[0], np.full(plays - 1, w[1:].sum() / (plays - 1))]
    w[2:] *= 0.9 + 0.2 * rng.random(len(w) - 2)
    return pihyst.Model(r, w, np.asarray(base.dz_thresholds), np.asarray(base.dz_weights), base.input_min, base.input_max)


def strokes(models, frames, rng, nan_every=0):
    """Random smooth strokes that turn (three sinusoids per channel), some beyond the
    reachable range (clamps), with NaN set-points sprinkled in."""
    c = len(models)
    z = np.empty((frames, c))
    t = np.arange(frames)[:, None]
    for i, m in enumerate(models):
        lo, hi = pihyst.Compensator(m).reachable_range
        period = rng.uniform(15, 300, 3)
        phase = rng.uniform(0, 2 * np.pi, 3)
        s = np.sin(2 * np.pi * t / period + phase).sum(axis=1) / 3
        z[:, i] = lo + (hi - lo) * (0.5 + 0.62 * s)  # ~ -5 % .. 105 % of the range
    if nan_every:
        z[rng.random(z.shape) < 1.0 / nan_every] = np.nan
    return z


def reference(models, z, method="singularity-free"):
    """Every channel through its own pihyst.Compensator."""
    comps = [pihyst.Compensator(m, method) for m in models]
    x = np.empty_like(z)
    f = np.empty(z.shape, dtype=np.uint32)
    for c, comp in enumerate(comps):
        for t in range(z.shape[0]):
            x[t, c], _, f[t, c] = comp.step(float(z[t, c]))
    return x, f


def assert_close(a, b, span=1e-12):
    # 1e-12 relative (the agreement) to the 10 V input span: identical until a
    # clamp, then the bank's forward plays recovered from the inverse's states (eq 9, an
    # involution) differ from the single channel's by round-off until the plays forget it
    np.testing.assert_allclose(a, b, rtol=0, atol=span * 10.0)


@pytest.mark.parametrize("method", ["singularity-free", "classical"])
def test_per_channel_bank_equals_each_channels_compensator(base, method):
    rng = np.random.default_rng(24)
    if method == "classical":  # the classical inverse needs every S_k > 0: positive weights
        base = pihyst.Model(base.thresholds, np.abs(base.weights), base.dz_thresholds, np.abs(base.dz_weights),
                            base.input_min, base.input_max)
    models = [spread(base, rng) for _ in range(19)]  # 19: lanes and a tail
    z = strokes(models, 1500, rng, nan_every=300)
    bank = pihyst.Bank(models, method=method)
    assert (len(bank), bank.shared, bank.lanes, bank.method) == (19, False, True, method)
    x_ref, f_ref = reference(models, z, method)
    x = np.empty_like(z)
    f = np.empty(z.shape, dtype=np.uint32)
    for t in range(z.shape[0]):
        x[t] = bank.step(z[t])
        f[t] = bank.flags
    assert_close(x, x_ref)
    np.testing.assert_array_equal(f, f_ref)
    # the rare paths ran: clamps, rejected set-points
    assert np.any(f & (pihyst.STEP_CLAMPED_LOW | pihyst.STEP_CLAMPED_HIGH))
    assert np.any(f & pihyst.STEP_REJECTED)


def test_shared_bank_equals_the_models_compensator(base):
    rng = np.random.default_rng(7)
    bank = pihyst.Bank(base, 21)
    assert (bank.channels, bank.shared, bank.lanes) == (21, True, True)
    z = strokes([base] * 21, 1200, rng, nan_every=400)
    x_ref, f_ref = reference([base] * 21, z)
    X, F = bank.plan(z, flags=True)
    assert X.shape == F.shape == z.shape and X.dtype == np.float64 and F.dtype == np.uint32
    assert_close(X, x_ref)
    np.testing.assert_array_equal(F, f_ref)


def test_plan_equals_steps_from_the_initial_state_and_leaves_step_alone(base):
    rng = np.random.default_rng(3)
    models = [spread(base, rng) for _ in range(6)]
    z = strokes(models, 400, rng)
    bank = pihyst.Bank(models)
    first = bank.step(z[0])
    X = bank.plan(z)
    assert np.array_equal(X[0], first)  # plan: a fresh bank
    bank.reset()
    steps = np.array([bank.step(row) for row in z])
    np.testing.assert_array_equal(X, steps)
    # Fortran order and strided frames are read as given
    np.testing.assert_array_equal(bank.plan(np.asfortranarray(z)), X)
    bank.reset()
    np.testing.assert_array_equal(bank.step(np.ascontiguousarray(z.T)[:, 0]), X[0])


def test_large_models_and_creep_run_per_channel_as_the_compensator(base):
    rng = np.random.default_rng(11)
    models = [spread(base, rng, plays=20) for _ in range(5)]  # above the 12-play capacity
    z = strokes(models, 600, rng, nan_every=200)
    bank = pihyst.Bank(models)
    assert bank.plays == 20 and bank.lanes
    # 20 plays of an ill-conditioned model: the inverse's larger weights carry the
    # recovered forward plays' round-off further (measured 1.6e-11 V): 1e-11 of the span
    assert_close(bank.plan(z), reference(models, z)[0], span=1e-11)
    creep = pihyst.Model(base.thresholds, base.weights, base.dz_thresholds, base.dz_weights, base.input_min,
                         base.input_max, creep_thresholds=[0.0], creep_time_constants=[0.05], creep_weights=[0.02])
    bank = pihyst.Bank(creep, 3, sample_period=1e-3)
    assert not bank.lanes  # creep: one compensator per channel
    z = strokes([base] * 3, 300, rng)  # (the range without creep)
    comps = [pihyst.Compensator(creep, sample_period=1e-3) for _ in range(3)]
    ref = np.array([[comps[c].step(float(z[t, c]))[0] for c in range(3)] for t in range(len(z))])
    assert_close(bank.plan(z), ref)


def test_nan_set_point_flags_only_its_channel(base):
    bank = pihyst.Bank(base, 4)
    x0 = bank.step(np.full(4, 5.0))
    x1 = bank.step(np.array([6.0, np.nan, 6.0, np.inf]))
    assert list(bank.flags & pihyst.STEP_REJECTED) == [0, pihyst.STEP_REJECTED, 0, pihyst.STEP_REJECTED]
    assert x1[1] == x0[1] and x1[3] == x0[3]  # held
    one = pihyst.Compensator(base)
    one.step(5.0)
    assert x1[0] == x1[2] == one.step(6.0)[0]


def test_bad_input_names_the_field(base):
    rng = np.random.default_rng(1)
    m12 = spread(base, rng)
    m13 = spread(base, rng, plays=13)
    m_dz = pihyst.Model(base.thresholds, base.weights, [0.0], [1.0], base.input_min, base.input_max)
    cases = [
        (lambda: pihyst.Bank([m12, m13]), "play.weights", 1),
        (lambda: pihyst.Bank([m12, m12, m_dz]), "dead_zone.weights", 2),
        (lambda: pihyst.Bank([]), "channels", None),
        (lambda: pihyst.Bank(base, 0), "channels", None),
        (lambda: pihyst.Bank(base, pihyst.MAX_BANK_CHANNELS + 1), "channels", pihyst.MAX_BANK_CHANNELS),
        (lambda: pihyst.Bank(base), "channels", None),
        (lambda: pihyst.Bank([m12, m12], 3), "channels", None),
        (lambda: pihyst.Bank(base, 2, method="preview"), "method", None),
        (lambda: pihyst.Bank(base, 2, method="fast"), "method", None),
    ]
    for make, field, index in cases:
        with pytest.raises(ValueError) as e:
            make()
        assert isinstance(e.value, pihyst.Error)
        assert (e.value.field, e.value.index) == (field, index), str(e.value)
        assert field in str(e.value)
    bank = pihyst.Bank(base, 3)
    for bad, field in [(np.zeros(2), "z"), (np.zeros(4), "z")]:
        with pytest.raises(pihyst.Error) as e:
            bank.step(bad)
        assert (e.value.field, e.value.index, e.value.value) == (field, 3, float(len(bad)))
    with pytest.raises(pihyst.Error) as e:
        bank.plan(np.zeros((5, 2)))
    assert (e.value.field, e.value.index, e.value.value) == ("Z", 3, 2.0)
    with pytest.raises(TypeError, match="Z: expected a 2-D float64"):
        bank.plan(np.zeros(3))
    with pytest.raises(TypeError):
        bank.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError, match=r"models\[1\]: expected a pihyst.Model"):
        pihyst.Bank([base, 1.0])


def test_a_rate_law_on_an_external_rate_is_refused(tmp_path):
    # Bank.step takes set-points alone: a law on an external rate would stay at its initial rate
    text = pihyst.Model.from_toml(ROOT / "configs" / "models" / "sim-identified-rate.toml").to_toml()
    assert 'source = "desired_output"' in text
    path = tmp_path / "external.toml"
    path.write_text(text.replace('source = "desired_output"', 'source = "external"'))
    model = pihyst.Model.from_toml(path)
    with pytest.raises(pihyst.Error, match='rate.source = "external"') as e:
        pihyst.Bank([model, model])
    assert e.value.field == "rate.source"


def test_step_runs_from_threads(base):
    # step() releases the GIL (gil_scoped_release in python/src/bank.cpp); here: banks
    # stepped from several threads at once compute what one thread computes, and one bank
    # shared by threads is stepped whole frames at a time (its own lock).
    rng = np.random.default_rng(9)
    models = [spread(base, rng) for _ in range(33)]
    z = strokes(models, 300, rng)
    expected = pihyst.Bank(models).plan(z)
    results = {}
    shared = pihyst.Bank(base, 33)

    def run(k):
        b = pihyst.Bank(models)
        results[k] = np.array([b.step(row) for row in z])
        for row in z[:50]:
            shared.step(row)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for k in range(4):
        np.testing.assert_array_equal(results[k], expected)
    assert shared.flags.shape == (33,)
