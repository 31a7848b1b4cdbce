//! Writing a run file so that a killed run never leaves a damaged one (`sandstir run`).
//!
//! HDF5 updates its metadata (group B-trees, object headers, the superblock) in place and a
//! flush writes it piece by piece, so a process killed during a write or a flush can leave a
//! file that HDF5 cannot open, or whose `/final` mixes two checkpoints (both were seen with
//! SIGKILL at random times, `tests/kill.rs`). No HDF5 setting makes a flush atomic; a rename
//! is. So the run writes two private copies of the file beside the target, `.NAME.a.tmp` and
//! `.NAME.b.tmp`, and each checkpoint goes to one of them in turn: the copy first catches up
//! with the snapshot the other one received, then gets the new snapshot, series, final state
//! and P(m), is flushed, and is then hard-linked into place as `NAME` with one atomic rename.
//! `NAME` is therefore always a copy that is complete up to a checkpoint and that nothing
//! writes to, whatever moment the process dies at: readers and `--resume` see the last
//! checkpoint (or, before the first one, no file, or the untouched old file with `--force`).
//!
//! The price: while the run lasts, the folder holds the two copies (one is `NAME` itself, a
//! hard link, so about twice the file's size in all), and each snapshot is written twice, the
//! second time read back from the first copy (measured in `docs/output.md`). At the end the
//! temporary names are removed; after a kill they stay, and the next run or `--resume` of
//! `NAME` reuses them.

use crate::error::{Error, Result, input};
use crate::write::{Meta, Writer};
use crate::{read::SnapMeta, xdmf};
use sandstir::sim::Series;
use sandstir::sim::Simulation;
use std::path::{Path, PathBuf};

/// A run file written through two alternating copies (module docs).
#[derive(Debug)]
pub struct SafeWriter {
    target: PathBuf,
    files: [Writer; 2],
    /// The copy the next checkpoint goes to (the other one is `target`, once committed).
    next: usize,
    /// Snapshots each copy still has to take over from the other.
    lacking: [Vec<xdmf::Snap>; 2],
    /// Whether `target` exists and may be replaced (set by the first commit, or by --force,
    /// or because it is the file being resumed).
    replace: bool,
    /// The temporary paths, removed when the writer is dropped.
    _guards: [RemoveOnDrop; 2],
}

/// Removes a temporary name when dropped (the target keeps its own link to the data).
#[derive(Debug)]
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `.NAME.SUFFIX.tmp` beside `target`.
fn beside(target: &Path, suffix: &str) -> PathBuf {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    target.with_file_name(format!(".{name}.{suffix}.tmp"))
}

/// Refuses a temporary copy that another live process is writing: HDF5 holds an exclusive
/// lock on every file it writes, so a lock that cannot be taken means a run is under way.
fn not_in_use(tmp: &Path, target: &Path) -> Result<()> {
    let Ok(f) = std::fs::OpenOptions::new().read(true).open(tmp) else { return Ok(()) };
    match f.try_lock() {
        Ok(()) => Ok(()),
        Err(std::fs::TryLockError::WouldBlock) => Err(input(format!(
            "`{}` is being written by another sandstir run (it holds `{}`)",
            target.display(),
            tmp.display()
        ))),
        // A file system without locks: nothing to learn from it.
        Err(std::fs::TryLockError::Error(_)) => Ok(()),
    }
}

/// Checks that `target` can be written (the folder exists, it is not a folder) and that an
/// existing file is only replaced with `force`.
fn check_target(target: &Path, force: bool) -> Result<()> {
    if target.is_dir() {
        return Err(input(format!("cannot write output file `{}`: it is a directory", target.display())));
    }
    let folder = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(input(format!(
            "cannot write output file `{}`: no such directory `{}`",
            target.display(),
            folder.display()
        )));
    }
    if !force && target.exists() {
        return Err(input(format!(
            "output file `{}` already exists; use --force to overwrite it, or --resume to continue it",
            target.display()
        )));
    }
    Ok(())
}

/// Words a failure while writing `target`: the system's reason (no space, file too large,
/// permission denied) comes first, since HDF5 reports it deep in its error stack.
pub fn describe(target: &Path, f: Error) -> Error {
    let msg = f.to_string();
    let lower = msg.to_lowercase();
    let reason = if lower.contains("no space") || lower.contains("errno = 28") {
        Some("no space left on the device")
    } else if lower.contains("file too large") || lower.contains("errno = 27") {
        Some("file too large (the file size limit of the process was reached)")
    } else if lower.contains("quota") {
        Some("disk quota exceeded")
    } else {
        None
    };
    let shown = target.display().to_string();
    let what = match reason {
        Some(r) => format!("cannot write output file `{shown}`: {r} ({msg})"),
        None if msg.contains(&shown) => msg,
        None => format!("cannot write output file `{shown}`: {msg}"),
    };
    match f {
        Error::Input(_) => Error::Input(what),
        Error::Runtime(_) | Error::Engine { .. } => Error::Runtime(what),
    }
}

impl SafeWriter {
    /// A new run file at `target`; an existing one is refused unless `force`, and is then left
    /// as it was until the first checkpoint replaces it.
    pub fn create(target: &Path, force: bool) -> Result<SafeWriter> {
        check_target(target, force)?;
        let paths = [beside(target, "a"), beside(target, "b")];
        for p in &paths {
            not_in_use(p, target)?;
        }
        let guards = paths.clone().map(RemoveOnDrop);
        let open = |p: &Path| -> Result<Writer> {
            std::fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .open(p)
                .map_err(|e| input(format!("cannot write output file `{}`: {e}", target.display())))?;
            Writer::create(p, true).map_err(|e| describe(target, e))
        };
        let files = [open(&paths[0])?, open(&paths[1])?];
        Ok(SafeWriter::new(target, files, force, guards))
    }

