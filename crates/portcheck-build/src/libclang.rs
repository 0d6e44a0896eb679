//! The libclang that bindgen loads (bindgen's `runtime` feature `dlopen`s it
//! and reads `LIBCLANG_PATH`).
//!
//! Order: `LIBCLANG_PATH` as the user set it; else the private prefix that
//! `cargo portcheck setup` fills ([`crate::prefix`]), which is then put into
//! `LIBCLANG_PATH` for bindgen; else whatever clang-sys finds on the system.
//! A libclang without its own resource directory (the one provisioned is
//! such) cannot find `<stddef.h>` and the other compiler headers, so
//! [`clang_args`] points it at the C compiler's: the same headers the native
//! build of the controller uses.

use crate::prefix::{self, Tool};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Where the libclang bindgen will load comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// `LIBCLANG_PATH`, set by the user.
    Variable(PathBuf),
    /// The private prefix provisioned by `cargo portcheck setup`.
    Provisioned(PathBuf),
    /// Neither: clang-sys searches the system's library directories.
    System,
}

impl Source {
    /// One line for `cargo portcheck doctor`.
    pub fn describe(&self) -> String {
        match self {
            Source::Variable(p) => format!("LIBCLANG_PATH={}", p.display()),
            Source::Provisioned(p) => format!("provisioned in {}", p.display()),
            Source::System => "the system's library directories".to_string(),
        }
    }
}

/// A directory holds a loadable libclang when it has `libclang.so` or a
/// versioned `libclang-N.so`/`libclang.so.N` (what clang-sys accepts).
pub fn holds_libclang(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with("libclang") && name.contains(".so")
        })
    })
}

/// Where libclang comes from, without changing anything.
pub fn locate() -> Source {
    if let Some(p) = std::env::var_os("LIBCLANG_PATH").filter(|p| !p.is_empty()) {
        return Source::Variable(PathBuf::from(p));
    }
    match prefix::of(Tool::Libclang) {
        Some(dir) if holds_libclang(&dir) => Source::Provisioned(dir),
        _ => Source::System,
    }
}

/// Make the provisioned libclang the one bindgen loads (when the user set no
/// `LIBCLANG_PATH`) and return the clang arguments every bindgen run needs.
///
/// Call it before bindgen, and in a multi-threaded program before any thread
/// starts: it may set `LIBCLANG_PATH` once.
pub fn prepare() -> Vec<String> {
    source();
    clang_args()
}

/// Where the libclang bindgen loads comes from, as found by the first call
/// (which makes a provisioned one bindgen's through `LIBCLANG_PATH`).
pub fn source() -> Source {
    static SOURCE: OnceLock<Source> = OnceLock::new();
    SOURCE
        .get_or_init(|| {
            let found = locate();
            if let Source::Provisioned(dir) = &found {
                std::env::set_var("LIBCLANG_PATH", dir);
            }
            found
        })
        .clone()
}

/// `-isystem <the C compiler's own include directory>`, when the compiler
/// names one: `<stddef.h>`, `<stdbool.h>`, `<stdarg.h>` and friends.
pub fn clang_args() -> Vec<String> {
    static ARGS: OnceLock<Vec<String>> = OnceLock::new();
    ARGS.get_or_init(|| match compiler_include_dir() {
        Some(dir) => vec!["-isystem".to_string(), dir.display().to_string()],
        None => Vec::new(),
    })
    .clone()
}

fn compiler_include_dir() -> Option<PathBuf> {
    let cc = std::env::var_os("CC")
        .filter(|c| !c.is_empty())
        .unwrap_or_else(|| "cc".into());
    let out = std::process::Command::new(cc)
        .arg("-print-file-name=include")
        .output()
        .ok()?;
    let dir = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    (out.status.success() && dir.join("stddef.h").is_file()).then_some(dir)
}

/// Load libclang now (on this thread, where bindgen then finds it loaded),
/// or say why it cannot be loaded and what to do.
pub fn load() -> Result<Source, String> {
    let source = source();
    clang_sys::load().map(|()| source.clone()).map_err(|e| {
        format!(
            "libclang cannot be loaded from {}: {}; {FIX}",
            source.describe(),
            e.trim()
        )
    })
}

/// In a build script: load libclang or stop the build with the fix, and
/// return the clang arguments for bindgen (`Builder::clang_args`).
pub fn require() -> Vec<String> {
    if let Err(e) = load() {
        panic!("{e}");
    }
    clang_args()
}

/// What to tell a user whose libclang cannot be loaded.
pub const FIX: &str =
    "provision it without root with `cargo portcheck setup`, or set LIBCLANG_PATH to the directory that holds libclang.so";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_with_a_versioned_libclang_holds_one() {
        let d = std::env::temp_dir().join(format!("portcheck-build-test-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        assert!(!holds_libclang(&d));
        std::fs::write(d.join("libclang-14.so.1"), b"").unwrap();
        assert!(holds_libclang(&d));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
