//! Benchmarks that print a table (the numbers depend on the machine: never
//! a timed test).
//!
//! `cargo xtask bench check [--runs N] [--timeout S] [--solver NAME]..
//! [--only TEXT]`: the C checker ([`portcheck::check`]) in-process, per case
//! the verdict, cells, CBMC runs and the median wall time of N runs: (a) the
//! case-study C controllers (examples/acc-gap, examples/acc-mpc,
//! examples/acc-mpc-robust, the supervised crates) on every
//! VHC with a committed car safe set, as `cargo portcheck` runs them
//! (falsification first): the time to a counterexample; (b) controllers
//! that are SAFE by construction on the hand-made sets of the tests
//! (tests/fixtures/engine/common.rs: 3-D, and 4-D with one cycle of delay):
//! proof times, per SAT solver (MiniSat built into CBMC, and external
//! CaDiCaL when `cadical` is on PATH).
//!
//! `cargo xtask bench fidelity [FILE..] [--samples N] [--seed S]
//! [--write-docs]`: how close each safe set is to the physical need
//! ([`fidelity`]).
//!
//! `cargo xtask bench load [--jobs N] [--entry E] [-j P]`: many jobs through
//! the release binary and the real CBMC, with the resources they take.
//!
//! The jobs are generated variants of the hand-made VHC of
//! tests/fixtures/acc-hand (sensor range h_max from 100 m up in 0.5 m steps:
//! each is its own VHC with its own source_hash and certificate run, on the
//! same invariant set), one job each. Measured: wall time, CPU time of
//! portcheck and everything it ran (getrusage of the children), CPU
//! utilisation (CPU / wall / cores), the peak summed RSS of the whole process
//! tree (sampled from /proc every 100 ms) and the largest single process
//! (ru_maxrss). A table, not a timed test: the numbers depend on the machine.

use anyhow::{bail, Context, Result};
use portcheck::check::{CheckOptions, Job};
use portcheck::config::model::Model;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::controller::Params;
use portcheck::safeset::{self, SafeSet};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

mod fidelity;

#[derive(clap::Args)]
pub struct Args {
    /// What to measure: `check` (C checker: counterexample and proof times), `fidelity` or `load`.
    what: String,
    /// `fidelity`: the safe-set files to measure (default: vhc/*.safeset.json).
    files: Vec<std::path::PathBuf>,
    /// `fidelity`: Monte Carlo samples per set (uniform over the ODD's box).
    #[arg(long, default_value_t = 1_000_000)]
    samples: usize,
    /// `fidelity`: seed of the samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// `fidelity`: also write the tables into docs/benchmarks.md.
    #[arg(long)]
    write_docs: bool,
    /// `check`: runs per case; the table shows the median wall time.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// `check`: timeout of one CBMC run, seconds.
    #[arg(long, default_value_t = 120)]
    timeout: u64,
    /// `check`: SAT solvers for the proof cases (repeatable; default
    /// `minisat`, plus `cadical` when it is on PATH).
    #[arg(long)]
    solver: Vec<String>,
    /// `check`: only the cases whose controller or set name contains this.
    #[arg(long)]
    only: Option<String>,
    /// Number of jobs (generated VHC variants).
    #[arg(long, default_value_t = 200)]
    jobs: usize,
    /// Controller of tests/fixtures/acc-hand/c/hand.c: `hand_tiny`'s
    /// falsification-free proof attempts are slow; `hand_div0` (default) is
    /// refuted natively and confirmed by CBMC on the concrete state;
    /// `hand_safe` runs full proofs (about 15 s of CBMC per job).
    #[arg(long, default_value = "hand_div0")]
    entry: String,
    /// Jobs at once (`cargo portcheck -j`; default: the number of cores).
    #[arg(short = 'j', long)]
    parallel: Option<usize>,
}

/// The set S of tests/fixtures/engine/common.rs (invariant by hand, see
/// tests/integration/soundness.rs), stamped with the VHC's parameters as a file needs.
fn hand_set(v: &portcheck::config::vhc::Vhc) -> SafeSet {
    let mut s = crate::common::set(v);
    s.certificate.method =
        "invariant by hand (tests/integration/soundness.rs); re-certified when planned".into();
    s.params = v
        .params()
        .into_iter()
        .map(|(k, x)| (k.to_string(), x))
        .collect();
    s
}

fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let t = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &t)?;
        } else {
            std::fs::copy(e.path(), t)?;
        }
    }
    Ok(())
}

/// Summed RSS (kB) of `root` and all its descendants.
fn tree_rss_kb(root: u32) -> u64 {
    proc_tree_sum(root, |pid| {
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        let (mut ppid, mut rss) = (None, 0u64);
        for l in status.lines() {
            if let Some(v) = l.strip_prefix("PPid:") {
                ppid = Some(v.trim().parse::<u32>().unwrap_or(0));
            } else if let Some(v) = l.strip_prefix("VmRSS:") {
                rss = v
                    .split_whitespace()
                    .next()
                    .and_then(|x| x.parse::<u64>().ok())
                    .unwrap_or(0);
            }
        }
        Some((ppid?, rss))
    })
}

/// Sum of a per-process value over `root` and its live descendants;
/// `read(pid)` gives (parent pid, value) of one process from /proc.
fn proc_tree_sum<T: Copy + std::iter::Sum>(root: u32, read: impl Fn(u32) -> Option<(u32, T)>) -> T {
    let mut procs = std::collections::HashMap::new();
    if let Ok(dir) = std::fs::read_dir("/proc") {
        for e in dir.flatten() {
            if let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() {
                if let Some(x) = read(pid) {
                    procs.insert(pid, x);
                }
            }
        }
    }
    let in_tree = |mut p: u32| {
        for _ in 0..64 {
            if p == root {
                return true;
            }
            match procs.get(&p) {
                Some(&(q, _)) if q != 0 => p = q,
                _ => return false,
            }
        }
        false
    };
    procs
        .iter()
        .filter(|(p, _)| in_tree(**p))
        .map(|(_, (_, v))| *v)
        .sum()
}

fn children_usage() -> (f64, u64) {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (secs(u.ru_utime) + secs(u.ru_stime), u.ru_maxrss as u64)
}

pub fn run(a: Args) -> Result<()> {
    if a.what != "fidelity" && !a.files.is_empty() {
        bail!(
            "only `cargo xtask bench fidelity` takes files; drop them from `cargo xtask bench {}`",
            a.what
        );
    }
    match a.what.as_str() {
        "load" => load(a),
        "check" => check_bench(a),
        "fidelity" => fidelity::run(fidelity::Options {
            files: a.files,
            samples: a.samples,
            seed: a.seed,
            write_docs: a.write_docs,
        }),
        other => bail!(
            "unknown benchmark {other:?}; the ones there are: `cargo xtask bench check`, `cargo xtask bench fidelity`, `cargo xtask bench load`"
        ),
    }
}

