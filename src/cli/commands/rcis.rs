//! `cargo portcheck rcis`: compute the safe sets of VHC files, or verify one.

use super::super::args::{Global, RcisArgs};
use crate::config::vhc::Vhc;
use crate::controller::metadata;
use crate::safeset::compute::Iteration;
use anyhow::{bail, Context, Result};
use portcheck_results::verdict::exit;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

/// What `rcis` shows of the iteration while it runs, on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shown {
    /// `--quiet`: not even the written files.
    Nothing,
    /// Not a terminal: a line per written file only.
    Results,
    /// A terminal: one live line (iteration, rows, seconds), as cargo.
    LiveLine,
    /// `-v`: a line per iteration.
    EveryIteration,
}

impl Shown {
    fn of(g: &Global) -> Shown {
        if g.quiet {
            Shown::Nothing
        } else if g.verbose > 0 {
            Shown::EveryIteration
        } else if std::io::stderr().is_terminal() {
            Shown::LiveLine
        } else {
            Shown::Results
        }
    }

    fn iteration(self, v: &Vhc, it: &Iteration) {
        let line = format!(
            "rcis ({}, {}): iteration {}, {} inequalities ({} added), {:.1} s",
            v.name, v.class, it.iteration, it.rows, it.added, it.seconds
        );
        let mut err = std::io::stderr().lock();
        match self {
            Shown::LiveLine => {
                let _ = write!(err, "\r\x1b[2K{line}");
                let _ = err.flush();
            }
            Shown::EveryIteration => {
                let _ = writeln!(err, "{line}");
            }
            Shown::Nothing | Shown::Results => {}
        }
    }

    /// Clear the live line before the next message.
    fn done(self) {
        if self == Shown::LiveLine {
            eprint!("\r\x1b[2K");
        }
    }
}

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
        a.slabs,
        Shown::of(g),
    )
}

/// `cargo portcheck rcis`: compute (and certify) the safe set of every class
/// of each VHC file, or verify one safe-set file against its VHC.
fn compute_or_verify(
    files: &[PathBuf],
    out: Option<&std::path::Path>,
    verify: Option<&std::path::Path>,
    max_iterations: Option<usize>,
    slabs: Option<usize>,
    shown: Shown,
) -> Result<i32> {
    use crate::config::vhc;
    use crate::safeset::compute::{self, RcisOptions};
    use crate::safeset::union::SafeUnion;
    use crate::safeset::{self, certificate};
    if let Some(path) = verify {
        let union = SafeUnion::load(path)?;
        let set = &union.set;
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
            let cert = certificate::verify_pieces(&union.pieces, set, v)?;
            let rows: usize = union.pieces.iter().map(|p| p.a.len()).sum();
            let pieces = match union.pieces.len() {
                1 => String::new(),
                n => format!(" in {n} pieces"),
            };
            println!(
                "{}: certified safe set of ({}, {}): {rows} inequalities{pieces}, margin {:.3e}, worst slack {:.3e}; {}",
                path.display(),
                set.vhc,
                set.class,
                cert.margin,
                cert.worst_slack,
                set.boundaries_in_words()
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
            let mut observe = |it: &Iteration| shown.iteration(v, it);
            let union = match slabs {
                None => compute::compute_observed(v, &opts, &mut observe).map(|set| {
                    SafeUnion::new(set.clone(), vec![safeset::Piece { a: set.a, b: set.b }])
                }),
                Some(n) => safeset::slabs::compute(v, n, &opts, &mut observe),
            };
            shown.done();
            let union = union?;
            let dir = out.map(|d| d.to_path_buf()).unwrap_or_else(|| {
                f.parent()
                    .unwrap_or(std::path::Path::new("."))
                    .to_path_buf()
            });
            let p = dir.join(safeset::file_name(&v.name, v.class));
            union.write(&p)?;
            if shown != Shown::Nothing {
                let pieces = match union.pieces.len() {
                    1 => String::new(),
                    n => format!(" in {n} pieces"),
                };
                eprintln!(
                    "{}: ({}, {}) {} inequalities{pieces} after {} iterations, {:.1} s; {}",
                    p.display(),
                    v.name,
                    v.class,
                    union.pieces.iter().map(|p| p.a.len()).sum::<usize>(),
                    union.set.stats.iterations,
                    union.set.stats.seconds,
                    union.set.boundaries_in_words()
                );
            }
        }
    }
    Ok(exit::SAFE)
}
