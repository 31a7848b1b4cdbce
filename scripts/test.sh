#!/usr/bin/env bash
# The whole test suite, as CI runs it. Statistical tests are compiled with optimisation
# ([profile.test] opt-level = 3 in Cargo.toml), so plain `cargo test` is fast enough.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Rust: unit, property and MODEL.md validation tests"
cargo test --workspace --all-targets 2>&1 | tee /tmp/sandstir-cargo-test.log
echo "== Rust: benches run once each (smoke mode, keeps them from rotting)"
cargo test -p sandstir --benches -q
