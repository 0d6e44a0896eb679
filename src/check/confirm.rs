//! Confirmation of a CBMC refutation: native replay of the violating state,
//! and the internal-state and run-time-error checks behind it.

use super::*;
use crate::geometry::label;
use portcheck_results::render;

impl<'a> CellProof<'a> {
    /// Why a violation seen only after other calls, or only by CBMC with
    /// some value of the internal state, is not a counterexample.
    pub(super) fn needs_internal_state(&self, state: &str, z: &[f64], seen: &str) -> CellVerdict {
        CellVerdict::Undecided(format!(
            "{state}: {seen} at {}, but its first call at z (a fresh native replay) does not show it. \
             portcheck checks a controller as a function of the state and its declared previous commands \
             (`cargo portcheck docs failure-modes`), so the proof covers every value of that state and this violation \
             cannot be replayed; make the state an input (roles a_1..a_k) or declare constants `const`",
            render::state(z)
        ))
    }

    /// A state where the native command violates `S`: confirm it with CBMC
    /// on the concrete state. CBMC proving the concrete step contradicts the
    /// replay: a tool defect, reported as INCONCLUSIVE.
    pub(super) fn confirm_violation(&self, z: &[f64], command: f64, j: Judgement) -> CellVerdict {
        let Judgement::Violated { violated, a_t, w } = j else {
            return CellVerdict::Undecided(
                "internal: confirmation of an admissible command".into(),
            );
        };
        // With internal state, a command of a batch replay came after other
        // calls: only the first call at z (a fresh process) is a counterexample.
        if let Some(state) = self.internal_state() {
            let batch = match self.replay.run(&[z.to_vec()], self.opts.timeout) {
                Ok(b) => b,
                Err(e) => return CellVerdict::Undecided(format!("native replay failed: {e}")),
            };
            let Some(&first) = batch.commands.first() else {
                return match batch.stop {
                    Stop::Crashed { message, .. } => self.confirm_runtime(z, Some(&message)),
                    _ => self.confirm_runtime(z, None),
                };
            };
            return match judge(self.model(), &self.geo.target, z, first, self.opts.tol) {
                j @ Judgement::Violated { .. } => self.confirm_violation_first(z, first, j),
                _ => self.needs_internal_state(
                    &state,
                    z,
                    &format!(
                        "after earlier calls its command {command:e} violates the safe set ({})",
                        render::violated(&violated)
                    ),
                ),
            };
        }
        self.confirm_violation_first(z, command, Judgement::Violated { violated, a_t, w })
    }

