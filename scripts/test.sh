#!/usr/bin/env bash
# The whole test suite, as CI runs it. Statistical tests are compiled with optimisation
# ([profile.test] opt-level = 3 in Cargo.toml), so plain `cargo test` is fast enough.
set -euo pipefail
cd "$(dirname "$0")/.."

# The CLI builds HDF5 from source: make sure a recent enough cmake is at hand.
. scripts/ensure-cmake.sh

# --all-targets also runs every criterion bench once in test mode (smoke check, seconds).
echo "== Rust: unit, property and MODEL.md validation tests, bench smoke run"
cargo test --workspace --all-targets

# The CLI's HDF5 files, read back with h5py (docs/output.md). `cargo test` above built the binary.
echo "== Python: CLI output files read with h5py"
if python3 -c "import h5py, pytest" 2>/dev/null; then
  SANDSTIR_BIN="${CARGO_TARGET_DIR:-target}/debug/sandstir" python3 -m pytest -q tests/python/test_cli_h5py.py
else
  echo "skipped: needs h5py and pytest (python3 -m pip install h5py pytest)"
fi
