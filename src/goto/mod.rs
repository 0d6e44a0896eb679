//! Proofs of C controllers from their own goto program: the goto-cc
//! compilation of exactly the files CBMC checks ([`crate::check::front`]),
//! evaluated in interval and affine arithmetic ([`eval`]) inside the branch
//! and bound of [`crate::rust::bnb`] ([`evaluator`]). Piecewise-affine code
//! (min/max logic, saturation, tables, explicit MPC point location)
//! decomposes along its own branches: a comparison that is ambiguous on a
//! box splits the box or runs both sides; each side keeps its outcome as a
//! linear fact about its states, a side with no state of `S` is dropped,
//! and the exact LPs on the lifted rows judge each side's affine command on
//! the states of box ∩ `S` that take it. Sides that meet again at a loop
//! head in one state go on as one run ([`eval::paths`], [`flow`]).
//!
//! A C job ([`check`]) runs:
//! 1. the front end and the native replay build ([`crate::check::prepare`]:
//!    the same refusals as the cell engine);
//! 2. [`program::parse`] of the goto binary; a construct outside its
//!    allow-list is [`program::NotModelled`] and the job goes to the cell
//!    engine ([`crate::check::check`]) with the reason in its notes;
//! 3. a cross-check: the evaluator's `f64` command must equal the native
//!    build's, bit for bit, at the falsification states (otherwise the
//!    evaluator does not model what ships: cell engine);
//! 4. the branch and bound (its falsification first; a violation is
//!    reported only when the native build replays it);
//! 5. on SAFE from the branch and bound, CBMC proves the run-time checks
//!    on `S` ([`runtime`]): SAFE needs both. Anything else goes to the cell
//!    engine.
//!
//! Why SAFE from here is sound: the branch and bound proves that at every
//! state of `S` every `f64` command the goto program computes is finite
//! and its saturation admissible, given that the evaluator's enclosures
//! contain that command ([`eval`] says why per construct; an affine run
//! decides a comparison on box ∩ `S` only, [`eval::Region`], which is all
//! the branch and bound claims anything about). The goto
//! program is the one CBMC checks, so CBMC's semantics of the C code are
//! the evaluator's. No operation on doubles overflows or makes a NaN on
//! `S`: every enclosure of a path that holds a state is finite, else the
//! run is not modelled ([`eval`]). CBMC itself proves that no other
//! run-time error happens on `S` (where the evaluator declines everything
//! CBMC would flag, these checks are a second line). Writable statics
//! decline (CBMC's `--nondet-static` reads them as any value).

pub mod eval;
pub mod evaluator;
pub mod flow;
pub mod program;
pub mod runtime;

use crate::check::{self, CheckOptions, Job, JobResult};
use crate::rust::bnb::{self, BnbOptions};
use evaluator::GotoEvaluator;
use portcheck_results::verdict::Verdict;
use runtime::RuntimeChecks;
use std::time::{Duration, Instant};

/// The engine that decided a C job, for its notes.
pub const ENGINE_GOTO: &str = "engine: goto evaluator (branch and bound) + CBMC run-time checks";
pub const ENGINE_CELLS: &str = "engine: CBMC cells";
pub const ENGINE_GOTO_UNSAFE: &str = "engine: goto evaluator (branch and bound), replayed natively";

/// A C job: the goto evaluator's branch and bound, else the cell engine.
pub fn check(job: &Job, opts: &CheckOptions, progress: &(dyn Fn(&str) + Sync)) -> JobResult {
    if job.supervisor.is_some() {
        return check::check(job, opts, progress);
    }
    let t0 = Instant::now();
    let mut notes = vec![];
    match attempt(job, opts, progress, &mut notes) {
        Ok(r) => {
            let mut r = r;
            r.seconds = t0.elapsed().as_secs_f64();
            notes.append(&mut r.notes);
            r.notes = notes;
            r
        }
        Err(why) => {
            notes.push(format!(
                "goto evaluator: {why}; falling back to the cell engine"
            ));
            (progress)(&notes[notes.len() - 1]);
            let mut r = check::check(job, opts, progress);
            notes.push(ENGINE_CELLS.into());
            notes.append(&mut r.notes);
            r.notes = notes;
            r.seconds = t0.elapsed().as_secs_f64();
            r
        }
    }
}

