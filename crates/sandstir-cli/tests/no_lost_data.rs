//! No lost data: a run killed with SIGKILL at a random moment leaves a run file that HDF5
//! opens, whose final state is its last snapshot's, and `--resume` from it ends bit for bit
//! where an uninterrupted run ends; a full disk, a file size limit or an unwritable path give
//! one clear error line and never truncate an existing file.
//!
//! Real processes are killed and real file systems filled: a small tmpfs (needs root, as on
//! CI; skipped with a printed reason where `mount` is refused) and RLIMIT_FSIZE (always).
//! `SANDSTIR_KILLS=N` changes the number of kills (default 16).

use std::collections::HashMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_sandstir");

#[path = "common/mod.rs"]
mod common;
use common::{HANG_GUARD, TempDir, final_columns, wait_for};

/// A fresh temporary folder for this file's tests.
fn tmp(name: &str) -> TempDir {
    TempDir::new("nolost", name)
}

/// A tmpfs of `size` mounted on a fresh folder, unmounted and removed when dropped.
struct Tmpfs(TempDir);

impl Tmpfs {
    /// The mount, or why it could not be made.
    fn mount(name: &str, size: &str, read_only: bool) -> Result<Tmpfs, String> {
        let d = tmp(name);
        let opts = format!("size={size}{}", if read_only { ",ro" } else { "" });
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &opts, "tmpfs"])
            .arg(&*d)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !out.status.success() {
            return Err(format!("mount -t tmpfs refused: {}", String::from_utf8_lossy(&out.stderr).trim()));
        }
        Ok(Tmpfs(d))
    }
}

impl std::ops::Deref for Tmpfs {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = Command::new("umount").arg(&*self.0).status().is_ok_and(|s| s.success());
        if !ok {
            // Busy (a child still running after a failed assertion): detach it lazily.
            let _ = Command::new("umount").arg("-l").arg(&*self.0).status();
        }
    }
}

fn sandstir(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(dir).output().expect("runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A failed run: the exit code, exactly one stderr line `error: ...`, no panic or backtrace.
fn one_line_error(out: &Output, code: i32) -> String {
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "exit code; stderr: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked") && !err.contains("backtrace") && !err.contains("RUST_"), "{err}");
    err
}

/// A small, write-heavy run: 4000 particles, a snapshot (and checkpoint) every 8 steps, a
/// record every 2 (given, not "auto", which follows t_end: the kill test changes t_end).
const RUN: [&str; 10] = [
    "--set",
    "particles.count=4000",
    "--set",
    "output.every=0.001",
    "--set",
    // 2500 per period of 20000 steps: on the phase grid, as given (docs/scenes.md).
    "output.snapshot_every=0.004",
    "--set",
    "output.velocities=true",
    "--set",
    "run.t_end=0.15",
];

/// xorshift64*: the kill times, reproducible from the seed.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
}

/// Everything a continued run must reproduce: the final state and counters, and the series.
fn fingerprint(path: &Path) -> Vec<Vec<u8>> {
    let f = hdf5::File::open(path).expect("open");
    let g = f.group("final").expect("final");
    let mut out = final_columns(&g);
    for a in ["step", "collisions", "initiations", "lonely", "still", "tc_elastic"] {
        out.push(g.attr(a).expect("attr").read_scalar::<u64>().expect("read").to_le_bytes().to_vec());
    }
    out.push(g.attr("dissipated").expect("attr").read_scalar::<f64>().expect("read").to_le_bytes().to_vec());
    for n in ["t", "energy", "temperature", "dispersion", "dissipated"] {
        let v = f.dataset(&format!("series/{n}")).expect("ds").read_raw::<f64>().expect("read");
        out.push(v.iter().flat_map(|x| x.to_le_bytes()).collect());
    }
    let c = f.dataset("series/collisions").expect("ds").read_raw::<u64>().expect("read");
    out.push(c.iter().flat_map(|x| x.to_le_bytes()).collect());
    out
}

/// Checks a killed run's file: it opens, every snapshot reads, and `/final` is the state of
/// the last snapshot (every snapshot is followed by a checkpoint). Returns the snapshot count.
fn check_killed_file(path: &Path) -> Result<usize, String> {
    check_file(path, true)
}

