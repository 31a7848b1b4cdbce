#!/usr/bin/env bash
# Sourced by scripts/test.sh and .ci/run. The CLI links HDF5 built from its bundled source
# (feature `hdf5-static`), which needs cmake >= 3.26; Debian 12's cmake (3.25) is too old and
# a fresh machine may have none. If no recent cmake is on PATH, this installs the one from
# PyPI (`pip install cmake`) and points the `cmake` crate at it through $CMAKE.

cmake_ok() {
  "$1" --version 2>/dev/null | head -n1 | python3 -c '
import re, sys
m = re.search(r"(\d+)\.(\d+)", sys.stdin.read())
sys.exit(0 if m and (int(m[1]), int(m[2])) >= (3, 26) else 1)'
}

if [ -n "${CMAKE:-}" ] && cmake_ok "$CMAKE"; then
  :
elif command -v cmake >/dev/null 2>&1 && cmake_ok cmake; then
  CMAKE="$(command -v cmake)"
else
  pip_cmake() { python3 -c 'import cmake, os; print(os.path.join(cmake.CMAKE_BIN_DIR, "cmake"))' 2>/dev/null; }
  if ! { p="$(pip_cmake)" && cmake_ok "$p"; }; then
    echo "== installing cmake >= 3.26 from PyPI (needed to build the bundled HDF5)"
    python3 -m pip install --quiet --disable-pip-version-check "cmake>=3.26"
    p="$(pip_cmake)"
  fi
  CMAKE="$p"
fi
export CMAKE
echo "cmake: $CMAKE ($("$CMAKE" --version | head -n1))"
