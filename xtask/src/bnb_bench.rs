//! `cargo xtask bench-bnb`: branch-and-bound proof time of Rust entry points
//! per VHC (issue 7; goal < 60 s per VHC on the 2-core machine).
//!
//! Rows: the case-study controller `examples/acc-gap-rs` on every VHC with a
//! safe set, once with the branch and bound alone (no falsification: the
//! time the proof needs to decide) and once as `cargo portcheck` runs it
//! (falsification first); and the known-answer controllers of
//! `tests/fixtures/rust-ctl` on the hand-made set (SAFE proofs).

use crate::common;
use anyhow::{Context, Result};
use portcheck::bnb::{self, BnbJob, BnbOptions};
use portcheck::controller::Params;
use portcheck::metadata::{self, RustEntry};
use portcheck::model::Model;
use portcheck::rust_entry::{self, Driver};
use portcheck::safeset::SafeSet;
use portcheck::vhc::ObjectClass;
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Worker threads of the branch and bound.
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

fn driver(manifest: &str, package: &str, function: Option<&str>) -> Result<Driver> {
    let root = crate::rcis::root();
    let mut c = metadata::read(package, &root.join(manifest))?;
    c.target_dir = root.join("target");
    if let Some(f) = function {
        c.name = format!("{}_{}", c.name, f.rsplit("::").next().unwrap());
        c.rust = Some(RustEntry {
            function: f.into(),
            generic: true,
            line: 1,
        });
    }
    Ok(rust_entry::build(&c)?)
}

fn row(label: &str, vhc: &str, rows: usize, job: &BnbJob, opts: &BnbOptions) {
    let t = Instant::now();
    let r = bnb::check(job, opts, &|_| {});
    let stats = r
        .notes
        .iter()
        .find(|n| n.starts_with("stats:"))
        .cloned()
        .unwrap_or_default();
    let get = |k: &str| {
        stats
            .split_whitespace()
            .find_map(|kv| kv.strip_prefix(&format!("{k}=")))
            .unwrap_or("-")
            .to_string()
    };
    println!(
        "{:<22} {:<5} {:>5} {:>8} {:<13} {:>8} {:>8} {:>6} {:>9.2}",
        label,
        vhc,
        rows,
        opts.falsify_samples,
        r.verdict.label(),
        get("cells"),
        get("lps"),
        get("ambiguous"),
        t.elapsed().as_secs_f64()
    );
}

pub fn run(a: Args) -> Result<()> {
    let acc = driver("examples/acc-gap-rs/Cargo.toml", "acc-gap-rs", None)?;
    println!(
        "{:<22} {:<5} {:>5} {:>8} {:<13} {:>8} {:>8} {:>6} {:>9}",
        "controller", "vhc", "rows", "falsify", "verdict", "boxes", "lps", "ambig", "seconds"
    );
    let params = |class| Params {
        v_d: 130.0 / 3.6,
        t_hd: 1.8,
        class,
        extra: BTreeMap::new(),
    };
    for path in crate::rcis::vhc_files()? {
        let file = portcheck::vhc::load(&path)?;
        let Some(v) = file.class(ObjectClass::Car) else {
            continue;
        };
        let set_path = portcheck::jobs::safe_set_path(&path, v);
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
            params: params(ObjectClass::Car),
        };
        for samples in [0, BnbOptions::default().falsify_samples] {
            let opts = BnbOptions {
                threads: a.threads,
                falsify_samples: samples,
                ..BnbOptions::default()
            };
            row("acc-gap-rs", &v.name, set.a.len(), &job, &opts);
        }
    }
    let hand = common::vhc();
    for f in ["rust_ctl::safe", "rust_ctl::ambiguous", "rust_ctl::sliver"] {
        let job = BnbJob {
            driver: driver("tests/fixtures/rust-ctl/Cargo.toml", "rust-ctl", Some(f))?,
            model: Model::new(&hand),
            set: common::set(&hand),
            params: params(ObjectClass::Car),
        };
        let opts = BnbOptions {
            threads: a.threads,
            falsify_samples: 0,
            ..BnbOptions::default()
        };
        row(f, &hand.name, job.set.a.len(), &job, &opts);
    }
    Ok(())
}