    /// [`Self::confirm_violation`] of the command of the controller's first call at `z`.
    pub(super) fn confirm_violation_first(
        &self,
        z: &[f64],
        command: f64,
        j: Judgement,
    ) -> CellVerdict {
        let Judgement::Violated { violated, a_t, w } = j else {
            return CellVerdict::Undecided(
                "internal: confirmation of an admissible command".into(),
            );
        };
        let (out, path) = self.concrete(z, a_t, w);
        let cx = |a_t: f64, w: f64, violated: Violated| {
            CellVerdict::Unsafe(Box::new(Counterexample {
                state: z.to_vec(),
                a_t,
                w,
                command,
                violated,
                replayed: true,
            }))
        };
        if out.proved() {
            return CellVerdict::Undecided(format!(
                "tool defect: the native replay violates the safe set at {} (command {command:e}, {}) \
                 but CBMC proves the concrete step ({}); please report this",
                render::state(z),
                render::violated(&violated),
                path.display()
            ));
        }
        let fails = out.failures();
        // A run-time error at the same state is the root cause: report it when
        // the sanitizing replay reproduces it.
        if let Some(p) = fails.iter().find(|p| p.kind == PropertyKind::RunTime) {
            if let Ok(checked) = self.checked_replay() {
                if let Ok(crate::check::replay::Batch {
                    stop: Stop::Crashed { message, .. },
                    ..
                }) = checked.run(&[z.to_vec()], self.opts.timeout)
                {
                    return CellVerdict::Unsafe(Box::new(Counterexample {
                        state: z.to_vec(),
                        a_t: p.last_double(harness::ENTRY, "pc_aT").unwrap_or(a_t),
                        w: p.last_double(harness::ENTRY, "pc_w").unwrap_or(w),
                        command,
                        violated: Violated::RuntimeError {
                            property: p.id.clone(),
                            description: format!("{} (native replay: {message})", p.description),
                        },
                        replayed: true,
                    }));
                }
            }
        }
        if fails.is_empty() {
            self.note(format!(
                "CBMC could not confirm the counterexample on the concrete state ({}); it stands on its native replay",
                out.problem().unwrap_or_default()
            ));
            return cx(a_t, w, violated);
        }
        // Prefer CBMC's own witness of the same row (its a_T and w are exact);
        // the row of a union's piece is judged by the corner that found it.
        if let Violated::Containment {
            row, piece: None, ..
        } = &violated
        {
            let id = format!("{}{row}:", harness::ROW);
            if let Some(p) = fails.iter().find(|p| p.description.starts_with(&id)) {
                if let (Some(at), Some(ww)) = (
                    p.last_double(harness::ENTRY, "pc_aT"),
                    p.last_double(harness::ENTRY, "pc_w"),
                ) {
                    let next = self.model().step(z, self.model().sat(command), at, ww);
                    let excess = dot(&self.job.set.a[*row], &next) - self.job.set.b[*row];
                    if excess > self.opts.tol {
                        let meaning = label::meaning(self.model(), &self.job.set.a[*row]);
                        return cx(at, ww, Violated::containment(*row, excess, meaning));
                    }
                }
            }
        }
        cx(a_t, w, violated)
    }

    /// A run-time error: natively (crash/hang message) or by CBMC. Confirm by
    /// the other side.
    pub(super) fn confirm_runtime(&self, z: &[f64], native: Option<&str>) -> CellVerdict {
        // The controller does not see a_T or w: any admissible pair will do.
        let (lo, hi) = self.model().lead_interval(z[VT]);
        let v = &self.model().vhc;
        let (out, path) = self.concrete(z, 0.5 * (lo + hi), 0.5 * (v.w_min + v.w_max));
        let fails = out.failures();
        if let Some(p) = fails.iter().find(|p| p.kind == PropertyKind::Unwinding) {
            return CellVerdict::Undecided(format!(
                "incomplete unwinding: {} ({}) at {} with --unwind {}; the controller's loop does not end \
                 (or needs more iterations: raise the unwind bound){}",
                p.description,
                p.id,
                render::state(z),
                self.opts.unwind,
                if native.is_none() { "; natively it did not return within the time limit" } else { "" }
            ));
        }
        if let Some(p) = fails.iter().find(|p| p.kind != PropertyKind::Harness) {
            match native {
                Some(msg) => {
                    return CellVerdict::Unsafe(Box::new(Counterexample {
                        state: z.to_vec(),
                        a_t: p.last_double(harness::ENTRY, "pc_aT").unwrap_or(0.0),
                        w: p.last_double(harness::ENTRY, "pc_w").unwrap_or(0.0),
                        command: f64::NAN,
                        violated: Violated::RuntimeError {
                            property: p.id.clone(),
                            description: format!("{} (native replay: {msg})", p.description),
                        },
                        replayed: true,
                    }))
                }
                None => {
                    return CellVerdict::Undecided(format!(
                        "the controller did not return natively at {}; CBMC reports {} ({})",
                        render::state(z),
                        p.description,
                        p.id
                    ))
                }
            }
        }
        CellVerdict::Undecided(match native {
            Some(msg) => format!(
                "the native replay crashed at {} ({msg}) but CBMC finds no run-time error there ({}; {}): \
                 tool defect or undefined behaviour CBMC does not model",
                render::state(z),
                out.problem().unwrap_or_else(|| "all properties proved".into()),
                path.display()
            ),
            None => format!(
                "the controller did not return natively within {} at {}; CBMC: {}",
                render::duration(self.opts.timeout),
                render::state(z),
                out.problem().unwrap_or_else(|| "no loop problem found".into())
            ),
        })
    }

    // ---- cells ----------------------------------------------------------------
}
