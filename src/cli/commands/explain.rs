//! `cargo portcheck explain`: one job's counterexample, replayed natively again.

use super::super::args::{ExplainArgs, Global};
use super::super::output::{print_out, replayable, results_file};
use crate::controller::metadata;
use crate::results::Results;
use crate::run::plan::{self, Filter};
use anyhow::{bail, Context, Result};
use portcheck_results::verdict::exit;

/// `cargo portcheck explain JOB`: exit 10 when the replay still shows the
/// violation, 1 when it no longer does (or cannot run), the job's own
/// status (0 SAFE, 20 INCONCLUSIVE) when it has no counterexample.
pub fn run(g: &Global, a: ExplainArgs) -> Result<i32> {
    use crate::report::explain;
    let controllers = metadata::discover(&g.selection());
    let file = results_file(
        a.results.as_deref(),
        &controllers,
        "cargo portcheck explain --results FILE JOB",
    )?;
    let text = std::fs::read_to_string(&file).with_context(|| {
        format!(
            "cannot read {}; run `cargo portcheck check` first, or pass `--results FILE` (written by `--format json --output FILE`)",
            file.display()
        )
    })?;
    let results =
        Results::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    let r = explain::find(&results, &a.job, &file.display().to_string())?;
    let state_names: Vec<String> = crate::config::vhc::load(&r.vhc_file)
        .ok()
        .and_then(|f| f.class(r.class).map(|v| v.state_names()))
        .unwrap_or_default();
    let Some(cx) = &r.counterexample else {
        print_out(&explain::render(r, &state_names, None))?;
        return Ok(portcheck_results::verdict::exit_code([&r.to_verdict()]));
    };
    // The job as planned now, to replay on the controller's current sources.
    let only = Filter {
        vhc: vec![r.vhc.clone()],
        class: Some(r.class),
    };
    let planned = match controllers {
        Ok(c) => plan::plan(&c, &only)
            .map_err(|e| {
                if !g.quiet {
                    eprintln!("portcheck: cannot plan the job to replay it: {e}");
                }
            })
            .unwrap_or_default(),
        Err(_) => vec![],
    };
    let job = planned.iter().find(|p| p.id() == r.id());
    let tol = job
        .and_then(|j| j.tolerance)
        .unwrap_or(crate::run::engine::DEFAULT_TOL);
    let job = job.map(replayable);
    let again = job.as_ref().map(|j| (explain::replay(j, cx, tol), j));
    print_out(&explain::render(
        r,
        &state_names,
        again.as_ref().map(|(a, j)| (a, *j)),
    ))?;
    match &again {
        Some((a, _)) if a.reproduces() => Ok(exit::UNSAFE),
        Some(_) => bail!(
            "the counterexample of {} does not show a violation on the controller as it is now: the sources \
             changed since {} was written (run `cargo portcheck check` again), or it is a portcheck defect",
            r.id(),
            file.display()
        ),
        None => bail!(
            "cannot replay {}: its controller crate was not found or its job no longer exists; run in the \
             controller crate or pass --manifest-path",
            r.id()
        ),
    }
}
