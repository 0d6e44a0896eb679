//! `cargo portcheck`: prove that a controller stays in the safe set of every VHC it ships to.
//!
//! Exit status (DESIGN.md section 4): 0 all SAFE, 10 some UNSAFE, 20 some
//! INCONCLUSIVE and none UNSAFE, 1 an error before any verdict, 2 usage.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use portcheck::jobs::{self, Engine, Filter, Progress};
use portcheck::metadata::{self, Selection};
use portcheck::report::Results;
use portcheck::verdict::exit;
use portcheck::vhc::ObjectClass;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "cargo-portcheck",
    bin_name = "cargo portcheck",
    version,
    about = "Prove that one ACC controller keeps the closed loop in the safe set of every VHC it ships to",
    args_conflicts_with_subcommands = true,
    after_help = "Exit status: 0 all SAFE, 10 some UNSAFE, 20 some INCONCLUSIVE (none UNSAFE), 1 error, 2 usage."
)]
struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    cmd: Option<Cmd>,
    /// `check` options when no subcommand is given.
    #[command(flatten)]
    check: CheckArgs,
}

#[derive(Args, Debug, Clone)]
struct Global {
    /// Path to Cargo.toml of the controller crate or workspace.
    #[arg(long, value_name = "PATH", global = true)]
    manifest_path: Option<PathBuf>,
    /// Package(s) to check (default: the current package, or every member with a portcheck table).
    #[arg(short = 'p', long = "package", value_name = "SPEC", global = true)]
    package: Vec<String>,
    /// Check every workspace member that has a portcheck table.
    #[arg(long, global = true)]
    workspace: bool,
    /// Coloring of the output.
    #[arg(long, value_enum, value_name = "WHEN", global = true, env = "CARGO_TERM_COLOR", default_value_t = Color::Auto)]
    color: Color,
    /// More output (every engine message); repeat for more.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// No progress output.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum Color {
    Auto,
    Always,
    Never,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Human,
    Json,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Check the controller against every configured VHC (the default).
    Check(CheckArgs),
    /// Compute safe sets of VHC files, or verify one.
    Rcis(RcisArgs),
    /// Report the tools portcheck needs (CBMC, libclang, a C compiler).
    Doctor,
}

#[derive(Args, Debug, Clone)]
struct CheckArgs {
    /// Jobs to run at once (default: the number of cores).
    #[arg(short = 'j', long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    jobs: Option<u16>,
    /// Timeout per CBMC run in seconds (default: `timeout-s` of the table, else 300).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    timeout: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    format: Format,
    /// Write the report to FILE instead of stdout.
    #[arg(long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Only this VHC (by name); repeatable.
    #[arg(long, value_name = "NAME")]
    vhc: Vec<String>,
    /// Only this object class.
    #[arg(long, value_parser = parse_class)]
    class: Option<ObjectClass>,
    /// Loop unwinding bound of CBMC (with unwinding assertions).
    #[arg(long, value_name = "N", default_value_t = 64)]
    unwind: u32,
    /// External SAT solver for CBMC (e.g. `cadical`, `kissat`).
    #[arg(long, value_name = "NAME")]
    solver: Option<String>,
    /// Random states of the native falsification pass.
    #[arg(long, value_name = "N", default_value_t = 2000)]
    falsify_samples: usize,
    /// Validate everything and list the jobs without running them.
    #[arg(long)]
    list: bool,
}

#[derive(Args, Debug, Clone)]
struct RcisArgs {
    /// VHC files (default: the VHC files of the selected controllers).
    #[arg(value_name = "VHC")]
    vhc: Vec<PathBuf>,
    /// Directory to write `<vhc>.<class>.safeset.json` into (default: beside each VHC file).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Verify this safe-set file against its VHC instead of computing.
    #[arg(long, value_name = "FILE")]
    verify: Option<PathBuf>,
    /// Give up (no file written) after this many iterations.
    #[arg(long, value_name = "N")]
    max_iterations: Option<usize>,
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("{s:?} is not a positive number of seconds")),
    }
}

fn parse_class(s: &str) -> Result<ObjectClass, String> {
    ObjectClass::parse(s).ok_or_else(|| format!("{s:?} is not an object class (car, pedestrian)"))
}

fn main() -> ExitCode {
    let mut args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    // `cargo portcheck ...` runs us as `cargo-portcheck portcheck ...`.
    if args.get(1).is_some_and(|a| a == "portcheck") {
        args.remove(1);
    }
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { exit::USAGE as u8 } else { 0 });
        }
    };
    match run(cli) {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            // One paragraph: the context chain on one line.
            eprintln!("error: {e:#}");
            ExitCode::from(exit::ERROR as u8)
        }
    }
}