/// Checks a run file: it opens, every snapshot and `/final` read, and (if `final_is_snapshot`)
/// `/final` is the state of the last snapshot. Returns the snapshot count.
fn check_file(path: &Path, final_is_snapshot: bool) -> Result<usize, String> {
    let f = hdf5::File::open(path).map_err(|e| format!("HDF5 cannot open it: {e}"))?;
    let snaps = f.group("snapshots").map_err(|e| format!("/snapshots: {e}"))?;
    let mut names = snaps.member_names().map_err(|e| format!("listing /snapshots: {e}"))?;
    // The snapshot groups; beside them, the index (layout 2, checked below).
    names.retain(|n| n.bytes().all(|b| b.is_ascii_digit()));
    names.sort();
    let mut last = (0u64, Vec::new());
    for name in &names {
        let g = snaps.group(name).map_err(|e| format!("{name}: {e}"))?;
        let step = g.attr("step").and_then(|a| a.read_scalar::<u64>()).map_err(|e| format!("{name}: {e}"))?;
        let pos =
            g.dataset("positions").and_then(|d| d.read_raw::<f64>()).map_err(|e| format!("{name}: {e}"))?;
        if g.link_exists("velocities") {
            g.dataset("velocities").and_then(|d| d.read_raw::<f64>()).map_err(|e| format!("{name}: {e}"))?;
        }
        last = (step, pos);
    }
    let fin = f.group("final").map_err(|e| format!("/final: {e}"))?;
    let step = fin.attr("step").and_then(|a| a.read_scalar::<u64>()).map_err(|e| format!("/final: {e}"))?;
    let pos =
        fin.dataset("positions").and_then(|d| d.read_raw::<f64>()).map_err(|e| format!("/final: {e}"))?;
    let ids = fin.dataset("ids").and_then(|d| d.read_raw::<u32>()).map_err(|e| format!("/final: {e}"))?;
    let mut by_id = vec![f64::NAN; pos.len()];
    for (s, &id) in ids.iter().enumerate() {
        by_id[2 * id as usize] = pos[2 * s];
        by_id[2 * id as usize + 1] = pos[2 * s + 1];
    }
    if final_is_snapshot && (step != last.0 || by_id != last.1) {
        return Err(format!("/final (step {step}) is not the last snapshot (step {})", last.0));
    }
    // The index is the groups': one time per snapshot, and the stacked positions' last row is
    // the last group's positions.
    let times =
        snaps.dataset("t").and_then(|d| d.read_raw::<f64>()).map_err(|e| format!("/snapshots/t: {e}"))?;
    if times.len() != names.len() {
        return Err(format!("/snapshots/t has {} entries for {} snapshots", times.len(), names.len()));
    }
    if !names.is_empty() {
        let all = snaps
            .dataset("positions")
            .and_then(|d| d.read_raw::<f64>())
            .map_err(|e| format!("/snapshots/positions: {e}"))?;
        if all[all.len() - last.1.len()..] != last.1[..] {
            return Err("the last row of /snapshots/positions is not the last snapshot".into());
        }
    }
    Ok(names.len())
}

/// The snapshot interval of [`RUN`], in thousandths of a time unit, and its end in intervals.
const SNAPSHOT_MILLIS: u64 = 4;
const RUN_SNAPSHOTS: u64 = 50;

/// `run.t_end` for a run of `k` snapshot intervals: k * 0.004 as the decimal a user would type
/// (the integer divided by 1000 is the double nearest that decimal).
fn t_end_of(k: u64) -> String {
    format!("run.t_end={}", (k * SNAPSHOT_MILLIS) as f64 / 1000.0)
}

