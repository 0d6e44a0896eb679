//! `cargo xtask demo`: the case study's portability matrix (paper Table II).
//!
//! Does its own set-up (CBMC, the release binary), checks every case-study
//! controller crate under `examples/` (C, Rust and networks) with `cargo
//! portcheck` against every VHC that has a committed safe set, and prints
//! per VHC the safe-set time and size and per controller the verdict (an
//! UNSAFE with its consequence) and its time, with each counterexample's
//! consequence on one line. A VHC without a safe set is shown as such, never
//! checked against anything else.

use crate::rcis::{root, vhc_files};
use anyhow::{bail, Context, Result};
use portcheck::config::vhc::ObjectClass;
use portcheck::results::Results;
use portcheck::safeset::{self, SafeSet};
use portcheck_build::prefix::Tool;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// C and Rust controllers, checked through `cargo portcheck` on every VHC
/// with a safe set: (row, crates).
const CONTROLLERS: [(&str, &[&str]); 7] = [
    ("acc-gap", &["acc-gap"]),
    ("acc-gap-rs", &["acc-gap-rs"]),
    ("acc-mpc", &["acc-mpc"]),
    // The explicit MPC designed for vhc1 (safe there by construction), proved from its code.
    ("acc-mpc-robust", &["acc-mpc-robust"]),
    // acc-gap behind the vhc1 supervisor, one build for every VHC: the
    // portability question itself (the per-VHC supervisors below are the fix).
    ("acc-gap + vhc1 supervisor", &["acc-gap-ported"]),
    // Networks: the three-step network check, through the same CLI.
    ("acc-nn", &["acc-nn"]),
    ("arch-comp-acc", &["arch-comp-acc"]),
];
/// acc-gap behind its generated runtime supervisors: one crate per supervisor
/// delay, each checked on the VHCs its manifest names (the supervisor is
/// generated per VHC, so it exists only for those).
const SUPERVISED: (&str, &[&str]) = (
    "acc-gap + supervisor",
    &["acc-gap-supervised", "acc-gap-supervised-vhc3"],
);
/// Crates checked side by side (the machine's two cores).
const CHECKS_AT_ONCE: usize = 2;
/// The crate whose proof takes longest starts first, so that the other core
/// checks the rest beside it instead of it running alone at the end.
const LONGEST: &str = "acc-mpc-robust";

/// Per VHC the verdict, its time and (if not SAFE) why.
type Cell = (String, String, f64, Option<String>);

/// One row of the matrix.
struct Row {
    name: String,
    cells: Vec<Cell>,
}

