//! The `sandstir` binary with a gridded flow read from a field file (docs/gridded.md): a scene
//! names the file relative to itself, `check` describes the field, `run` records its path and
//! checksum, `--resume` continues bit for bit and refuses a field that changed, and bad files
//! get one-line errors that name them.

use std::f64::consts::PI;
use std::path::Path;
use std::process::{Command, Output};

use sandstir::flow::gridded::{Components, FieldData};

const BIN: &str = env!("CARGO_BIN_EXE_sandstir");

#[path = "common/mod.rs"]
mod common;
use common::{TempDir, final_columns};

fn sandstir(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(dir).env("COLUMNS", "100").output().expect("runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The oscillating cellular flow (U = 1, two cells, b = 0.1, omega = 2) as a streamfunction on
/// an n x n grid of the unit box, `frames` frames over one period.
fn cellular(n: usize, frames: usize, bump: f64) -> FieldData {
    let (k, h, period) = (2.0 * PI, 1.0 / n as f64, PI);
    let mut psi = Vec::new();
    for f in 0..frames {
        let t = f as f64 * period / frames as f64;
        let s = 0.1 * (2.0 * t).cos();
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f64 * h, j as f64 * h);
                psi.push((k * (x + s)).sin() * (k * y).sin() / k);
            }
        }
    }
    psi[5] += bump;
    let times = (0..frames).map(|f| f as f64 * period / frames as f64).collect();
    FieldData::new("test", (n, n), [0.0; 2], [h, h], times, Components::Psi(psi)).unwrap()
}

const SCENE: &str = r#"
[flow]
kind = "gridded"
file = "cell.h5"
period = 3.141592653589793

[particles]
count = 400

[drag]
tau = 0.2

[collisions]
model = "paper"
tau_c = 0.05
restitution = 0.7

[run]
t_end = 2.0
"#;

fn read_final(path: &Path) -> Vec<Vec<u8>> {
    let f = hdf5::File::open(path).expect("open");
    final_columns(&f.group("final").expect("final"))
}

#[test]
fn a_scene_runs_and_resumes_with_its_field_file() {
    let d = TempDir::new("cli-gridded", "run");
    let scenes = d.join("scenes");
    std::fs::create_dir_all(&scenes).unwrap();
    sandstir_io::field::write(&scenes.join("cell.h5"), &cellular(32, 16, 0.0), ("", "")).unwrap();
    std::fs::write(scenes.join("grains.toml"), SCENE).unwrap();
    // From another folder: the field file is found beside the scene.
    let out = sandstir(&d, &["check", "scenes/grains.toml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report = text(&out.stdout);
    assert!(report.contains("gridded") && report.contains("32 x 32 nodes"), "{report}");
    assert!(report.contains("16 frames"), "{report}");
    let sum = cellular(32, 16, 0.0).checksum();
    assert!(report.contains(&sum), "{report}");

    // The same cadences in both runs (the automatic ones follow t_end, and the phase grid of
    // the automatic dt follows them).
    let cadence = ["--set", "output.every=0.05", "--set", "output.snapshot_every=0.5"];
    let mut full = vec!["run", "scenes/grains.toml", "--out", "full.h5", "--quiet", "--force"];
    full.extend_from_slice(&cadence);
    let out = sandstir(&d, &full);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let f = hdf5::File::open(d.join("full.h5")).unwrap();
    let attr = |n: &str| f.attr(n).unwrap().read_scalar::<hdf5::types::VarLenUnicode>().unwrap().to_string();
    assert_eq!(attr("flow_checksum"), sum);
    assert!(attr("flow_file").ends_with("scenes/cell.h5") && Path::new(&attr("flow_file")).is_absolute());
    drop(f);

    let mut half =
        vec!["run", "scenes/grains.toml", "--out", "half.h5", "--quiet", "--force", "--set", "run.t_end=1.0"];
    half.extend_from_slice(&cadence);
    assert!(sandstir(&d, &half).status.success());
    let out = sandstir(&d, &["run", "--resume", "half.h5", "--quiet", "--set", "run.t_end=2.0"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(read_final(&d.join("full.h5")), read_final(&d.join("half.h5")), "resumed final state");

    // The field changes under the run: the continuation refuses it, naming the checksums.
    assert!(sandstir(&d, &half).status.success());
    sandstir_io::field::write(&scenes.join("cell.h5"), &cellular(32, 16, 1e-6), ("", "")).unwrap();
    let out = sandstir(&d, &["run", "--resume", "half.h5", "--quiet", "--set", "run.t_end=2.0"]);
    let err = text(&out.stderr);
    assert!(!out.status.success() && err.contains("checksum") && err.contains(&sum), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

#[test]
fn bad_fields_get_one_line_errors() {
    let d = TempDir::new("cli-gridded", "bad");
    sandstir_io::field::write(&d.join("cell.h5"), &cellular(16, 4, 0.0), ("", "")).unwrap();
    std::fs::write(d.join("grains.toml"), SCENE).unwrap();
    let cases: [(&[&str], &str); 4] = [
        (&["--set", "box.length=2"], "does not fit the box"),
        (&["--set", "flow.file=absent.h5"], "absent.h5"),
        (&["--set", "flow.period=2", "--set", "run.t_end=1"], "flow.period = 2"),
        (&["--set", "flow.interpolation=linear"], "needs velocity components"),
    ];
    for (sets, want) in cases {
        let mut args = vec!["check", "grains.toml"];
        args.extend_from_slice(sets);
        let out = sandstir(&d, &args);
        let err = text(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{sets:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
    // A field that does not repeat ends at its last frame.
    let mut scene: toml::Table = SCENE.parse().unwrap();
    scene["flow"].as_table_mut().unwrap().remove("period");
    // Four frames reach t = 3 pi/4 = 2.36.
    scene["run"].as_table_mut().unwrap().insert("t_end".into(), toml::Value::Float(3.0));
    std::fs::write(d.join("open.toml"), toml::to_string(&scene).unwrap()).unwrap();
    let out = sandstir(&d, &["check", "open.toml"]);
    let err = text(&out.stderr);
    assert!(err.contains("run.t_end") && err.contains("past the field's last frame"), "{err}");
}
