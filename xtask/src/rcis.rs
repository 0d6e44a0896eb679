//! `cargo xtask rcis [--check]`: the committed case-study safe sets.
//!
//! Files are deterministic except `stats.seconds` (wall time of the run
//! that wrote them); `--check` recomputes every set and fails when any other
//! byte differs, i.e. when a committed set is stale.

use anyhow::{bail, Context, Result};
use portcheck::safeset::compute::{self, RcisOptions};
use portcheck::safeset::{self, SafeSet};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// Fail if a committed file differs from a fresh computation.
    #[arg(long)]
    check: bool,
    /// Only these VHC names (default: every vhc*.toml in vhc/).
    #[arg(long)]
    only: Vec<String>,
    /// Only this object class (car, pedestrian).
    #[arg(long)]
    class: Option<String>,
}

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

pub fn vhc_files() -> Result<Vec<PathBuf>> {
    let dir = root().join("vhc");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "toml")
                && p.file_name().is_some_and(|n| n != "odd.toml")
        })
        .collect();
    files.sort();
    Ok(files)
}

/// The file text with the one nondeterministic value blanked.
fn comparable(set: &SafeSet) -> String {
    let mut s = set.clone();
    s.stats.seconds = 0.0;
    s.to_json()
}

pub fn run(args: Args) -> Result<()> {
    let mut stale = Vec::new();
    println!(
        "{:<6} {:<11} {:>6} {:>6} {:>9} {:>12}",
        "vhc", "class", "iters", "rows", "seconds", "worst_slack"
    );
    for path in vhc_files()? {
        let file = portcheck::config::vhc::load(&path)?;
        if !args.only.is_empty() && !args.only.contains(&file.name) {
            continue;
        }
        for vhc in file.classes.values() {
            if args
                .class
                .as_deref()
                .is_some_and(|c| c != vhc.class.as_str())
            {
                continue;
            }
            let set = compute::compute(vhc, &RcisOptions::default())?;
            println!(
                "{:<6} {:<11} {:>6} {:>6} {:>9.2} {:>12.3e}",
                vhc.name,
                vhc.class,
                set.stats.iterations,
                set.stats.inequalities,
                set.stats.seconds,
                set.certificate.worst_slack
            );
            println!("       {}", set.boundaries_in_words());
            let out = safeset::beside(&path, &vhc.name, vhc.class);
            if args.check {
                let same = SafeSet::load(&out)
                    .map(|old| comparable(&old) == comparable(&set))
                    .unwrap_or(false);
                if !same {
                    stale.push(out.display().to_string());
                }
            } else {
                set.write(&out)?;
            }
        }
    }
    if !stale.is_empty() {
        bail!(
            "stale safe sets (run `cargo xtask rcis` and commit): {}",
            stale.join(", ")
        );
    }
    Ok(())
}
