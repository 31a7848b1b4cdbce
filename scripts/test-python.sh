#!/usr/bin/env bash
# Python stage: builds the wheel once (`maturin build --release`, as a user who makes wheels
# would), installs that wheel into a fresh virtual environment (.venv-ci) with the test, plot,
# h5, sweep and xarray extras, without building anything (`--only-binary=:all:`) and without
# cargo or cmake on the PATH, then runs pytest on tests/python against that install (settings
# in pyproject.toml: warnings are errors, strict markers and xfail), and builds the Python API
# reference from the installed package's docstrings with pdoc (target/pydoc, warnings are
# errors).
#
# PYTHON picks the interpreter (default python3). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
VENV=.venv-ci
BUILD_VENV=.venv-build
WHEELS=${SANDSTIR_WHEEL_DIR:-target/wheels-ci}

echo "== Python: build the wheel (maturin build --release)"
start=$(date +%s)
if [ ! -x "$BUILD_VENV/bin/maturin" ]; then
  rm -rf "$BUILD_VENV"
  "$PY" -m venv "$BUILD_VENV"
  "$BUILD_VENV/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.9.4,<2"
fi
rm -rf "$WHEELS"
"$BUILD_VENV/bin/maturin" build --release --quiet --out "$WHEELS" --interpreter "$PY"
wheel=$(ls "$WHEELS"/sandstir-*.whl)
echo "   $(basename "$wheel") built in $(( $(date +%s) - start )) s"

echo "== Python: fresh venv, pip install the wheel [test,plot,h5,sweep,xarray,docs], no toolchain"
rm -rf "$VENV"
"$PY" -m venv "$VENV"
start=$(date +%s)
# Only the venv and the system's basic tools on the PATH: no cargo, rustc or cmake, and pip may
# not build anything from source.
env PATH="$PWD/$VENV/bin:/usr/bin:/bin" "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
  --only-binary=:all: "$wheel[test,plot,h5,sweep,xarray,docs]"
echo "   installed in $(( $(date +%s) - start )) s"
# The extension carries HDF5 inside (linked statically): it needs no libhdf5 at run time.
so=$(ls "$VENV"/lib/python*/site-packages/sandstir/_core*.so)
if ldd "$so" | grep -qi hdf5; then
  echo "the wheel's extension links a shared libhdf5:" >&2
  ldd "$so" >&2
  exit 1
fi

echo "== Python: pytest tests/python"
# Run from outside the source tree, so that `import sandstir` finds the installed package
# and not python/sandstir (which lacks the compiled extension unless `maturin develop` ran).
root=$PWD
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
set +e
MPLBACKEND=Agg "$root/$VENV/bin/python" -m pytest -c "$root/pyproject.toml" --rootdir "$root" "$root/tests/python" "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  # pytest collected nothing: fine only if there is nothing to collect.
  if compgen -G "$root/tests/python/test_*.py" >/dev/null; then
    echo "pytest collected no test, but tests/python has test files" >&2
    exit 1
  fi
  echo "no Python tests"
  exit 0
fi
if [ "$rc" -ne 0 ]; then
  exit "$rc"
fi
echo "== Python: API reference (pdoc) -> target/pydoc"
rm -rf "$root/target/pydoc"
"$root/$VENV/bin/python" -W error -m pdoc sandstir sandstir.plot sandstir.stats sandstir.sweeps \
  sandstir.exceptions -o "$root/target/pydoc"
echo "   $(find "$root/target/pydoc" -name '*.html' | wc -l) pages"
