//! Writing a run file so that a killed run never leaves a damaged one (`sandstir run`).
//!
//! HDF5 updates its metadata (group B-trees, object headers, the superblock) in place and a
//! flush writes it piece by piece, so a process killed during a write or a flush can leave a
//! file that HDF5 cannot open, or whose `/final` mixes two checkpoints (both were seen with
//! SIGKILL at random times, `sandstir-cli/tests/no_lost_data.rs`). No HDF5 setting makes a
//! flush atomic; a rename is. So the run writes two private copies of the file beside the
//! target, `.NAME.a.tmp` and `.NAME.b.tmp`, and each checkpoint goes to one of them in turn: the
//! copy first catches up with the snapshot the other one received, then gets the new snapshot,
//! series, final state and P(m), is flushed, and is then hard-linked into place as `NAME` with
//! one atomic rename.
//! `NAME` is therefore always a copy that is complete up to a checkpoint and that nothing
//! writes to, whatever moment the process dies at: readers and `--resume` see the last
//! checkpoint (or, before the first one, no file, or the untouched old file with `--force`).
//!
//! The price: while the run lasts, the folder holds the two copies (one is `NAME` itself, a
//! hard link, so about twice the file's size in all), and each snapshot is written twice, the
//! second time read back from the first copy (measured in `docs/output.md`). At the end the
//! temporary names are removed; after a kill they stay, and the next run or `--resume` of
//! `NAME` replaces them.
//!
//! **One writer per file.** Two runs writing the same `NAME` would write into each other's
//! copies, so the second one is refused. The refusal must not depend on timing: checking
//! that a copy is free and then opening it leaves a gap in which another run can do the same
//! (HDF5 only locks a file once it has opened it), and a run that truncated or removed the
//! other one's copies in that gap destroyed its data. So, before it touches any copy, a run
//! takes an exclusive lock on a third file beside the target, `.NAME.lock` (an empty file,
//! created if missing, locked with `File::try_lock` and held for the writer's whole life).
//! Taking that lock is the one atomic step that decides which run owns the copies; a run that
//! cannot take it is refused at once, having changed nothing. The owner then creates each copy
//! exclusively (`create_new`, O_EXCL): a copy that is already there is a leftover of a killed
//! run (nobody else can hold the lock file), and is removed first (after a kill, one of the
//! copies is `NAME` itself, so it is unlinked, never truncated). Only the names a run created
//! itself are removed when it ends. The lock file goes last, after both copies are closed.
//!
//! The lock file is this module's own, so it works with `HDF5_USE_FILE_LOCKING=FALSE`, which
//! turns off the lock HDF5 takes on the copies. A lock file left by a killed run holds no lock
//! (the system drops a process's locks when it dies) and blocks nothing. Two further checks
//! guard against runs that do not use the lock file, or file systems without locks: a copy that
//! exists and that HDF5 holds locked is refused rather than removed, and so is a copy that
//! reappears while it is being replaced, or that HDF5 cannot lock when the run opens it.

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
    /// Whether the copy `next` was checked for readers since the last commit ([`Self::claim`]).
    claimed: bool,
    /// The temporary paths, removed when the writer is dropped (after `files` are closed).
    _guards: [RemoveOnDrop; 2],
    /// The lock that makes this run the only writer of `target`; the last field, so that it
    /// is released only after the copies are closed and their names removed.
    _lock: RunLock,
}

/// Removes a temporary name when dropped (the target keeps its own link to the data). Made
/// only for a name this run created itself (see [`create_copy`]).
#[derive(Debug)]
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `.NAME.SUFFIX.tmp` beside `target`.
pub(crate) fn beside(target: &Path, suffix: &str) -> PathBuf {
    beside_with(target, &format!("{suffix}.tmp"))
}

/// `.NAME.EXTENSION` beside `target`.
fn beside_with(target: &Path, extension: &str) -> PathBuf {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    target.with_file_name(format!(".{name}.{extension}"))
}

/// The refusal of a second writer of `target`; `held` is the file that shows the other run.
fn busy(target: &Path, held: &Path) -> Error {
    input(format!(
        "`{}` is being written by another sandstir run (it holds `{}`)",
        target.display(),
        held.display()
    ))
}

/// The exclusive right to write `target`: a lock on `.NAME.lock` beside it, held as long as
/// this value lives. Dropping it removes the name and then releases the lock, in that order
/// (see [`RunLock::take`] for why the order matters).
#[derive(Debug)]
struct RunLock {
    path: PathBuf,
    /// The open lock file: the system releases the lock when it is closed (after `drop`).
    _file: std::fs::File,
}

