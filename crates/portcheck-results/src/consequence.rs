//! The consequence of an UNSAFE (DESIGN.md section 4.1) as the results
//! document records it: the hazard reached or the set exit, and the
//! closed-loop run that shows it. The search that finds it is
//! `portcheck::consequence`.

use crate::render;
use serde::{Deserialize, Serialize};

/// A boundary of the ODD that is unsafe to reach (DESIGN.md section 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hazard {
    /// `h < h_min`.
    CollisionMargin,
    /// `h < t_hmin * v`.
    Headway,
    /// `v > v_max`.
    Speeding,
}

impl Hazard {
    pub fn label(self) -> &'static str {
        match self {
            Hazard::CollisionMargin => "collision margin",
            Hazard::Headway => "headway",
            Hazard::Speeding => "speeding",
        }
    }
}

/// Lead acceleration and disturbance from cycle `from` on, until the next segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// First cycle of the segment (cycle 0 is the counterexample's step).
    pub from: usize,
    /// Lead acceleration [m/s^2] before clipping to the lead's speed range.
    pub a_t: f64,
    /// Ego disturbance [m/s^2].
    pub w: f64,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum End {
    /// The last state is in this hazard.
    Hazard { hazard: Hazard },
    /// The lead is beyond sensor range (`h > h_max`): the following task ends.
    LeadOutOfRange,
    /// The controller gave no command at the last state.
    NoCommand { reason: String },
    /// The horizon was reached.
    Horizon,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Time of each state [s], from 0.
    pub t: Vec<f64>,
    /// States `z_0 = counterexample, z_1, ...`.
    pub z: Vec<Vec<f64>>,
    /// Controller command at each state before saturation (finite); one
    /// fewer than states (the last one is not asked, or gave no command).
    pub command: Vec<f64>,
    /// Lead acceleration and disturbance applied after each state.
    pub a_t: Vec<f64>,
    pub w: Vec<f64>,
    /// `max_i (A_i z - b_i)` of each state (> 0: outside `S`).
    pub excess: Vec<f64>,
    pub end: End,
}

impl Trajectory {
    /// First cycle whose state is outside `S` by more than `tol`.
    pub fn leaves_at(&self, tol: f64) -> Option<usize> {
        self.excess.iter().position(|e| *e > tol)
    }
    /// Time of the last state [s].
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }
}

/// What the search found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Kind {
    /// A replayed trajectory reaches `hazard` at time `t` in `state`.
    Hazard {
        hazard: Hazard,
        t: f64,
        state: Vec<f64>,
    },
    /// No hazard within the horizon; the closest approach of the search.
    SetExit {
        closest_hazard: Hazard,
        closest_margin_m: f64,
        closest_t: f64,
    },
    /// Not searched.
    Unknown { reason: String },
}

/// A run of the search: its inputs and trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Witness {
    pub scenario: String,
    pub inputs: Vec<Segment>,
    pub trajectory: Trajectory,
}

/// The consequence of one UNSAFE (the `consequence` of its results record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Consequence {
    #[serde(flatten)]
    pub kind: Kind,
    pub horizon_s: f64,
    /// Sequences run.
    pub searched: usize,
    pub seconds: f64,
    /// The hazard's run, or the closest approach of a set exit.
    pub witness: Option<Witness>,
}

impl Consequence {
    /// Short form, for the verdict column: `hazard: collision margin at 7.2 s`.
    pub fn label(&self) -> String {
        match &self.kind {
            Kind::Hazard { hazard, t, .. } => format!("hazard: {} at {t:.1} s", hazard.label()),
            Kind::SetExit { .. } => "set exit".into(),
            Kind::Unknown { .. } => "consequence unknown".into(),
        }
    }

    /// One sentence for a person.
    pub fn describe(&self) -> String {
        let scenario = self
            .witness
            .as_ref()
            .map(|w| w.scenario.as_str())
            .unwrap_or("");
        match &self.kind {
            Kind::Hazard { hazard, t, state } => {
                let at = match hazard {
                    Hazard::CollisionMargin => format!("h = {:.1} m", state[2]),
                    Hazard::Headway => {
                        format!("h = {:.1} m at v = {}", state[2], render::speed(state[0]))
                    }
                    Hazard::Speeding => format!("v = {}", render::speed(state[0])),
                };
                format!(
                    "{} broken at t = {t:.1} s, {at}, {scenario}",
                    hazard.label()
                )
            }
            Kind::SetExit {
                closest_hazard,
                closest_margin_m,
                closest_t,
            } => format!(
                "no hazard within {:.0} s under {} admissible lead and disturbance sequences: the controller \
                 leaves the certified set, which may be conservative there (closest approach: {} with {closest_margin_m:.1} m to spare \
                 at t = {closest_t:.1} s, {scenario})",
                self.horizon_s,
                self.searched,
                closest_hazard.label()
            ),
            Kind::Unknown { reason } => format!("consequence not searched: {reason}"),
        }
    }
}
