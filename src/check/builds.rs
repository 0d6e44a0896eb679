//! Native builds of a controller unit, made once per run: the replay builds
//! and the hazard scan of one unit serve every check of it in the process
//! (the pieces of a union, the cell engine after the goto evaluator, jobs
//! whose units are the same).
//!
//! A build is shared only between units that read the same inputs: the key
//! is the unit's name, flags and adapter, the state dimension, the contents
//! of its sources, of every file under its include directories and of the
//! files beside each source (where `#include "x.h"` looks first). A unit
//! whose include directories hold more than [`MAX_FILES`] files, or that
//! cannot be read, is built on its own in the caller's directory.

use crate::check::replay::{self, Hazards, Replay};
use crate::controller::CUnit;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

/// Files under a unit's include directories that the key may read.
pub const MAX_FILES: usize = 2000;

type Cells<T> = Mutex<HashMap<String, Arc<OnceLock<Result<T, String>>>>>;

/// The replay build of `unit` (`checked`: with the sanitizers), shared
/// under `shared`, or built in `own` when its inputs cannot be keyed.
pub fn replay(
    unit: &CUnit,
    n: usize,
    shared: &Path,
    own: &Path,
    checked: bool,
) -> Result<Replay, String> {
    static BUILDS: OnceLock<Cells<Replay>> = OnceLock::new();
    let build = |dir: &Path| Replay::build(unit, n, dir, checked).map_err(|e| e.to_string());
    let tag = format!("replay n={n} checked={checked}");
    match key(unit, &tag) {
        Some(k) => once(&BUILDS, &k, || build(&shared.join("native").join(&k[..16]))),
        None => build(own),
    }
}

/// The hazard scan of `unit` ([`replay::hazards`]), shared as [`replay`].
pub fn hazards(unit: &CUnit, shared: &Path, own: &Path) -> Result<Hazards, String> {
    static SCANS: OnceLock<Cells<Hazards>> = OnceLock::new();
    let scan = |dir: &Path| replay::hazards(unit, dir).map_err(|e| e.to_string());
    match key(unit, "hazards") {
        Some(k) => once(&SCANS, &k, || scan(&shared.join("native").join(&k[..16]))),
        None => scan(own),
    }
}

/// The value of `make` for `key`, made once in the process (callers of the
/// same key wait for the first).
fn once<T: Clone>(
    cells: &'static OnceLock<Cells<T>>,
    key: &str,
    make: impl FnOnce() -> Result<T, String>,
) -> Result<T, String> {
    let cell = cells
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .entry(key.to_string())
        .or_default()
        .clone();
    cell.get_or_init(make).clone()
}

/// The SHA-256 (hex) of everything a build of `unit` reads, with `tag`.
fn key(unit: &CUnit, tag: &str) -> Option<String> {
    let mut h = Sha256::new();
    let mut field = |name: &str, bytes: &[u8]| {
        h.update(name.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    field("tag", tag.as_bytes());
    field("name", unit.name.as_bytes());
    field("adapter", unit.adapter.as_bytes());
    for f in unit.cc_flags() {
        field("flag", f.as_bytes());
    }
    for s in &unit.sources {
        field("source", s.to_string_lossy().as_bytes());
        field("text", &std::fs::read(s).ok()?);
    }
    let mut files = Vec::new();
    for d in &unit.include_dirs {
        walk(d, &mut files)?;
    }
    // `#include "x.h"` also searches the including file's own directory.
    for s in &unit.sources {
        let dir = s
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        for e in std::fs::read_dir(dir).ok()? {
            let p = e.ok()?.path();
            if p.is_file() {
                files.push(p);
            }
        }
        if files.len() > MAX_FILES {
            return None;
        }
    }
    files.sort();
    files.dedup();
    for f in files {
        field("header", f.to_string_lossy().as_bytes());
        field("text", &std::fs::read(&f).ok()?);
    }
    Some(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Every file under `dir` into `out`; `None` beyond [`MAX_FILES`] or when
/// a directory cannot be read.
fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Option<()> {
    for e in std::fs::read_dir(dir).ok()? {
        let p = e.ok()?.path();
        if p.is_dir() {
            walk(&p, out)?;
        } else {
            out.push(p);
            if out.len() > MAX_FILES {
                return None;
            }
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header beside the source, and one in an include directory, are
    /// inputs of the build: editing either gives another key.
    #[test]
    fn every_file_a_build_reads_is_in_its_key() {
        let dir = tempfile::tempdir().unwrap();
        let (src, inc) = (dir.path().join("src"), dir.path().join("inc"));
        std::fs::create_dir_all(&src).unwrap();
        std::fs::create_dir_all(&inc).unwrap();
        std::fs::write(
            src.join("ctl.c"),
            "#include \"near.h\"\n#include \"far.h\"\n",
        )
        .unwrap();
        std::fs::write(src.join("near.h"), "#define A 1\n").unwrap();
        std::fs::write(inc.join("far.h"), "#define B 1\n").unwrap();
        let unit = CUnit {
            name: "ctl".into(),
            sources: vec![src.join("ctl.c")],
            include_dirs: vec![inc.clone()],
            defines: vec![],
            adapter: String::new(),
            reads_previous: false,
        };
        let k0 = key(&unit, "t").unwrap();
        assert_eq!(key(&unit, "t").unwrap(), k0);
        assert_ne!(key(&unit, "u").unwrap(), k0);
        std::fs::write(src.join("near.h"), "#define A 2\n").unwrap();
        let k1 = key(&unit, "t").unwrap();
        assert_ne!(k1, k0);
        std::fs::write(inc.join("far.h"), "#define B 2\n").unwrap();
        assert_ne!(key(&unit, "t").unwrap(), k1);
    }
}
