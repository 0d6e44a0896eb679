//! `cargo portcheck explain JOB`: one job of a results file, its
//! counterexample, and the counterexample replayed natively again on the
//! controller as it is now (the same [`Replay`] and [`judge`] the checker
//! confirmed it with), its consequence (DESIGN.md section 4.1) with the
//! closed-loop run that shows it, or, without one, a few closed-loop cycles
//! with the counterexample's inputs held ([`trajectory`]).
//!
//! A job is named by its id (`report::job_id`, the `id` of the JSON record
//! and the bracket at the end of the build-time gate's warning lines) or by
//! any text that matches exactly one id.
//!
//! [`trajectory`]: crate::report::trajectory

use crate::check::replay::{judge, Judgement, Replay, Stop};
use crate::geometry::target::Target;
use crate::report::replayable::Replayable;
use crate::report::trajectory::{ending, Trajectory};
use crate::results::{describe, Record, Results};
use portcheck_results::render as words;
use portcheck_results::verdict::{Counterexample, Violated};
use std::fmt::Write;
use std::time::Duration;

/// Why a job has no native replay (a counterexample is replayed in C).
pub(crate) const NO_C_REPLAY: &str = "a Rust entry point has no C unit to replay natively";

#[derive(Debug, thiserror::Error)]
pub enum ExplainError {
    #[error("no job `{job}` in {file}; its jobs are: {}", ids.join(", "))]
    NotFound {
        job: String,
        file: String,
        ids: Vec<String>,
    },
    #[error("`{job}` matches {} jobs of {file}: {}; give more of the id", ids.len(), ids.join(", "))]
    Ambiguous {
        job: String,
        file: String,
        ids: Vec<String>,
    },
}

/// The record named `job` (exact id, else the only id containing it).
pub fn find<'a>(results: &'a Results, job: &str, file: &str) -> Result<&'a Record, ExplainError> {
    if let Some(r) = results.jobs.iter().find(|r| r.id() == job) {
        return Ok(r);
    }
    let hits: Vec<&Record> = results
        .jobs
        .iter()
        .filter(|r| r.id().contains(job))
        .collect();
    match hits.as_slice() {
        [one] => Ok(one),
        [] => Err(ExplainError::NotFound {
            job: job.into(),
            file: file.into(),
            ids: results.jobs.iter().map(Record::id).collect(),
        }),
        many => Err(ExplainError::Ambiguous {
            job: job.into(),
            file: file.into(),
            ids: many.iter().map(|r| r.id()).collect(),
        }),
    }
}

/// What the new replay of a counterexample showed.
#[derive(Debug, Clone, PartialEq)]
pub enum Again {
    /// The controller's command now, and what it means for the safe set.
    Command { command: f64, judgement: Judgement },
    /// The sanitizing build stopped at the state (a run-time error).
    Crashed(String),
    /// The replay could not run (no compiler, the sources do not compile, ...).
    Failed(String),
}

impl Again {
    /// The violation is still there.
    pub fn reproduces(&self) -> bool {
        matches!(
            self,
            Again::Command {
                judgement: Judgement::Violated { .. },
                ..
            } | Again::Crashed(_)
        )
    }
}

/// Replay `cx` natively on the planned job's controller (a run-time error
/// with the sanitizing build, anything else with the plain one).
pub fn replay(job: &Replayable, cx: &Counterexample, tol: f64) -> Again {
    let n = job.model.n;
    if cx.state.len() != n {
        return Again::Failed(format!(
            "the counterexample has {} state components, the model of {} has {n}",
            cx.state.len(),
            job.vhc.name
        ));
    }
    let checked = matches!(cx.violated, Violated::RuntimeError { .. });
    let dir = job.work_dir.join(if checked {
        "explain-checked"
    } else {
        "explain"
    });
    let Some(unit) = job.c_unit() else {
        return Again::Failed(NO_C_REPLAY.into());
    };
    let r = match Replay::build(unit, n, &dir, checked) {
        Ok(r) => r,
        Err(e) => return Again::Failed(e.to_string()),
    };
    match r.run(std::slice::from_ref(&cx.state), Duration::from_secs(30)) {
        Err(e) => Again::Failed(e.to_string()),
        Ok(b) => match (b.commands.first(), b.stop) {
            (Some(&command), _) => {
                let target = Target::reaching(job.model, job.set, job.reach);
                Again::Command {
                    command,
                    judgement: judge(job.model, &target, &cx.state, command, tol),
                }
            }
            (None, Stop::Crashed { message, .. }) => Again::Crashed(message),
            (None, Stop::Hung { .. }) => {
                Again::Failed("the controller did not return within 30 s".into())
            }
            (None, Stop::Done) => Again::Failed("the replay returned no command".into()),
        },
    }
}

