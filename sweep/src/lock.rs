//! The lock of a results folder: one sweep or merge writes a folder at a time.
//!
//! The lock is an advisory lock of the operating system on `sweep.lock` (flock on Unix),
//! so it is released when its holder ends, however it ends (also SIGKILL, or a node of a
//! cluster that goes down); the file itself only tells who holds it.

use ismh_scenario::IoAction;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::error::{io_error, Result, SweepError};

/// The lock file of a folder.
pub const LOCK_FILE: &str = "sweep.lock";

/// A held lock on a folder; released when dropped.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    dir: PathBuf,
}

/// This process as a lock holder: process id and host name.
pub fn holder_text() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "an unknown host".into());
    format!("pid {} on {host}", std::process::id())
}

fn read_holder(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.read_to_string(&mut text);
    let text = text.trim();
    if text.is_empty() {
        "a process that has not yet written its id".into()
    } else {
        text.to_string()
    }
}

impl FolderLock {
    /// Takes the lock of `dir` (which must exist), or says who holds it.
    ///
    /// # Errors
    /// [`SweepError::Locked`] naming the folder and the holder; I/O errors.
    pub fn acquire(dir: &Path) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_error(IoAction::CreateLock, &path))?;
        // A few tries: a status query holds a shared lock for a moment.
        let mut tries = 0;
        loop {
            match file.try_lock() {
                Ok(()) => break,
                Err(TryLockError::WouldBlock) if tries < 20 => {
                    tries += 1;
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
                Err(TryLockError::WouldBlock) => {
                    return Err(SweepError::Locked {
                        folder: dir.to_path_buf(),
                        holder: read_holder(&mut file),
                    })
                }
                Err(TryLockError::Error(e)) => return Err(io_error(IoAction::Lock, &path)(e)),
            }
        }
        // Who holds it is information only: a full disk must not stop the sweep here.
        let _ = file
            .set_len(0)
            .and_then(|()| file.write_all(format!("{}\n", holder_text()).as_bytes()));
        Ok(FolderLock {
            _file: file,
            dir: dir.to_path_buf(),
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// Who holds the lock of `dir` now, without taking it or creating anything; `None` when
/// nobody does (or the folder has no lock file).
pub fn holder(dir: &Path) -> Option<String> {
    let mut file = File::open(dir.join(LOCK_FILE)).ok()?;
    match file.try_lock_shared() {
        Ok(()) => None,
        Err(TryLockError::WouldBlock) => Some(read_holder(&mut file)),
        Err(TryLockError::Error(_)) => None,
    }
}
