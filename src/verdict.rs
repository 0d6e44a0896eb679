//! Verdicts and exit codes (DESIGN.md section 4).

use serde::{Deserialize, Serialize};

/// What was violated at a counterexample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Violated {
    /// Row `row` of the safe set is exceeded by `excess` after one step.
    Containment { row: usize, excess: f64 },
    /// The command is NaN or infinite.
    NonFiniteCommand,
    /// A run-time error of the controller code (CBMC property description).
    RuntimeError {
        property: String,
        description: String,
    },
}

/// A concrete counterexample: a person can replay it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Counterexample {
    /// `[v, v_T, h, a_1..a_k]`.
    pub state: Vec<f64>,
    pub a_t: f64,
    pub w: f64,
    /// The command the controller returned, before saturation.
    pub command: f64,
    pub violated: Violated,
    /// The native replay of the controller reproduced the violation.
    pub replayed: bool,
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
}
