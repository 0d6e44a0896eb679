//! `cargo portcheck check` (the default): plan, run and report every job.

use super::super::args::{CheckArgs, Global};
use super::super::output::emit;
use crate::controller::metadata;
use crate::results::{Results, ShardInfo};
use crate::run::engine::EngineOptions;
use crate::run::plan::{self, Engine, Filter, Progress};
use crate::run::session::{self, SessionOptions};
use anyhow::Result;
use portcheck_results::verdict::exit;
use std::io::IsTerminal;

pub fn run(g: &Global, a: CheckArgs) -> Result<i32> {
    let controllers = metadata::discover(&g.selection())?;
    let filter = Filter {
        vhc: a.vhc.clone(),
        class: a.class,
    };
    let all = plan::plan(&controllers, &filter)?;
    let total = all.len();
    let ids: Vec<String> = all.iter().map(|j| j.id()).collect();
    // Shards, merges, the cache and `explain` name a job by its id.
    let mut seen = std::collections::BTreeMap::new();
    for (j, id) in all.iter().zip(&ids) {
        if let Some(first) = seen.insert(id.as_str(), j.label()) {
            anyhow::bail!(
                "two jobs have the id {id} ({first}; {}): their parameter values agree in the first 6 \
                 significant digits; in [package.metadata.portcheck.params] write each value once, or values \
                 that differ within 6 digits",
                j.label()
            );
        }
    }
    let keep: Vec<usize> = match a.shard {
        Some(s) => s.select(&ids),
        None => (0..total).collect(),
    };
    let mut all: Vec<Option<plan::Planned>> = all.into_iter().map(Some).collect();
    // (position in the full plan, job)
    let planned: Vec<(usize, plan::Planned)> = keep
        .iter()
        .map(|&i| (i, all[i].take().expect("each job selected once")))
        .collect();
    if a.list {
        for (_, j) in &planned {
            println!("{}\t{}\t{}", j.id(), j.label(), j.set_path.display());
        }
        return Ok(exit::SAFE);
    }
    let engine = crate::run::engine::Checker::new(&engine_options(&a))?;
    let version = engine.version();
    let progress = if g.quiet {
        Progress::Quiet
    } else if g.verbose > 0 {
        Progress::Verbose
    } else {
        Progress::Normal {
            tty: std::io::stderr().is_terminal(),
        }
    };
    let opts = SessionOptions {
        no_cache: a.no_cache,
        jobs: a.jobs.map(usize::from),
        progress,
    };
    let records = session::run(&controllers, &planned, engine, &opts, |s| {
        if !g.quiet {
            let shard = a
                .shard
                .map(|s| format!(" (shard {s} of {total} planned)"))
                .unwrap_or_default();
            eprintln!(
                "portcheck: {} job(s){shard}, {} answered from the cache, {} to check on {} ({} at a time)",
                s.jobs, s.cached, s.to_check, s.engine, s.parallel
            );
        }
    });
    let mut results = Results::new(records, Some(version));
    results.shard = a.shard.map(|s| ShardInfo {
        index: s.index,
        count: s.count,
        planned: total,
        plan: Some(crate::run::shard::plan_digest(&ids)),
    });
    // For `cargo portcheck explain` (best effort: the report below is what counts).
    if let Some(c) = controllers.first() {
        store_last(&results, &session::last_results_path(&c.target_dir));
    }
    emit(g, &results, a.format, a.output.as_deref())?;
    Ok(results.exit_code)
}

fn engine_options(a: &CheckArgs) -> EngineOptions {
    EngineOptions {
        timeout_s: a.timeout,
        unwind: a.unwind,
        solver: a.solver.clone(),
        falsify_samples: a.falsify_samples,
    }
}

/// Keep a copy of the results where `explain` finds them; failing to is only a warning.
fn store_last(results: &Results, path: &std::path::Path) {
    let stored = path
        .parent()
        .map_or(Ok(()), std::fs::create_dir_all)
        .and_then(|()| std::fs::write(path, results.to_json()));
    if let Err(e) = stored {
        eprintln!(
            "warning: cannot keep the results in {} for `cargo portcheck explain`: {e}",
            path.display()
        );
    }
}