/// The closed-loop run as a table, ended by what ended it.
fn table(s: &mut String, tr: &Trajectory) {
    let _ = writeln!(
        s,
        "  {:>6} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "t [s]", "v [m/s]", "v_T [m/s]", "h [m]", "a [m/s²]", "excess"
    );
    for (k, z) in tr.z.iter().enumerate() {
        let cmd = tr
            .command
            .get(k)
            .map(|c| format!("{c:12.4}"))
            .unwrap_or_else(|| format!("{:>12}", "-"));
        let _ = writeln!(
            s,
            "  {:>6.2} {:>12.4} {:>12.4} {:>12.4} {cmd} {:>12.3e}",
            tr.t[k], z[0], z[1], z[2], tr.excess[k]
        );
    }
    let _ = writeln!(s, "  ended: {}", ending(&tr.end));
}

/// The text `explain` prints: the record, and the replay if there was one.
pub fn render(r: &Record, state_names: &[String], again: Option<(&Again, &Replayable)>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "job:        {}", r.id());
    let _ = writeln!(
        s,
        "controller: {} (entry {}), VHC {} ({}), class {}",
        r.controller,
        r.entry,
        r.vhc,
        r.vhc_file.display(),
        r.class
    );
    let _ = writeln!(s, "safe set:   {}", r.safe_set.display());
    let _ = writeln!(
        s,
        "verdict:    {}{}",
        r.verdict,
        if r.cached { " (from the cache)" } else { "" }
    );
    if let Some(c) = &r.consequence {
        let _ = writeln!(s, "consequence: {}: {}", c.label(), c.describe());
    }
    if let Some(loc) = &r.entry_location {
        let _ = writeln!(s, "entry at:   {}:{}", loc.file.display(), loc.line);
    }
    for n in &r.notes {
        let _ = writeln!(s, "note:       {n}");
    }
    let Some(cx) = &r.counterexample else {
        if let Some(reason) = &r.reason {
            let _ = writeln!(s, "reason:     {reason}");
        }
        let _ = writeln!(s, "no counterexample to replay");
        return s;
    };
    let _ = writeln!(s, "counterexample: {}", describe(cx));
    for (i, x) in cx.state.iter().enumerate() {
        let name = state_names.get(i).map(String::as_str).unwrap_or("?");
        let _ = writeln!(s, "  {name:<4} = {}", words::coordinate_exact(i, *x));
    }
    let _ = writeln!(
        s,
        "  a_T  = {} m/s², w = {} m/s²",
        words::exact(cx.a_t),
        words::exact(cx.w)
    );
    let _ = writeln!(
        s,
        "  command = {} m/s² (before saturation)",
        words::exact(cx.command)
    );
    if let Some(w) = r.consequence.as_ref().and_then(|c| c.witness.as_ref()) {
        let _ = writeln!(
            s,
            "closed loop of the consequence, {} (max_i A_i z - b_i > 0: outside S):",
            w.scenario
        );
        table(&mut s, &w.trajectory);
    }
    let Some((again, job)) = again else {
        let _ = writeln!(
            s,
            "not replayed again: the controller crate of this job was not found (run in it, or pass --manifest-path)"
        );
        return s;
    };
    match again {
        Again::Command { command, judgement } => {
            let same = command.to_bits() == cx.command.to_bits();
            let _ = writeln!(
                s,
                "replayed again natively: command = {} ({})",
                words::exact(*command),
                if same {
                    "bit-identical to the report"
                } else {
                    "DIFFERENT from the report: the controller changed since the run"
                }
            );
            let _ = writeln!(
                s,
                "  {}",
                match judgement {
                    Judgement::Violated { violated, a_t, w } => format!(
                        "still a violation: {} with a_T = {}, w = {}",
                        words::violated(&violated),
                        words::acceleration(*a_t),
                        words::acceleration(*w)
                    ),
                    Judgement::WithinTolerance { row, excess } => format!(
                        "no longer a violation beyond the tolerance (row {row}, {excess:.3e})"
                    ),
                    Judgement::AcrossPieces { excess } => format!(
                        "undecided: no single piece of the union holds z+ for every (a_T, w) (least excess \
                         {excess:.3e}), and no corner of (a_T, w) takes it out of all of them"
                    ),
                    Judgement::Admissible =>
                        "no longer a violation: the command is admissible".into(),
                }
            );
            if r.consequence.is_none() && command.is_finite() {
                match crate::report::trajectory::run(
                    job.model,
                    (job.set, job.reach),
                    job.code,
                    cx,
                    5,
                    &job.work_dir.join("explain"),
                    Duration::from_secs(30),
                ) {
                    Ok(tr) => {
                        let _ = writeln!(
                            s,
                            "closed loop from the counterexample, its inputs held (max_i A_i z - b_i > 0: outside S):"
                        );
                        table(&mut s, &tr);
                    }
                    Err(e) => {
                        let _ = writeln!(s, "no closed loop: {e}");
                    }
                }
            }
        }
        Again::Crashed(m) => {
            let _ = writeln!(
                s,
                "replayed again natively (sanitizers, FP traps): crashed: {m}"
            );
        }
        Again::Failed(m) => {
            let _ = writeln!(s, "NOT replayed again: {m}");
        }
    }
    s
}
