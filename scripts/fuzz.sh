#!/usr/bin/env bash
# Bounded coverage-guided fuzz pass over scenes (fuzz/fuzz_targets/scene.rs) with libFuzzer, on
# the stable toolchain: the sanitizer-coverage flags that cargo-fuzz would pass are set here by
# hand, so neither cargo-fuzz nor nightly is needed.
#
#   scripts/fuzz.sh [SECONDS]      fuzz for SECONDS (default 60), starting from fuzz/corpus/scene
#   scripts/fuzz.sh --merge        fold new inputs found by earlier runs into the committed corpus
#
# New inputs go to target/fuzz/corpus-new (the committed corpus is only read), crashes to
# target/fuzz/artifacts; each crash becomes a regression test in tests/physics/fuzz_regressions.rs.
set -euo pipefail
cd "$(dirname "$0")/.."

flags="--cfg fuzzing -Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4"
flags+=" -Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table"
flags+=" -Cllvm-args=-sanitizer-coverage-trace-compares -Cllvm-args=-simplifycfg-branch-fold-threshold=0"
# With an explicit --target, RUSTFLAGS reach only the target's code, not build scripts and
# proc macros (which would not link without libFuzzer's runtime).
host=$(rustc -vV | sed -n 's/^host: //p')
RUSTFLAGS="$flags" cargo build --quiet --release --manifest-path fuzz/Cargo.toml --target-dir target/fuzz \
  --target "$host" --bin scene
bin=target/fuzz/$host/release/scene
mkdir -p target/fuzz/corpus-new target/fuzz/artifacts

if [ "${1:-}" = "--merge" ]; then
  "$bin" -merge=1 fuzz/corpus/scene target/fuzz/corpus-new
  exit 0
fi
secs=${1:-60}
echo "== fuzz: scene, ${secs} s"
# -rss_limit_mb: an input that makes the engine allocate out of proportion is a finding.
"$bin" -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 -max_len=4096 -print_final_stats=1 \
  -artifact_prefix=target/fuzz/artifacts/ target/fuzz/corpus-new fuzz/corpus/scene
