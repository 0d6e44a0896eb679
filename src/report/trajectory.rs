//! A counterexample run on in closed loop: the controller (natively, through
//! [`Replay`]) and the model of DESIGN.md section 1 over the following cycles.
//!
//! The first step uses the counterexample's lead acceleration and
//! disturbance; later steps keep them (the lead acceleration clipped to the
//! interval admissible at the lead's speed), so the run shows what the
//! worst case of the first step goes on to do. It stops early when the
//! controller returns no finite command or the replay fails.

use crate::check::replay::Replay;
use crate::config::model::Model;
use crate::safeset::SafeSet;
use portcheck_results::verdict::Counterexample;
use std::time::Duration;

#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Time of each state [s], from 0.
    pub t: Vec<f64>,
    /// States `z_0 = counterexample, z_1, ...`.
    pub z: Vec<Vec<f64>>,
    /// Controller command at each state (before saturation); one fewer than
    /// states when the run ended on a state it was not evaluated at.
    pub command: Vec<f64>,
    /// Lead acceleration applied after each state.
    pub a_t: Vec<f64>,
    pub w: f64,
    /// `max_i (A_i z - b_i)` of each state (> 0: outside `S`).
    pub excess: Vec<f64>,
    /// Why the run ended before `cycles`, if it did.
    pub stopped: Option<String>,
}

/// Run `cycles` steps from the counterexample.
pub fn run(
    model: &Model,
    set: &SafeSet,
    replay: &Replay,
    cx: &Counterexample,
    cycles: usize,
    timeout: Duration,
) -> Trajectory {
    let mut z = cx.state.clone();
    let mut tr = Trajectory {
        t: vec![0.0],
        z: vec![z.clone()],
        command: vec![],
        a_t: vec![],
        w: cx.w,
        excess: vec![set.violation(&z).1],
        stopped: None,
    };
    for k in 0..cycles {
        let a = match replay.run(std::slice::from_ref(&z), timeout) {
            Ok(b) => match b.commands.first() {
                Some(&a) => a,
                None => {
                    tr.stopped = Some(format!("the controller stopped at cycle {k}: {:?}", b.stop));
                    break;
                }
            },
            Err(e) => {
                tr.stopped = Some(format!("native replay failed: {e}"));
                break;
            }
        };
        tr.command.push(a);
        if !a.is_finite() {
            tr.stopped = Some(format!("the command at cycle {k} is {a}"));
            break;
        }
        let (lo, hi) = model.lead_interval(z[1]);
        let a_t = if k == 0 { cx.a_t } else { cx.a_t.clamp(lo, hi) };
        tr.a_t.push(a_t);
        z = model.step(&z, model.sat(a), a_t, cx.w);
        tr.t.push((k + 1) as f64 * model.vhc.t_s);
        tr.excess.push(set.violation(&z).1);
        tr.z.push(z.clone());
    }
    tr
}

impl Trajectory {
    /// First cycle whose state is outside `S` by more than `tol`.
    pub fn leaves_at(&self, tol: f64) -> Option<usize> {
        self.excess.iter().position(|e| *e > tol)
    }
}
