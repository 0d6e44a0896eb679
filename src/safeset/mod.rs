//! The safe-set file (`portcheck.safeset/1`, DESIGN.md section 3).
//!
//! `S = { z : A z <= b }` in the state order of DESIGN.md section 1. A file is
//! only ever written with a passed certificate; loading checks the schema,
//! the shape, the certificate flag, a hash over `A` and `b` (so an edited
//! inequality is caught) and, when the VHC is given, `source_hash`.

pub mod compute;

use crate::config::vhc::{LeadModel, ObjectClass, Vhc};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const SCHEMA: &str = "portcheck.safeset/1";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    /// The independent invariance check passed.
    pub checked: bool,
    /// Margin (in scaled state units) by which `S` maps into its own shrunk copy.
    pub margin: f64,
    /// Smallest slack over all certificate LPs (>= 0 when checked).
    pub worst_slack: f64,
    /// What was checked, for a human reader.
    #[serde(default)]
    pub method: String,
    /// Hash of `A` and `b` as certified.
    #[serde(default)]
    pub set_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub iterations: usize,
    pub seconds: f64,
    pub inequalities: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafeSet {
    pub schema: String,
    pub vhc: String,
    pub class: ObjectClass,
    pub lead_model: LeadModel,
    pub state: Vec<String>,
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
    pub params: BTreeMap<String, f64>,
    pub certificate: Certificate,
    pub source_hash: String,
    pub stats: Stats,
}

#[derive(Debug, thiserror::Error)]
pub enum SafeSetError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: not a safe-set file: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// Hash of the inequalities, bit-exact.
pub fn set_hash(a: &[Vec<f64>], b: &[f64]) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update((a.len() as u64).to_le_bytes());
    for (row, r) in a.iter().zip(b) {
        h.update((row.len() as u64).to_le_bytes());
        for x in row {
            h.update(x.to_bits().to_le_bytes());
        }
        h.update(r.to_bits().to_le_bytes());
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

impl SafeSet {
    pub fn dim(&self) -> usize {
        self.state.len()
    }

    /// Delay `k` of the model this set belongs to.
    pub fn k(&self) -> usize {
        self.dim() - 3
    }

    /// Largest violation `max_i (A_i z - b_i)` (<= 0 inside).
    pub fn violation(&self, z: &[f64]) -> (usize, f64) {
        let mut worst = (0, f64::NEG_INFINITY);
        for (i, (row, r)) in self.a.iter().zip(&self.b).enumerate() {
            let s: f64 = row.iter().zip(z).map(|(x, y)| x * y).sum::<f64>() - r;
            if s > worst.1 || s.is_nan() {
                worst = (i, s);
            }
        }
        worst
    }

    pub fn contains(&self, z: &[f64], tol: f64) -> bool {
        self.violation(z).1 <= tol
    }

    /// Deterministic JSON text of the file.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("safe set serialises");
        s.push('\n');
        s
    }

    pub fn write(&self, path: &Path) -> Result<(), SafeSetError> {
        assert!(
            self.certificate.checked,
            "a safe set is written only with its certificate"
        );
        let io = |source| SafeSetError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        // Write then rename so that a crash never leaves half a file behind.
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, self.to_json()).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Parse and validate the file's own consistency (not the VHC).
    pub fn from_json(path: &Path, text: &str) -> Result<SafeSet, SafeSetError> {
        let set: SafeSet = serde_json::from_str(text).map_err(|e| SafeSetError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            message: e.to_string(),
        })?;
        let bad = |message: String| SafeSetError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        if set.schema != SCHEMA {
            return Err(bad(format!(
                "schema is {:?}, expected {SCHEMA:?}",
                set.schema
            )));
        }
        let k = set
            .state
            .len()
            .checked_sub(3)
            .ok_or_else(|| bad("state has fewer than 3 coordinates".into()))?;
        let mut want = vec!["v".to_string(), "v_T".into(), "h".into()];
        want.extend((1..=k).map(|j| format!("a_{j}")));
        if set.state != want {
            return Err(bad(format!(
                "state is [{}], expected [{}]",
                set.state.join(", "),
                want.join(", ")
            )));
        }
        if set.a.len() != set.b.len() || set.a.is_empty() {
            return Err(bad(format!(
                "A has {} rows and b has {}; both must be equal and non-zero",
                set.a.len(),
                set.b.len()
            )));
        }
        for (i, row) in set.a.iter().enumerate() {
            if row.len() != set.dim() {
                return Err(bad(format!(
                    "row {i} of A has {} entries, the state has {}",
                    row.len(),
                    set.dim()
                )));
            }
            if row.iter().chain([&set.b[i]]).any(|x| !x.is_finite()) {
                return Err(bad(format!("row {i} has a non-finite entry")));
            }
        }
        if !set.certificate.checked {
            return Err(bad("the certificate is not checked: this is not a safe set; recompute it with `cargo portcheck rcis`".into()));
        }
        if set.certificate.set_hash != set_hash(&set.a, &set.b) {
            return Err(bad(
                "the inequalities do not match the certified set_hash (the file was edited after certification); \
                 recompute it with `cargo portcheck rcis` or check it with `cargo portcheck rcis --verify`"
                    .into(),
            ));
        }
        Ok(set)
    }

    pub fn load(path: &Path) -> Result<SafeSet, SafeSetError> {
        let text = std::fs::read_to_string(path).map_err(|source| SafeSetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        SafeSet::from_json(path, &text)
    }

    /// Load and check that the file belongs to this VHC as it is now.
    pub fn load_for(path: &Path, vhc: &Vhc) -> Result<SafeSet, SafeSetError> {
        let set = SafeSet::load(path)?;
        set.matches(path, vhc)?;
        Ok(set)
    }

    pub fn matches(&self, path: &Path, vhc: &Vhc) -> Result<(), SafeSetError> {
        let bad = |message: String| SafeSetError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        if self.vhc != vhc.name || self.class != vhc.class {
            return Err(bad(format!(
                "this is the safe set of ({}, {}), not of ({}, {})",
                self.vhc, self.class, vhc.name, vhc.class
            )));
        }
        if self.source_hash != vhc.source_hash() {
            return Err(bad(format!(
                "source_hash {} does not match VHC {} ({}) as it is now ({}): the VHC or ODD file changed; \
                 recompute the set with `cargo portcheck rcis` (or `cargo xtask rcis` for the case study)",
                self.source_hash,
                vhc.name,
                vhc.class,
                vhc.source_hash()
            )));
        }
        Ok(())
    }
}

/// Where the safe set of (VHC, class) is looked up and written: beside
/// its VHC file, under [`file_name`].
pub fn beside(vhc_file: &Path, vhc: &str, class: ObjectClass) -> PathBuf {
    vhc_file
        .parent()
        .unwrap_or(Path::new("."))
        .join(file_name(vhc, class))
}

/// The conventional file name of the safe set of (VHC, class).
pub fn file_name(vhc: &str, class: ObjectClass) -> String {
    format!("{vhc}.{}.safeset.json", class.as_str())
}