fn run(cli: Cli) -> Result<i32> {
    let g = cli.global;
    match cli.cmd {
        Some(Cmd::Doctor) => doctor(),
        Some(Cmd::Rcis(a)) => rcis(&g, a),
        Some(Cmd::Check(a)) => check(&g, a),
        None => check(&g, cli.check),
    }
}

fn selection(g: &Global) -> Selection {
    Selection {
        manifest_path: g.manifest_path.clone(),
        packages: g.package.clone(),
        workspace: g.workspace,
    }
}

fn check(g: &Global, a: CheckArgs) -> Result<i32> {
    let controllers = metadata::discover(&selection(g))?;
    let filter = Filter {
        vhc: a.vhc.clone(),
        class: a.class,
    };
    let planned = jobs::plan(&controllers, &filter)?;
    if a.list {
        for j in &planned {
            println!("{}\t{}", j.label(), j.set_path.display());
        }
        return Ok(exit::SAFE);
    }
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let parallel = a
        .jobs
        .map(usize::from)
        .unwrap_or(cores)
        .min(planned.len())
        .max(1);
    let threads = (cores / parallel).max(1);
    let engine = engine::make(&a, threads)?;
    let progress = if g.quiet {
        Progress::Quiet
    } else if g.verbose > 0 {
        Progress::Verbose
    } else {
        Progress::Normal {
            tty: std::io::stderr().is_terminal(),
        }
    };
    if !g.quiet {
        eprintln!(
            "portcheck: {} job(s) on {} ({} at a time)",
            planned.len(),
            engine.version_line(),
            parallel
        );
    }
    let records = jobs::run(&planned, &engine, parallel, progress);
    let results = Results::new(records, Some(engine.version()));
    let to_stdout_tty = a.output.is_none() && std::io::stdout().is_terminal();
    let color = match g.color {
        Color::Always => true,
        Color::Never => false,
        Color::Auto => to_stdout_tty && std::env::var_os("NO_COLOR").is_none(),
    };
    let text = match a.format {
        Format::Human => results.to_human(color && a.output.is_none()),
        Format::Json => results.to_json(),
    };
    match &a.output {
        Some(path) => {
            std::fs::write(path, &text)
                .with_context(|| format!("cannot write the report to {}", path.display()))?;
            if !g.quiet {
                print!(
                    "{}",
                    results.to_human(color && std::io::stdout().is_terminal())
                );
            }
        }
        None => print!("{text}"),
    }
    Ok(results.exit_code)
}

