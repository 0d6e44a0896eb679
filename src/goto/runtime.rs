//! The run-time checks of a C controller on the safe set. The evaluator
//! proves where the command lies and, from the same enclosures, that no
//! operation on doubles overflows or makes a NaN and that the command is
//! finite at every state of `S` (an operation whose enclosure may be an
//! infinity or NaN from operands that are not is a fault of its path, which
//! then proves nothing: [`super::eval`]). CBMC proves that computing the
//! command is free of every other run-time error (array bounds, pointers,
//! division by zero, integer overflow, conversions, unwinding assertions)
//! at every state of `S`. One harness: the rows of `S` assumed (loosened by
//! their rounding bound, so a superset of `S`) over `S`'s bounding box, no
//! assertion of its own. CBMC's double checks over hundreds of rows of
//! floating-point arithmetic (a generated filter) exhaust its memory, where
//! interval enclosures of the same operations settle them per box.

use crate::cbmc::{self, RunOptions};
use crate::check::cells::{odd_box, Geometry};
use crate::check::front::Front;
use crate::check::harness::{self, Cell, Meta, Row};
use crate::check::{CheckOptions, Job};
use std::path::Path;

/// What CBMC said about the run-time checks.
#[derive(Debug, Clone, PartialEq)]
pub enum RuntimeChecks {
    Proved {
        seconds: f64,
        /// CBMC's peak resident memory (kB, sampled).
        peak_rss_kb: u64,
    },
    /// A failed check, a timeout or a tool failure (the reason).
    NotProved(String),
}

/// The harness under CBMC with loops unwound `unwind` times.
pub fn check(
    job: &Job,
    opts: &CheckOptions,
    unwind: u32,
    front: &Front,
    dir: &Path,
) -> RuntimeChecks {
    let model = &job.model;
    let set = &job.set;
    let geo = Geometry::new(model, set);
    let (lo, hi) = odd_box(model);
    let (lo, hi) = geo.tighten(&lo, &hi);
    let names = model.vhc.state_names();
    let rows: Vec<Row> = set
        .a
        .iter()
        .zip(&set.b)
        .enumerate()
        .map(|(index, (coef, rhs))| Row {
            index,
            coef,
            rhs: *rhs,
        })
        .collect();
    let meta = Meta {
        unit: job.unit.name.clone(),
        vhc: model.vhc.name.clone(),
        class: model.vhc.class.to_string(),
    };
    let text = harness::cell(
        &meta,
        &Cell {
            id: "runtime".into(),
            band: 0,
            names: &names,
            lo: &lo,
            hi: &hi,
            rows,
            a_min: geo.target.a_min,
            a_max: geo.target.a_max,
            range: None,
            affine: None,
            lifted: vec![],
            finite: harness::Finite::Proved,
        },
    );
    let path = dir.join("runtime.c");
    if let Err(e) = std::fs::write(&path, text) {
        return RuntimeChecks::NotProved(format!("{}: {e}", path.display()));
    }
    let files = match front.files(&path, None) {
        Ok(f) => f,
        Err(e) => return RuntimeChecks::NotProved(e),
    };
    let input = cbmc::Input {
        files,
        include_dirs: vec![],
        defines: vec![],
        entry: harness::ENTRY.into(),
    };
    let mut run = RunOptions::new(opts.timeout, unwind, opts.solver.clone());
    // Overflow and NaN of doubles, and a finite command, are the evaluator's
    // (module docs): CBMC keeps every other check.
    run.checks.float_overflow = false;
    run.checks.nan = false;
    let out = opts.cbmc.run(&input, &run);
    if out.proved() {
        return RuntimeChecks::Proved {
            seconds: out.seconds,
            peak_rss_kb: out.peak_rss_kb,
        };
    }
    let why = out.problem().unwrap_or_else(|| {
        out.failures()
            .iter()
            .map(|p| p.description.clone())
            .collect::<Vec<_>>()
            .join("; ")
    });
    RuntimeChecks::NotProved(format!(
        "CBMC did not prove the run-time checks on S ({why})"
    ))
}