#[test]
fn sigkill_at_random_times_never_loses_the_last_checkpoint() {
    // Each killed run is given t_end = 1e6 (hours of work), so every kill lands during the run
    // by construction. The kill moment is drawn over the span of one whole RUN (measured), so
    // it falls anywhere from the first checkpoint to a few dozen snapshots in; most of the time
    // goes into writing snapshots, so most kills land inside a write. The killed file is then
    // resumed to a t_end past its last snapshot and compared with a straight run to the same
    // t_end (the automatic dt of this scene is tau_c/20 = 5e-4 for any t_end >= 0.05, so the
    // killed, resumed and straight runs share one dt).
    let kills: usize = std::env::var("SANDSTIR_KILLS").ok().and_then(|k| k.parse().ok()).unwrap_or(16);
    let d = tmp("kill");
    let start = Instant::now();
    let mut straight: HashMap<u64, Vec<Vec<u8>>> = HashMap::new();
    let mut reference = |k: u64| -> Vec<Vec<u8>> {
        straight
            .entry(k)
            .or_insert_with(|| {
                let out_name = format!("whole-{k}.h5");
                let t_end = t_end_of(k);
                let mut args = vec!["run", "paper/fig1b", "--out", &out_name, "--quiet", "--force"];
                args.extend_from_slice(&RUN);
                args.extend_from_slice(&["--set", &t_end]);
                let out = sandstir(&d, &args);
                assert!(out.status.success(), "{}", text(&out.stderr));
                fingerprint(&d.join(&out_name))
            })
            .clone()
    };
    let _ = reference(RUN_SNAPSHOTS);
    let span = start.elapsed().as_micros().max(1) as u64;

    let mut rng = Rng(0x5eed_0000_0000_0001);
    let mut snapshots = 0;
    for k in 0..kills {
        let file = d.join("killed.h5");
        let _ = std::fs::remove_file(&file);
        let mut args = vec!["run", "paper/fig1b", "--out", "killed.h5", "--quiet", "--force"];
        args.extend_from_slice(&RUN);
        args.extend_from_slice(&["--set", "run.t_end=1e6"]);
        let mut child = Command::new(BIN)
            .args(&args)
            .current_dir(&*d)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        // The file appears with the first checkpoint (a kill before it leaves no file).
        assert!(wait_for(|| file.exists(), HANG_GUARD), "kill {k}: no checkpoint was written");
        std::thread::sleep(Duration::from_micros(rng.next() % span));
        assert!(child.try_wait().expect("poll").is_none(), "kill {k}: the run ended by itself");
        child.kill().expect("SIGKILL");
        let status = child.wait().expect("wait");
        assert!(status.code().is_none(), "kill {k}: the run was not killed: {status}");
        let n = check_killed_file(&file).unwrap_or_else(|e| panic!("kill {k}: {e}")) as u64;
        snapshots += n;
        // n snapshots: the last at (n - 1) intervals. `--resume` continues it to a later t_end
        // (at least RUN's): the same bits as the straight run to that t_end.
        let end = RUN_SNAPSHOTS.max(n + 1);
        let t_end = t_end_of(end);
        let out = sandstir(&d, &["run", "--resume", "killed.h5", "--quiet", "--set", &t_end]);
        assert!(out.status.success(), "kill {k}: resume: {}", text(&out.stderr));
        let resumed = fingerprint(&file);
        let whole = reference(end);
        // Which part differs, not the bytes (they would fill the screen).
        let differs: Vec<usize> =
            (0..whole.len().max(resumed.len())).filter(|&i| whole.get(i) != resumed.get(i)).collect();
        assert!(differs.is_empty(), "kill {k} after {n} snapshots: resumed run differs in parts {differs:?}");
        let leftovers: Vec<_> = std::fs::read_dir(&*d)
            .expect("ls")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp") || n.ends_with(".lock"))
            .collect();
        assert!(leftovers.is_empty(), "kill {k}: temporary files left after the resume: {leftovers:?}");
    }
    eprintln!("{kills} kills, all during the run, {snapshots} snapshots in the killed files");
}

/// A run that fills the disk, or hits the file size limit, fails with one error line naming
/// the file and the reason.
fn assert_space_error(out: &Output, file: &str, reason: &str) {
    let err = one_line_error(out, 1);
    assert!(err.contains(file), "names the file: {err}");
    assert!(err.to_lowercase().contains(reason), "says `{reason}`: {err}");
}

/// A run big enough to fill a 3 MiB disk: 20 000 particles (320 KB a snapshot).
const BIG: [&str; 6] =
    ["--set", "particles.count=20000", "--set", "output.snapshot_every=0.005", "--set", "run.t_end=0.2"];

