//! Verdicts and exit codes (DESIGN.md section 4).

use crate::label::{Label, RowMeaning};
use serde::{Deserialize, Serialize};

/// What was violated at a counterexample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Violated {
    /// Row `row` of the safe set is exceeded by `excess` (in the row's
    /// units) after one step. Build it with [`Violated::containment`].
    Containment {
        row: usize,
        excess: f64,
        /// What the row protects (`other` in files written without labels).
        #[serde(default)]
        label: Label,
        /// `excess` in the label's unit (m, m/s or m/s²); absent for `other`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        physical_excess: Option<f64>,
        /// For a safe set that is a union of pieces: the piece whose row
        /// it is, the one `z+` misses least (`z+` lies in no piece); absent
        /// for one polytope.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        piece: Option<usize>,
    },
    /// The command is NaN or infinite.
    NonFiniteCommand,
    /// A run-time error of the controller code (CBMC property description).
    RuntimeError {
        property: String,
        description: String,
    },
}

impl Violated {
    /// Row `row`, whose meaning is `meaning`, exceeded by `excess`.
    pub fn containment(row: usize, excess: f64, meaning: RowMeaning) -> Violated {
        Violated::Containment {
            row,
            excess,
            label: meaning.label,
            physical_excess: meaning.physical(excess),
            piece: None,
        }
    }

    /// This violation, of a row of piece `piece` of a union.
    pub fn in_piece(self, piece: usize) -> Violated {
        match self {
            Violated::Containment {
                row,
                excess,
                label,
                physical_excess,
                ..
            } => Violated::Containment {
                row,
                excess,
                label,
                physical_excess,
                piece: Some(piece),
            },
            other => other,
        }
    }
}

/// A concrete counterexample: a person can replay it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Counterexample {
    /// `[v, v_T, h, a_1..a_k]`.
    pub state: Vec<f64>,
    pub a_t: f64,
    pub w: f64,
    /// The command the controller returned, before saturation (`"NaN"`,
    /// `"inf"` or `"-inf"` in JSON when it is not finite: JSON has no such numbers).
    #[serde(with = "maybe_finite")]
    pub command: f64,
    pub violated: Violated,
    /// The native replay of the controller reproduced the violation.
    pub replayed: bool,
}

/// A double that may be NaN or infinite, as a JSON number or string.
mod maybe_finite {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if *x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Num(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Num(x) => Ok(x),
            Repr::Text(t) => match t.as_str() {
                "NaN" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                _ => Err(serde::de::Error::custom(format!(
                    "command {t:?}: expected a number, \"NaN\", \"inf\" or \"-inf\""
                ))),
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "verdict", rename_all = "UPPERCASE")]
pub enum Verdict {
    Safe,
    Unsafe { counterexample: Box<Counterexample> },
    Inconclusive { reason: String },
}

impl Verdict {
    pub fn label(&self) -> &'static str {
        match self {
            Verdict::Safe => "SAFE",
            Verdict::Unsafe { .. } => "UNSAFE",
            Verdict::Inconclusive { .. } => "INCONCLUSIVE",
        }
    }
}

/// Exit status of `cargo portcheck` for a set of verdicts.
pub mod exit {
    pub const SAFE: i32 = 0;
    pub const ERROR: i32 = 1;
    pub const USAGE: i32 = 2;
    pub const UNSAFE: i32 = 10;
    pub const INCONCLUSIVE: i32 = 20;
}

pub fn exit_code<'a>(verdicts: impl IntoIterator<Item = &'a Verdict>) -> i32 {
    let mut code = exit::SAFE;
    for v in verdicts {
        match v {
            Verdict::Unsafe { .. } => return exit::UNSAFE,
            Verdict::Inconclusive { .. } => code = exit::INCONCLUSIVE,
            Verdict::Safe => {}
        }
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn exit_codes_follow_design() {
        let inc = Verdict::Inconclusive {
            reason: "timeout".into(),
        };
        let uns = Verdict::Unsafe {
            counterexample: Box::new(Counterexample {
                state: vec![0.0; 3],
                a_t: 0.0,
                w: 0.0,
                command: 0.0,
                violated: Violated::NonFiniteCommand,
                replayed: true,
            }),
        };
        assert_eq!(exit_code([&Verdict::Safe]), 0);
        assert_eq!(exit_code([&Verdict::Safe, &inc]), 20);
        assert_eq!(exit_code([&inc, &uns, &Verdict::Safe]), 10);
        assert_eq!(exit_code(std::iter::empty()), 0);
    }

    #[test]
    fn non_finite_commands_round_trip_through_json() {
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -2.5] {
            let c = Counterexample {
                state: vec![1.0; 3],
                a_t: 0.0,
                w: 0.0,
                command: x,
                violated: Violated::NonFiniteCommand,
                replayed: true,
            };
            let j = serde_json::to_string(&c).unwrap();
            let back: Counterexample = serde_json::from_str(&j).unwrap();
            assert!(
                back.command == x || (x.is_nan() && back.command.is_nan()),
                "{j}"
            );
        }
        let bad = r#"{"state":[],"a_t":0,"w":0,"command":"big","violated":{"kind":"non-finite-command"},"replayed":true}"#;
        assert!(serde_json::from_str::<Counterexample>(bad).is_err());
    }
}