impl RunLock {
    /// Takes the lock of `target`, or refuses with [`busy`] when a live run holds it.
    ///
    /// The lock file is created if missing and never truncated (it stays empty). A file left
    /// by a killed run is unlocked, so `try_lock` takes it. A run that ends removes the name
    /// while it still holds the lock; another run may have opened the file just before, and
    /// would then lock a file that no longer has that name while a third run creates and locks
    /// a new one. So after locking, the name must still be the locked file, else the run tries
    /// again with whatever the name is now.
    fn take(target: &Path) -> Result<RunLock> {
        let path = beside_with(target, "lock");
        let cannot =
            |e: std::io::Error| input(format!("cannot write output file `{}`: {e}", target.display()));
        // Each retry means another run released the lock in between; a few suffice, the bound
        // only rules out spinning forever.
        for _ in 0..64 {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(cannot)?;
            match try_lock_patiently(&file) {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => return Err(busy(target, &path)),
                // A file system without locks: the exclusive creation of the copies (and
                // HDF5's own lock, where it works) is then all that separates two runs.
                Err(std::fs::TryLockError::Error(_)) => return Ok(RunLock { path, _file: file }),
            }
            match std::fs::metadata(&path) {
                Ok(now) if same_inode(&file.metadata().map_err(cannot)?, &now) => {
                    return Ok(RunLock { path, _file: file });
                }
                // Removed or replaced since it was opened: that run is over, look again.
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(cannot(e)),
            }
        }
        Err(busy(target, &path))
    }
}

/// An exclusive lock on `file`, tried for up to about 0.2 s: a live run holds its lock for
/// its whole life, so a refusal after that wait is certain, while [`being_written`] (`sandstir
/// info`, `sandstir.open`) holds a shared lock only for an instant.
fn try_lock_patiently(file: &std::fs::File) -> std::result::Result<(), std::fs::TryLockError> {
    for _ in 0..40 {
        match file.try_lock() {
            Err(std::fs::TryLockError::WouldBlock) => std::thread::sleep(std::time::Duration::from_millis(5)),
            other => return other,
        }
    }
    file.try_lock()
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Still locked here: the lock is released when `_file` is closed, right after.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether a live `sandstir run` holds the lock of `target` (`.NAME.lock`), that is, is
/// writing it now. Asked with a shared lock, taken and at once released; a run that starts
/// in that instant and finds its exclusive lock refused tries again (`RunLock::take`).
pub fn being_written(target: &Path) -> bool {
    let Ok(f) = std::fs::File::open(beside_with(target, "lock")) else { return false };
    matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock))
}

/// Whether two metadata describe the same file (device and inode).
#[cfg(unix)]
fn same_inode(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

/// Whether two metadata describe the same file: elsewhere an open file cannot be removed, so
/// the name cannot have changed.
#[cfg(not(unix))]
fn same_inode(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    true
}

/// Whether a live process is writing the existing file `tmp`: HDF5 holds an exclusive lock on
/// every file it writes unless told not to (sandstir's own writer does not lock, `write`).
/// Only a writer that does not use the lock file can be such a process, since the caller holds
/// it. Readers hold shared locks (h5py and the others, by default), which this does not count:
/// a reader of a killed run's file must not stop the run that replaces it.
fn locked_by_hdf5(tmp: &Path) -> bool {
    let Ok(f) = std::fs::OpenOptions::new().read(true).open(tmp) else { return false };
    // A file system without locks (`Error`) tells nothing: the file counts as a leftover.
    matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock))
}

/// Whether any process holds a lock on the file at `path`: a reader that opened it with
/// HDF5's default locking and has not closed it yet.
fn held_by_a_reader(path: &Path) -> bool {
    let Ok(f) = std::fs::OpenOptions::new().read(true).open(path) else { return false };
    matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock))
}

/// Creates the copy `tmp` of `target` exclusively, and returns the guard that removes it. A
/// file already there is a leftover of a killed run (the caller holds the lock of `target`):
/// it is removed, not truncated, since after a kill one copy is also `target` itself. The
/// checks refuse instead of removing what looks like another live run's copy.
fn create_copy(tmp: &Path, target: &Path) -> Result<RemoveOnDrop> {
    let cannot = |e: std::io::Error| input(format!("cannot write output file `{}`: {e}", target.display()));
    let create = || std::fs::OpenOptions::new().write(true).create_new(true).open(tmp);
    match create() {
        Ok(_) => return Ok(RemoveOnDrop(tmp.to_owned())),
        Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => return Err(cannot(e)),
        Err(_) => {}
    }
    if locked_by_hdf5(tmp) {
        return Err(busy(target, tmp));
    }
    match std::fs::remove_file(tmp) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(cannot(e)),
    }
    match create() {
        Ok(_) => Ok(RemoveOnDrop(tmp.to_owned())),
        // Created again meanwhile: another run, which did not take the lock file, got it.
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(busy(target, tmp)),
        Err(e) => Err(cannot(e)),
    }
}

