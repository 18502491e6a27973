"""Creep through Python (math.md §8): the closed form of a held step, the sample period from
t or given, the tool's numbers for simulate, plan and identify --creep, the TOML round trip."""

from __future__ import annotations

import numpy as np
import pytest

import pihyst
from conftest import assert_same_numbers, cli_json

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
    np.testing.assert_array_equal(pihyst.Compensator(m, sample_period=0.5).plan(z, t).x, plan.x)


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
    plan = pihyst.Compensator(back, sample_period=0.123).plan(np.ascontiguousarray(out["z_desired"]), t)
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
    assert_same_numbers({k: got[k] for k in ref}, ref)
    assert model.has_creep and report.creep_weight_form == "per-tau"
