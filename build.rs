//! The engine's fingerprint for the verdict cache: one SHA-256 over every
//! file of the library's sources, the templates and the workspace crates the
//! verdicts are computed with. Any change to any of them makes every cached
//! verdict a miss (conservative by construction: no hand-kept file list).

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

const TREES: &[&str] = &[
    "src",
    "templates",
    "crates/portcheck-build/src",
    "crates/portcheck-float/src",
    "crates/portcheck-results/src",
];

fn files_below(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files_below(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
    );
    let mut files = Vec::new();
    for t in TREES {
        println!("cargo:rerun-if-changed={t}");
        files_below(&root.join(t), &mut files);
    }
    files.sort();
    let mut h = Sha256::new();
    for f in &files {
        let name = f
            .strip_prefix(&root)
            .unwrap_or(f)
            .to_string_lossy()
            .into_owned();
        let bytes = std::fs::read(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    let digest: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    println!("cargo:rustc-env=PORTCHECK_ENGINE_DIGEST={digest}");
    println!("cargo:rustc-env=PORTCHECK_ENGINE_FILES={}", files.len());
}
