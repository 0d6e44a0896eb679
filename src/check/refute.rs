//! A refuted cell: whether the CBMC counterexample is a violation of the
//! controller or a cell too coarse for its requirement.

use super::*;
use portcheck_results::render;

impl<'a> CellProof<'a> {
    /// CBMC refuted a cell harness: find out whether the point is real.
    pub(super) fn refuted(&self, c: &CellBox, fails: &[&Property], path: &Path) -> CellRun {
        let n = self.model().n;
        if let Some(p) = fails.iter().find(|p| p.kind == PropertyKind::Unwinding) {
            return CellRun::Decided(CellVerdict::Undecided(format!(
                "incomplete unwinding: {} ({}) with --unwind {}; the controller's loop does not end within the bound \
                 (raise the unwind bound if it is finite) [cell {}]",
                p.description, p.id, self.opts.unwind, c.id
            )));
        }
        // Prefer a run-time error over a range failure: it is the stronger finding.
        let p = fails
            .iter()
            .find(|p| p.kind != PropertyKind::Harness)
            .or_else(|| fails.first())
            .expect("non-empty");
        let z: Option<Vec<f64>> = (0..n)
            .map(|j| p.last_double(harness::ENTRY, &format!("pc_z{j}")))
            .collect();
        let Some(z) = z else {
            return CellRun::Decided(CellVerdict::Undecided(format!(
                "CBMC refuted {} in {} without a usable trace",
                p.id,
                path.display()
            )));
        };
        let at = render::state(&z);
        if !self.in_set(&z) {
            // Only the loosened assumptions admitted this point: not a state of S.
            return CellRun::Admissible(format!(
                "CBMC refuted {} at {at}, just outside S",
                p.description
            ));
        }
        if p.kind != PropertyKind::Harness {
            let checked = match self.checked_replay() {
                Ok(r) => r,
                Err(e) => {
                    return CellRun::Decided(CellVerdict::Undecided(format!(
                        "cannot build the checked replay: {e}"
                    )))
                }
            };
            return CellRun::Decided(match checked.run(std::slice::from_ref(&z), self.opts.timeout) {
                Ok(b) => match b.stop {
                    Stop::Crashed { message, .. } => self.confirm_runtime(&z, Some(&message)),
                    Stop::Hung { .. } => self.confirm_runtime(&z, None),
                    Stop::Done => match self.internal_state() {
                        Some(state) => self.needs_internal_state(
                            &state,
                            &z,
                            &format!("CBMC reports {} ({}) with some value of it", p.description, p.id),
                        ),
                        None => CellVerdict::Undecided(format!(
                            "CBMC reports {} ({}) at {at}, which the native replay with sanitizers and FP traps \
                             does not reproduce (command {:e}); not reported as UNSAFE",
                            p.description, p.id, b.commands[0]
                        )),
                    },
                },
                Err(e) => CellVerdict::Undecided(format!("native replay failed: {e}")),
            });
        }
        let batch = match self.replay.run(std::slice::from_ref(&z), self.opts.timeout) {
            Ok(b) => b,
            Err(e) => {
                return CellRun::Decided(CellVerdict::Undecided(format!(
                    "native replay failed: {e}"
                )))
            }
        };
        let Some(&command) = batch.commands.first() else {
            return CellRun::Decided(match batch.stop {
                Stop::Crashed { message, .. } => self.confirm_runtime(&z, Some(&message)),
                _ => self.confirm_runtime(&z, None),
            });
        };
        // CBMC's command at z (from any static state, --nondet-static) and
        // the native one (fresh process) should be the same double.
        let cbmc_a = p
            .last_double(harness::ENTRY, "pc_a")
            .filter(|a| *a != command && !(a.is_nan() && command.is_nan()));
        if let Some(a) = cbmc_a {
            self.note(format!(
                "CBMC's command {a:e} and the native {command:e} differ at {at}"
            ));
        }
        match judge(self.model(), &self.geo.target, &z, command, self.opts.tol) {
            j @ Judgement::Violated { .. } => CellRun::Decided(self.confirm_violation(&z, command, j)),
            Judgement::WithinTolerance { row, excess } => CellRun::Decided(CellVerdict::Undecided(format!(
                "at {at} the command {command:e} violates row {row} of S by {excess:e}, within the tolerance {:e}: \
                 numerically undecided",
                self.opts.tol
            ))),
            Judgement::AcrossPieces { excess } => CellRun::Admissible(format!(
                "CBMC refuted {} at {at}: the command {command:e} keeps z+ in no single piece of the union for \
                 every (a_T, w) (the least worst-case excess {excess:e}), though no corner of (a_T, w) takes it out \
                 of all of them",
                p.description
            )),
            Judgement::Admissible => {
                // CBMC's own command is not admissible at z: every cell that
                // contains z is refuted with it again, splitting cannot help.
                let inadmissible = cbmc_a
                    .filter(|&a| judge(self.model(), &self.geo.target, &z, a, self.opts.tol) != Judgement::Admissible);
                match (inadmissible, self.internal_state()) {
                    (Some(a), Some(state)) => CellRun::Decided(self.needs_internal_state(
                        &state,
                        &z,
                        &format!("CBMC refutes {} with some value of it (command {a:e})", p.description),
                    )),
                    (Some(a), None) => CellRun::Decided(CellVerdict::Undecided(format!(
                        "CBMC refuted {} at {at} with the command {a:e} (not admissible there), natively \
                         {command:e} (admissible): the command is not a function of the state alone (uninitialised \
                         memory, or a library function CBMC models differently), which portcheck cannot prove [{}]",
                        p.description,
                        path.display()
                    ))),
                    (None, _) => CellRun::Admissible(format!(
                        "CBMC refuted {} at {at} (command {command:e}), which is admissible there",
                        p.description
                    )),
                }
            }
        }
    }
}