fn load(a: Args) -> Result<()> {
    let root = crate::rcis::root();
    let bin = crate::release_binary()?;
    let work = root.join("target/portcheck/bench-load");
    let _ = std::fs::remove_dir_all(&work);
    let krate = work.join("crate");
    copy_dir(&root.join("tests/fixtures/acc-hand"), &krate)?;
    let base = std::fs::read_to_string(krate.join("vhc/hand.toml"))?;
    let mut files = Vec::new();
    for i in 0..a.jobs {
        let name = format!("hand_{i:03}");
        let text = base
            .replace("name = \"hand\"", &format!("name = \"{name}\""))
            .replace(
                "h_max_m = 220.0",
                &format!("h_max_m = {:.1}", 100.0 + 0.5 * i as f64),
            );
        let p = krate.join(format!("vhc/{name}.toml"));
        std::fs::write(&p, text)?;
        let f = vhc::load(&p)?;
        let v = f.class(ObjectClass::Car).context("car class")?;
        hand_set(v).write(
            &krate
                .join("vhc")
                .join(safeset::file_name(&name, ObjectClass::Car)),
        )?;
        files.push(format!("\"vhc/{name}.toml\""));
    }
    let manifest = krate.join("Cargo.toml");
    let m = std::fs::read_to_string(&manifest)?
        .replace(
            "vhc = [\"vhc/hand.toml\"]",
            &format!("vhc = [{}]", files.join(", ")),
        )
        .replace("entry = \"hand_safe\"", &format!("entry = \"{}\"", a.entry));
    std::fs::write(&manifest, m)?;
    let report = work.join("results.json");
    let mut cmd = Command::new(&bin);
    cmd.args(["portcheck", "check", "-q", "--format", "json", "--output"])
        .arg(&report)
        .arg("--manifest-path")
        .arg(&manifest)
        .env("CARGO_TARGET_DIR", work.join("target"));
    if let Some(p) = a.parallel {
        cmd.args(["-j", &p.to_string()]);
    }
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    eprintln!(
        "bench load: {} jobs ({}) on {cores} cores, crate {}",
        a.jobs,
        a.entry,
        krate.display()
    );
    let (cpu0, _) = children_usage();
    let t0 = Instant::now();
    let mut child = cmd.spawn()?;
    let pid = child.id();
    let mut peak_kb = 0u64;
    let mut samples = 0usize;
    let mut busy_samples = 0usize;
    let mut last_cpu = proc_tree_cpu(pid);
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break s;
        }
        peak_kb = peak_kb.max(tree_rss_kb(pid));
        std::thread::sleep(Duration::from_millis(100));
        // Both cores busy: the tree used > 1.5 core over the last 100 ms.
        let cpu = proc_tree_cpu(pid);
        samples += 1;
        if cpu - last_cpu > 1.5 * 0.1 * (cores as f64 / 2.0).max(1.0) {
            busy_samples += 1;
        }
        last_cpu = cpu;
    };
    let wall = t0.elapsed().as_secs_f64();
    let (cpu1, maxrss_kb) = children_usage();
    let cpu = cpu1 - cpu0;
    let text =
        std::fs::read_to_string(&report).with_context(|| format!("no report (exit {status})"))?;
    let r = portcheck::results::Results::from_json(&text).map_err(anyhow::Error::msg)?;
    let count = |v: &str| r.jobs.iter().filter(|j| j.verdict == v).count();
    println!("| jobs | entry | verdicts (SAFE/UNSAFE/INCONCLUSIVE) | exit | wall s | CPU s | CPU / (wall x cores) | samples >= 1.5 cores busy | peak RSS of the tree | largest process |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {} | {}/{}/{} | {} | {:.1} | {:.1} | {:.0} % | {:.0} % | {:.0} MiB | {:.0} MiB |",
        r.jobs.len(),
        a.entry,
        count("SAFE"),
        count("UNSAFE"),
        count("INCONCLUSIVE"),
        status.code().map_or("signal".into(), |c| c.to_string()),
        wall,
        cpu,
        100.0 * cpu / (wall * cores as f64),
        100.0 * busy_samples as f64 / samples.max(1) as f64,
        peak_kb as f64 / 1024.0,
        maxrss_kb as f64 / 1024.0,
    );
    Ok(())
}

/// CPU seconds (user + system) of the live process tree under `root`.
fn proc_tree_cpu(root: u32) -> f64 {
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    proc_tree_sum(root, |pid| {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // Fields after the command name (which may contain spaces) in parentheses.
        let rest = stat.rfind(')').map(|i| &stat[i + 2..])?;
        let f: Vec<&str> = rest.split_whitespace().collect();
        if f.len() < 15 {
            return None;
        }
        let t: f64 = f[11..15]
            .iter()
            .map(|x| x.parse::<f64>().unwrap_or(0.0))
            .sum();
        Some((f[1].parse::<u32>().unwrap_or(0), t / tick))
    })
}

/// One row group of `bench check`: a job and how to label it.
struct Case {
    controller: String,
    set: String,
    /// SAFE by construction: a proof time (run per solver).
    proof: bool,
    job: Job,
}

