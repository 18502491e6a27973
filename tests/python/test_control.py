"""pihyst.control (the loop's PID, notch and ILC one by one) and pihyst.sim.Plant.run_loop
(the real loop on the simulated plant with feedback and learning). The references are
computed here from the blocks' equations (docs/feedback.md), or are the numbers of
`pihyst repro feedback` (the same runs through the pihyst tool's code)."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

import pihyst
from pihyst import control

TRACKING = pihyst.sim.TRACE_FLAGS["tracking"]


def test_pid_follows_its_difference_equations():
    # docs/feedback.md: P = kp (b r - y); D_k = Tf/(Tf+T) D_(k-1) - kd/(Tf+T) (y_k - y_(k-1));
    # I_(k+1) = I_k + ki T e_k (no limits, so no back-calculation)
    T, kp, ki, kd, b, tf = 1e-4, 0.3, 200.0, 1e-4, 0.7, 2e-4
    pid = control.Pid(T, kp=kp, ki=ki, kd=kd, setpoint_weight=b, derivative_filter_s=tf)
    rng = np.random.default_rng(3)
    r = rng.uniform(-1, 1, 200)
    y = rng.uniform(-1, 1, 200)
    i_term, d_term, y_prev = 0.0, 0.0, None
    for k in range(200):
        if y_prev is not None:
            d_term = tf / (tf + T) * d_term - kd / (tf + T) * (y[k] - y_prev)
        u = kp * (b * r[k] - y[k]) + i_term + d_term
        assert pid.step(r[k], y[k]) == pytest.approx(u, rel=1e-12, abs=1e-14)
        i_term += ki * T * (r[k] - y[k])
        y_prev = y[k]


def test_notch_is_the_documented_biquad():
    fs, f0, depth, width = 10000.0, 1000.0, 20.0, 500.0
    n = control.Notch(f0, depth, width, fs)
    c = n.coefficients
    # the gain at f0 from the coefficients: |H(e^jw0)| = 10^(-depth/20) (pre-warped design)
    z = np.exp(-1j * 2 * np.pi * f0 / fs)
    h = (c["b0"] + c["b1"] * z + c["b2"] * z * z) / (1 + c["a1"] * z + c["a2"] * z * z)
    assert abs(h) == pytest.approx(10 ** (-depth / 20), rel=1e-9)
    # DC gain 1, and the filter runs its difference equation (direct form, from rest)
    assert (c["b0"] + c["b1"] + c["b2"]) / (1 + c["a1"] + c["a2"]) == pytest.approx(1.0, rel=1e-12)
    x = np.random.default_rng(1).normal(size=50)
    out, y1, y2, x1, x2 = [], 0.0, 0.0, 0.0, 0.0
    for v in x:
        yv = c["b0"] * v + c["b1"] * x1 + c["b2"] * x2 - c["a1"] * y1 - c["a2"] * y2
        out.append(yv)
        x2, x1, y2, y1 = x1, v, y1, yv
    assert [n.step(v) for v in x] == pytest.approx(out, rel=1e-10, abs=1e-12)


def test_ilc_p_type_learns_one_period_later():
    # Q = identity (q_taps 1), L = identity, lead 0: u_(j+1)[k] = u_j[k] + gain e_j[k]
    P, gain = 8, 0.4
    ilc = control.Ilc(10000.0, period_samples=P, gain=gain, lead_samples=0, q_taps=1)
    e = np.arange(1, P + 1, dtype=float)
    for k in range(P):
        assert ilc.correction(k) == 0.0
        ilc.learn(k, e[k])
    assert ilc.iterations == 1
    for k in range(P):
        assert ilc.correction(P + k) == pytest.approx(gain * e[k], rel=1e-15)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: control.Pid(kp=-1.0), "pid.kp"),
        (lambda: control.Pid(kq=1.0), "pid.kq"),
        (lambda: control.Pid(0.0, kp=1.0), "pid.sample_period_s"),
        (lambda: control.Notch(6000.0, 20.0, 500.0, 10000.0), "notch.frequency_hz"),
        (lambda: control.Ilc(period_samples=0), "ilc.period_samples"),
        (lambda: control.Ilc(period_samples=100, gain=3.0), "ilc.gain"),
        (lambda: control.Ilc(period_samples=100, q_taps=-1), "ilc.q_taps"),
    ],
)
def test_blocks_refuse_bad_settings_by_field(make, field):
    with pytest.raises(pihyst.Error) as e:
        make()
    assert e.value.field == field, str(e.value)


def window_true_rms(run, start, stop):
    sel = (run.index >= start) & (run.index < stop) & ((run.flags & TRACKING) != 0)
    return math.sqrt(float(np.mean((run.true_um[sel] - run.desired_um[sel]) ** 2)))


@pytest.fixture(scope="module")
def feedback():
    return pihyst.repro.feedback(seed=2)


def row(study, motion, config, periods=None):
    return next(r for r in study["rows"] if r["motion"] == motion and r["config"] == config and r.get("ilc_periods") == periods)


def ff_pid(ki):
    # docs/feedback.md's controller: kp = ki / 15000, a notch on the 1 kHz resonance
    return {
        "mode": "both",
        "inject": "displacement",
        "sensor_delay_samples": 1,
        "pid": {"ki": ki, "kp": ki / 15000.0, "derivative_filter_s": 1e-4, "output_min": -3.0, "output_max": 3.0,
                "back_calculation": 1000.0},
        "notch": {"frequencies_hz": [1000.0], "depths_db": [20.0], "widths_hz": [500.0]},
    }


def raster(study):
    lo, hi = study["z_range_um"]
    mid = 0.5 * (lo + hi)
    return {"kind": "triangle", "frequency_hz": 20.0, "z_min_um": mid - 6.0, "z_max_um": mid + 6.0, "turnaround": 0.8}


def test_run_loop_gives_repro_feedbacks_rows(feedback):
    # The same plant, model, controller and motion as the study's rows: the same numbers.
    plant = pihyst.repro.feedback_plant(seed=2)
    P = 500  # 20 Hz at 10 kHz
    for config, control_settings in (("ff", None), ("ff+pid", ff_pid(1000.0))):
        run = plant.run_loop(feedback["model"], raster(feedback), 11 / 20, control=control_settings)
        expected = row(feedback, "raster-20hz", config)["rms_true_um"]
        assert window_true_rms(run, P, 11 * P) == pytest.approx(expected, rel=1e-12), config
        assert run.stats["samples"] >= 5500  # and the stop ramp


def test_run_loop_with_learning_gives_repro_feedbacks_ilc_rows(feedback):
    plant = pihyst.repro.feedback_plant(seed=2)
    P = 500
    settings = ff_pid(100.0)
    settings["ilc"] = {"enabled": True, "period_samples": P, "gain": 0.3, "lead_samples": 1, "q_taps": 63,
                       "q_cutoff_hz": 500.0}
    run = plant.run_loop(feedback["model"], raster(feedback), 31 * P / 10000.0, control=settings)
    for n in (10, 30):
        expected = row(feedback, "raster-20hz", "ff+pid+ilc", n)["rms_true_um"]
        # the study runs to its longest count (100 periods); the first 31 are the same samples
        assert window_true_rms(run, n * P, (n + 1) * P) == pytest.approx(expected, rel=1e-12), n
    assert run.stats["control"]["ilc_iterations"] >= 30


def test_repro_feedback_json_is_the_tools(feedback, cli):
    out = subprocess.run([str(cli), "repro", "feedback", "--seed", "2"], capture_output=True, text=True, check=True)
    tool = json.loads(out.stdout)
    assert tool["z_range_um"] == feedback["z_range_um"]
    assert [r["rms_true_um"] for r in tool["rows"]] == [r["rms_true_um"] for r in feedback["rows"]]


@pytest.mark.parametrize(
    "trajectory, settings, field",
    [
        ({"kind": "spiral"}, None, "trajectory.kind"),
        ({"kind": "triangle", "levels_um": [1.0]}, None, "trajectory.levels_um"),
        ({"kind": "triangle", "frequency_hz": -1.0}, None, "trajectory.frequency_hz"),
        ({"kind": "triangle"}, {"mode": "sideways"}, "control.mode"),
        ({"kind": "triangle"}, {"pid": {"kp": float("nan")}}, "control.pid.kp"),
        ({"kind": "triangle"}, {"ilc": {"enabled": True, "period_samples": 999}}, "ilc.period_samples"),
        ({"kind": "triangle"}, {"notch": {"frequencies_hz": [1000.0]}}, "control.notch.depths_db"),
        ({"kind": "triangle"}, {"gain": 1.0}, "control.gain"),
    ],
)
def test_run_loop_refuses_bad_settings_by_key(trajectory, settings, field):
    plant = pihyst.sim.Plant()
    model = pihyst.Model([0.0, 2.0], [1.0, 0.5])
    with pytest.raises(pihyst.Error) as e:
        plant.run_loop(model, trajectory, 0.1, control=settings)
    assert (e.value.field or "").startswith(field), f"{e.value} (field {e.value.field})"
