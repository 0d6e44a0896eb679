//! `cargo portcheck rcis`: compute the safe sets of VHC files, or verify one.

use super::super::args::{Global, RcisArgs};
use crate::controller::metadata;
use anyhow::{bail, Context, Result};
use portcheck_results::verdict::exit;
use std::path::PathBuf;

pub fn run(g: &Global, a: RcisArgs) -> Result<i32> {
    // `--verify` finds its VHC beside the set; only computing needs the crate's list.
    let files = if a.vhc.is_empty() && a.verify.is_none() {
        let mut v: Vec<PathBuf> = Vec::new();
        for c in metadata::discover(&g.selection())? {
            for f in c.vhc {
                if !v.contains(&f) {
                    v.push(f);
                }
            }
        }
        v
    } else {
        a.vhc.clone()
    };
    compute_or_verify(
        &files,
        a.out.as_deref(),
        a.verify.as_deref(),
        a.max_iterations,
        g.quiet,
    )
}

/// `cargo portcheck rcis`: compute (and certify) the safe set of every class
/// of each VHC file, or verify one safe-set file against its VHC.
fn compute_or_verify(
    files: &[PathBuf],
    out: Option<&std::path::Path>,
    verify: Option<&std::path::Path>,
    max_iterations: Option<usize>,
    quiet: bool,
) -> Result<i32> {
    use crate::config::vhc;
    use crate::safeset::compute::{self, RcisOptions};
    use crate::safeset::{self, SafeSet};
    if let Some(path) = verify {
        let set = SafeSet::load(path)?;
        let candidates: Vec<PathBuf> = if files.is_empty() {
            vec![path
                .parent()
                .unwrap_or(std::path::Path::new("."))
                .join(format!("{}.toml", set.vhc))]
        } else {
            files.to_vec()
        };
        for f in &candidates {
            if !f.exists() {
                continue;
            }
            let file = vhc::load(f)?;
            if file.name != set.vhc {
                continue;
            }
            let v = file.class(set.class).with_context(|| {
                format!(
                    "{}: VHC {} has no `{}` class, but {} is its safe set",
                    f.display(),
                    file.name,
                    set.class,
                    path.display()
                )
            })?;
            set.matches(path, v)?;
            let cert = compute::verify(&set, v)?;
            println!(
                "{}: certified safe set of ({}, {}): {} inequalities, margin {:.3e}, worst slack {:.3e}",
                path.display(),
                set.vhc,
                set.class,
                set.a.len(),
                cert.margin,
                cert.worst_slack
            );
            return Ok(exit::SAFE);
        }
        bail!(
            "no VHC file named `{}` among {}; pass it: `cargo portcheck rcis --verify {} path/to/{}.toml`",
            set.vhc,
            candidates.iter().map(|c| c.display().to_string()).collect::<Vec<_>>().join(", "),
            path.display(),
            set.vhc
        );
    }
    if files.is_empty() {
        bail!("no VHC file given: `cargo portcheck rcis path/to/vhc.toml ...` (or run it in a controller crate)");
    }
    let mut opts = RcisOptions::default();
    if let Some(n) = max_iterations {
        opts.max_iterations = n;
    }
    for f in files {
        let file = vhc::load(f)?;
        for v in file.classes.values() {
            let set = compute::compute(v, &opts)?;
            let dir = out.map(|d| d.to_path_buf()).unwrap_or_else(|| {
                f.parent()
                    .unwrap_or(std::path::Path::new("."))
                    .to_path_buf()
            });
            let p = dir.join(safeset::file_name(&v.name, v.class));
            set.write(&p)?;
            if !quiet {
                eprintln!(
                    "{}: ({}, {}) {} inequalities after {} iterations, {:.1} s",
                    p.display(),
                    v.name,
                    v.class,
                    set.a.len(),
                    set.stats.iterations,
                    set.stats.seconds
                );
            }
        }
    }
    Ok(exit::SAFE)
}
