"""pihyst.Compensator: plan (batch, GIL released, outputs not copied), step, reset,
errors; pihyst.sim.Plant."""

from __future__ import annotations

import threading
import time
import tracemalloc

import numpy as np
import pytest

import pihyst
from conftest import SEC3D


@pytest.fixture(scope="module")
def model():
    return pihyst.Model.from_toml(str(SEC3D))


def triangle(n_per_ramp: int, ramps: int) -> np.ndarray:
    up = np.linspace(0.0, 10.0, n_per_ramp + 1)
    parts = [up] + [(up[::-1] if i % 2 == 0 else up)[1:] for i in range(ramps - 1)]
    return np.concatenate(parts)


def test_plan_inverts_the_model_on_its_major_loop(model):
    # compensator o model = identity on the major loop (the paper's claim, Table I);
    # round-off only: 1e-9 um against z of about 15 um
    z = model.simulate(triangle(1000, 4))
    x, z_model, flags = pihyst.Compensator(model).plan(z)
    assert np.max(np.abs(model.simulate(x) - z)) < 1e-9
    np.testing.assert_array_equal(z_model, model.simulate(x))


def test_step_equals_plan_and_reset_starts_again(model):
    z = model.simulate(triangle(200, 3))
    c = pihyst.Compensator(model)
    plan = c.plan(z)
    steps = np.array([c.step(v)[0] for v in z])
    np.testing.assert_array_equal(steps, plan.x)
    c.reset()
    assert c.step(z[0])[0] == plan.x[0]
    x, z_model, flags = c.step(float("nan"))
    assert flags & pihyst.STEP_REJECTED


def test_preview_steps_with_targets_equal_its_plan(model):
    rng = np.random.default_rng(5)
    ext = np.r_[0.0, np.cumsum(rng.uniform(2, 4, 6) * np.resize([1, -1], 6))]
    ext = np.clip(ext, 0.5, 14)
    z = np.concatenate([np.linspace(a, b, 300, endpoint=False) for a, b in zip(ext[:-1], ext[1:])])
    c = pihyst.Compensator(model, "preview")
    plan = c.plan(z)
    # the next turning point of each sample, found here independently
    d = np.sign(np.diff(z))
    turns = [i for i in range(1, len(z) - 1) if d[i - 1] != 0 and d[i] != d[i - 1]]
    nxt = np.full(len(z), np.nan)
    j = 0
    for i in range(len(z)):
        while j < len(turns) and turns[j] < i:
            j += 1
        nxt[i] = z[turns[j]] if j < len(turns) else np.nan
    xs = [c.step(v, None if np.isnan(t) else t)[0] for v, t in zip(z, nxt)]
    np.testing.assert_allclose(xs, plan.x, rtol=0, atol=1e-12)
    assert plan.preview["reversals"] == c.preview_status["reversals"] > 0


def test_unreachable_set_point_names_the_sample(model):
    lo, hi = pihyst.Compensator(model).reachable_range
    z = np.array([1.0, 2.0, hi + 5.0])
    with pytest.raises(pihyst.Error) as e:
        pihyst.Compensator(model).plan(z)
    assert (e.value.field, e.value.index, e.value.value) == ("z", 2, hi + 5.0)
    assert str(e.value).startswith("z_desired sample 2: z = ")


def test_bad_method_and_arrays(model):
    with pytest.raises(pihyst.Error, match="method: 'fast' is not one of"):
        pihyst.Compensator(model, "fast")
    c = pihyst.Compensator(model)
    with pytest.raises(TypeError, match="z_desired: expected a 1-D float64"):
        c.plan(np.ones(3, dtype=np.float32))
    with pytest.raises(ValueError, match="1-D"):
        c.plan(np.ones((3, 1)))
    with pytest.raises(pihyst.Error) as e:
        c.plan(np.array([1.0, np.inf]))
    assert e.value.index == 1


def test_plan_releases_the_gil(model):
    # While plan works, another Python thread must run. Its timestamps are taken only
    # while it holds the GIL; without the release it could not run inside the call except
    # within a switch interval of its start or end, so only the middle counts.
    z = model.simulate(triangle(250_000, 8))  # 2e6 samples: long enough to see
    c = pihyst.Compensator(model)
    stamps = []
    stop = threading.Event()

    def worker():
        while not stop.is_set():
            stamps.append(time.perf_counter())
            time.sleep(0)

    th = threading.Thread(target=worker)
    th.start()
    try:
        time.sleep(0.01)
        t0 = time.perf_counter()
        c.plan(z)
        t1 = time.perf_counter()
    finally:
        stop.set()
        th.join()
    margin = max(0.05, 0.2 * (t1 - t0))
    inside = [s for s in stamps if t0 + margin < s < t1 - margin]
    assert t1 - t0 > 2 * margin + 0.01, "plan too short for the check; raise the sample count"
    assert inside, "no progress of the other thread while plan ran (GIL held?)"


