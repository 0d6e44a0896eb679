//! A job on a safe set that is a union of pieces (DESIGN.md section 3.2):
//! each piece in turn is the polytope an engine covers, with the whole
//! union as where the next state must lie ([`Reach::Union`]); the pieces'
//! verdicts are joined. `S` is the union of the pieces, so every state of
//! `S` is covered by some piece's proof: SAFE when every piece is SAFE,
//! UNSAFE as soon as one piece has a counterexample, INCONCLUSIVE
//! otherwise (naming the piece).

use crate::run::plan::{Outcome, Planned};
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use portcheck_results::verdict::Verdict;

/// Run `check` on the job's set, or on each piece of its union.
pub fn per_piece(
    job: &Planned,
    progress: &(dyn Fn(&str) + Sync),
    check: impl Fn(&SafeSet, &Reach, &(dyn Fn(&str) + Sync)) -> Outcome,
) -> Outcome {
    let Reach::Union(pieces) = &job.reach else {
        return check(&job.set, &job.reach, progress);
    };
    let n = pieces.len();
    let mut joined = Outcome {
        verdict: Verdict::Safe,
        seconds: 0.0,
        cbmc_runs: 0,
        cells: 0,
        notes: vec![],
        consequence: None,
    };
    for (i, piece) in pieces.iter().enumerate() {
        let set = Reach::piece_as_set(&job.set, piece);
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
