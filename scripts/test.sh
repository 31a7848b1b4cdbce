#!/usr/bin/env bash
# The whole test suite, as CI runs it. Statistical tests are compiled with optimisation
# ([profile.test] opt-level = 3 in Cargo.toml), so plain `cargo test` is fast enough.
set -euo pipefail
cd "$(dirname "$0")/.."

# The CLI builds HDF5 from source: make sure a recent enough cmake is at hand.
. scripts/ensure-cmake.sh

# --all-targets also runs every criterion bench once in test mode (smoke check, seconds).
echo "== Rust: unit, property and docs/model.md validation tests, bench smoke run"
cargo test --workspace --all-targets

# The Rust API reference: every public item documented (missing_docs in each crate), no
# broken links (warnings are errors). The binary is left out: it is named like the core crate.
echo "== Rust: API reference (cargo doc) -> target/doc"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --lib -p sandstir -p sandstir-io -p sandstir-cli -p sandstir-py

# A bounded coverage-guided fuzz pass over scene text (libFuzzer; new inputs stay in target/).
echo "== Fuzz: scene text -> parse -> validate -> build -> steps, ${SANDSTIR_FUZZ_SECONDS:-60} s"
mkdir -p target
fuzz_rc=0
./scripts/fuzz.sh "${SANDSTIR_FUZZ_SECONDS:-60}" > target/fuzz.log 2>&1 || fuzz_rc=$?
grep -E '^(==|Done|stat::)|ERROR|panicked|SUMMARY|Test unit written' target/fuzz.log || true
if [ "$fuzz_rc" -ne 0 ]; then
  tail -n 40 target/fuzz.log
  echo "fuzzing found a failure (exit $fuzz_rc): the input is in target/fuzz/artifacts/" >&2
  exit "$fuzz_rc"
fi

# The Python package in a fresh venv (`pip install .` with the test, plot and h5 extras), its
# pytest suite, and the CLI's HDF5 files read back with h5py (SANDSTIR_BIN: the binary that
# `cargo test` above built).
target_dir=${CARGO_TARGET_DIR:-target}
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
SANDSTIR_BIN="$target_dir/debug/sandstir" ./scripts/test-python.sh
