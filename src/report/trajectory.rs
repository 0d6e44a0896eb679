//! A counterexample run on in closed loop for the reports: the run of its
//! consequence ([`crate::consequence`]) when the results carry one, else the
//! counterexample's own lead acceleration and disturbance held (the lead
//! acceleration clipped to the lead's speed range) on the same closed loop
//! ([`closed_loop`]).

use crate::config::model::Model;
use crate::consequence::closed_loop::{self, Segment};
use crate::consequence::native::{Code, Native};
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use portcheck_results::verdict::Counterexample;
use std::path::Path;
use std::time::Duration;

pub use crate::consequence::closed_loop::{End, Trajectory};

/// Run `cycles` steps from the counterexample with its inputs held; the
/// controller is built under `dir`.
pub fn run(
    model: &Model,
    set: (&SafeSet, &Reach),
    code: Code,
    cx: &Counterexample,
    cycles: usize,
    dir: &Path,
    timeout: Duration,
) -> Result<Trajectory, String> {
    let mut ctl = Native::start(code, model.n, dir, timeout)?;
    let held = [Segment {
        from: 1,
        a_t: cx.a_t,
        w: cx.w,
    }];
    Ok(closed_loop::run(model, set, &mut ctl, cx, &held, cycles))
}

/// What ended a run, for a person.
pub fn ending(end: &End) -> String {
    match end {
        End::Hazard { hazard } => format!("{} broken", hazard.label()),
        End::LeadOutOfRange => "the lead left sensor range (h > h_max)".into(),
        End::NoCommand { reason } => format!("no command: {reason}"),
        End::Horizon => "end of the horizon".into(),
    }
}
