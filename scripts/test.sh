#!/usr/bin/env bash
# The whole test suite, as CI runs it. Statistical tests are compiled with optimisation
# ([profile.test] opt-level = 3 in Cargo.toml), so plain `cargo test` is fast enough.
set -euo pipefail
cd "$(dirname "$0")/.."

# --all-targets also runs every criterion bench once in test mode (smoke check, seconds).
echo "== Rust: unit, property and MODEL.md validation tests, bench smoke run"
cargo test --workspace --all-targets

# The Python package: fresh venv, `pip install .`, pytest (scripts/test-python.sh).
./scripts/test-python.sh