#[test]
fn full_disk_gives_a_clear_error_and_keeps_an_existing_file() {
    let disk = match Tmpfs::mount("full", "3m", false) {
        Ok(m) => m,
        Err(why) => {
            eprintln!("skipped: {why} (the file size limit test covers the same path)");
            return;
        }
    };
    let mut args = vec!["run", "paper/fig1b", "--out", "new.h5", "--quiet"];
    args.extend_from_slice(&BIG);
    let out = sandstir(&disk, &args);
    assert_space_error(&out, "new.h5", "no space");
    // What fitted is a complete file up to its last checkpoint.
    check_killed_file(&disk.join("new.h5")).expect("the last checkpoint survives");

    // An existing file (2.5 MiB of recognisable bytes, so that not even the first checkpoint
    // fits beside it) and --force: the failing run leaves it exactly as it was, and frees the
    // space of its temporary copies.
    let _ = std::fs::remove_file(disk.join("new.h5"));
    let _ = std::fs::remove_file(disk.join("new.xmf"));
    let old: Vec<u8> = (0..5u32 << 19).map(|i| (i % 251) as u8).collect();
    std::fs::write(disk.join("old.h5"), &old).expect("write");
    let mut args = vec!["run", "paper/fig1b", "--out", "old.h5", "--quiet", "--force"];
    args.extend_from_slice(&BIG);
    let out = sandstir(&disk, &args);
    assert_space_error(&out, "old.h5", "no space");
    assert!(std::fs::read(disk.join("old.h5")).expect("read") == old, "the existing file changed");
    let names: Vec<_> =
        std::fs::read_dir(&*disk).expect("ls").filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert_eq!(names.len(), 1, "only the old file is left: {names:?}");
}

