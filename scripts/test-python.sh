#!/usr/bin/env bash
# Python stage: installs the package into a fresh virtual environment (.venv-ci) with the
# README's command, `pip install .`, plus the test, plot, h5 and sweep extras, then runs pytest on
# tests/python (settings in pyproject.toml: warnings are errors, strict markers and xfail).
#
# PYTHON picks the interpreter (default python3). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
VENV=.venv-ci

echo "== Python: fresh venv, pip install .[test,plot,h5,sweep]"
rm -rf "$VENV"
"$PY" -m venv "$VENV"
start=$(date +%s)
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check ".[test,plot,h5,sweep]"
echo "   installed in $(( $(date +%s) - start )) s"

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
exit "$rc"
