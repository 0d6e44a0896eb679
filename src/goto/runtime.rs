//! The run-time checks of a C controller on the safe set, by CBMC: the
//! evaluator proves where the command lies, CBMC proves that computing it
//! is free of run-time errors (array bounds, pointers, division by zero,
//! overflow, NaN, conversions, unwinding assertions) and that it is finite,
//! at every state of `S`. One harness: the rows of `S` assumed (loosened by
//! their rounding bound, so a superset of `S`) over `S`'s bounding box, the
//! command asserted finite, no containment assertion.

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

pub fn check(job: &Job, opts: &CheckOptions, front: &Front, dir: &Path) -> RuntimeChecks {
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
            a_min: geo.adm.a_min,
            a_max: geo.adm.a_max,
            range: None,
            affine: None,
            lifted: vec![],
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
    let out = opts.cbmc.run(
        &input,
        &RunOptions::new(opts.timeout, opts.unwind, opts.solver.clone()),
    );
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
