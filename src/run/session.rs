//! One check session: planned jobs are answered from the verdict cache
//! ([`crate::run::cache`]) or run on the engine, fresh final verdicts are stored
//! back, and every job comes back as a report record in plan order.
//! `cargo portcheck check` and the build-time gate ([`crate::gate`]) share it.

use crate::controller::metadata::Controller;
use crate::results::Record;
use crate::run::cache::Cache;
use crate::run::engine::Checker;
use crate::run::plan::{self, Engine, Planned, Progress};

/// How a session runs.
#[derive(Debug, Clone, Copy)]
pub struct SessionOptions {
    /// Check every job again (fresh verdicts are still stored).
    pub no_cache: bool,
    /// Jobs at once (default: the number of cores).
    pub jobs: Option<usize>,
    pub progress: Progress,
}

/// What a session is about to do, before the first job runs.
#[derive(Debug, Clone)]
pub struct Start {
    pub jobs: usize,
    pub cached: usize,
    pub to_check: usize,
    /// Jobs at once.
    pub parallel: usize,
    /// `cbmc X.Y.Z (path)`.
    pub engine: String,
}

/// Run `planned` (each with its position in the full plan) of `controllers`
/// on `engine`. `on_start` is called once the cache has been consulted.
pub fn run(
    controllers: &[Controller],
    planned: &[(usize, Planned)],
    engine: Checker,
    opts: &SessionOptions,
    on_start: impl FnOnce(&Start),
) -> Vec<Record> {
    let run_key = engine.run_key();
    let version = engine.version();
    // One cache per target directory (every controller of one workspace shares it).
    let caches: Vec<(String, Cache)> = controllers
        .iter()
        .map(|c| (c.name.clone(), Cache::new(&c.target_dir)))
        .collect();
    let cache_of = |j: &Planned| {
        caches
            .iter()
            .find(|(n, _)| *n == j.controller)
            .map(|(_, c)| c)
    };
    let keys: Vec<Option<String>> = planned
        .iter()
        .map(|(_, j)| crate::run::cache::key(j, &run_key))
        .collect();
    let mut records: Vec<Option<Record>> = vec![None; planned.len()];
    if !opts.no_cache {
        for (slot, ((_, j), k)) in records.iter_mut().zip(planned.iter().zip(&keys)) {
            if let (Some(k), Some(c)) = (k, cache_of(j)) {
                if let Some(out) = c.get(k) {
                    let seconds = out.seconds;
                    let mut r = plan::record(j, out, seconds, &version);
                    r.cached = true;
                    *slot = Some(r);
                }
            }
        }
    }
    let todo: Vec<usize> = (0..planned.len())
        .filter(|&i| records[i].is_none())
        .collect();
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let parallel = opts.jobs.unwrap_or(cores).min(todo.len()).max(1);
    let engine = engine.with_threads((cores / parallel).max(1));
    on_start(&Start {
        jobs: planned.len(),
        cached: planned.len() - todo.len(),
        to_check: todo.len(),
        parallel,
        engine: engine.version_line(),
    });
    let run: Vec<Planned> = todo.iter().map(|&i| planned[i].1.clone()).collect();
    let fresh = plan::run(&run, &engine, parallel, opts.progress);
    for (&i, r) in todo.iter().zip(fresh) {
        if let (Some(k), Some(c)) = (&keys[i], cache_of(&planned[i].1)) {
            let job = &planned[i].1;
            // An input edited while the job ran: the verdict may be of neither
            // version, so it must not answer for the one the key was taken of.
            if crate::run::cache::key(job, &run_key).as_ref() != Some(k) {
                eprintln!(
                    "warning: the inputs of {} changed while it was checked: its verdict is not cached; \
                     run the check again",
                    job.label()
                );
                records[i] = Some(r);
                continue;
            }
            let out = plan::Outcome {
                verdict: r.to_verdict(),
                seconds: r.seconds,
                cbmc_runs: r.cbmc_runs,
                cells: r.cells,
                notes: r.notes[job.notes.len().min(r.notes.len())..].to_vec(),
                consequence: r.consequence.clone(),
            };
            if let Err(e) = c.put(k, &job.id(), &out) {
                eprintln!(
                    "warning: cannot write the cache entry of {} under {}: {e}",
                    job.label(),
                    c.dir.display()
                );
            }
        }
        records[i] = Some(r);
    }
    let locations: Vec<(String, Option<crate::controller::location::Location>)> = controllers
        .iter()
        .map(|c| {
            let at = match &c.rust {
                Some(e) => crate::rust::allow::entry_location(c, e),
                None => crate::controller::location::entry(&c.sources, &c.header, &c.entry),
            };
            (c.name.clone(), at)
        })
        .collect();
    records
        .into_iter()
        .zip(planned)
        .map(|(r, (index, _))| {
            let mut r = r.expect("every job has a record");
            r.plan_index = *index;
            r.entry_location = locations
                .iter()
                .find(|(n, _)| *n == r.controller)
                .and_then(|(_, l)| l.clone());
            r
        })
        .collect()
}

/// Where `cargo portcheck check` keeps the results of its last run, for
/// `cargo portcheck explain` (and the build-time gate, for the same).
pub fn last_results_path(target_dir: &std::path::Path) -> std::path::PathBuf {
    target_dir.join("portcheck").join("last-results.json")
}
