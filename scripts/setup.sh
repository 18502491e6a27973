#!/usr/bin/env bash
# Installs what pihyst needs to build, test and plot: the Debian 12 packages below
# (skips what is already there; apt-get as root, or through sudo) and a virtual
# environment .venv (Debian's python3 with its numpy/matplotlib/pytest visible, plus LCM's
# Python package from PyPI, which decodes ffctl's LCM logs, and the Python package pihyst
# built from this checkout: docs/python.md).
#
# `scripts/setup.sh main` installs only what the main job needs (scripts/main.sh: ffctl, its
# LCM types and the plot): a compiler, CMake, ffctl's libraries, LCM, and .venv with LCM's
# Python package; no test, cross or identification tool chain, no pihyst Python package.
set -euo pipefail
cd "$(dirname "$0")/.."
MODE=${1:-all}
case "$MODE" in
  all | main) ;;
  *) echo "setup: usage: scripts/setup.sh [main]" >&2; exit 2 ;;
esac

# What the main job needs (ffctl, lcm-gen's Python types, the plot).
MAIN_PACKAGES=(
  g++ cmake ninja-build pkg-config
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
  liblcm-dev liblcm-bin libglib2.0-dev
  python3 python3-numpy python3-matplotlib python3-venv
)
# Everything: the tests, the benchmarks, the identification (Eigen, NLopt), the Python
# package, the sanitizers, the cross builds and qemu; libiio (the IIO backend, optional:
# ffctl builds without it) with its tools (iio_info) and iiod; comedilib (the Comedi backend).
PACKAGES=(
  g++ cmake ninja-build pkg-config
  libgtest-dev libgmock-dev libbenchmark-dev valgrind
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
  liblcm-dev liblcm-bin libglib2.0-dev
  python3 python3-numpy python3-matplotlib python3-venv python3-pytest python3-dev
  iproute2 util-linux rt-tests
  libiio-dev libiio-utils iiod libcomedi-dev
  libeigen3-dev libnlopt-cxx-dev
  gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib g++-aarch64-linux-gnu qemu-user clang libclang-rt-14-dev
)
LCM_PY_VERSION=1.5.3
# The Python package's build tools (PyPI), pinned: pihyst is built without build
# isolation, so a rebuild reuses build-python/ (incremental, ccache).
NANOBIND_VERSION=3.1.0
SCIKIT_BUILD_CORE_VERSION=1.2.0

if [ "$MODE" = main ]; then PACKAGES=("${MAIN_PACKAGES[@]}"); fi
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  if [ "$(id -u)" -eq 0 ]; then
    SUDO=()
  elif command -v sudo >/dev/null 2>&1; then
    SUDO=(sudo)
  else
    echo "setup: need root (or sudo) to apt-get install: ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${SUDO[@]}" apt-get update -q
  "${SUDO[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# .venv: Debian's interpreter (its python3-numpy/matplotlib stay visible) + lcm.
VENV=${PIHYST_VENV:-.venv}
if ! "$VENV/bin/python" -c "import lcm, matplotlib, numpy" >/dev/null 2>&1; then
  echo "setup: creating $VENV with LCM's Python package $LCM_PY_VERSION" >&2
  /usr/bin/python3 -m venv --system-site-packages "$VENV"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check "lcm==$LCM_PY_VERSION"
  "$VENV/bin/python" -c "import lcm, matplotlib, numpy"
fi

[ "$MODE" = main ] && exit 0

# pihyst's Python package into the venv (pip install .: pyproject.toml, python/).
if ! "$VENV/bin/python" -c "import nanobind, scikit_build_core" >/dev/null 2>&1 ||
   [ "$("$VENV/bin/python" -c "import nanobind; print(nanobind.__version__)")" != "$NANOBIND_VERSION" ]; then
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check "nanobind==$NANOBIND_VERSION" \
    "scikit-build-core==$SCIKIT_BUILD_CORE_VERSION"
fi
# Rebuilt only when what it is built from changed (a hash of those files, kept in the venv):
# main.sh and test.sh run this script every time.
STAMP="$VENV/.pihyst-source-sha1"
source_hash=$(find pyproject.toml CMakeLists.txt cmake include src python -type f -not -name '*.pyc' -print0 |
  LC_ALL=C sort -z | xargs -0 sha1sum | sha1sum | cut -d' ' -f1)
if [ "$(cat "$STAMP" 2>/dev/null)" != "$source_hash" ] || ! "$VENV/bin/python" -c "import pihyst" >/dev/null 2>&1; then
  echo "setup: building and installing the Python package pihyst into $VENV" >&2
  export CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-$(nproc)}
  if command -v ccache >/dev/null 2>&1; then export CMAKE_CXX_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER:-ccache}; fi
  rm -f "$STAMP"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation .
  "$VENV/bin/python" -c "import pihyst"
  echo "$source_hash" > "$STAMP"
fi
