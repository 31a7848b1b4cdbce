//! Replays the committed fuzz corpus (fuzz/corpus/scene, found by scripts/fuzz.sh) through the
//! fuzz target's property, without instrumentation: every input that once reached new code
//! stays covered by the ordinary test run.

#[path = "../../fuzz/fuzz_targets/check.rs"]
mod check;

#[test]
fn committed_fuzz_corpus_passes_the_scene_property() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/scene");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("fuzz/corpus/scene exists") {
        let path = entry.expect("entry").path();
        let data = std::fs::read(&path).expect("readable");
        let res = std::panic::catch_unwind(|| check::check(&data));
        assert!(res.is_ok(), "fuzz corpus input {} fails the scene property", path.display());
        n += 1;
    }
    // The seed scenes alone are 12; a corpus that vanished would make this test vacuous.
    assert!(n >= 12, "only {n} corpus inputs in {}", dir.display());
}