/// The case-study C controllers on every VHC with a committed car safe set,
/// planned exactly as `cargo portcheck` plans them; the supervised ones are
/// proofs (through the supervisor's contract), the others counterexamples.
fn case_study_cases(root: &Path) -> Result<Vec<Case>> {
    let mut cases = Vec::new();
    for package in [
        "acc-gap",
        "acc-mpc",
        "acc-mpc-robust",
        "acc-gap-supervised",
        "acc-gap-supervised-vhc3",
    ] {
        let manifest = root.join("examples").join(package).join("Cargo.toml");
        let mut c = portcheck::controller::metadata::read(package, &manifest)?;
        c.target_dir = root.join("target");
        let filter = portcheck::run::plan::Filter {
            vhc: vec![],
            class: Some(ObjectClass::Car),
        };
        // A VHC without a committed set is left out (plan would refuse the controller).
        c.vhc.retain(|p| {
            vhc::load(p).is_ok_and(|f| {
                f.class(ObjectClass::Car)
                    .is_some_and(|v| portcheck::safeset::beside(p, &v.name, v.class).exists())
            })
        });
        for p in portcheck::run::plan::plan(&[c], &filter)? {
            // The supervised code proved from its own code, without its contract.
            if p.subject.supervisor().is_some() {
                cases.push(Case {
                    controller: format!("{package} (no contract)"),
                    set: p.vhc.name.clone(),
                    proof: true,
                    job: Job {
                        unit: p.subject.c_unit().expect("a C controller").clone(),
                        model: p.model.clone(),
                        set: p.set.clone(),
                        reach: portcheck::safeset::union::Reach::Itself,
                        params: p.params.clone(),
                        supervisor: None,
                    },
                });
            }
            cases.push(Case {
                controller: package.into(),
                set: p.vhc.name.clone(),
                // The robust MPC is safe by construction on its design VHC.
                proof: p.subject.supervisor().is_some()
                    || (package == "acc-mpc-robust" && p.vhc.name == "vhc1"),
                job: Job {
                    unit: p.subject.c_unit().expect("a C controller").clone(),
                    model: p.model,
                    set: p.set,
                    reach: portcheck::safeset::union::Reach::Itself,
                    params: p.params,
                    supervisor: p.subject.supervisor().cloned(),
                },
            });
        }
    }
    Ok(cases)
}

/// Controllers that are SAFE by construction on the hand-made sets of the
/// engine tests (the arguments are in tests/integration/engine_verdicts.rs and
/// tests/integration/soundness.rs).
fn known_answer_cases() -> Vec<Case> {
    use crate::common;
    let params = Params {
        v_d: 30.0,
        t_hd: 1.8,
        class: ObjectClass::Car,
        extra: Default::default(),
    };
    let hand = common::vhc();
    // The same S with a in [-5, 5]: ctl_safe's commands up to 6 saturate, still admissible.
    let hand5 = vhc::Vhc {
        name: "hand5".into(),
        a_min: -5.0,
        a_max: 5.0,
        ..common::vhc()
    };
    let delay = common::vhc_delay();
    // common.rs names its fixtures relative to the crate it is compiled in (here xtask/).
    let here = common::fixtures();
    let there = crate::rcis::root().join("tests/fixtures/engine");
    let at_root = |p: &std::path::PathBuf| there.join(p.strip_prefix(&here).unwrap_or(p));
    let case = |controller: &str, unit: portcheck::controller::CUnit, v: &vhc::Vhc, set| Case {
        controller: controller.into(),
        set: format!("{} (hand-made)", v.name),
        proof: true,
        job: Job {
            unit: portcheck::controller::CUnit {
                sources: unit.sources.iter().map(at_root).collect(),
                include_dirs: unit.include_dirs.iter().map(at_root).collect(),
                ..unit
            },
            model: Model::new(v),
            set,
            reach: portcheck::safeset::union::Reach::Itself,
            params: params.clone(),
            supervisor: None,
        },
    };
    vec![
        case(
            "ctl_safe",
            common::unit("ctl_safe"),
            &hand,
            common::set(&hand),
        ),
        case(
            "ctl_safe",
            common::unit("ctl_safe"),
            &hand5,
            common::set(&hand5),
        ),
        case(
            "ctl_delay",
            common::unit_delay(),
            &delay,
            common::set_delay(&delay),
        ),
    ]
}

fn on_path(name: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(name).is_file()))
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

