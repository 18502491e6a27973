"""The package as installed: stubs and py.typed, docstrings on every public function, and
the wheel (`pip wheel .`) importing in a fresh virtual environment, away from the build tree."""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

import pihyst
import pihyst.plot
import pihyst.repro
import pihyst.sim

PUBLIC = {
    pihyst: ["Model", "Compensator", "Plan", "FitReport", "Error", "identify"],
    pihyst.sim: ["Plant", "Run", "Track"],
    pihyst.repro: ["eq9", "fig5", "fig11", "nonperiodic", "table2", "feedback"],
    pihyst.plot: ["loops", "tracking"],
}


def test_stubs_and_py_typed_are_installed():
    pkg = Path(pihyst.__file__).parent
    assert (pkg / "py.typed").is_file()
    stub = (pkg / "_pihyst.pyi").read_text()
    for name in ("class Model", "class Compensator", "def plan(", "def simulate(", "def conditioning(", "class Plan"):
        assert name in stub, name


def test_stub_matches_the_module():
    # the stub parses, and names what the module has (nanobind's stubgen wrote it at build time)
    import ast

    from pihyst import _pihyst

    tree = ast.parse((Path(pihyst.__file__).parent / "_pihyst.pyi").read_text())
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    for name in ("Model", "Compensator", "Plan"):
        members = {n.name for n in classes[name].body if isinstance(n, ast.FunctionDef)}
        public = {a for a in dir(getattr(_pihyst, name)) if not a.startswith("_")}
        assert public <= members, f"{name}: {public - members} missing from the stub"
    simulate = next(n for n in classes["Model"].body if isinstance(n, ast.FunctionDef) and n.name == "simulate")
    assert "NDArray" in ast.unparse(simulate.returns)  # arrays are typed as arrays


def test_every_public_function_has_a_docstring():
    for module, names in PUBLIC.items():
        assert module.__doc__, module.__name__
        for name in names:
            obj = getattr(module, name)
            assert obj.__doc__ and obj.__doc__.strip(), f"{module.__name__}.{name}"
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_") or not callable(member) and not isinstance(member, property):
                        continue
                    assert getattr(member, "__doc__", None), f"{module.__name__}.{name}.{attr}"


def test_plotting_does_not_import_matplotlib_until_called():
    code = "import pihyst, pihyst.plot, sys; assert 'matplotlib' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_error_is_a_value_error_with_fields():
    assert issubclass(pihyst.Error, ValueError)
    e = pihyst.Error("message")
    assert (e.field, e.index, e.value) == (None, None, None)


@pytest.mark.skipif(os.environ.get("PIHYST_SKIP_WHEEL") == "1", reason="PIHYST_SKIP_WHEEL=1")
def test_wheel_imports_in_a_fresh_venv(root, tmp_path):
    # the build tools of the running interpreter (no build isolation: build-python/ is reused)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "--disable-pip-version-check", "-w", str(wheels), str(root)], check=True)
    (wheel,) = wheels.glob("pihyst-*.whl")
    env_dir = tmp_path / "venv"
    # system site packages for numpy only; pihyst comes from the wheel
    venv.EnvBuilder(system_site_packages=True, with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--disable-pip-version-check",
                    str(wheel)], check=True)
    code = (
        "import numpy as np, pihyst, os;"
        "assert os.path.realpath(pihyst.__file__).startswith(os.path.realpath(os.environ['VENV']));"
        "m = pihyst.Model([0, 1, 2], [1.0, 0.5, 0.25]);"
        "z = m.simulate(np.linspace(0, 10, 101));"
        "x, zm, f = pihyst.Compensator(m).plan(z);"
        "assert abs(x[-1] - 10) < 1e-9;"
        "print('ok', pihyst.__file__)"
    )
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_LIBRARY_PATH")}
    clean["VENV"] = str(env_dir)
    out = subprocess.run([str(py), "-c", code], cwd=tmp_path, env=clean, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")