fn rcis(g: &Global, a: RcisArgs) -> Result<i32> {
    // `--verify` finds its VHC beside the set; only computing needs the crate's list.
    let files = if a.vhc.is_empty() && a.verify.is_none() {
        let mut v: Vec<PathBuf> = Vec::new();
        for c in metadata::discover(&selection(g))? {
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
    engine::rcis(
        &files,
        a.out.as_deref(),
        a.verify.as_deref(),
        a.max_iterations,
        g.quiet,
    )
}

fn doctor() -> Result<i32> {
    let mut ok = true;
    let (cbmc_ok, line) = engine::doctor_cbmc();
    ok &= cbmc_ok;
    println!("cbmc:     {line}");
    let dir = tempfile_dir()?;
    match portcheck::prototype::libclang_works(&dir) {
        Ok(()) => println!("libclang: ok (bindgen reads C headers)"),
        Err(e) => {
            ok = false;
            println!(
                "libclang: NOT usable ({e}); install it with `apt-get install libclang-dev` or point LIBCLANG_PATH \
                 at the directory holding libclang.so"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let cc = portcheck::adapter::c_compiler();
    match std::process::Command::new(&cc).arg("--version").output() {
        Ok(o) if o.status.success() => {
            let first = String::from_utf8_lossy(&o.stdout)
                .lines()
                .next()
                .unwrap_or("")
                .to_string();
            println!("cc:       ok: {} ({first})", cc.to_string_lossy());
        }
        _ => {
            ok = false;
            println!(
                "cc:       NOT found: {:?}; install a C compiler (`apt-get install gcc`) or set CC",
                cc
            );
        }
    }
    // Optional: Rust entry points are proved by the interval branch and bound without it.
    println!(
        "kani:     {}",
        if portcheck::kani::available() {
            "found (`cargo kani`): Rust jobs the branch and bound leaves undecided also go to Kani"
        } else {
            "not found (optional): Rust entry points use the interval branch and bound only"
        }
    );
    println!(
        "{}",
        if ok {
            "everything portcheck needs is in place"
        } else {
            "some tools are missing: see above"
        }
    );
    Ok(if ok { exit::SAFE } else { exit::ERROR })
}

fn tempfile_dir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("portcheck-doctor-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    Ok(d)
}

/// The engines behind the front end: the CBMC checker and the safe-set computation.
mod engine {
    use super::*;
    use portcheck::cbmc::Cbmc;
    use portcheck::check::{self, CheckOptions, Job};
    use portcheck::jobs::{Outcome, Planned};
    use std::time::Duration;

    /// Default per-CBMC-run timeout when neither `--timeout` nor `timeout-s` is given.
    const DEFAULT_TIMEOUT_S: f64 = 300.0;
    /// Default tolerance when the table gives none.
    const DEFAULT_TOL: f64 = 1e-9;

    pub struct Checker {
        cbmc: Cbmc,
        timeout: Option<Duration>,
        threads: usize,
        unwind: u32,
        solver: Option<String>,
        falsify_samples: usize,
    }

    impl Checker {
        pub fn version_line(&self) -> String {
            format!("cbmc {} ({})", self.version(), self.cbmc.path.display())
        }
    }

    impl Engine for Checker {
        fn version(&self) -> String {
            let (a, b, c) = self.cbmc.version;
            format!("{a}.{b}.{c}")
        }
        fn run(&self, job: &Planned, progress: &(dyn Fn(&str) + Sync)) -> Outcome {
            let timeout = self
                .timeout
                .or(job.timeout_s.map(Duration::from_secs_f64))
                .unwrap_or(Duration::from_secs_f64(DEFAULT_TIMEOUT_S));
            let opts = CheckOptions {
                cbmc: self.cbmc.clone(),
                timeout,
                threads: self.threads,
                unwind: self.unwind,
                solver: self.solver.clone(),
                tol: job.tolerance.unwrap_or(DEFAULT_TOL),
                falsify_samples: self.falsify_samples,
                work_dir: job.work_dir.clone(),
            };
            let j = Job {
                unit: job.unit.clone(),
                model: job.model.clone(),
                set: job.set.clone(),
                params: job.params.clone(),
            };
            if let Some(manifest) = &job.network_manifest {
                return self.run_network(job, manifest, timeout);
            }
            if let Some(driver) = &job.rust {
                return self.run_rust(job, driver, timeout, opts.tol, progress);
            }
            let r = check::check(&j, &opts, progress);
            Outcome {
                verdict: r.verdict,
                seconds: r.seconds,
                cbmc_runs: r.cbmc_runs,
                cells: r.cells,
                notes: r.notes,
            }
        }
    }

    impl Checker {
        /// A Rust entry point: the interval branch and bound (generic entry
        /// points) after falsification; Kani, when installed, for what the
        /// branch and bound leaves undecided.
        fn run_rust(
            &self,
            job: &Planned,
            driver: &portcheck::rust_entry::Driver,
            timeout: Duration,
            tol: f64,
            progress: &(dyn Fn(&str) + Sync),
        ) -> Outcome {
            use portcheck::bnb::{self, BnbJob, BnbOptions};
            use portcheck::verdict::Verdict;
            let t0 = std::time::Instant::now();
            let opts = BnbOptions {
                threads: self.threads,
                tol,
                falsify_samples: self.falsify_samples,
                // One controller call or one box: seconds at most, unless it hangs.
                timeout: timeout.min(Duration::from_secs(10)),
                ..BnbOptions::default()
            };
            let bj = BnbJob {
                driver: driver.clone(),
                model: job.model.clone(),
                set: job.set.clone(),
                params: job.params.clone(),
            };
            let r = bnb::check(&bj, &opts, progress);
            let mut notes = r.notes;
            let mut verdict = r.verdict;
            if matches!(verdict, Verdict::Inconclusive { .. }) && portcheck::kani::available() {
                progress("kani: running the closed-loop harness");
                let text = portcheck::kani::harness(
                    &driver.function,
                    &job.model,
                    &job.set,
                    &job.params,
                    self.unwind,
                );
                let k = portcheck::kani::run(&driver.dir, &text, timeout);
                notes.push(format!("kani: {}", k.label()));
                if k == Verdict::Safe {
                    verdict = k;
                } else if let (
                    Verdict::Inconclusive { reason },
                    Verdict::Inconclusive { reason: kr },
                ) = (&verdict, &k)
                {
                    verdict = Verdict::Inconclusive {
                        reason: format!("{reason}; {kr}"),
                    };
                }
            }
            Outcome {
                verdict,
                seconds: t0.elapsed().as_secs_f64(),
                cbmc_runs: 0,
                cells: r.cells,
                notes,
            }
        }

        /// The three-step network check (integration, CBMC on the deployment
        /// code with the reduced network, the exact verifier): SAFE only if all three are.
        fn run_network(
            &self,
            job: &Planned,
            manifest: &std::path::Path,
            timeout: Duration,
        ) -> Outcome {
            use portcheck::netverify::{
                cbmc_code_check, three_step, NetVerifyOptions, NetworkCrate,
            };
            let t0 = std::time::Instant::now();
            let net = match NetworkCrate::load(manifest) {
                Ok(n) => n,
                Err(e) => {
                    return Outcome {
                        verdict: portcheck::verdict::Verdict::Inconclusive {
                            reason: format!("network table: {e}"),
                        },
                        seconds: t0.elapsed().as_secs_f64(),
                        cbmc_runs: 0,
                        cells: 0,
                        notes: vec![],
                    }
                }
            };
            let engine = cbmc_code_check(
                self.cbmc.clone(),
                job.set.clone(),
                self.unwind,
                timeout,
                job.work_dir.join("cbmc"),
            );
            let opts = NetVerifyOptions {
                timeout,
                ..NetVerifyOptions::default()
            };
            let r = three_step(
                &net.job(&job.model, &job.set, &job.params, &job.work_dir, opts),
                Some(&engine),
            );
            let step = |name: &str, s: &portcheck::netverify::StepOutcome| {
                format!(
                    "{name}: {} in {:.2} s {}",
                    s.verdict.label(),
                    s.seconds,
                    s.note
                )
            };
            Outcome {
                verdict: r.verdict,
                seconds: t0.elapsed().as_secs_f64(),
                cbmc_runs: 1,
                cells: 0,
                notes: vec![
                    step("step 1 (integration)", &r.integration),
                    step("step 2 (CBMC, reduced network)", &r.code_level),
                    format!(
                        "step 3 (verifier): {} in {:.2} s",
                        r.verifier.verdict.label(),
                        r.verifier.stats.seconds
                    ),
                ],
            }
        }
    }

    /// An explicitly set PORTCHECK_CBMC that does not exist is an error, not a reason to look elsewhere.
    fn locate() -> Result<Cbmc> {
        if let Some(p) = std::env::var_os("PORTCHECK_CBMC").filter(|p| !p.is_empty()) {
            let p = PathBuf::from(p);
            if !p.is_file() {
                bail!(
                    "PORTCHECK_CBMC={} does not exist: point it at a cbmc binary (>= 5.95) or unset it to search PATH; \
                     install CBMC with `bash .ci/install-cbmc.sh`",
                    p.display()
                );
            }
        }
        Ok(Cbmc::locate()?)
    }

    pub fn make(a: &CheckArgs, threads: usize) -> Result<Checker> {
        Ok(Checker {
            cbmc: locate()?,
            timeout: a.timeout.map(Duration::from_secs_f64),
            threads,
            unwind: a.unwind,
            solver: a.solver.clone(),
            falsify_samples: a.falsify_samples,
        })
    }

    pub fn doctor_cbmc() -> (bool, String) {
        match locate() {
            Ok(c) => {
                let (x, y, z) = c.version;
                (
                    true,
                    format!(
                        "ok: {} (CBMC {x}.{y}.{z}, found via {})",
                        c.path.display(),
                        c.source
                    ),
                )
            }
            Err(e) => (false, format!("NOT usable: {e:#}")),
        }
    }

    /// `cargo portcheck rcis`: compute (and certify) the safe set of every class
    /// of each VHC file, or verify one safe-set file against its VHC.
    pub fn rcis(
        files: &[PathBuf],
        out: Option<&std::path::Path>,
        verify: Option<&std::path::Path>,
        max_iterations: Option<usize>,
        quiet: bool,
    ) -> Result<i32> {
        use portcheck::rcis::{self, RcisOptions};
        use portcheck::safeset::{self, SafeSet};
        use portcheck::vhc;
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
                let cert = rcis::verify(&set, v)?;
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
                let set = rcis::compute(v, &opts)?;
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
}
