//! Helpers shared by the CLI's integration tests (each test file includes this module).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// A fresh temporary folder, removed (with everything in it) when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    /// `sandstir-<prefix>-<pid>-<name>` in the system's temporary folder, emptied first.
    pub fn new(prefix: &str, name: &str) -> TempDir {
        let d = std::env::temp_dir().join(format!("sandstir-{prefix}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        TempDir(d)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The columns of a run file's `/final` group as raw bytes: positions, velocities and
/// last_collision where present, then ids (what a continued run must reproduce bit for bit).
pub fn final_columns(g: &hdf5::Group) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for name in ["positions", "velocities", "last_collision"] {
        if g.link_exists(name) {
            let v = g.dataset(name).expect("ds").read_raw::<f64>().expect("read");
            out.push(v.iter().flat_map(|x| x.to_le_bytes()).collect());
        }
    }
    let ids = g.dataset("ids").expect("ids").read_raw::<u32>().expect("read");
    out.push(ids.iter().flat_map(|x| x.to_le_bytes()).collect());
    out
}

/// How long a test waits for a state that normally arrives within a second before it calls the
/// wait a hang. It guards against hangs only: no verdict depends on how fast a run is, so it
/// sits far above any normal duration, even with every core busy with another load.
pub const HANG_GUARD: std::time::Duration = std::time::Duration::from_secs(600);

/// Polls `ready` every millisecond until it holds (true) or `guard` has passed (false).
pub fn wait_for(mut ready: impl FnMut() -> bool, guard: std::time::Duration) -> bool {
    let start = std::time::Instant::now();
    while !ready() {
        if start.elapsed() > guard {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    true
}
