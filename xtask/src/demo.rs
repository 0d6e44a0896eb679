//! `cargo xtask demo`: the case study's portability matrix (paper Table II).
//!
//! Does its own set-up (CBMC, the release binary), checks every case-study
//! controller crate under `examples/` with `cargo portcheck` against every
//! VHC that has a committed safe set, and prints per VHC the safe-set time
//! and size and per controller the verdict and its time, with each
//! counterexample on one line. A VHC without a safe set is shown as such,
//! never checked against anything else.

use crate::rcis::{root, vhc_files};
use anyhow::{bail, Context, Result};
use portcheck::report::Results;
use portcheck::safeset::{self, SafeSet};
use portcheck::vhc::ObjectClass;
use std::fmt::Write as _;
use std::process::Command;

const CONTROLLERS: [&str; 3] = ["acc-gap", "acc-mpc", "acc-nn"];

pub fn run() -> Result<()> {
    let root = root();
    if portcheck::cbmc::Cbmc::locate().is_err() {
        println!("demo: provisioning CBMC (bash .ci/install-cbmc.sh)");
        let ok = Command::new("bash").arg(root.join(".ci/install-cbmc.sh")).status()?.success();
        if !ok {
            bail!("could not provision CBMC; see .ci/install-cbmc.sh");
        }
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let ok = Command::new(&cargo)
        .args(["build", "--release", "--quiet", "--bin", "cargo-portcheck"])
        .current_dir(&root)
        .status()?
        .success();
    if !ok {
        bail!("building cargo-portcheck failed");
    }
    let bin = root.join("target/release/cargo-portcheck");
    let out_dir = root.join("target/portcheck/demo");
    std::fs::create_dir_all(&out_dir)?;

    // Safe sets: one column per VHC of the case study.
    let mut columns = Vec::new();
    for path in vhc_files()? {
        let file = portcheck::vhc::load(&path)?;
        let set_path = path.parent().unwrap().join(safeset::file_name(&file.name, ObjectClass::Car));
        let set = file.class(ObjectClass::Car).and_then(|v| SafeSet::load_for(&set_path, v).ok());
        columns.push((file.name.clone(), set));
    }
    let with_sets: Vec<String> = columns.iter().filter(|(_, s)| s.is_some()).map(|(n, _)| n.clone()).collect();

    let mut results = Vec::new();
    for c in CONTROLLERS {
        let manifest = root.join("examples").join(c).join("Cargo.toml");
        let text = std::fs::read_to_string(&manifest).unwrap_or_default();
        if !text.contains("[package.metadata.portcheck]") {
            results.push((c, None));
            continue;
        }
        let json = out_dir.join(format!("{c}.json"));
        let mut cmd = Command::new(&bin);
        cmd.args(["portcheck", "check", "-q", "--class", "car", "--format", "json", "--output"])
            .arg(&json)
            .arg("--manifest-path")
            .arg(&manifest);
        for v in &with_sets {
            cmd.args(["--vhc", v]);
        }
        println!("demo: checking {c} on {} ...", with_sets.join(", "));
        let status = cmd.status().with_context(|| format!("running {}", bin.display()))?;
        if !matches!(status.code(), Some(0 | 10 | 20)) {
            bail!("cargo portcheck failed on {c} (exit {status})");
        }
        let r = Results::from_json(&std::fs::read_to_string(&json)?).map_err(anyhow::Error::msg)?;
        results.push((c, Some(r)));
    }

    let mut table = String::new();
    let w = 26;
    write!(table, "{:<w$}", "operation")?;
    for (name, _) in &columns {
        write!(table, "{name:>w$}")?;
    }
    writeln!(table)?;
    write!(table, "{:<w$}", "RCIS computation [s]")?;
    for (_, s) in &columns {
        let cell = s.as_ref().map_or("no safe set".into(), |s| format!("{:.1}", s.stats.seconds));
        write!(table, "{cell:>w$}")?;
    }
    writeln!(table)?;
    write!(table, "{:<w$}", "RCIS inequalities")?;
    for (_, s) in &columns {
        let cell = s.as_ref().map_or("-".into(), |s| s.stats.inequalities.to_string());
        write!(table, "{cell:>w$}")?;
    }
    writeln!(table)?;
    let mut lines = Vec::new();
    for (c, r) in &results {
        write!(table, "{:<w$}", format!("{c} checking"))?;
        for (name, _) in &columns {
            let cell = match r {
                None => "not wired yet".to_string(),
                Some(r) => match r.jobs.iter().find(|j| &j.vhc == name) {
                    None => "-".into(),
                    Some(j) => {
                        if let Some(reason) = &j.reason {
                            lines.push(format!("{c} / {name}: {} — {reason}", j.verdict));
                        }
                        format!("{} {:.0} s", j.verdict, j.seconds)
                    }
                },
            };
            write!(table, "{cell:>w$}")?;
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