def test_plan_outputs_are_not_copied(model):
    # The arrays own the C++ result vectors: numpy allocates no data for them
    # (tracemalloc sees numpy's allocations, not C++'s). 1e6 samples: a copy would
    # be 8 MB per float64 output.
    z = model.simulate(triangle(125_000, 8))
    c = pihyst.Compensator(model)
    tracemalloc.start()
    try:
        plan = c.plan(z)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000, f"numpy allocated {peak} bytes"
    for a in (plan.x, plan.z_model, plan.error, plan.flags):
        assert not a.flags.owndata and a.base is not None and len(a) == len(z)
    # and numpy's own copy would be seen (the check can fail)
    tracemalloc.start()
    try:
        _ = plan.x.copy()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak >= 8 * len(z)


def test_sim_plant_run_is_deterministic_and_noisy():
    x = triangle(2000, 2)
    a = pihyst.sim.Plant(seed=3).run(x)
    b = pihyst.sim.Plant(seed=3).run(x)
    np.testing.assert_array_equal(a.z, b.z)
    c = pihyst.sim.Plant(seed=4).run(x)
    assert not np.array_equal(a.z, c.z)
    # sensor noise 0.02 um std + 0.08 um resolution: the measured stays within 0.2 um of the truth
    assert np.max(np.abs(a.z - a.z_true)) < 0.2
    quiet = pihyst.sim.Plant(sensor_noise_um=0.0).run(x)
    assert np.max(np.abs(quiet.z - quiet.z_true)) <= 0.08


def test_sim_plant_tracks_with_the_compensator(model):
    # the plant's actuator set to the model itself (rate-independent), no noise: feed-forward
    # leaves only the D/A's 16-bit and the sensor's quantisation
    plant = pihyst.sim.Plant(model=model, sensor_noise_um=0.0, sensor_resolution_um=1e-6)
    z = model.simulate(triangle(2000, 3))
    tr = plant.track(z, pihyst.Compensator(model))
    assert np.max(np.abs(tr.z_true - z)) < 0.01  # 10 V / 2^16 = 0.15 mV: ~2 nm at the steepest slope
    with pytest.raises(pihyst.Error) as e:
        pihyst.sim.Plant(sensor_noise_um=-1.0)
    assert "sensor_noise_um" in e.value.field


OFFSET_CREEP_MODEL = """[play]
thresholds = [0, 1]
weights = [2, 1]
[dead_zone]
thresholds = [0]
weights = [1]
[input]
min = 0
max = 5
[output]
offset = -100
[creep]
thresholds = [0]
time_constants = [0.01]
weights = [0.5]
"""


def test_sim_plant_from_a_model_file_is_that_model(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(OFFSET_CREEP_MODEL)
    plant = pihyst.sim.Plant(model_file=path, sensor_noise_um=0.0, sensor_resolution_um=1e-6, adc_bits=24,
                             dac_bits=24)
    # the sensor spans the model's reachable output (H 0..14 um, creep 0.5 * [0, 5]) widened by
    # half its 16.5 um span each side, at the -100 um offset (by hand)
    assert plant.sensor_range == pytest.approx((-108.25, -75.25), abs=1e-12)
    # rest at 0, then a step to 2 V: H = 2*2 + 1*(2 - 1) = 5 and the creep state
    # 2 (1 - exp(-(k - 1) T / tau)) (math.md §8.1), T = 0.1 ms, tau = 10 ms
    x = np.r_[0.0, np.full(300, 2.0)]
    r = plant.run(x)
    k = np.arange(1, 301)
    expected = -100.0 + 5.0 + 0.5 * 2.0 * (1.0 - np.exp(-(k - 1) * 1e-4 / 0.01))
    assert r.z[0] == pytest.approx(-100.0, abs=1e-5)
    np.testing.assert_allclose(r.z[1:], expected, atol=1e-5)  # A/D step 33 um / 2^24
    np.testing.assert_allclose(r.z_true[1:], expected, atol=1e-6)
    assert plant.saturated_readings == 0
    # the same plant from the Model object; and not both
    same = pihyst.sim.Plant(model=pihyst.Model.from_toml(str(path)), sensor_noise_um=0.0, sensor_resolution_um=1e-6,
                            adc_bits=24, dac_bits=24)
    np.testing.assert_array_equal(same.run(x).z, r.z)
    with pytest.raises(pihyst.Error) as e:
        pihyst.sim.Plant(model_file=path, model=pihyst.Model.from_toml(str(path)))
    assert e.value.field == "model_file"


def test_sim_plant_warns_when_readings_saturate(model):
    # the sensor stops at 8 um: readings of a 0..15 um motion saturate, and the warning says so
    plant = pihyst.sim.Plant(model=model, sensor_max_um=8.0)
    z = model.simulate(triangle(2000, 3))
    with pytest.warns(RuntimeWarning, match=r"readings were at an end of the sensor's range \[-?[0-9.]+, 8\] um"):
        tr = plant.track(z, pihyst.Compensator(model))
    assert plant.saturated_readings > 0
    assert np.max(tr.z) <= 8.0 + 1e-9
    # within the range: no warning
    import warnings

    quiet = pihyst.sim.Plant(model=model)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet.track(z, pihyst.Compensator(model))
    assert quiet.saturated_readings == 0
