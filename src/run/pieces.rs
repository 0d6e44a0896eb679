//! A job on a safe set that is a union of pieces (DESIGN.md section 3.2):
//! each piece in turn is the polytope an engine covers, with the whole
//! union as where the next state must lie ([`Reach::Union`]); the pieces'
//! verdicts are joined. `S` is the union of the pieces, so every state of
//! `S` is covered by some piece's proof: SAFE when every piece is SAFE,
//! UNSAFE as soon as one piece has a counterexample, INCONCLUSIVE
//! otherwise (naming the piece).

use crate::check::replay::{judge, Judgement};
use crate::consequence::native::Native;
use crate::geometry::target::Target;
use crate::run::plan::{Outcome, Planned};
use crate::safeset::union::Reach;
use crate::safeset::{Piece, SafeSet};
use portcheck_results::verdict::Verdict;
use std::time::Duration;

/// States per piece of the native screen that orders the pieces.
const SCREEN_STATES: usize = 500;

/// Run `check` on the job's set, or on each piece of its union (those
/// where the native controller already leaves the union first,
/// [`screen`]).
pub fn per_piece(
    job: &Planned,
    tol: f64,
    progress: &(dyn Fn(&str) + Sync),
    check: impl Fn(&SafeSet, &Reach, &(dyn Fn(&str) + Sync)) -> Outcome,
) -> Outcome {
    let Reach::Union(pieces) = &job.reach else {
        return check(&job.set, &job.reach, progress);
    };
    let n = pieces.len();
    let order = screen(job, pieces, tol);
    let mut joined = Outcome {
        verdict: Verdict::Safe,
        seconds: 0.0,
        cbmc_runs: 0,
        cells: 0,
        notes: vec![],
        consequence: None,
    };
    for i in order {
        let set = Reach::piece_as_set(&job.set, &pieces[i]);
        let named = |m: &str| progress(&format!("piece {i} of {n}: {m}"));
        let o = check(&set, &job.reach, &named);
        joined.seconds += o.seconds;
        joined.cbmc_runs += o.cbmc_runs;
        joined.cells += o.cells;
        joined.notes.extend(
            o.notes
                .into_iter()
                .map(|s| format!("piece {i} of {n}: {s}")),
        );
        match o.verdict {
            Verdict::Safe => {}
            unsafe_ @ Verdict::Unsafe { .. } => {
                joined.verdict = unsafe_;
                joined.consequence = o.consequence;
                return joined;
            }
            // Later pieces may still have a counterexample, which decides the job.
            Verdict::Inconclusive { reason } => {
                if matches!(joined.verdict, Verdict::Safe) {
                    joined.verdict = Verdict::Inconclusive {
                        reason: format!("piece {i} of {n} of the safe set: {reason}"),
                    };
                }
            }
        }
    }
    joined
}

/// The order in which to check the pieces: first those where the
/// controller, run natively at states of the piece, takes a state out of
/// the union (so an UNSAFE comes without proving the other pieces), then
/// the rest, each group in file order. Only the order depends on it: every
/// piece is still checked until one is UNSAFE. Where the controller does
/// not run natively, or crashes or hangs at a state, the file order (the
/// checks find and say why).
fn screen(job: &Planned, pieces: &[Piece], tol: f64) -> Vec<usize> {
    let in_order: Vec<usize> = (0..pieces.len()).collect();
    let dir = job.work_dir.join("screen");
    let Ok(mut ctl) = Native::start(job.code(), job.model.n, &dir, Duration::from_secs(10)) else {
        return in_order;
    };
    let target = Target::union(&job.model, pieces);
    let (mut first, mut rest) = (Vec::new(), Vec::new());
    for (i, p) in pieces.iter().enumerate() {
        let states = crate::check::falsify::samples(&job.model, &p.a, &p.b, SCREEN_STATES, 0x5c4e);
        let mut leaves = false;
        for z in &states {
            match ctl.command(z) {
                Ok(a) => {
                    if matches!(
                        judge(&job.model, &target, z, a, tol),
                        Judgement::Violated { .. }
                    ) {
                        leaves = true;
                        break;
                    }
                }
                // A crash or a hang: the checks find and confirm it; a
                // screen that waits for more of them would only cost time.
                Err(_) => return in_order,
            }
        }
        if leaves {
            first.push(i);
        } else {
            rest.push(i);
        }
    }
    first.extend(rest);
    first
}
