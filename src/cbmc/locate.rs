//! Find the CBMC binary and check that it is recent enough.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Oldest CBMC whose JSON output and checks we rely on.
pub const MIN_VERSION: (u32, u32, u32) = (5, 95, 0);

/// What to do when CBMC is missing, in one sentence.
pub const INSTALL_HINT: &str =
    "provision it without root with `cargo portcheck setup` (CBMC 6.6 into \
~/.local/share/portcheck/cbmc), or point PORTCHECK_CBMC at a cbmc >= 5.95 binary";

/// A located CBMC binary.
#[derive(Debug, Clone, PartialEq)]
pub struct Cbmc {
    pub path: PathBuf,
    pub version: (u32, u32, u32),
    /// Where it was found (`PORTCHECK_CBMC`, `PATH` or the provisioned prefix).
    pub source: String,
}

#[derive(Debug, thiserror::Error)]
pub enum CbmcError {
    #[error("CBMC not found (looked at: {}); {INSTALL_HINT}", tried.join("; "))]
    NotFound { tried: Vec<String> },
    #[error("{path} (from {source_name}) did not run `--version`: {message}; {INSTALL_HINT}")]
    Broken {
        path: PathBuf,
        source_name: String,
        message: String,
    },
    #[error(
        "{path} (from {source_name}) is CBMC {}.{}.{}, portcheck needs >= {}.{}.{}; {INSTALL_HINT}",
        version.0, version.1, version.2, MIN_VERSION.0, MIN_VERSION.1, MIN_VERSION.2
    )]
    TooOld {
        path: PathBuf,
        source_name: String,
        version: (u32, u32, u32),
    },
}

/// Parse the first `X.Y[.Z]` of `cbmc --version` output ("6.6.0 (cbmc-6.6.0)").
pub fn parse_version(text: &str) -> Option<(u32, u32, u32)> {
    let word = text
        .split_whitespace()
        .find(|w| w.chars().next().is_some_and(|c| c.is_ascii_digit()))?;
    let mut it = word.split('.').map(|p| {
        p.chars()
            .take_while(|c| c.is_ascii_digit())
            .collect::<String>()
    });
    let major = it.next()?.parse().ok()?;
    let minor = it.next()?.parse().ok()?;
    let patch = it.next().and_then(|p| p.parse().ok()).unwrap_or(0);
    Some((major, minor, patch))
}

impl Cbmc {
    /// `PORTCHECK_CBMC`, then `PATH`, then the provisioned prefix
    /// `~/.local/share/portcheck/cbmc/bin/cbmc`. The first candidate that
    /// exists decides: a broken or too old binary there is an error (it is
    /// what the user configured), not a reason to silently try the next one.
    pub fn locate() -> Result<Cbmc, CbmcError> {
        let mut tried = Vec::new();
        if let Some(p) = std::env::var_os("PORTCHECK_CBMC").filter(|p| !p.is_empty()) {
            let p = PathBuf::from(p);
            if p.is_file() {
                return Cbmc::probe(&p, "PORTCHECK_CBMC");
            }
            tried.push(format!("PORTCHECK_CBMC={} (no such file)", p.display()));
        } else {
            tried.push("PORTCHECK_CBMC (unset)".into());
        }
        if let Some(path) = std::env::var_os("PATH") {
            for dir in std::env::split_paths(&path) {
                let p = dir.join("cbmc");
                if p.is_file() {
                    return Cbmc::probe(&p, "PATH");
                }
            }
        }
        tried.push("cbmc on PATH (none)".into());
        if let Some(prefix) = portcheck_build::prefix::of(portcheck_build::prefix::Tool::Cbmc) {
            let p = prefix.join("bin/cbmc");
            if p.is_file() {
                return Cbmc::probe(&p, "the provisioned prefix");
            }
            tried.push(format!("{} (no such file)", p.display()));
        }
        Err(CbmcError::NotFound { tried })
    }

    /// Run `path --version` and check the version.
    pub fn probe(path: &Path, source: &str) -> Result<Cbmc, CbmcError> {
        let broken = |message: String| CbmcError::Broken {
            path: path.to_path_buf(),
            source_name: source.to_string(),
            message,
        };
        let out = Command::new(path)
            .arg("--version")
            .output()
            .map_err(|e| broken(e.to_string()))?;
        if !out.status.success() {
            return Err(broken(format!(
                "{} ({})",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let version = parse_version(&text)
            .ok_or_else(|| broken(format!("unreadable version {:?}", text.trim())))?;
        if version < MIN_VERSION {
            return Err(CbmcError::TooOld {
                path: path.to_path_buf(),
                source_name: source.to_string(),
                version,
            });
        }
        Ok(Cbmc {
            path: path.to_path_buf(),
            version,
            source: source.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions() {
        assert_eq!(parse_version("6.6.0 (cbmc-6.6.0)\n"), Some((6, 6, 0)));
        assert_eq!(parse_version("5.95.1"), Some((5, 95, 1)));
        assert_eq!(parse_version("5.12"), Some((5, 12, 0)));
        assert_eq!(parse_version("garbage"), None);
        assert!((5, 12, 0) < MIN_VERSION && (6, 6, 0) >= MIN_VERSION);
    }

    #[test]
    fn probe_reports_missing_old_and_broken_binaries() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let e = Cbmc::probe(&dir.path().join("nope"), "PORTCHECK_CBMC")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("nope") && e.contains("cargo portcheck setup"),
            "{e}"
        );
        let old = dir.path().join("cbmc");
        std::fs::write(&old, "#!/bin/sh\necho '5.12.0 (cbmc-5.12.0)'\n").unwrap();
        std::fs::set_permissions(&old, std::fs::Permissions::from_mode(0o755)).unwrap();
        let e = Cbmc::probe(&old, "PATH").unwrap_err().to_string();
        assert!(
            e.contains("5.12.0") && e.contains(">= 5.95.0") && e.contains("cargo portcheck setup"),
            "{e}"
        );
        let e = CbmcError::NotFound {
            tried: vec!["PORTCHECK_CBMC (unset)".into()],
        }
        .to_string();
        assert!(
            e.contains("not found") && e.contains("PORTCHECK_CBMC"),
            "{e}"
        );
    }
}