pub fn run() -> Result<()> {
    let root = root();
    // Built first, in the caller's environment: loading libclang below sets
    // `LIBCLANG_PATH`, which bindgen's build script watches, so a build after
    // it would compile bindgen and everything above it again.
    let bin = crate::release_binary()?;
    // The tools a fresh machine lacks, provisioned without root (`cargo portcheck setup`).
    if portcheck::cbmc::Cbmc::locate().is_err() {
        println!("demo: provisioning CBMC");
        portcheck::setup::provision(Tool::Cbmc)?;
    }
    if portcheck_build::libclang::load().is_err() {
        println!("demo: provisioning libclang");
        portcheck::setup::provision(Tool::Libclang)?;
    }
    let out_dir = root.join("target/portcheck/demo");
    std::fs::create_dir_all(&out_dir)?;

    // Safe sets: one column per VHC of the case study.
    let mut columns = Vec::new();
    for path in vhc_files()? {
        let file = portcheck::config::vhc::load(&path)?;
        let set_path = safeset::beside(&path, &file.name, ObjectClass::Car);
        let set = file
            .class(ObjectClass::Car)
            .and_then(|v| SafeSet::load_for(&set_path, v).ok());
        columns.push((file.name.clone(), set));
    }
    let with_sets: Vec<String> = columns
        .iter()
        .filter(|(_, s)| s.is_some())
        .map(|(n, _)| n.clone())
        .collect();

    let matrix: Vec<(&str, &[&str], bool)> = CONTROLLERS
        .iter()
        .map(|&(row, crates)| (row, crates, true))
        .chain([(SUPERVISED.0, SUPERVISED.1, false)])
        .collect();
    // Every crate is one `cargo portcheck check` of one job at a time;
    // CHECKS_AT_ONCE of them run side by side, so no core idles while the
    // last job of a crate runs alone.
    let mut work: Vec<(usize, &str, bool)> = matrix
        .iter()
        .enumerate()
        .flat_map(|(i, (_, crates, every_vhc))| crates.iter().map(move |c| (i, *c, *every_vhc)))
        .collect();
    // Stable: the rest keeps the matrix order.
    work.sort_by_key(|&(_, c, _)| c != LONGEST);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done: std::sync::Mutex<Vec<(usize, usize, Result<Vec<Cell>>)>> = Default::default();
    std::thread::scope(|scope| {
        for _ in 0..CHECKS_AT_ONCE {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&(row, c, every_vhc)) = work.get(k) else {
                    break;
                };
                let vhcs = every_vhc.then_some(&with_sets[..]);
                let cells = check_crate(&bin, &root, &out_dir, c, vhcs);
                done.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((k, row, cells));
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_by_key(|(k, _, _)| *k);
    let mut rows: Vec<Row> = matrix
        .iter()
        .map(|(name, _, _)| Row {
            name: name.to_string(),
            cells: vec![],
        })
        .collect();
    for (_, row, cells) in done {
        rows[row].cells.extend(cells?);
    }

    // The table's cells, header first; every column as wide as its widest cell.
    let mut grid: Vec<Vec<String>> = Vec::new();
    let per_vhc = |name: &str, cell: &dyn Fn(&(String, Option<SafeSet>)) -> String| {
        std::iter::once(name.to_string())
            .chain(columns.iter().map(cell))
            .collect::<Vec<_>>()
    };
    grid.push(per_vhc("operation", &|(name, _)| name.clone()));
    grid.push(per_vhc("RCIS computation [s]", &|(_, s)| {
        s.as_ref()
            .map_or("no safe set".into(), |s| format!("{:.1}", s.stats.seconds))
    }));
    grid.push(per_vhc("RCIS inequalities", &|(_, s)| {
        s.as_ref()
            .map_or("-".into(), |s| s.stats.inequalities.to_string())
    }));
    let mut lines = Vec::new();
    for row in &rows {
        let mut cells = vec![format!("{} checking", row.name)];
        for (name, _) in &columns {
            cells.push(match row.cells.iter().find(|c| &c.0 == name) {
                None => "-".to_string(),
                Some((_, verdict, secs, reason)) => {
                    if let Some(reason) = reason {
                        lines.push(format!("{} / {name}: {verdict} — {reason}", row.name));
                    }
                    format!("{verdict} {secs:.0} s")
                }
            });
        }
        grid.push(cells);
    }
    let width = |k: usize| grid.iter().map(|r| r[k].chars().count()).max().unwrap_or(0);
    let widths: Vec<usize> = (0..grid[0].len()).map(width).collect();
    let mut table = String::new();
    for r in &grid {
        for (k, cell) in r.iter().enumerate() {
            let w = widths[k];
            if k == 0 {
                write!(table, "{cell:<w$}")?;
            } else {
                write!(table, "  {cell:>w$}")?;
            }
        }
        writeln!(table)?;
    }
    let report = out_dir.join("report.md");
    let mut md = format!("# portcheck case study\n\n```\n{table}```\n\n");
    for l in &lines {
        md.push_str(&format!("- {l}\n"));
    }
    std::fs::write(&report, &md)?;
    println!("\n{table}");
    for l in &lines {
        println!("{l}");
    }
    println!("\nreport: {}", report.display());
    Ok(())
}

/// One crate through `cargo portcheck check`: its cells (VHC, verdict,
/// seconds, reason). `vhcs`: these VHCs; `None`: the ones its manifest names.
fn check_crate(
    bin: &Path,
    root: &Path,
    out_dir: &Path,
    c: &str,
    vhcs: Option<&[String]>,
) -> Result<Vec<Cell>> {
    let manifest = root.join("examples").join(c).join("Cargo.toml");
    let json = out_dir.join(format!("{c}.json"));
    let mut cmd = Command::new(bin);
    cmd.args([
        "portcheck",
        "check",
        "-q",
        "--jobs",
        "1",
        "--class",
        "car",
        "--format",
        "json",
        "--output",
    ])
    .arg(&json)
    .arg("--manifest-path")
    .arg(&manifest);
    for v in vhcs.unwrap_or_default() {
        cmd.args(["--vhc", v]);
    }
    let on = vhcs.map_or("the VHCs of its manifest".into(), |v| v.join(", "));
    println!("demo: checking {c} on {on} ...");
    let t0 = std::time::Instant::now();
    let status = cmd
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    // The crate's wall time: its jobs and what they need (builds, drivers).
    println!("demo: {c} checked in {:.0} s", t0.elapsed().as_secs_f64());
    if !matches!(status.code(), Some(0 | 10 | 20)) {
        bail!("cargo portcheck failed on {c} (exit {status})");
    }
    let r = Results::from_json(&std::fs::read_to_string(&json)?).map_err(anyhow::Error::msg)?;
    Ok(r.jobs
        .iter()
        .map(|j| {
            // An UNSAFE says what follows from it first (DESIGN.md 4.1).
            let why = match &j.consequence {
                Some(c) => Some(c.describe()),
                None => j.reason.clone(),
            };
            (j.vhc.clone(), j.verdict_label(), j.seconds, why)
        })
        .collect())
}
