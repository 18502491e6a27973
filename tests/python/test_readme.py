"""The README's Python example runs as it stands (like Readme.ExampleTracksTheIllConditionedPlant
for the C++ one), and so does examples/python/01_identify_and_compensate.py."""

from __future__ import annotations

import re
import subprocess
import sys


def test_readme_python_example(root):
    text = (root / "README.md").read_text()
    m = re.search(r"<!-- readme-python-example:[^>]*-->\n```python\n(.*?)```", text, re.S)
    assert m, "README.md: no readme-python-example block"
    code = m.group(1)
    assert len(code.strip().splitlines()) <= 10
    p = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("max tracking error ")


def test_example_script_runs(root, tmp_path):
    out = tmp_path / "fig.png"
    p = subprocess.run([sys.executable, str(root / "examples" / "python" / "01_identify_and_compensate.py"), str(out)],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert out.stat().st_size > 10_000
    assert "preview" in p.stdout and "refused" in p.stdout


def test_records_as_recorded_example_runs(root, tmp_path):
    p = subprocess.run([sys.executable, str(root / "examples" / "python" / "02_records_as_recorded.py")],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr  # it checks the model beats a straight line 5x
    assert "(memory wiped)" in p.stdout and "(lowest reading)" in p.stdout


def test_feedback_with_ilc_example_runs(root, tmp_path):
    p = subprocess.run([sys.executable, str(root / "examples" / "python" / "03_feedback_with_ilc.py")],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr  # it checks the learnt error is below a third of feed-forward's
    assert "period 30" in p.stdout


def test_model_files_load_from_path_objects(root, tmp_path):
    import pihyst

    m = pihyst.Model.from_toml(root / "configs" / "models" / "tan2009-sec3d.toml")
    m.to_toml(tmp_path / "copy.toml")
    assert pihyst.Model.from_toml(tmp_path / "copy.toml").to_toml() == m.to_toml()


def test_own_loop_example_runs(root, tmp_path):
    p = subprocess.run([sys.executable, str(root / "examples" / "python" / "04_own_loop.py")],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr  # it checks the error is the D/A's quantisation alone
    assert "slew-limited" in p.stdout


def test_deformable_mirror_example_runs(root, tmp_path):
    p = subprocess.run([sys.executable, str(root / "examples" / "python" / "05_deformable_mirror.py"), "--frames", "150"],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr  # it checks the bank's error is below a quarter of none's
    assert "3368 actuators, 150 frames" in p.stdout and "open-loop hysteresis error" in p.stdout
