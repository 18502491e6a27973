"""The Python module and the pihyst tool give the same numbers (to 1e-12): the paper's
reproductions (README / docs/numbers.md), plan, simulate, info and identify."""

from __future__ import annotations

import numpy as np
import pytest

import pihyst
from conftest import SEC3D, assert_same_numbers, cli_json, without_record_names

TRIANGLE = SEC3D.parents[1] / "trajectories" / "triangle-0-10V.csv"


def read_csv(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.ascontiguousarray(data[name], dtype=float) for name in data.dtype.names}


def without_curves(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("curves", "model", "models")}


@pytest.mark.parametrize("figure", ["eq9", "fig5", "fig11"])
def test_repro_matches_the_cli(cli, figure):
    ref = cli_json(cli, "repro", figure)
    py = getattr(pihyst.repro, figure)()
    assert_same_numbers(without_curves(py), ref)
    assert set(without_curves(py)) == set(ref)


@pytest.mark.parametrize("seed", [1, 7])
def test_repro_nonperiodic_matches_the_cli(cli, seed):
    ref = cli_json(cli, "repro", "nonperiodic", "--seed", str(seed))
    py = pihyst.repro.nonperiodic(seed)
    assert_same_numbers(without_curves(py), ref)


def test_repro_table2_matches_the_cli(cli, tmp_path):
    ref = cli_json(cli, "repro", "table2", "--seed", "1", "--write-model", tmp_path / "t2.toml")
    py = pihyst.repro.table2(1)
    assert_same_numbers(without_curves(py), ref)
    assert py["model"].to_toml() == (tmp_path / "t2.toml").read_text()


def test_repro_feedback_matches_the_cli(cli):
    ref = cli_json(cli, "repro", "feedback", "--seed", "1")
    py = pihyst.repro.feedback(1)
    assert_same_numbers(without_curves(py), ref)
    assert isinstance(py["model"], pihyst.Model)


def test_repro_xy_matches_the_cli(cli):
    ref = cli_json(cli, "repro", "xy", "--seed", "2")
    py = pihyst.repro.xy(2)
    assert_same_numbers(without_curves(py), ref)
    assert [m.name for m in py["models"]] == ["xy-identified-x", "xy-identified-y"]


def test_repro_curves_match_the_cli_csv(cli, tmp_path):
    cli_json(cli, "repro", "fig11", "--csv", tmp_path / "fig11.csv")
    ref = read_csv(tmp_path / "fig11.csv")
    py = pihyst.repro.fig11()["curves"]
    for name, column in ref.items():
        np.testing.assert_allclose(py[name], column, rtol=0, atol=1e-12)


def loop_trajectory(cli, tmp_path):
    """The README's 'plan for the plant's own major loop': z of the model on the triangle."""
    cli_json(cli, "simulate", "--model", SEC3D, "--input", TRIANGLE, "--out", tmp_path / "loop.csv")
    loop = read_csv(tmp_path / "loop.csv")
    traj = tmp_path / "traj.csv"
    np.savetxt(traj, np.column_stack([loop["t"], loop["z"]]), delimiter=",", header="t,z", comments="", fmt="%.17g")
    return loop, traj


def test_simulate_matches_the_cli(cli, tmp_path):
    loop, _ = loop_trajectory(cli, tmp_path)
    z = pihyst.Model.from_toml(str(SEC3D)).simulate(loop["x"], loop["t"])
    np.testing.assert_allclose(z, loop["z"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["singularity-free", "preview"])
def test_plan_matches_the_cli(cli, tmp_path, method):
    _, traj = loop_trajectory(cli, tmp_path)
    ref = cli_json(cli, "plan", "--model", SEC3D, "--trajectory", traj, "--method", method, "--out", tmp_path / "p.csv")
    out = read_csv(tmp_path / "p.csv")
    plan = pihyst.Compensator(pihyst.Model.from_toml(str(SEC3D)), method).plan(out["z_desired"])
    x, z_model, flags = plan
    np.testing.assert_allclose(x, out["x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(z_model, out["z_model"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(plan.error, out["error"], rtol=0, atol=1e-12)
    assert flags.dtype == np.uint32 and len(flags) == ref["samples"]
    assert plan.samples == ref["samples"] and plan.method == ref["method"]
    assert plan.clamped_samples == ref["clamped_samples"] == np.count_nonzero(flags)
    assert_same_numbers({"rms_error": plan.rms_error, "max_error": plan.max_error}, {k: ref[k] for k in ("rms_error", "max_error")})
    if method == "preview":
        assert plan.preview == {k: ref[k] for k in plan.preview}


def test_info_matches_conditioning(cli):
    for model in sorted(SEC3D.parent.glob("*.toml")):
        ref = cli_json(cli, "info", "--model", model)
        del ref["model"]
        py = pihyst.Model.from_toml(str(model)).conditioning()
        assert_same_numbers(py, ref)
        assert set(py) == set(ref)


def test_identify_matches_the_cli(cli, tmp_path):
    # a record of the Section III-D plant (its model stands in for the actuator)
    loop, _ = loop_trajectory(cli, tmp_path)
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.column_stack([loop["t"], loop["x"], loop["z"]]), delimiter=",", header="t,x,z", comments="",
               fmt="%.17g")
    args = dict(thresholds=[0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5],
                dz_thresholds=[0, 3.88304, 5.72264], dead_zone_weight=0.48538)
    ref = cli_json(cli, "identify", "--data", rec, "--thresholds", *map(str, args["thresholds"]),
                   "--dz-thresholds", *map(str, args["dz_thresholds"]), "--dead-zone-weight", "0.48538",
                   "--out", tmp_path / "fit.toml")
    data = read_csv(rec)
    model, report = pihyst.identify(data, **args)
    for key in ("out",):
        ref.pop(key)
    got = report.to_dict()
    assert_same_numbers(without_record_names({k: got[k] for k in ref}), without_record_names(ref))
    # the model file: the same numbers (the description names the data differently)
    ref_model = pihyst.Model.from_toml(str(tmp_path / "fit.toml"))
    for field in ("thresholds", "weights", "dz_thresholds", "dz_weights"):
        np.testing.assert_allclose(getattr(model, field), getattr(ref_model, field), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method,extra", [("constrained", ["--constraints", "kuhnen"]), ("output-error", [])])
def test_identify_methods_match_the_cli(cli, tmp_path, method, extra):
    loop, _ = loop_trajectory(cli, tmp_path)
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.column_stack([loop["t"], loop["x"], loop["z"]]), delimiter=",", header="t,x,z", comments="",
               fmt="%.17g")
    ref = cli_json(cli, "identify", "--data", rec, "--plays", "6", "--dead-zones", "2", "--method", method, *extra,
                   "--max-evaluations", "200", "--out", tmp_path / "fit.toml")
    kw = {"constraints": "kuhnen"} if extra else {}
    _, report = pihyst.identify(read_csv(rec), plays=6, dead_zones=2, method=method, max_evaluations=200, **kw)
    ref.pop("out")
    got = report.to_dict()
    assert_same_numbers(without_record_names({k: got[k] for k in ref}), without_record_names(ref))
