"""identify --auto / pihyst.identify(structure="auto"): the same choice and numbers
from Python as from the tool, and on the creep plant's staircase-and-hold records a chosen
model that holds a compensated step within 1.2x the sensor floor."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest

import pihyst
from conftest import assert_same_numbers, cli_json, without_record_names

T = 1e-4


def ramps_and_holds(seed, legs=16):
    # random ramps over 0..10 V at 20 V/s with a 0.3 s hold after every fourth, 10 kHz
    rng = np.random.default_rng(seed)
    x = [0.0]
    for leg in range(legs):
        at, e = x[-1], rng.uniform(0, 10)
        n = int(abs(e - at) / 2e-3) + 1
        x += list(at + (e - at) * np.arange(1, n + 1) / n)
        if leg % 4 == 3:
            x += [x[-1]] * 3000
    return np.array(x)


def without_sources(report):
    # the candidates' failure reasons name the data ("identify (records[0], training part)" /
    # the tool's path)
    out = without_record_names(report)
    out["candidates"] = [dict(c, reason=re.sub(r"^identify \([^)]*\): ", "", c["reason"])) if "reason" in c else c
                         for c in out["candidates"]]
    return out


def test_auto_matches_the_cli(cli, tmp_path):
    x = ramps_and_holds(4)
    rec = pihyst.sim.Plant(seed=3).record(x)
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([rec["t"], rec["x"], rec["z"]]), delimiter=",", header="t,x,z", comments="",
               fmt="%.17g")
    back = np.genfromtxt(path, delimiter=",", names=True)  # the tool reads what was written
    ref = cli_json(cli, "identify", "--auto", "--data", path, "--out", tmp_path / "auto.toml")
    ref.pop("out")
    model, report = pihyst.identify({"t": back["t"], "x": back["x"], "z": back["z"]}, structure="auto")
    got = report.to_dict()
    for k in ("candidates", "chosen", "chosen_because", "validation"):
        assert k in ref and got[k] is not None, k
    assert_same_numbers(without_sources({k: got[k] for k in ref}), without_sources(ref))
    def body(toml):  # (the description names the data: the path, or records[0])
        return [line for line in toml.splitlines() if not line.startswith("description")]
    assert body(model.to_toml()) == body(pihyst.Model.from_toml(str(tmp_path / "auto.toml")).to_toml())
    # the report's structure is the model's
    chosen = report.candidates[report.chosen]
    assert len(model.thresholds) == chosen["plays"]
    assert model.has_creep == (chosen["creep"] > 0)


def test_auto_refuses_structure_options_and_bad_values():
    x = ramps_and_holds(4, legs=4)
    rec = pihyst.sim.Plant(seed=3).record(x)
    with pytest.raises(pihyst.Error, match="--auto chooses --plays itself"):
        pihyst.identify(rec, plays=12, structure="auto")
    with pytest.raises(pihyst.Error, match="structure: 'best' is not one of given, auto"):
        pihyst.identify(rec, structure="best")
    with pytest.raises(pihyst.Error, match=r"the records have 200 samples; holding out 4 blocks of 1/16 of each for "
                                           r"validation leaves 148 to fit and 52 to validate"):
        pihyst.identify({k: v[:200] for k, v in rec.items()}, structure="auto")


def test_auto_holds_a_step_on_the_creep_plant(root):
    # The target: on the creep plant's staircase-and-hold records (the ones
    # test_creep.py::test_creep_from_holds_holds_a_step_on_the_creep_plant identifies by hand
    # with --plays 48 --creep 48 --creep-source holds) the structure --auto chooses holds a
    # 0 -> 10 um step, 10 s, through the singularity-free compensator within 1.2x the sensor
    # floor sqrt(0.02^2 + 0.08^2 / 12) = 0.0306 um (rms from 10 ms after the step).
    # Unpaced, fixed seeds: deterministic.
    sys.path.insert(0, str(root / "studies"))
    import creep_step_diagnosis as diag

    creep_plant = diag.PLANTS["creep"]
    rec = diag.record(creep_plant, diag.record_trajectory())
    model, report = pihyst.identify(rec, input_min=0, input_max=10, structure="auto")
    chosen = report.candidates[report.chosen]
    assert chosen["creep"] > 0 and chosen["usable"], report.chosen_because
    floor = np.sqrt(0.02 ** 2 + 0.08 ** 2 / 12)
    held, _ = diag.hold(creep_plant, model)
    assert held["rms"] <= 1.2 * floor, (held, report.chosen_because)
    # the default --creep 12 on the same records is warned about (its compensated step holds off)
    _, plain = pihyst.identify(rec, input_min=0, input_max=10, creep=12)
    assert any("a compensated step may hold off" in w for w in plain.warnings), plain.warnings
