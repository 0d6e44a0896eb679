//! The modular check of a supervised controller: the supervisor contract
//! proved on the controller alone.

use super::*;
use std::path::PathBuf;

/// A generated C supervisor that a controller crate wraps
/// (`supervisors` in its metadata), matched to one (VHC, class) and found
/// byte-identical to what [`crate::supervisor::Supervisor::render`] makes of the certified
/// set. Its contract (module docs): for every `z` in `S` and any proposal,
/// `<prefix>_filter(z, p)` is in `[a_min, a_max]` and keeps `z+` in `S`.
/// The checker then proves only that the controller returns the filter's
/// result at the current state ([`super::harness::contract`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Contract {
    /// The supervisor's `.c` file (left out of the modular harness).
    pub file: PathBuf,
    /// `sup_<vhc>_<class>`.
    pub prefix: String,
    /// The header's file name, `sup_<vhc>_<class>.h`.
    pub header: String,
}

impl<'a> CellProof<'a> {
    /// The modular proof of a controller that wraps a generated supervisor:
    /// the supervisor's contract holds by construction (it is byte-identical
    /// to the generator's output for this certified set), so it remains to
    /// prove, on a box containing `S`, that the controller returns the
    /// filter's result at the current state, with every run-time check of its
    /// own code on. One CBMC run; any failure is INCONCLUSIVE (the contract
    /// does not apply), and real violations are found by the falsification
    /// that ran before, with the real supervisor compiled in.
    pub(super) fn contract(&self, c: &Contract) -> Verdict {
        let boxes = self.geo.initial_boxes();
        let n = self.model().n;
        let (mut lo, mut hi) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
        for (_, l, h) in &boxes {
            for j in 0..n {
                lo[j] = lo[j].min(l[j]);
                hi[j] = hi[j].max(h[j]);
            }
        }
        if boxes.is_empty() {
            return Verdict::Inconclusive {
                reason: "the safe set meets no lead-speed band".into(),
            };
        }
        let v = &self.model().vhc;
        let text = harness::contract(
            &self.meta,
            &v.state_names(),
            &lo,
            &hi,
            (v.a_min, v.a_max),
            c,
        );
        let path = self.dir.join("contract.c");
        if let Err(e) = std::fs::write(&path, text) {
            return Verdict::Inconclusive {
                reason: format!("{}: {e}", path.display()),
            };
        }
        (self.progress)(&format!(
            "proof: modular, through the contract of {}",
            c.prefix
        ));
        let out = self.cbmc_with(&path, Some(&c.file));
        if out.proved() {
            return Verdict::Safe;
        }
        if let Some(v) = self.contract_counterexample(&out) {
            return v;
        }
        let why = match out.failures().first() {
            Some(p) => format!("{} ({})", p.description, p.id),
            None => out
                .problem()
                .unwrap_or_else(|| "CBMC neither proved nor refuted".into()),
        };
        if out.status == cbmc::RunStatus::Timeout {
            // Not the controller's fault: the proof needs more time.
            return Verdict::Inconclusive {
                reason: format!(
                    "the modular proof through the supervisor {} [{}]: {why}",
                    c.prefix,
                    path.display()
                ),
            };
        }
        Verdict::Inconclusive {
            reason: format!(
                "the modular proof through the supervisor {} does not go through: {why} [{}]; the controller must \
                 call {}_filter once with the current state (its previous commands included) and return its result \
                 unmodified",
                c.prefix,
                path.display(),
                c.prefix
            ),
        }
    }

    /// A refutation of the contract harness at a state of `S` where the
    /// native controller (real supervisor compiled in) violates the safe set
    /// or crashes: a counterexample, confirmed as any other.
    fn contract_counterexample(&self, out: &cbmc::RunOutcome) -> Option<Verdict> {
        let n = self.model().n;
        for p in out.failures() {
            let Some(z) = (0..n)
                .map(|j| p.last_double(harness::ENTRY, &format!("pc_z{j}")))
                .collect::<Option<Vec<f64>>>()
            else {
                continue;
            };
            if !self.in_set(&z) {
                continue;
            }
            let Ok(batch) = self.replay.run(std::slice::from_ref(&z), self.opts.timeout) else {
                continue;
            };
            let outcome = match (batch.commands.first(), batch.stop) {
                (Some(&a), _) => {
                    match judge(self.model(), &self.geo.target, &z, a, self.opts.tol) {
                        j @ Judgement::Violated { .. } => self.confirm_violation(&z, a, j),
                        _ => continue,
                    }
                }
                (None, Stop::Crashed { message, .. }) => self.confirm_runtime(&z, Some(&message)),
                (None, _) => continue,
            };
            if let CellVerdict::Unsafe(counterexample) = outcome {
                return Some(Verdict::Unsafe { counterexample });
            }
        }
        None
    }
}
