"""Examples.DeformableMirrorVersionsAgree: the deformable-mirror example's three versions
(examples/cpp, examples/c through the C API, examples/python through pihyst.Bank) draw the
same models and strokes and print the same open-loop error numbers.

usage: mirror_versions_agree.py CPP_PROGRAM C_PROGRAM PYTHON_SCRIPT

Each runs 300 frames (--frames: the full 2,000 are the Examples.05_* tests' run). The
tolerance, 1e-9 relative: the versions differ in round-off only (the C version's forward
model sums its plays serially, the C++ one pairwise; numpy's sin and sums are not libm's
and serial loops), a few ulps in every sample, against numbers printed to 10 digits."""

import re
import subprocess
import sys

FRAMES = "300"
LINE = re.compile(r"open-loop hysteresis error \(um\): with the bank rms (\S+) max (\S+); without rms (\S+) max (\S+)")


def errors(cmd):
    p = subprocess.run(cmd + ["--frames", FRAMES], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stdout}{p.stderr}")
    m = LINE.search(p.stdout)
    if not m:
        sys.exit(f"{' '.join(cmd)}: no error line in\n{p.stdout}")
    print(p.stdout.strip().splitlines()[0], "->", m.group(0))
    return [float(v) for v in m.groups()]


def main() -> int:
    cpp, c, py = sys.argv[1:4]
    runs = {"C++": errors([cpp]), "C": errors([c]), "Python": errors([sys.executable, py])}
    ref = runs["C++"]
    names = ["rms with the bank", "max with the bank", "rms without", "max without"]
    bad = 0
    for who, vals in runs.items():
        for name, a, b in zip(names, vals, ref):
            if abs(a - b) > 1e-9 * abs(b):
                print(f"{who}: {name} {a!r}, C++ {b!r} (relative {abs(a - b) / abs(b):.1e} > 1e-9)")
                bad += 1
    print("the three versions agree" if not bad else f"{bad} numbers differ")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
