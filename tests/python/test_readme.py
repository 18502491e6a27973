"""The README's Python example runs as it stands (like Readme.ExampleTracksTheIllConditionedPlant
for the C++ one), and so does examples/python/identify_and_compensate.py."""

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
    p = subprocess.run([sys.executable, str(root / "examples" / "python" / "identify_and_compensate.py"), str(out)],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert out.stat().st_size > 10_000
    assert "preview" in p.stdout and "refused" in p.stdout
