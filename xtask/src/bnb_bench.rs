//! `cargo xtask bench-bnb`: branch-and-bound proof time of Rust entry points
//! per VHC (issue 7; goal < 60 s per VHC on the 2-core machine).
//!
//! Rows: the case-study controller `examples/acc-gap-rs` on every VHC with a
//! safe set, once with the branch and bound alone (no falsification: the
//! time the proof needs to decide) and once as `cargo portcheck` runs it
//! (falsification first); and the known-answer controllers of
//! `tests/fixtures/rust-ctl` on the hand-made sets (k = 0 and, for the
//! laws reading a_1, k = 1). Each row runs in interval mode
//! (`BnbOptions::affine = false`) and in affine mode (the default), `--runs`
//! times each; boxes and seconds are medians.

use crate::common;
use anyhow::{Context, Result};
use portcheck::config::model::Model;
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::metadata::{self, RustEntry};
use portcheck::controller::Params;
use portcheck::rust::bnb::{self, BnbJob, BnbOptions};
use portcheck::rust::driver::{self, Driver};
use portcheck::safeset::SafeSet;
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Worker threads of the branch and bound.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Runs per row and mode (medians are reported).
    #[arg(long, default_value_t = 3)]
    runs: usize,
}

fn driver(
    manifest: &str,
    package: &str,
    function: Option<&str>,
    previous: usize,
) -> Result<Driver> {
    let root = crate::rcis::root();
    let mut c = metadata::read(package, &root.join(manifest))?;
    c.target_dir = root.join("target");
    if let Some(f) = function {
        c.name = format!("{}_{}", c.name, f.rsplit("::").next().unwrap());
        c.rust = Some(RustEntry {
            function: f.into(),
            generic: true,
            previous,
            line: 1,
        });
    }
    Ok(driver::build(&c)?)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One mode of a row: the verdict (the same in every run, else "varies"),
/// median boxes and seconds.
fn measure(job: &BnbJob, opts: &BnbOptions, runs: usize) -> (String, f64, f64) {
    let mut verdicts = Vec::new();
    let (mut boxes, mut secs) = (Vec::new(), Vec::new());
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let r = bnb::check(job, opts, &|_| {});
        secs.push(t.elapsed().as_secs_f64());
        let cells = r
            .notes
            .iter()
            .find(|n| n.starts_with("stats:"))
            .and_then(|n| {
                n.split_whitespace()
                    .find_map(|kv| kv.strip_prefix("cells="))
                    .and_then(|x| x.parse().ok())
            })
            .unwrap_or(f64::NAN);
        boxes.push(cells);
        verdicts.push(r.verdict.label().to_string());
    }
    let v = if verdicts.iter().all(|v| v == &verdicts[0]) {
        verdicts[0].clone()
    } else {
        "varies".into()
    };
    (v, median(boxes), median(secs))
}

fn row(label: &str, vhc: &str, rows: usize, job: &BnbJob, opts: &BnbOptions, runs: usize) {
    let (vi, bi, si) = measure(
        job,
        &BnbOptions {
            affine: false,
            ..opts.clone()
        },
        runs,
    );
    let (va, ba, sa) = measure(
        job,
        &BnbOptions {
            affine: true,
            ..opts.clone()
        },
        runs,
    );
    let verdict = if vi == va { vi } else { format!("{vi}/{va}") };
    println!(
        "{:<26} {:<7} {:>5} {:>8} {:<13} {:>9} {:>9.2} {:>9} {:>9.2}",
        label, vhc, rows, opts.falsify_samples, verdict, bi, si, ba, sa
    );
}

pub fn run(a: Args) -> Result<()> {
    let acc = driver("examples/acc-gap-rs/Cargo.toml", "acc-gap-rs", None, 0)?;
    println!(
        "{:<26} {:<7} {:>5} {:>8} {:<13} {:>9} {:>9} {:>9} {:>9}",
        "controller",
        "vhc",
        "rows",
        "falsify",
        "verdict",
        "int_boxes",
        "int_s",
        "aff_boxes",
        "aff_s"
    );
    println!(
        "(medians of {} runs per mode, {} threads)",
        a.runs, a.threads
    );
    let params = |class| Params {
        v_d: 130.0 / 3.6,
        t_hd: 1.8,
        class,
        extra: BTreeMap::new(),
    };
    for path in crate::rcis::vhc_files()? {
        let file = portcheck::config::vhc::load(&path)?;
        let Some(v) = file.class(ObjectClass::Car) else {
            continue;
        };
        let set_path = portcheck::safeset::beside(&path, &v.name, v.class);
        if !set_path.exists() {
            println!(
                "{:<22} {:<5} no safe set ({})",
                "acc-gap-rs",
                v.name,
                set_path.display()
            );
            continue;
        }
        let set =
            SafeSet::load_for(&set_path, v).with_context(|| set_path.display().to_string())?;
        let job = BnbJob {
            driver: acc.clone(),
            model: Model::new(v),
            set: set.clone(),
            reach: portcheck::safeset::union::Reach::Itself,
            params: params(ObjectClass::Car),
        };
        for samples in [0, BnbOptions::default().falsify_samples] {
            let opts = BnbOptions {
                threads: a.threads,
                falsify_samples: samples,
                ..BnbOptions::default()
            };
            row("acc-gap-rs", &v.name, set.a.len(), &job, &opts, a.runs);
        }
    }
    let hand = common::vhc();
    let delayed = common::vhc_delay();
    for (f, previous) in [
        ("rust_ctl::safe", 0),
        ("rust_ctl::ambiguous", 0),
        ("rust_ctl::sliver", 0),
        ("rust_ctl::tight", 0),
        ("rust_ctl::tight_unsafe", 0),
        ("rust_ctl::delay", 1),
        ("rust_ctl::delay_wrong_sign", 1),
    ] {
        let (v, set) = if previous == 0 {
            (&hand, common::set(&hand))
        } else {
            (&delayed, common::set_delay(&delayed))
        };
        let job = BnbJob {
            driver: driver(
                "tests/fixtures/rust-ctl/Cargo.toml",
                "rust-ctl",
                Some(f),
                previous,
            )?,
            model: Model::new(v),
            set,
            reach: portcheck::safeset::union::Reach::Itself,
            params: params(ObjectClass::Car),
        };
        let opts = BnbOptions {
            threads: a.threads,
            falsify_samples: 0,
            ..BnbOptions::default()
        };
        row(f, &v.name, job.set.a.len(), &job, &opts, a.runs);
    }
    Ok(())
}