#[test]
fn full_disk_mid_run_keeps_the_last_checkpoint_resumable() {
    let disk = match Tmpfs::mount("midrun", "3m", false) {
        Ok(m) => m,
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    // Small snapshots: several checkpoints fit before the disk is full.
    let mut args = vec!["run", "paper/fig1b", "--out", "r.h5", "--quiet"];
    args.extend_from_slice(&["--set", "particles.count=4000", "--set", "output.snapshot_every=0.005"]);
    args.extend_from_slice(&["--set", "run.t_end=5"]);
    let out = sandstir(&disk, &args);
    assert_space_error(&out, "r.h5", "no space");
    let n = check_killed_file(&disk.join("r.h5")).expect("the last checkpoint survives");
    assert!(n >= 2, "{n} snapshots");
    // Moved to a disk with room, it resumes.
    let room = tmp("room");
    std::fs::copy(disk.join("r.h5"), room.join("r.h5")).expect("copy");
    let out = sandstir(&room, &["run", "--resume", "r.h5", "--quiet", "--set", "run.t_end=0.2"]);
    assert!(out.status.success() || text(&out.stderr).contains("already reached"), "{}", text(&out.stderr));
}

/// `sandstir run` under RLIMIT_FSIZE (bash's `ulimit -f`, in KiB) with SIGXFSZ ignored, so
/// that a write past the limit fails with EFBIG instead of killing the process.
fn limited(dir: &Path, kib: u64, args: &[&str]) -> Output {
    let script = format!("trap '' XFSZ; ulimit -f {kib} && exec \"$0\" \"$@\"");
    Command::new("bash").arg("-c").arg(script).arg(BIN).args(args).current_dir(dir).output().expect("bash")
}

#[test]
fn file_size_limit_gives_a_clear_error_and_keeps_an_existing_file() {
    let d = tmp("fsize");
    let mut args = vec!["run", "paper/fig1b", "--out", "new.h5", "--quiet"];
    args.extend_from_slice(&BIG);
    let out = limited(&d, 4096, &args);
    assert_space_error(&out, "new.h5", "file too large");
    check_killed_file(&d.join("new.h5")).expect("the last checkpoint survives");

    // With a limit below the first checkpoint, an existing file stays as it was.
    let old: Vec<u8> = (0..1u32 << 20).map(|i| (i % 251) as u8).collect();
    std::fs::write(d.join("old.h5"), &old).expect("write");
    let mut args = vec!["run", "paper/fig1b", "--out", "old.h5", "--quiet", "--force"];
    args.extend_from_slice(&BIG);
    let out = limited(&d, 100, &args);
    assert_space_error(&out, "old.h5", "file too large");
    assert!(std::fs::read(d.join("old.h5")).expect("read") == old, "the existing file changed");
    let tmp: Vec<_> = std::fs::read_dir(&*d)
        .expect("ls")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(tmp.is_empty(), "temporary copies left: {tmp:?}");
}

#[test]
fn unwritable_paths_give_clear_errors() {
    let d = tmp("unwritable");
    std::fs::create_dir(d.join("folder")).expect("mkdir");
    let run =
        |out: &str| sandstir(&d, &["run", "paper/fig1a", "--out", out, "--quiet", "--set", "run.t_end=0.1"]);
    let err = one_line_error(&run("no/such/dir/x.h5"), 2);
    assert!(err.contains("`no/such/dir/x.h5`") && err.contains("no such directory"), "{err}");
    let err = one_line_error(&run("folder"), 2);
    assert!(err.contains("`folder`") && err.contains("is a directory"), "{err}");
    let err = one_line_error(&run("/proc/x.h5"), 2);
    assert!(err.contains("`/proc/x.h5`"), "{err}");

    // A read-only folder: root ignores permission bits, so a read-only mount shows it.
    match Tmpfs::mount("ro", "1m", true) {
        Ok(ro) => {
            let target = ro.join("x.h5");
            let err = one_line_error(&run(&target.to_string_lossy()), 2);
            assert!(err.contains(&*target.to_string_lossy()) && err.contains("Read-only"), "{err}");
        }
        Err(why) => eprintln!("read-only folder part skipped: {why}"),
    }
}

#[test]
fn a_second_writer_of_the_same_file_is_refused_and_the_first_run_completes() {
    second_writer_is_refused(None);
}

#[test]
fn a_second_writer_is_refused_without_hdf5_file_locking() {
    // HDF5_USE_FILE_LOCKING=FALSE (users set it for file systems without locks) turns off the
    // lock HDF5 takes on the copies; the run's own lock file still refuses the second writer.
    second_writer_is_refused(Some("FALSE"));
}

/// Two runs writing one file, with `HDF5_USE_FILE_LOCKING` set to `locking` in both if given.
fn second_writer_is_refused(locking: Option<&str>) {
    // Run 1 writes `shared.h5` and never ends by itself (t_end = 1e6 would take hours): the
    // overlap of the two writers holds by construction, whatever the machine's speed or load.
    // While run 1 holds its private copies, run 2 (with --force, so that "already exists" does
    // not stop it first) must be refused with one clear line; then the test stops run 1 with
    // SIGINT (Ctrl-C), and run 1 must close a sound file with no temporary names left.
    let d = tmp(if locking.is_some() { "second-writer-nolock" } else { "second-writer" });
    let command = || {
        let mut c = Command::new(BIN);
        c.current_dir(&*d);
        if let Some(v) = locking {
            c.env("HDF5_USE_FILE_LOCKING", v);
        }
        c
    };
    let args = |force: bool| {
        let mut a = vec!["run", "paper/fig1b", "--out", "shared.h5", "--quiet"];
        if force {
            a.push("--force");
        }
        a.extend_from_slice(&[
            "--set",
            "particles.count=4000",
            "--set",
            "output.snapshot_every=0.05",
            "--set",
            "run.t_end=1e6",
            // Ctrl-C stops at the next record: not t_end/500 = 2000 time units away.
            "--set",
            "output.every=0.05",
        ]);
        a
    };
    let mut first =
        command().args(args(false)).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("spawn");
    // The copy appears at run 1's first checkpoint, after its Ctrl-C handler is in place; the
    // wait is a guard against a hang only.
    let copy = d.join(".shared.h5.a.tmp");
    assert!(wait_for(|| copy.exists(), HANG_GUARD), "run 1 never created its copy");
    let second = command().args(args(true)).output().expect("runs");
    assert!(first.try_wait().expect("poll").is_none(), "run 1 ended by itself: {:?}", first.try_wait());
    let err = one_line_error(&second, 2);
    assert!(err.contains("`shared.h5` is being written by another sandstir run"), "{err}");
    interrupt(&first);
    let status = first.wait().expect("wait");
    let mut stderr = String::new();
    std::io::Read::read_to_string(first.stderr.as_mut().expect("piped"), &mut stderr).expect("read");
    assert_eq!(status.code(), Some(130), "run 1 after Ctrl-C: {stderr}");
    // Stopped at a record between snapshots: every snapshot reads and /final is the state at
    // the stop, which `--resume` continues.
    let n = check_file(&d.join("shared.h5"), false).expect("run 1 left a sound file");
    assert!(n >= 1, "{n} snapshots");
    for tmp in [".shared.h5.a.tmp", ".shared.h5.b.tmp", ".shared.h5.lock"] {
        assert!(!d.join(tmp).exists(), "{tmp} left behind");
    }
}

/// Sends SIGINT (what Ctrl-C sends) to a child.
fn interrupt(child: &std::process::Child) {
    let pid = child.id().to_string();
    let sent = Command::new("kill").args(["-INT", &pid]).status().expect("kill");
    assert!(sent.success(), "kill -INT {pid}");
}
