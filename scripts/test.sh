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

# The Python package in a fresh venv (`pip install .` with the test, plot and h5 extras), its
# pytest suite, and the CLI's HDF5 files read back with h5py (SANDSTIR_BIN: the binary that
# `cargo test` above built).
target_dir=${CARGO_TARGET_DIR:-target}
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
SANDSTIR_BIN="$target_dir/debug/sandstir" ./scripts/test-python.sh
