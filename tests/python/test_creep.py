"""Creep through Python (math.md §8): the closed form of a held step, the sample period from
t or given, the tool's numbers for simulate, plan and identify --creep, the TOML round trip."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import pihyst
from conftest import assert_same_numbers, cli_json, without_record_names

T = 1e-3   # sample period (s)
TAU = 0.01


def creep_model(**kw):
    # PI plays r = 0, 1, 2 with weights 1, 0.5, 0.25, no dead zone, one creep operator r = 0
    return pihyst.Model([0.0, 1.0, 2.0], [1.0, 0.5, 0.25], creep_thresholds=[0.0], creep_time_constants=[TAU],
                        creep_weights=[0.1], **kw)


def test_held_step_follows_the_closed_form():
    # x: 0, then 5 held. Plays after the step: 5, 4, 3 -> H = 5 + 2 + 0.75 = 7.75; the creep
    # state from rest at 0 (c_k depends on x up to k-1): c_k = 5 (1 - exp(-(k-1) T / tau)), k >= 1
    n = 200
    x = np.full(n, 5.0)
    x[0] = 0.0
    k = np.arange(n)
    expected = 7.75 + 0.1 * 5.0 * (1.0 - np.exp(-(k - 1) * T / TAU))
    expected[0] = 0.0
    m = creep_model()
    z = m.simulate(x, t=k * T)
    np.testing.assert_allclose(z, expected, rtol=0, atol=1e-12)  # round-off of a few additions
    np.testing.assert_array_equal(m.simulate(x, sample_period=T), z)


def test_creep_needs_a_uniform_sample_period():
    m = creep_model()
    x = np.linspace(0, 5, 500)
    with pytest.raises(pihyst.Error) as e:
        m.simulate(x)
    assert e.value.field == "sample_period"
    t = np.arange(500) * T
    t[10:] += 0.5 * T
    with pytest.raises(pihyst.Error) as e:
        m.simulate(x, t)
    assert (e.value.field, e.value.index) == ("t", 10)
    with pytest.raises(pihyst.Error):
        pihyst.Compensator(m)  # the step path needs the period too
    assert m.has_creep and list(m.creep_time_constants) == [TAU]


def test_plan_inverts_a_creep_model():
    m = creep_model(input_max=5.0)
    t = np.arange(4000) * T
    x = 2.25 * (1.0 - np.cos(2 * np.pi * 2.0 * t))  # from rest at 0, where the compensator starts
    z = m.simulate(x, t)
    plan = pihyst.Compensator(m, sample_period=T).plan(z)
    # compensator o model = identity for a well-conditioned model with creep (math.md §8.4)
    np.testing.assert_allclose(m.simulate(plan.x, t), z, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(pihyst.Compensator(m, sample_period=T).plan(z, t).x, plan.x)
    # a t that contradicts the compensator's sample_period is refused, naming both
    with pytest.raises(pihyst.Error, match=r"sample_period = 0\.5 s contradicts the time column of t \(sample period 0\.001 s\)"):
        pihyst.Compensator(m, sample_period=0.5).plan(z, t)


def test_creep_matches_the_cli_and_round_trips(cli, tmp_path):
    m = creep_model(input_max=5.0)
    path = tmp_path / "creep.toml"
    m.to_toml(str(path))
    back = pihyst.Model.from_toml(str(path))
    assert back.to_toml() == m.to_toml()
    np.testing.assert_array_equal(back.creep_weights, m.creep_weights)
    t = np.arange(3000) * T
    x = 2.25 * (1.0 - np.cos(2 * np.pi * 3.0 * t)) * np.abs(np.cos(2 * np.pi * 0.4 * t))
    inp = tmp_path / "in.csv"
    np.savetxt(inp, np.column_stack([t, x]), delimiter=",", header="t,x", comments="", fmt="%.17g")
    cli_json(cli, "simulate", "--model", path, "--input", inp, "--out", tmp_path / "sim.csv")
    sim = np.genfromtxt(tmp_path / "sim.csv", delimiter=",", names=True)
    z = back.simulate(x, t)
    np.testing.assert_allclose(z, sim["z"], rtol=0, atol=1e-12)
    traj = tmp_path / "traj.csv"
    np.savetxt(traj, np.column_stack([t, z]), delimiter=",", header="t,z", comments="", fmt="%.17g")
    ref = cli_json(cli, "plan", "--model", path, "--trajectory", traj, "--out", tmp_path / "plan.csv")
    out = np.genfromtxt(tmp_path / "plan.csv", delimiter=",", names=True)
    plan = pihyst.Compensator(back, sample_period=T).plan(np.ascontiguousarray(out["z_desired"]), t)
    np.testing.assert_allclose(plan.x, out["x"], rtol=0, atol=1e-12)
    assert_same_numbers({"rms_error": plan.rms_error, "max_error": plan.max_error},
                        {"rms_error": ref["rms_error"], "max_error": ref["max_error"]})


def test_identify_creep_matches_the_cli(cli, tmp_path):
    m = creep_model(input_max=5.0)
    t = np.arange(6000) * T
    x = np.clip(2.5 + 2.4 * np.sign(np.sin(2 * np.pi * 1.5 * t)) * np.abs(np.sin(2 * np.pi * 0.7 * t)), 0, 5)
    z = m.simulate(x, t)
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.column_stack([t, x, z]), delimiter=",", header="t,x,z", comments="", fmt="%.17g")
    ref = cli_json(cli, "identify", "--data", rec, "--plays", "3", "--dead-zones", "1", "--input-max", "5",
                   "--creep", "1", "--creep-time-constants", "0.01", "--out", tmp_path / "fit.toml")
    model, report = pihyst.identify({"t": t, "x": x, "z": z}, plays=3, dead_zones=1, input_max=5.0, creep=1,
                                    creep_time_constants=[0.01])
    ref.pop("out")
    got = report.to_dict()
    assert_same_numbers(without_record_names({k: got[k] for k in ref}), without_record_names(ref))
    assert model.has_creep and report.creep_weight_form == "per-tau"


def plant_spectrum(percent, t0, t1, m):
    # math.md §8.6, computed here: tau_i = e^gamma t0 10^(i/m), i = 0 .. m log10(t1/t0),
    # trapezoid weights a/m (half at both ends), a = percent / 100
    d = int(round(m * np.log10(t1 / t0)))
    tau = np.exp(np.euler_gamma) * t0 * 10.0 ** (np.arange(d + 1) / m)
    w = np.full(d + 1, percent / 100.0 / m)
    w[0] *= 0.5
    w[-1] *= 0.5
    return tau, w


@pytest.mark.parametrize("percent,t0,t1,m", [(1.0, 1e-3, 1e3, 4), (3.0, 1e-4, 10.0, 2)])
def test_sim_plant_creep_keys(percent, t0, t1, m):
    # [backend.sim.creep]: the plant with creep is the plant without it plus the creep of its
    # quasi-static displacement z_s, each state advanced with z_s of its own period
    # (c_n = c_(n-1) + (1 - e^(-T/tau)) (z_s,n - c_(n-1)), math.md §8.1/§8.6), no noise, no
    # dynamics: a 0 -> 5 V step held 2 s, then back to 2 V
    period = 1e-4
    x = np.r_[np.full(20000, 5.0), np.full(5000, 2.0)]
    kw = dict(sensor_noise_um=0.0, sensor_resolution_um=1e-9)
    zs = pihyst.sim.Plant(**kw).run(x).z_true
    on = pihyst.sim.Plant(creep=True, creep_percent_per_decade=percent, creep_min_time_s=t0, creep_max_time_s=t1,
                          creep_per_decade=m, **kw).run(x).z_true
    tau, w = plant_spectrum(percent, t0, t1, m)
    a = -np.expm1(-period / tau)
    c = np.zeros_like(tau)
    expected = np.empty_like(zs)
    for n, z in enumerate(zs):
        c = c + a * (z - c)
        expected[n] = z + w @ c
    np.testing.assert_allclose(on, expected, rtol=1e-12, atol=1e-12)  # the same sums, another order
    # the log law on the held step: z = z_s (1 + a log10(t / t0)) within 0.03 a z_s over
    # 0.1 .. 2 s (math.md §8.6 bounds the truncation by 0.0025 a over 10 ms .. 10 s for the
    # defaults; from 0.1 s on, the rate-dependent z_s has settled after the 5 V step)
    if (t0, t1) == (1e-3, 1e3):
        k = np.arange(1000, 20000)
        law = zs[k] * (1 + percent / 100 * np.log10((k + 1) * period / t0))
        assert np.max(np.abs(on[k] - law)) < 0.03 * percent / 100 * zs[k[-1]]
    # off by default, and bit-identical to the plant without creep
    np.testing.assert_array_equal(pihyst.sim.Plant(creep=False, creep_percent_per_decade=5.0, **kw).run(x).z_true, zs)


@pytest.mark.parametrize("key,value,field", [
    ("creep_percent_per_decade", 11.0, "backend.sim.creep.percent_per_decade"),
    ("creep_min_time_s", 0.0, "backend.sim.creep.min_time_s"),
    ("creep_max_time_s", 1e-3, "backend.sim.creep.max_time_s"),
    ("creep_per_decade", 0, "backend.sim.creep.per_decade"),
])
def test_sim_plant_creep_bad_keys(key, value, field):
    with pytest.raises(pihyst.Error) as e:
        pihyst.sim.Plant(creep=True, **{key: value})
    assert e.value.field == field and field in str(e.value)


def test_reachable_range_now_follows_the_creep_output():
    # math.md §8.4: a sample reaches z = S[y + K_k] for y on H's major loop. H = x on [0, 10],
    # S(y) = y + 0.5 max(y - 5, 0), one creep operator r = 0, tau = 10 samples, weight 0.1.
    # Holding z = 6.6 until the creep settles: y = S^-1(6.6) = 9.1 / 1.5, x = y / 1.1 (H + K = 1.1 x),
    # K = 0.1 x, so the range is [S(K), S(10 + K)] where it is [S(0), S(10)] = [0, 12.5] without creep
    # (by hand; 2000 samples are 200 tau, so the creep has settled to round-off).
    m = pihyst.Model([0.0], [1.0], dz_thresholds=[0.0, 5.0], dz_weights=[1.0, 0.5], input_min=0.0,
                     input_max=10.0, creep_thresholds=[0.0], creep_time_constants=[TAU], creep_weights=[0.1])
    c = pihyst.Compensator(m, method="classical", sample_period=T)  # one play: no singularity-free loop
    assert c.reachable_range == pytest.approx((0.0, 12.5), abs=1e-12)
    for _ in range(2000):
        x, _, flags = c.step(6.6)
    assert flags == pihyst.STEP_OK
    k = 0.1 * (9.1 / 1.5) / 1.1
    assert x == pytest.approx(9.1 / 1.5 / 1.1, abs=1e-9)
    s = lambda y: y + 0.5 * max(y - 5.0, 0.0)
    assert c.reachable_range_now == pytest.approx((s(k), s(10.0 + k)), abs=1e-9)
    assert c.reachable_range == pytest.approx((0.0, 12.5), abs=1e-12)  # the major loop's, unchanged
    _, _, flags = c.step(s(10.0 + k) + 0.01)
    assert flags & pihyst.STEP_UNREACHABLE
    plain = pihyst.Compensator(pihyst.Model([0.0], [1.0], dz_thresholds=[0.0, 5.0], dz_weights=[1.0, 0.5],
                                            input_min=0.0, input_max=10.0), method="classical")
    plain.step(6.6)
    assert plain.reachable_range_now == plain.reachable_range



def test_creep_from_holds_holds_a_step_on_the_creep_plant(root):
    # math.md §8.6, with studies/creep_step_diagnosis.py's records and step (its functions): the
    # creep plant's records through the shipped feed-forward (a 2 um staircase held 2 s per
    # level, then triangles), identified with 48 plays and the creep from the holds; a 0 -> 10 um
    # step held 10 s through the compensator. The creep issue's targets: the drift (the error's
    # mean over the last 10 ms minus that of 10..20 ms after the step) at least 10x smaller than
    # without creep compensation, measured here on the same plant and seed, and the hold rms
    # from 10 ms on within 1.2x the sensor floor sqrt(0.02^2 + 0.08^2 / 12) = 0.0306 um (the
    # plant's noise and resolution). Unpaced, the same seeds every run: deterministic.
    sys.path.insert(0, str(root / "studies"))
    import creep_step_diagnosis as diag

    creep_plant = diag.PLANTS["creep"]
    rec = diag.record(creep_plant, diag.record_trajectory())
    plain, _ = pihyst.identify(rec, plays=48, dead_zones=3, input_min=0, input_max=10)
    held, report = pihyst.identify(rec, plays=48, dead_zones=3, input_min=0, input_max=10, creep=48,
                                   creep_source="holds")
    assert report.creep_source == "holds"
    assert report.creep_holds == 15  # the staircase's 14 levels and the 0.5 s at the end
    uncompensated, _ = diag.hold(creep_plant, plain)
    compensated, _ = diag.hold(creep_plant, held)
    floor = np.sqrt(0.02 ** 2 + 0.08 ** 2 / 12)
    assert abs(uncompensated["drift"]) > 0.2  # the plant creeps ~3 % of the step from 10 ms to 10 s
    assert abs(compensated["drift"]) <= abs(uncompensated["drift"]) / 10
    assert compensated["rms"] <= 1.2 * floor
