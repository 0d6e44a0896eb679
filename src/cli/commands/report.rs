//! `cargo portcheck report`: the HTML report of a results file.

use super::super::args::{Global, ReportArgs};
use super::super::output::results_file;
use crate::controller::metadata;
use crate::results::Results;
use crate::run::plan::{self, Filter};
use anyhow::{Context, Result};
use portcheck_results::verdict::exit;

pub fn run(g: &Global, a: ReportArgs) -> Result<i32> {
    let controllers = metadata::discover(&g.selection());
    let file = results_file(
        a.results.as_deref(),
        &controllers,
        "cargo portcheck report RESULTS",
    )?;
    let text = std::fs::read_to_string(&file).with_context(|| {
        format!(
            "cannot read {}; run `cargo portcheck check` first, or pass the file of `--message-format json --output FILE`",
            file.display()
        )
    })?;
    let results = Results::from_json(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: {e}; write it with `cargo portcheck --message-format json --output {}`",
            file.display(),
            file.display()
        )
    })?;
    // The controllers replay their counterexamples; without the crate the report has no time series.
    let mut only = Filter::default();
    for j in &results.jobs {
        if !only.vhc.contains(&j.vhc) {
            only.vhc.push(j.vhc.clone());
        }
    }
    let planned = match controllers
        .map_err(anyhow::Error::from)
        .and_then(|c| Ok(plan::plan(&c, &only)?))
    {
        Ok(p) => p,
        Err(e) => {
            if !g.quiet {
                eprintln!(
                    "portcheck: no controller crate here ({e:#}): the report has no time series"
                );
            }
            vec![]
        }
    };
    let replayable: Vec<_> = planned
        .iter()
        .map(super::super::output::replayable)
        .collect();
    let input = crate::report::html::prepare(&results, &replayable, a.cycles);
    let html = crate::report::html::render(&input)?;
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&a.output, html)
        .with_context(|| format!("cannot write the report to {}", a.output.display()))?;
    if !g.quiet {
        println!("{}", a.output.display());
    }
    Ok(exit::SAFE)
}