/// Words a failure of HDF5 to open the copy `tmp` that this run created: a lock HDF5 cannot
/// take means another process has the file open (a run that does not use the lock file, or a
/// reader that locks), which is the refusal of a second writer, not a failed write.
fn opening(target: &Path, tmp: &Path, e: Error) -> Error {
    let msg = e.to_string().to_lowercase();
    if msg.contains("unable to lock file") || msg.contains("unable to lock the file") {
        busy(target, tmp)
    } else {
        describe(target, e)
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
        // First the lock, then the copies (module docs). Locals drop in reverse order, so on
        // an error below the lock is released last, after the copies made are removed.
        let lock = RunLock::take(target)?;
        // A renewal's byte copy that a killed run left ([`Self::claim`]); the lock makes the
        // name ours.
        let _ = std::fs::remove_file(beside(target, "new"));
        let paths = [beside(target, "a"), beside(target, "b")];
        let open = |p: &Path| -> Result<(Writer, RemoveOnDrop)> {
            let guard = create_copy(p, target)?;
            Ok((Writer::create(p, true).map_err(|e| opening(target, p, e))?, guard))
        };
        let (a, guard_a) = open(&paths[0])?;
        let (b, guard_b) = open(&paths[1])?;
        Ok(SafeWriter::new(target, [a, b], force, [guard_a, guard_b], lock))
    }

    /// Continues the run file `target` in place: both copies start as copies of it (without
    /// the snapshots after the resumed state); `target` itself is never written.
    pub fn reopen(target: &Path, keep: &[SnapMeta], prefix: Series) -> Result<SafeWriter> {
        let lock = RunLock::take(target)?;
        // A renewal's byte copy that a killed run left ([`Self::claim`]); the lock makes the
        // name ours.
        let _ = std::fs::remove_file(beside(target, "new"));
        let paths = [beside(target, "a"), beside(target, "b")];
        let open = |p: &Path| -> Result<(Writer, RemoveOnDrop)> {
            // The copies a killed run left are replaced by fresh copies of `target` (one of
            // them is `target` itself, which must not be written: it is unlinked first).
            let guard = create_copy(p, target)?;
            std::fs::copy(target, p).map_err(|e| {
                describe(target, Error::Runtime(format!("cannot copy it to `{}`: {e}", p.display())))
            })?;
            Ok((Writer::reopen(p, keep, prefix.clone()).map_err(|e| opening(target, p, e))?, guard))
        };
        let (a, guard_a) = open(&paths[0])?;
        let (b, guard_b) = open(&paths[1])?;
        Ok(SafeWriter::new(target, [a, b], true, [guard_a, guard_b], lock))
    }

    fn new(
        target: &Path,
        mut files: [Writer; 2],
        replace: bool,
        guards: [RemoveOnDrop; 2],
        lock: RunLock,
    ) -> SafeWriter {
        for f in &mut files {
            f.sidecar = false;
        }
        SafeWriter {
            target: target.to_owned(),
            files,
            next: 0,
            lacking: [Vec::new(), Vec::new()],
            replace,
            claimed: false,
            _guards: guards,
            _lock: lock,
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

    /// Makes sure that the copy the next checkpoint goes to is read by nobody, before the
    /// first write into it since it stopped being the target. A reader that opened the target
    /// two checkpoints ago and still has it open (with HDF5's default lock, which h5py, netCDF
    /// and ParaView take) holds that copy; writing into it would change the file under the
    /// reader. The copy is then replaced by a byte copy of the current target (which is
    /// complete and flushed), under the same name, and the reader keeps the file it opened.
    fn claim(&mut self, i: usize) -> Result<()> {
        if self.claimed {
            return Ok(());
        }
        self.claimed = true;
        let path = self.files[i].path().to_owned();
        if !held_by_a_reader(&path) {
            return Ok(());
        }
        let from = self.files[1 - i].path().to_owned();
        let fresh = beside(&self.target, "new");
        let _ = std::fs::remove_file(&fresh);
        let cannot = |e: std::io::Error| {
            let _ = std::fs::remove_file(&fresh);
            Error::Runtime(format!("cannot renew `{}` (a reader holds it): {e}", path.display()))
        };
        std::fs::copy(&from, &fresh).map_err(cannot)?;
        std::fs::rename(&fresh, &path).map_err(cannot)?;
        let renewed = Writer::open_copy(&path, &self.files[1 - i])?;
        let old = std::mem::replace(&mut self.files[i], renewed);
        old.close()?;
        // The new copy holds everything the target holds.
        self.lacking[i].clear();
        Ok(())
    }

    /// A snapshot of the current state, into the copy of the next checkpoint.
    pub fn snapshot(&mut self, sim: &Simulation) -> Result<()> {
        let i = self.next;
        let r = self.claim(i).and_then(|()| self.catch_up(i)).and_then(|()| {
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
        self.claim(i)
            .and_then(|()| self.catch_up(i))
            .and_then(|()| self.files[i].checkpoint(sim, complete))
            .and_then(|()| self.commit(i))
            .map_err(|e| describe(&self.target, e))?;
        self.next = 1 - i;
        self.claimed = false;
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
        let SafeWriter { target, files, _guards, _lock, .. } = self;
        let [a, b] = files;
        let closed = a.close().and(b.close()).map_err(|e| describe(&target, e));
        // The temporary names go first, then the lock (module docs).
        drop(_guards);
        drop(_lock);
        closed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder, removed when dropped.
    struct Dir(PathBuf);

    impl Dir {
        fn new(name: &str) -> Dir {
            let d = std::env::temp_dir().join(format!("sandstir-io-swap-{}-{name}", std::process::id()));
            let _ = std::fs::remove_dir_all(&d);
            std::fs::create_dir_all(&d).expect("mkdir");
            Dir(d)
        }

        /// The names in the folder, sorted.
        fn names(&self) -> Vec<String> {
            let mut v: Vec<String> = std::fs::read_dir(&self.0)
                .expect("ls")
                .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn refused(r: Result<SafeWriter>) -> String {
        match r {
            Err(Error::Input(m)) => m,
            other => panic!("not refused as input: {other:?}"),
        }
    }

    #[test]
    fn a_second_writer_is_refused_and_touches_nothing() {
        let d = Dir::new("second");
        let t = d.0.join("t.h5");
        let first = SafeWriter::create(&t, false).expect("first writer");
        let held = d.names();
        assert_eq!(held, [".t.h5.a.tmp", ".t.h5.b.tmp", ".t.h5.lock"]);
        let sizes = |names: &[String]| -> Vec<u64> {
            names.iter().map(|n| std::fs::metadata(d.0.join(n)).expect("stat").len()).collect()
        };
        let before = sizes(&held);
        for second in [SafeWriter::create(&t, true), SafeWriter::reopen(&t, &[], Series::default())] {
            let m = refused(second);
            assert!(m.contains("`") && m.contains("is being written by another sandstir run"), "{m}");
            assert_eq!(d.names(), held, "the first writer's files are all there");
            assert_eq!(sizes(&held), before, "and none was truncated");
        }
        drop(first);
        assert!(d.names().is_empty(), "left: {:?}", d.names());
        // Once the first writer is gone, the file can be written again.
        drop(SafeWriter::create(&t, false).expect("after the first writer"));
        assert!(d.names().is_empty(), "left: {:?}", d.names());
    }

    #[test]
    fn a_killed_runs_leftovers_block_nothing_and_the_old_file_stays_until_replaced() {
        // What SIGKILL leaves: the target hard-linked to one copy, the other copy, and an
        // unlocked lock file.
        let d = Dir::new("leftovers");
        let t = d.0.join("t.h5");
        let old: Vec<u8> = (0..4096u32).map(|i| (i % 251) as u8).collect();
        std::fs::write(&t, &old).expect("write");
        std::fs::hard_link(&t, d.0.join(".t.h5.a.tmp")).expect("link");
        std::fs::write(d.0.join(".t.h5.b.tmp"), b"half a checkpoint").expect("write");
        std::fs::write(d.0.join(".t.h5.lock"), b"").expect("write");
        // Killed while renewing a copy a reader held (`claim`).
        std::fs::write(d.0.join(".t.h5.new.tmp"), b"half a byte copy").expect("write");
        let w = SafeWriter::create(&t, true).expect("the leftovers do not block");
        assert!(std::fs::read(&t).expect("read") == old, "the old file changed before the first checkpoint");
        drop(w);
        assert_eq!(d.names(), ["t.h5"]);
        assert!(std::fs::read(&t).expect("read") == old, "the old file changed");
    }

    #[test]
    fn a_copy_locked_by_another_process_is_refused_not_removed() {
        // A writer that does not use the lock file (HDF5 locks the copy it writes).
        let d = Dir::new("hdf5-locked");
        let t = d.0.join("t.h5");
        let copy = d.0.join(".t.h5.b.tmp");
        std::fs::write(&copy, b"another run's copy").expect("write");
        let other = std::fs::File::open(&copy).expect("open");
        other.try_lock().expect("lock");
        let m = refused(SafeWriter::create(&t, true));
        assert!(m.contains("is being written by another sandstir run") && m.contains(".t.h5.b.tmp"), "{m}");
        assert_eq!(d.names(), [".t.h5.b.tmp"], "only the other run's copy is left");
        assert_eq!(std::fs::read(&copy).expect("read"), b"another run's copy");
    }
}
