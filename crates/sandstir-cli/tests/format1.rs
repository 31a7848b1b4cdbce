//! Files of the first layout (`sandstir_format` = 1, written before dimension scales, units and
//! the snapshot index) still work: `info` and `plot` read them, and `--resume` continues one,
//! bit for bit, into a file of the current layout.
//!
//! The fixture `tests/data/format1.h5` was written by sandstir at commit 207f807 (the last
//! commit of layout 1) with
//! `sandstir run paper/fig1d --set run.t_end=0.2 --set output.velocities=true
//!  --set 'analysis.snapshots=["pair_correlation"]' --out format1.h5`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_sandstir");

#[path = "common/mod.rs"]
mod common;
use common::{TempDir, final_columns};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/format1.h5")
}

fn sandstir(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(dir).env("COLUMNS", "100").output().expect("runs")
}

fn ok(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {err}", out.status.code());
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn the_fixture_is_a_layout_1_file() {
    let f = hdf5::File::open(fixture()).expect("opens");
    assert_eq!(f.attr("sandstir_format").and_then(|a| a.read_scalar::<u32>()).expect("format"), 1);
    assert!(!f.link_exists("snapshots/t"), "layout 1 has no snapshot index");
}

#[test]
fn info_and_plot_read_a_layout_1_file() {
    let d = TempDir::new("format1", "info");
    let info = ok(&sandstir(&d, &["info", fixture().to_str().expect("utf-8")]));
    assert!(info.contains("(complete)"), "{info}");
    assert!(info.contains("snapshots   11 from t = 0 to t = 0.2 (positions and velocities)"), "{info}");
    ok(&sandstir(&d, &["plot", fixture().to_str().expect("utf-8"), "--out", "pics"]));
    for png in ["positions.png", "pm.png", "series.png"] {
        let len = std::fs::metadata(d.join("pics").join(png)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{png}: {len} bytes");
    }
}

#[test]
fn resume_continues_a_layout_1_file_bit_for_bit_as_layout_2() {
    let d = TempDir::new("format1", "resume");
    let old = d.join("old.h5");
    std::fs::copy(fixture(), &old).expect("copy");
    ok(&sandstir(&d, &["run", "--resume", "old.h5", "--set", "run.t_end=0.4", "--quiet"]));
    // The same scene run from t = 0 to 0.4 in one go, with the time step and cadences the
    // fixture recorded (written as `--resume` writes them, so they parse to the same doubles).
    let f = hdf5::File::open(fixture()).expect("opens");
    let attr = |name: &str| f.attr(name).expect(name);
    let dt: f64 = attr("dt").read_scalar().expect("dt");
    let every = |name: &str| format!("{:?}", attr(name).read_scalar::<u64>().expect(name) as f64 * dt);
    let pins = [
        format!("run.dt={dt:?}"),
        format!("output.every={}", every("record_every")),
        format!("output.snapshot_every={}", every("snapshot_every")),
    ];
    let mut args = vec![
        "run",
        "paper/fig1d",
        "--out",
        "fresh.h5",
        "--quiet",
        "--set",
        "run.t_end=0.4",
        "--set",
        "output.velocities=true",
        "--set",
        "analysis.snapshots=[\"pair_correlation\"]",
    ];
    for p in &pins {
        args.extend(["--set", p.as_str()]);
    }
    ok(&sandstir(&d, &args));
    let resumed = hdf5::File::open(&old).expect("resumed file opens");
    let fresh = hdf5::File::open(d.join("fresh.h5")).expect("fresh file opens");
    let format =
        |f: &hdf5::File| f.attr("sandstir_format").and_then(|a| a.read_scalar::<u32>()).expect("format");
    assert_eq!(format(&resumed), 2, "the continued file is of the current layout");
    assert_eq!(
        final_columns(&resumed.group("final").expect("final")),
        final_columns(&fresh.group("final").expect("final")),
        "the continued run ends where the uninterrupted one does"
    );
    let read_f64 = |f: &hdf5::File, p: &str| f.dataset(p).and_then(|d| d.read_raw::<f64>()).expect(p);
    assert_eq!(read_f64(&resumed, "series/t"), read_f64(&fresh, "series/t"));
    assert_eq!(read_f64(&resumed, "series/dispersion"), read_f64(&fresh, "series/dispersion"));
    // The index of layout 2 covers the old snapshots and the new ones alike.
    assert_eq!(read_f64(&resumed, "snapshots/t"), read_f64(&fresh, "snapshots/t"));
    assert_eq!(read_f64(&resumed, "snapshots/positions"), read_f64(&fresh, "snapshots/positions"));
    // The scene's booleans became u8, and the series has its dimension scale and units.
    let b = resumed.group("scene").and_then(|g| g.attr("output.velocities")).expect("attribute");
    assert_eq!(b.read_scalar::<u8>().expect("u8"), 1);
    assert!(
        b.dtype()
            .and_then(|t| t.to_descriptor())
            .is_ok_and(|t| t == hdf5::types::TypeDescriptor::Unsigned(hdf5::types::IntSize::U1))
    );
    let e = resumed.dataset("series/energy").expect("energy");
    assert!(e.attr("DIMENSION_LIST").is_ok() && e.attr("units").is_ok());
    assert!(resumed.dataset("snapshots/0003/positions").and_then(|d| d.attr("units")).is_ok());
}