    /// Continues the run file `target` in place: both copies start as copies of it (without
    /// the snapshots after the resumed state); `target` itself is never written.
    pub fn reopen(target: &Path, keep: &[SnapMeta], prefix: Series) -> Result<SafeWriter> {
        let paths = [beside(target, "a"), beside(target, "b")];
        for p in &paths {
            not_in_use(p, target)?;
        }
        let guards = paths.clone().map(RemoveOnDrop);
        let open = |p: &Path| -> Result<Writer> {
            let _ = std::fs::remove_file(p);
            std::fs::copy(target, p).map_err(|e| {
                describe(target, Error::Runtime(format!("cannot copy it to `{}`: {e}", p.display())))
            })?;
            Writer::reopen(p, keep, prefix.clone()).map_err(|e| describe(target, e))
        };
        let files = [open(&paths[0])?, open(&paths[1])?];
        Ok(SafeWriter::new(target, files, true, guards))
    }

    fn new(target: &Path, mut files: [Writer; 2], replace: bool, guards: [RemoveOnDrop; 2]) -> SafeWriter {
        for f in &mut files {
            f.sidecar = false;
        }
        SafeWriter {
            target: target.to_owned(),
            files,
            next: 0,
            lacking: [Vec::new(), Vec::new()],
            replace,
            _guards: guards,
        }
    }

    /// The series recorded before a resume, continued by the checkpoints.
    pub fn set_prefix(&mut self, prefix: Series) {
        for f in &mut self.files {
            f.prefix = prefix.clone();
        }
    }

    /// The target path.
    pub fn path(&self) -> &Path {
        &self.target
    }

    /// Snapshots in the target file.
    pub fn snapshots(&self) -> usize {
        self.files[1 - self.next].snapshots()
    }

    /// The header, into both copies.
    pub fn header(&mut self, sim: &Simulation, meta: &Meta) -> Result<()> {
        for f in &mut self.files {
            f.header(sim, meta).map_err(|e| describe(&self.target, e))?;
        }
        Ok(())
    }

    /// Brings the copy `i` up to date with the snapshots only the other copy has.
    fn catch_up(&mut self, i: usize) -> Result<()> {
        let [a, b] = &mut self.files;
        let (to, from) = if i == 0 { (a, &*b) } else { (b, &*a) };
        for snap in self.lacking[i].drain(..) {
            to.copy_snapshot(from, &snap)?;
        }
        Ok(())
    }

    /// A snapshot of the current state, into the copy of the next checkpoint.
    pub fn snapshot(&mut self, sim: &Simulation) -> Result<()> {
        let i = self.next;
        let r = self.catch_up(i).and_then(|()| {
            let before = self.files[i].snapshots();
            self.files[i].snapshot(sim)?;
            if self.files[i].snapshots() > before
                && let Some(s) = self.files[i].snaps.last()
            {
                self.lacking[1 - i].push(s.clone());
            }
            Ok(())
        });
        r.map_err(|e| describe(&self.target, e))
    }

    /// A checkpoint into the next copy, which then atomically becomes the target file.
    pub fn checkpoint(&mut self, sim: &Simulation, complete: bool) -> Result<()> {
        let i = self.next;
        self.catch_up(i)
            .and_then(|()| self.files[i].checkpoint(sim, complete))
            .and_then(|()| self.commit(i))
            .map_err(|e| describe(&self.target, e))?;
        self.next = 1 - i;
        let f = &self.files[i];
        xdmf::write(&self.target, &f.snaps, f.particles).map_err(|e| {
            describe(&self.target, Error::Runtime(format!("cannot write the XDMF sidecar: {e}")))
        })
    }

    /// Makes copy `i` the target: a hard link under a third temporary name, renamed over the
    /// target (a rename replaces its destination atomically). Without `force`, the first
    /// commit links the target directly, which fails if a file appeared there meanwhile.
    fn commit(&mut self, i: usize) -> Result<()> {
        let copy = self.files[i].path().to_owned();
        if !self.replace {
            return match std::fs::hard_link(&copy, &self.target) {
                Ok(()) => {
                    self.replace = true;
                    Ok(())
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(input(format!(
                    "output file `{}` already exists; it was not overwritten",
                    self.target.display()
                ))),
                Err(e) => Err(Error::Runtime(format!("cannot link `{}` into place: {e}", copy.display()))),
            };
        }
        let link = beside(&self.target, "link");
        let _ = std::fs::remove_file(&link);
        std::fs::hard_link(&copy, &link).and_then(|()| std::fs::rename(&link, &self.target)).map_err(|e| {
            let _ = std::fs::remove_file(&link);
            Error::Runtime(format!("cannot move `{}` into place: {e}", copy.display()))
        })
    }

    /// Closes both copies and removes their temporary names (the target keeps the last one).
    pub fn close(self) -> Result<()> {
        let SafeWriter { target, files, _guards, .. } = self;
        let [a, b] = files;
        a.close().and(b.close()).map_err(|e| describe(&target, e))
        // `_guards` drops here and removes the temporary names.
    }
}