/// `Ok`: the job is decided here (SAFE with the run-time checks, or UNSAFE).
fn attempt(
    job: &Job,
    opts: &CheckOptions,
    progress: &(dyn Fn(&str) + Sync),
    notes: &mut Vec<String>,
) -> Result<JobResult, String> {
    let dir = check::new_job_dir(opts, job).with_extension("goto");
    let (front, replay) = check::prepare_for(job, opts, &dir, true)?;
    let listings = front.listings()?;
    notes.push(front.note());
    progress(&notes[notes.len() - 1]);
    let prog =
        program::parse(&listings.functions, &listings.symbol_table).map_err(|e| e.to_string())?;
    drop(listings);
    let ev = GotoEvaluator {
        prog,
        geo: check::cells::Geometry::new(&job.model, &job.set),
        name: job.unit.name.clone(),
        previous: if job.unit.reads_previous {
            job.model.vhc.k
        } else {
            0
        },
        replay,
        timeout: opts.timeout.min(Duration::from_secs(10)),
        iterations: Default::default(),
    };
    cross_check(&ev, job, opts)?;
    let bo = BnbOptions {
        threads: opts.threads,
        tol: opts.tol,
        falsify_samples: opts.falsify_samples,
        timeout: ev.timeout,
        ..BnbOptions::default()
    };
    let r = bnb::prove(&ev, &job.model, &job.set, &job.reach, &bo, progress);
    notes.extend(r.notes.iter().cloned());
    match &r.verdict {
        Verdict::Safe => {}
        Verdict::Unsafe { .. } => {
            notes.push(ENGINE_GOTO_UNSAFE.into());
            return Ok(JobResult { notes: vec![], ..r });
        }
        Verdict::Inconclusive { reason } => return Err(reason.clone()),
    }
    progress("goto evaluator: containment proved; CBMC run-time checks on S");
    // Loops over constant tables run a fixed number of times: unwound that
    // far, CBMC decides their exits and indices by constant propagation
    // (cut short, its unwinding assertion is a search over the doubles).
    // Any bound is sound: CBMC's unwinding assertions check it.
    let ran = ev.iterations.load(std::sync::atomic::Ordering::Relaxed);
    let unwind = opts.unwind.max(ran.saturating_add(2));
    match runtime::check(job, opts, unwind, &front, &dir) {
        RuntimeChecks::Proved {
            seconds,
            peak_rss_kb,
        } => {
            notes.push(format!(
                "runtime checks: CBMC proved them on S in {seconds:.2} s (peak memory {:.0} MB, \
                 unwinding bound {unwind}: loops ran at most {ran} iterations in the evaluator)",
                peak_rss_kb as f64 / 1024.0
            ));
            notes.push(ENGINE_GOTO.into());
            Ok(JobResult {
                cbmc_runs: 1,
                notes: vec![],
                ..r
            })
        }
        RuntimeChecks::NotProved(why) => Err(why),
    }
}

/// The evaluator's `f64` command must be the native build's at the
/// falsification states: otherwise it models another program.
fn cross_check(ev: &GotoEvaluator, job: &Job, opts: &CheckOptions) -> Result<(), String> {
    let states = check::falsify::samples(
        &job.model,
        &job.set.a,
        &job.set.b,
        opts.falsify_samples.clamp(1, 500),
        0xc0de,
    );
    let batch = ev
        .replay
        .run(&states, opts.timeout)
        .map_err(|e| e.to_string())?;
    for (z, native) in states.iter().zip(&batch.commands) {
        let ours = eval::command(&ev.prog, z.as_slice()).map_err(|e| e.to_string())?;
        if ours.to_bits() != native.to_bits() {
            return Err(format!(
                "the evaluator computes {ours:e} at {}, the native build {native:e}: it does not model \
                 this program",
                portcheck_results::render::state(z)
            ));
        }
    }
    Ok(())
}
