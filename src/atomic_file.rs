//! Files that concurrent jobs (threads of one run, or several runs) write
//! under the same content-derived name: each writer writes a temporary file
//! of its own and renames it into place, so a reader never sees half a file
//! and no writer removes another's temporary.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A temporary name beside `path` that no other writer uses.
pub fn temporary(path: &Path) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(
        ".{}.{}.tmp",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    PathBuf::from(tmp)
}

/// Move the finished temporary `tmp` to `path` (removing it on failure).
pub fn commit(tmp: &Path, path: &Path) -> std::io::Result<()> {
    std::fs::rename(tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(tmp);
    })
}

/// Write `bytes` to `path` atomically (the directory must exist).
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary(path);
    std::fs::write(&tmp, bytes)?;
    commit(&tmp, path)
}
