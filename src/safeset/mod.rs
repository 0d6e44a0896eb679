//! The safe-set file (DESIGN.md section 3).
//!
//! `S = { z : A z <= b }` in the state order of DESIGN.md section 1. A set of
//! the `paper` profile is written as `portcheck.safeset/1` (`A`, `b`), one of
//! the `physical` profile as `portcheck.safeset/2` (`profile`, `exits`,
//! `v_reacq_mps`, `pieces`); both are read. A file is only ever written with
//! a passed certificate; loading checks the schema, the shape, the
//! certificate flag, a hash over `A` and `b` (so an edited inequality is
//! caught) and, when the VHC is given, `source_hash`. [`SafeSet`] is one
//! polytope and refuses a schema-2 file with more than one piece;
//! [`union::SafeUnion`] reads every piece.

pub mod certificate;
pub mod compute;
pub mod error;
pub mod reacquisition;
pub mod slabs;
pub mod union;

use crate::config::vhc::{Boundary, LeadModel, ObjectClass, Profile, Vhc};
use crate::geometry::polytope;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const SCHEMA: &str = "portcheck.safeset/1";
/// The schema of a set that is a union of polytopes, with its profile and exits.
pub const SCHEMA_2: &str = "portcheck.safeset/2";

/// How far a lead appearing at the sensor's edge is caught (DESIGN.md section 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reacquisition {
    /// Every state at `h = h_max` with ego speed in `[0, v]` (any lead
    /// speed, any buffered commands) lies in `S`.
    UpTo(f64),
    /// Not even a stopped ego at `h = h_max` lies in `S` for every lead speed.
    Never,
}

/// Which model the set was computed for, with what that model adds.
#[derive(Debug, Clone, PartialEq)]
pub enum Semantics {
    /// The paper's linear model, every boundary a hazard (schema 1).
    Paper,
    /// Standstill; the sensor range an exit or a hazard (schema 2).
    Physical {
        sensor_range: Boundary,
        reacquisition: Reacquisition,
    },
}

impl Semantics {
    pub fn profile(&self) -> Profile {
        match self {
            Semantics::Paper => Profile::Paper,
            Semantics::Physical { .. } => Profile::Physical,
        }
    }
}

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

#[derive(Debug, Clone, PartialEq)]
pub struct SafeSet {
    pub schema: String,
    pub vhc: String,
    pub class: ObjectClass,
    pub lead_model: LeadModel,
    pub state: Vec<String>,
    /// The one polytope `A z <= b` (schema 2: its one piece).
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
    pub params: BTreeMap<String, f64>,
    pub certificate: Certificate,
    pub source_hash: String,
    pub stats: Stats,
    pub semantics: Semantics,
}

/// The file of schema 1 (also the paper profile's output).
#[derive(Serialize, Deserialize)]
struct FileV1 {
    schema: String,
    vhc: String,
    class: ObjectClass,
    lead_model: LeadModel,
    state: Vec<String>,
    #[serde(rename = "A")]
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
    params: BTreeMap<String, f64>,
    certificate: Certificate,
    source_hash: String,
    stats: Stats,
}

/// The file of schema 2.
#[derive(Serialize, Deserialize)]
struct FileV2 {
    schema: String,
    vhc: String,
    class: ObjectClass,
    lead_model: LeadModel,
    state: Vec<String>,
    profile: Profile,
    /// The ODD boundaries that are exits (`"h_max"` or none).
    exits: Vec<String>,
    /// Largest ego speed at which a lead appearing at `h_max` is caught
    /// (`null`: not even at standstill).
    v_reacq_mps: Option<f64>,
    pieces: Vec<Piece>,
    params: BTreeMap<String, f64>,
    certificate: Certificate,
    source_hash: String,
    stats: Stats,
}

#[derive(Deserialize)]
struct SchemaOnly {
    schema: String,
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

/// One polytope `{ z : A z <= b }` of a set, in state coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Piece {
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
}

