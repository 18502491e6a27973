"""Fixtures of the Python package's tests (docs/python.md, docs/testing.md).

The package must be installed in the interpreter running pytest (scripts/setup.sh
installs it into .venv); the agreement tests also run the pihyst tool, from
$PIHYST_CLI or build/apps/pihyst (scripts/test.sh builds it first).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SEC3D = ROOT / "configs" / "models" / "tan2009-sec3d.toml"


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def cli() -> Path:
    path = Path(os.environ.get("PIHYST_CLI", ROOT / "build" / "apps" / "pihyst")).resolve()
    if not path.is_file():
        pytest.fail(f"the pihyst tool is not built at {path} (scripts/build.sh, or set PIHYST_CLI)")
    return path


def run_cli(cli: Path, *args: str, cwd: Path | None = None, expect: int = 0) -> subprocess.CompletedProcess:
    p = subprocess.run([str(cli), *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert p.returncode == expect, f"pihyst {' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr}"
    return p


def cli_json(cli: Path, *args: str, cwd: Path | None = None) -> dict:
    return json.loads(run_cli(cli, *args, cwd=cwd).stdout)


# Python and the tool call the same C++ functions; 1e-12 (relative to the value, and
# absolute for values near 0) allows for nothing but a different compilation of the same
# operations (the module is position-independent code).
TOL = 1e-12


def assert_same_numbers(py, ref, path: str = "") -> None:
    """Every number of `ref` (the tool's JSON) equals `py`'s to TOL; other values exactly."""
    if isinstance(ref, dict):
        for k, v in ref.items():
            assert k in py, f"{path}.{k} missing"
            assert_same_numbers(py[k], v, f"{path}.{k}")
    elif isinstance(ref, list):
        assert len(py) == len(ref), f"{path}: {len(py)} != {len(ref)} elements"
        for i, (a, b) in enumerate(zip(py, ref)):
            assert_same_numbers(a, b, f"{path}[{i}]")
    elif isinstance(ref, bool) or ref is None or isinstance(ref, str):
        assert py == ref, f"{path}: {py!r} != {ref!r}"
    else:
        assert math.isclose(float(py), float(ref), rel_tol=TOL, abs_tol=TOL), f"{path}: {py!r} != {ref!r}"


def without_record_names(report: dict) -> dict:
    """A fit report with the records' names left out of record_starts (the tool names a
    record by its path, Python by records[i]): for comparing the two."""
    out = dict(report)
    if "record_starts" in out:
        out["record_starts"] = [{k: v for k, v in s.items() if k != "record"} for s in out["record_starts"]]
    if "warnings" in out:  # "<record>: ..." names the record too
        out["warnings"] = [w.split(": ", 1)[1] if w.startswith(("records[", "/")) else w for w in out["warnings"]]
    return out