fn check_bench(a: Args) -> Result<()> {
    let root = crate::rcis::root();
    let cbmc = portcheck::cbmc::Cbmc::locate()?;
    let solvers: Vec<String> = if a.solver.is_empty() {
        let mut s = vec!["minisat".to_string()];
        if on_path("cadical") {
            s.push("cadical".into());
        }
        s
    } else {
        a.solver.clone()
    };
    let runs = a.runs.max(1);
    let mut cases = case_study_cases(&root)?;
    cases.extend(known_answer_cases());
    if let Some(only) = &a.only {
        cases.retain(|c| c.controller.contains(only.as_str()) || c.set.contains(only.as_str()));
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let load0 = load_average();
    let (x, y, z) = cbmc.version;
    println!(
        "bench check: CBMC {x}.{y}.{z}, 2 checker threads, {cores} cores, {runs} runs per row (median wall time), \
         CBMC timeout {} s; load average at start {load0}",
        a.timeout
    );
    println!("| controller | VHC / set | rows | dim | solver | engine | verdict | cells | CBMC runs | falsify s | CBMC s | CBMC peak MB | seconds (median) | min-max |");
    println!("|---|---|---:|---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for c in &cases {
        // Counterexample rows: CBMC only confirms a concrete state; the solver hardly matters.
        let row_solvers = if c.proof { &solvers[..] } else { &solvers[..1] };
        for solver in row_solvers {
            let opts = CheckOptions {
                cbmc: cbmc.clone(),
                timeout: Duration::from_secs(a.timeout),
                threads: 2,
                unwind: 64,
                solver: (solver != "minisat").then(|| solver.clone()),
                tol: 1e-9,
                falsify_samples: 2000,
                work_dir: root.join("target/portcheck/bench-check"),
            };
            let mut secs = Vec::new();
            let mut last = None;
            for _ in 0..runs {
                let t = Instant::now();
                let r = portcheck::goto::check(&c.job, &opts, &|_| {});
                secs.push(t.elapsed().as_secs_f64());
                // An INCONCLUSIVE time is a chain of timeouts, not worth repeating.
                let stop = matches!(
                    r.verdict,
                    portcheck_results::verdict::Verdict::Inconclusive { .. }
                );
                last = Some(r);
                if stop {
                    break;
                }
            }
            let r = last.expect("at least one run");
            // The engine's own split of the time (last run), from its stats note.
            let stats = r
                .notes
                .iter()
                .find(|n| n.starts_with("stats:"))
                .cloned()
                .unwrap_or_default();
            let stat = |k: &str| {
                stats
                    .split_whitespace()
                    .find_map(|kv| kv.strip_prefix(&format!("{k}=")))
                    .unwrap_or("-")
                    .to_string()
            };
            // Largest peak memory of one CBMC run: the cells' stats, or the
            // goto engine's run-time check.
            let peak = match stat("cbmc_peak_rss_mb") {
                p if p != "-" => p,
                _ => r
                    .notes
                    .iter()
                    .find_map(|n| {
                        n.split_once("(peak memory ")
                            .and_then(|(_, t)| t.split(' ').next())
                    })
                    .unwrap_or("-")
                    .to_string(),
            };
            let (lo, hi) = (
                secs.iter().copied().fold(f64::INFINITY, f64::min),
                secs.iter().copied().fold(0.0, f64::max),
            );
            println!(
                "| {} | {} | {} | {} | {solver} | {} | {} | {} | {} | {} | {} | {peak} | {:.2} | {lo:.2}-{hi:.2} ({} runs) |",
                c.controller,
                c.set,
                c.job.set.a.len(),
                c.job.model.n,
                if r.notes.iter().any(|n| n == portcheck::goto::ENGINE_GOTO) {
                    "goto"
                } else if c.job.supervisor.is_some() {
                    "contract"
                } else {
                    "cells"
                },
                r.verdict.label(),
                r.cells,
                r.cbmc_runs,
                stat("falsify_seconds"),
                stat("cbmc_seconds"),
                median(&mut secs),
                secs.len(),
            );
            if let portcheck_results::verdict::Verdict::Inconclusive { reason } = &r.verdict {
                eprintln!("  {} / {}: {reason}", c.controller, c.set);
            }
        }
    }
    println!("load average at end: {}", load_average());
    Ok(())
}