impl Piece {
    /// Largest violation `max_i (A_i z - b_i)` (<= 0 inside; NaN counts as outside).
    pub fn excess(&self, z: &[f64]) -> f64 {
        polytope::worst_row(&self.a, &self.b, z).1
    }
}

/// The text of a set file.
pub(crate) fn read(path: &Path) -> Result<String, SafeSetError> {
    std::fs::read_to_string(path).map_err(|source| SafeSetError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The certified hash of the pieces: [`set_hash`] of the one piece, or of
/// every piece in order (prefixed by their count).
pub fn pieces_hash(pieces: &[Piece]) -> String {
    match pieces {
        [one] => set_hash(&one.a, &one.b),
        _ => {
            use sha2::{Digest, Sha256};
            let mut h = Sha256::new();
            h.update(b"portcheck.pieces\0");
            h.update((pieces.len() as u64).to_le_bytes());
            for p in pieces {
                h.update(set_hash(&p.a, &p.b).as_bytes());
            }
            let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
            format!("sha256:{hex}")
        }
    }
}

/// Why a consumer that uses one polytope refuses a union of `count`.
pub fn refusal(count: usize, who: &str) -> String {
    format!(
        "the set is a union of {count} polytopes and {who} uses one polytope; recompute the set with \
         `cargo portcheck rcis` (it writes one polytope), or certify the union with `cargo portcheck rcis --verify FILE`"
    )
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
        polytope::worst_row(&self.a, &self.b, z)
    }

    pub fn contains(&self, z: &[f64], tol: f64) -> bool {
        self.violation(z).1 <= tol
    }

    /// Deterministic JSON text of the file.
    pub fn to_json(&self) -> String {
        self.to_json_with(vec![Piece {
            a: self.a.clone(),
            b: self.b.clone(),
        }])
    }

    /// The JSON text of the file with these pieces (schema 2; a paper set
    /// is one polytope and writes its own `A`, `b`).
    pub(crate) fn to_json_with(&self, pieces: Vec<Piece>) -> String {
        let c = self.clone();
        let mut s = match c.semantics {
            Semantics::Paper => serde_json::to_string_pretty(&FileV1 {
                schema: SCHEMA.into(),
                vhc: c.vhc,
                class: c.class,
                lead_model: c.lead_model,
                state: c.state,
                a: c.a,
                b: c.b,
                params: c.params,
                certificate: c.certificate,
                source_hash: c.source_hash,
                stats: c.stats,
            }),
            Semantics::Physical {
                sensor_range,
                reacquisition,
            } => serde_json::to_string_pretty(&FileV2 {
                schema: SCHEMA_2.into(),
                vhc: c.vhc,
                class: c.class,
                lead_model: c.lead_model,
                state: c.state,
                profile: Profile::Physical,
                exits: match sensor_range {
                    Boundary::Exit => vec!["h_max".into()],
                    Boundary::Hazard => Vec::new(),
                },
                v_reacq_mps: match reacquisition {
                    Reacquisition::UpTo(v) => Some(v),
                    Reacquisition::Never => None,
                },
                pieces,
                params: c.params,
                certificate: c.certificate,
                source_hash: c.source_hash,
                stats: c.stats,
            }),
        }
        .expect("safe set serialises");
        s.push('\n');
        s
    }

    /// What the set's boundaries mean, in words: "sensor range 220 m (an
    /// exit); re-acquisition safe up to 31.0 m/s".
    pub fn boundaries_in_words(&self) -> String {
        let h_max = self.params.get("h_max").copied().unwrap_or(f64::NAN);
        match &self.semantics {
            Semantics::Paper => "paper profile: every boundary a hazard".into(),
            Semantics::Physical {
                sensor_range: Boundary::Hazard,
                ..
            } => format!("physical profile; sensor range {h_max} m a hazard"),
            Semantics::Physical {
                sensor_range: Boundary::Exit,
                reacquisition: Reacquisition::UpTo(v),
            } => format!(
                "physical profile; sensor range {h_max} m (an exit); re-acquisition safe up to {v:.1} m/s ({:.0} km/h)",
                v * 3.6
            ),
            Semantics::Physical {
                sensor_range: Boundary::Exit,
                reacquisition: Reacquisition::Never,
            } => format!(
                "physical profile; sensor range {h_max} m (an exit); a lead appearing there is not caught even at \
                 standstill, so leaving the sensor range is a hazard for every job"
            ),
        }
    }

    /// Whether leaving the sensor range is benign for a job with set speed
    /// `v_d` (DESIGN.md section 2: only when the ego cannot be faster than
    /// `v_reacq` when a lead reappears). The checkers prove over all of `S`,
    /// where the ego may drive up to `v_max`, so the exit is benign for a job
    /// only when `max(v_max, v_d) <= v_reacq`; otherwise it is a hazard,
    /// with the reason in words.
    pub fn sensor_range_for(&self, v_d: f64) -> (Boundary, Option<String>) {
        let Semantics::Physical {
            sensor_range: Boundary::Exit,
            reacquisition,
        } = self.semantics
        else {
            return (Boundary::Hazard, None);
        };
        let p = |k: &str| self.params.get(k).copied().unwrap_or(f64::NAN);
        let (h_max, v_max) = (p("h_max"), p("v_max"));
        let top = v_max.max(v_d);
        let why = match reacquisition {
            Reacquisition::UpTo(v) if top <= v => return (Boundary::Exit, None),
            Reacquisition::UpTo(v) => format!(
                "{} {}: a lead appearing at {h_max} m cannot be avoided above {v:.1} m/s; set speed {v_d:.1} m/s, \
                 the set reaches {v_max:.1} m/s, so leaving the sensor range is checked as a hazard",
                self.vhc, self.class
            ),
            Reacquisition::Never => format!(
                "{} {}: a lead appearing at {h_max} m is not avoided even at standstill, so leaving the sensor \
                 range is checked as a hazard",
                self.vhc, self.class
            ),
        };
        (Boundary::Hazard, Some(why))
    }

    /// The schema of the set's file: 1 for the paper profile, 2 otherwise.
    pub fn schema_of(semantics: &Semantics) -> &'static str {
        match semantics {
            Semantics::Paper => SCHEMA,
            Semantics::Physical { .. } => SCHEMA_2,
        }
    }

    pub fn write(&self, path: &Path) -> Result<(), SafeSetError> {
        write_certified(path, &self.certificate, &self.to_json())
    }

    /// Parse and validate the file's own consistency (not the VHC). A
    /// union of more than one polytope is refused: this type is one
    /// polytope, for the consumers that use one ([`union::SafeUnion`] reads
    /// every piece).
    pub fn from_json(path: &Path, text: &str) -> Result<SafeSet, SafeSetError> {
        Ok(SafeSet::from_json_pieces(path, text, Pieces::One)?.0)
    }

    /// Parse and validate a file of either schema: the set (its `A`, `b`
    /// the first piece) and every piece; more than one piece only when
    /// `accept` says so.
    pub(crate) fn from_json_pieces(
        path: &Path,
        text: &str,
        accept: Pieces,
    ) -> Result<(SafeSet, Vec<Piece>), SafeSetError> {
        let parse = |e: serde_json::Error| SafeSetError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            message: e.to_string(),
        };
        let bad = |message: String| SafeSetError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let schema = serde_json::from_str::<SchemaOnly>(text)
            .map_err(parse)?
            .schema;
        let pieces: Vec<Piece>;
        let set = match schema.as_str() {
            SCHEMA => {
                let f: FileV1 = serde_json::from_str(text).map_err(parse)?;
                pieces = vec![Piece {
                    a: f.a.clone(),
                    b: f.b.clone(),
                }];
                SafeSet {
                    schema: f.schema,
                    vhc: f.vhc,
                    class: f.class,
                    lead_model: f.lead_model,
                    state: f.state,
                    a: f.a,
                    b: f.b,
                    params: f.params,
                    certificate: f.certificate,
                    source_hash: f.source_hash,
                    stats: f.stats,
                    semantics: Semantics::Paper,
                }
            }
            SCHEMA_2 => {
                let f: FileV2 = serde_json::from_str(text).map_err(parse)?;
                let semantics = match f.profile {
                    Profile::Paper => Semantics::Paper,
                    Profile::Physical => {
                        let sensor_range = match f.exits.iter().map(String::as_str).collect::<Vec<_>>()[..] {
                            [] => Boundary::Hazard,
                            ["h_max"] => Boundary::Exit,
                            _ => {
                                return Err(bad(format!(
                                    "exits are {:?}; the only boundary that can be an exit is \"h_max\"",
                                    f.exits
                                )))
                            }
                        };
                        let reacquisition = match f.v_reacq_mps {
                            Some(v) if v.is_finite() && v >= 0.0 => Reacquisition::UpTo(v),
                            None => Reacquisition::Never,
                            Some(v) => {
                                return Err(bad(format!(
                                    "v_reacq_mps is {v}; it must be a speed >= 0 or null"
                                )))
                            }
                        };
                        Semantics::Physical {
                            sensor_range,
                            reacquisition,
                        }
                    }
                };
                pieces = f.pieces;
                if accept == Pieces::One && pieces.len() > 1 {
                    return Err(bad(refusal(pieces.len(), "this part of portcheck")));
                }
                let Some(first) = pieces.first() else {
                    return Err(bad("`pieces` is empty; a set has at least one piece".into()));
                };
                let piece = first.clone();
                SafeSet {
                    schema: f.schema,
                    vhc: f.vhc,
                    class: f.class,
                    lead_model: f.lead_model,
                    state: f.state,
                    a: piece.a,
                    b: piece.b,
                    params: f.params,
                    certificate: f.certificate,
                    source_hash: f.source_hash,
                    stats: f.stats,
                    semantics,
                }
            }
            other => {
                return Err(bad(format!(
                    "schema is {other:?}, expected {SCHEMA:?} or {SCHEMA_2:?}"
                )))
            }
        };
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
        for (k, p) in pieces.iter().enumerate() {
            let of = if pieces.len() > 1 {
                format!("piece {k}: ")
            } else {
                String::new()
            };
            if p.a.len() != p.b.len() || p.a.is_empty() {
                return Err(bad(format!(
                    "{of}A has {} rows and b has {}; both must be equal and non-zero",
                    p.a.len(),
                    p.b.len()
                )));
            }
            for (i, row) in p.a.iter().enumerate() {
                if row.len() != set.dim() {
                    return Err(bad(format!(
                        "{of}row {i} of A has {} entries, the state has {}",
                        row.len(),
                        set.dim()
                    )));
                }
                if row.iter().chain([&p.b[i]]).any(|x| !x.is_finite()) {
                    return Err(bad(format!("{of}row {i} has a non-finite entry")));
                }
            }
        }
        if !set.certificate.checked {
            return Err(bad("the certificate is not checked: this is not a safe set; recompute it with `cargo portcheck rcis`".into()));
        }
        if set.certificate.set_hash != pieces_hash(&pieces) {
            return Err(bad(
                "the inequalities do not match the certified set_hash (the file was edited after certification); \
                 recompute it with `cargo portcheck rcis` or check it with `cargo portcheck rcis --verify`"
                    .into(),
            ));
        }
        Ok((set, pieces))
    }

    pub fn load(path: &Path) -> Result<SafeSet, SafeSetError> {
        SafeSet::from_json(path, &read(path)?)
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

/// How many pieces a reader accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Pieces {
    /// One polytope ([`SafeSet`]).
    One,
    /// A union ([`union::SafeUnion`]).
    Any,
}

/// Write a set's file text, only with its certificate; write then rename
/// so that a crash never leaves half a file behind.
pub(crate) fn write_certified(
    path: &Path,
    certificate: &Certificate,
    text: &str,
) -> Result<(), SafeSetError> {
    assert!(
        certificate.checked,
        "a safe set is written only with its certificate"
    );
    let io = |source| SafeSetError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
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
