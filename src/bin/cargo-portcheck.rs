//! `cargo portcheck`: prove that a controller stays in the safe set of every VHC it ships to.
//!
//! Exit status (DESIGN.md section 4): 0 all SAFE, 10 some UNSAFE, 20 some
//! INCONCLUSIVE and none UNSAFE, 1 an error before any verdict, 2 usage.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::metadata::{self, Selection};
use portcheck::results::{Results, ShardInfo};
use portcheck::run::engine::EngineOptions;
use portcheck::run::plan::{self, Engine, Filter, Progress};
use portcheck::run::session::{self, SessionOptions};
use portcheck_results::verdict::exit;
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
    /// JUnit XML: a testsuite per (controller, VHC), a testcase per job.
    Junit,
    /// SARIF 2.1.0: a result per UNSAFE or INCONCLUSIVE job.
    Sarif,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Check the controller against every configured VHC (the default).
    Check(CheckArgs),
    /// Compute safe sets of VHC files, or verify one.
    Rcis(RcisArgs),
    /// Report the tools portcheck needs (CBMC, libclang, a C compiler).
    Doctor,
    /// Provision CBMC and libclang without root (into ~/.local/share/portcheck, or PORTCHECK_CBMC_PREFIX /
    /// PORTCHECK_LIBCLANG_PREFIX), then run `doctor`.
    Setup,
    /// Generate a runtime supervisor (safety filter) from a VHC's safe set.
    Supervisor(SupervisorArgs),
    /// Write the HTML report (safe-set slices, counterexamples) of a results JSON file.
    Report(ReportArgs),
    /// Combine the JSON results of `--shard` runs into one report and one exit status.
    Merge(MergeArgs),
    /// Print one job's counterexample and replay it natively again.
    Explain(ExplainArgs),
    /// Print a shell completion script (e.g. `cargo portcheck completions bash > ~/.local/share/bash-completion/completions/cargo-portcheck`).
    Completions(CompletionsArgs),
}

#[derive(Args, Debug, Clone)]
struct ExplainArgs {
    /// The job: its id as in the JSON (`controller/vhc/class/v_d=../t_hd=..`) or any part of it naming one job.
    #[arg(value_name = "JOB")]
    job: String,
    /// Results JSON (default: the last `check` run's, <target>/portcheck/last-results.json).
    #[arg(long, value_name = "FILE")]
    results: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

#[derive(Args, Debug, Clone)]
struct ReportArgs {
    /// Results of `cargo portcheck --format json --output FILE`.
    #[arg(value_name = "RESULTS")]
    results: PathBuf,
    /// The HTML file to write.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "target/portcheck/report.html"
    )]
    output: PathBuf,
    /// Closed-loop cycles of each counterexample's time series (default: 5 s).
    #[arg(long, value_name = "N")]
    cycles: Option<usize>,
}

#[derive(Args, Debug, Clone)]
struct MergeArgs {
    /// JSON results files (`check --format json --output FILE`), one per shard.
    #[arg(value_name = "FILE", required = true)]
    files: Vec<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    format: Format,
    /// Write the report to FILE instead of stdout.
    #[arg(long, value_name = "FILE")]
    output: Option<PathBuf>,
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
    #[arg(long, value_name = "N", default_value_t = portcheck::run::engine::DEFAULT_UNWIND)]
    unwind: u32,
    /// External SAT solver for CBMC (e.g. `cadical`, `kissat`).
    #[arg(long, value_name = "NAME")]
    solver: Option<String>,
    /// Random states of the native falsification pass.
    #[arg(long, value_name = "N", default_value_t = portcheck::run::engine::DEFAULT_FALSIFY_SAMPLES)]
    falsify_samples: usize,
    /// Validate everything and list the jobs without running them.
    #[arg(long)]
    list: bool,
    /// Check every job again instead of answering from target/portcheck/cache (fresh verdicts are still stored).
    #[arg(long)]
    no_cache: bool,
    /// Run only shard I of N (1-based) of the planned jobs; merge the shards' JSON with `cargo portcheck merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<portcheck::run::shard::Shard>,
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

#[derive(Args, Debug, Clone)]
struct SupervisorArgs {
    /// VHC by name (looked up among the controller crate's VHC files, then `vhc/NAME.toml`) or a VHC file.
    #[arg(long, value_name = "NAME|FILE")]
    vhc: String,
    /// Object class.
    #[arg(long, value_parser = parse_class, default_value = "car")]
    class: ObjectClass,
    /// Output language.
    #[arg(long, value_enum)]
    lang: SupLang,
    /// Directory to write the files into (default: target/portcheck/supervisor).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Relative inward margin of every bound (docs/supervisor.md).
    #[arg(long, value_name = "REL", default_value_t = portcheck::supervisor::DEFAULT_MARGIN_REL)]
    margin: f64,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum SupLang {
    C,
    Rust,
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
    // Before any thread starts: the provisioned libclang becomes bindgen's.
    portcheck_build::libclang::prepare();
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
        Some(Cmd::Setup) => setup(),
        Some(Cmd::Rcis(a)) => rcis(&g, a),
        Some(Cmd::Supervisor(a)) => supervisor(&g, a),
        Some(Cmd::Report(a)) => report(&g, a),
        Some(Cmd::Check(a)) => check(&g, a),
        Some(Cmd::Merge(a)) => merge(&g, a),
        Some(Cmd::Explain(a)) => explain(&g, a),
        Some(Cmd::Completions(a)) => {
            print_out(&completions(a.shell))?;
            Ok(exit::SAFE)
        }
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
    let all = plan::plan(&controllers, &filter)?;
    let total = all.len();
    let ids: Vec<String> = all.iter().map(|j| j.id()).collect();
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
            println!("{}\t{}", j.label(), j.set_path.display());
        }
        return Ok(exit::SAFE);
    }
    let engine = portcheck::run::engine::Checker::new(&engine_options(&a))?;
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
        plan: Some(portcheck::run::shard::plan_digest(&ids)),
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

/// The completion script of `shell` for the command `cargo-portcheck`.
fn completions(shell: clap_complete::Shell) -> String {
    use clap::CommandFactory;
    const BIN: &str = "cargo-portcheck";
    // clap_complete's bash script names its cases after the bin name and
    // mangles a `-` in it inconsistently (subcommands never complete): build
    // it for a name without one and register it for the real command.
    let name = match shell {
        clap_complete::Shell::Bash => "cargo_portcheck",
        _ => BIN,
    };
    let mut cmd = Cli::command().bin_name(name);
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut cmd, name, &mut out);
    let text = String::from_utf8_lossy(&out).into_owned();
    match shell {
        clap_complete::Shell::Bash => {
            text.lines()
                .map(|l| match l.strip_suffix(" cargo_portcheck") {
                    Some(head) if l.trim_start().starts_with("complete ") => {
                        format!("{head} {BIN}")
                    }
                    _ => l.to_string(),
                })
                .collect::<Vec<_>>()
                .join("\n")
                + "\n"
        }
        _ => text,
    }
}

/// `cargo portcheck explain JOB`: exit 10 when the replay still shows the
/// violation, 1 when it no longer does (or cannot run), the job's own
/// status (0 SAFE, 20 INCONCLUSIVE) when it has no counterexample.
fn explain(g: &Global, a: ExplainArgs) -> Result<i32> {
    use portcheck::report::explain;
    let controllers = metadata::discover(&selection(g));
    let file = match (&a.results, &controllers) {
        (Some(f), _) => f.clone(),
        (None, Ok(c)) if !c.is_empty() => session::last_results_path(&c[0].target_dir),
        (None, Err(e)) => bail!("{e}; pass the results file: `cargo portcheck explain --results FILE JOB`"),
        (None, Ok(_)) => bail!("no controller crate here; pass the results file: `cargo portcheck explain --results FILE JOB`"),
    };
    let text = std::fs::read_to_string(&file).with_context(|| {
        format!(
            "cannot read {}; run `cargo portcheck check` first, or pass `--results FILE` (written by `--format json --output FILE`)",
            file.display()
        )
    })?;
    let results =
        Results::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    let r = explain::find(&results, &a.job, &file.display().to_string())?;
    let state_names: Vec<String> = portcheck::config::vhc::load(&r.vhc_file)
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
        .unwrap_or(portcheck::run::engine::DEFAULT_TOL);
    let again = job.map(|j| (explain::replay(j, cx, tol), j));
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

/// `cargo portcheck merge`: one report and one exit status from shard results.
fn merge(g: &Global, a: MergeArgs) -> Result<i32> {
    let inputs = a
        .files
        .iter()
        .map(|f| portcheck::run::shard::read(f))
        .collect::<Result<Vec<_>, _>>()?;
    let (results, warnings) = portcheck::run::shard::merge(&inputs)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    emit(g, &results, a.format, a.output.as_deref())?;
    Ok(results.exit_code)
}

/// Write the report in `format` to `output` (a human summary then goes to stdout) or stdout.
fn emit(
    g: &Global,
    results: &Results,
    format: Format,
    output: Option<&std::path::Path>,
) -> Result<()> {
    let to_stdout_tty = output.is_none() && std::io::stdout().is_terminal();
    let color = match g.color {
        Color::Always => true,
        Color::Never => false,
        Color::Auto => to_stdout_tty && std::env::var_os("NO_COLOR").is_none(),
    };
    let text = match format {
        Format::Human => results.to_human(color && output.is_none()),
        Format::Json => results.to_json(),
        Format::Junit => portcheck::report::junit::render(results),
        Format::Sarif => {
            let root = std::env::current_dir().context("cannot read the current directory")?;
            portcheck::report::sarif::render(results, &root)
        }
    };
    match output {
        Some(path) => {
            std::fs::write(path, &text)
                .with_context(|| format!("cannot write the report to {}", path.display()))?;
            if !g.quiet {
                print_out(&results.to_human(color && std::io::stdout().is_terminal()))?;
            }
        }
        None => print_out(&text)?,
    }
    Ok(())
}

/// Stdout without `print!`'s panic: a report that cannot be written (a full
/// disk, a closed pipe) is an error (exit 1), never a silent success.
fn print_out(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .context("cannot write the report to stdout")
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
    rcis_run(
        &files,
        a.out.as_deref(),
        a.verify.as_deref(),
        a.max_iterations,
        g.quiet,
    )
}

fn report(g: &Global, a: ReportArgs) -> Result<i32> {
    let text = std::fs::read_to_string(&a.results)
        .with_context(|| format!("cannot read {}", a.results.display()))?;
    let results = Results::from_json(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: {e}; write it with `cargo portcheck --format json --output {}`",
            a.results.display(),
            a.results.display()
        )
    })?;
    // The controllers replay their counterexamples; without the crate the report has no time series.
    let mut only = Filter::default();
    for j in &results.jobs {
        if !only.vhc.contains(&j.vhc) {
            only.vhc.push(j.vhc.clone());
        }
    }
    let planned = match metadata::discover(&selection(g))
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
    let input = portcheck::report::html::prepare(&results, &planned, a.cycles);
    let html = portcheck::report::html::render(&input)?;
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

fn supervisor(g: &Global, a: SupervisorArgs) -> Result<i32> {
    use portcheck::supervisor::{Lang, Supervisor};
    let file = find_vhc(g, &a.vhc)?;
    let vhc_file = portcheck::config::vhc::load(&file)?;
    let v = vhc_file.class(a.class).with_context(|| {
        format!(
            "{}: VHC {} has no `{}` class; pass --class with one it defines",
            file.display(),
            vhc_file.name,
            a.class
        )
    })?;
    let set_path = portcheck::safeset::beside(&file, &v.name, v.class);
    let set = portcheck::safeset::SafeSet::load_for(&set_path, v).with_context(|| {
        format!(
            "no usable safe set for ({}, {}); compute it with `cargo portcheck rcis {}`",
            v.name,
            v.class,
            file.display()
        )
    })?;
    let model = portcheck::config::model::Model::new(v);
    let sup = Supervisor::new(&model, &set, a.margin)?;
    let lang = match a.lang {
        SupLang::C => Lang::C,
        SupLang::Rust => Lang::Rust,
    };
    let dir = a
        .out
        .unwrap_or_else(|| PathBuf::from("target/portcheck/supervisor"));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (u, l, s) = sup.kept();
    for (name, text) in sup.render(lang) {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))?;
        if !g.quiet {
            println!("{}", p.display());
        }
    }
    if !g.quiet {
        eprintln!(
            "supervisor for ({}, {}) from {}: {} rows of S, {u} upper / {l} lower / {s} state-only lifted rows kept of {}",
            v.name,
            v.class,
            set_path.display(),
            set.a.len(),
            sup.bands.iter().map(|b| b.lifted_rows).sum::<usize>()
        );
    }
    Ok(exit::SAFE)
}

/// A VHC file by path, by name among the selected crates' VHC files, or as `vhc/NAME.toml`.
fn find_vhc(g: &Global, name: &str) -> Result<PathBuf> {
    let p = PathBuf::from(name);
    if p.is_file() {
        return Ok(p);
    }
    if !portcheck::config::vhc::is_identifier(name) {
        bail!("--vhc {name:?}: no such file, and not a VHC name (a C identifier)");
    }
    let mut tried = Vec::new();
    if let Ok(crates) = metadata::discover(&selection(g)) {
        for c in crates {
            for f in c.vhc {
                if f.file_stem().is_some_and(|s| s == name) {
                    return Ok(f);
                }
                tried.push(f.display().to_string());
            }
        }
    }
    let local = PathBuf::from("vhc").join(format!("{name}.toml"));
    if local.is_file() {
        return Ok(local);
    }
    tried.push(local.display().to_string());
    bail!(
        "no VHC file for `{name}` (looked at: {}); pass the file: --vhc path/to/{name}.toml",
        tried.join(", ")
    )
}

fn doctor() -> Result<i32> {
    let mut ok = true;
    let (cbmc_ok, line) = portcheck::run::engine::doctor_cbmc();
    ok &= cbmc_ok;
    println!("cbmc:     {line}");
    let dir = tempfile_dir()?;
    match portcheck::controller::prototype::libclang_works(&dir) {
        Ok(()) => println!(
            "libclang: ok (bindgen reads C headers; from {})",
            portcheck_build::libclang::source().describe()
        ),
        Err(e) => {
            ok = false;
            println!("libclang: NOT usable: {e}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let cc = portcheck::controller::adapter::c_compiler();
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
        if portcheck::rust::kani::available() {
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

/// `cargo portcheck setup`: provision CBMC and libclang, then check every tool.
fn setup() -> Result<i32> {
    use portcheck_build::prefix::Tool;
    for tool in [Tool::Cbmc, Tool::Libclang] {
        let prefix = portcheck::setup::provision(tool)?;
        println!("{}: provisioned in {}", tool.name(), prefix.display());
    }
    doctor()
}

fn tempfile_dir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("portcheck-doctor-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    Ok(d)
}

/// `cargo portcheck rcis`: compute (and certify) the safe set of every class
/// of each VHC file, or verify one safe-set file against its VHC.
fn rcis_run(
    files: &[PathBuf],
    out: Option<&std::path::Path>,
    verify: Option<&std::path::Path>,
    max_iterations: Option<usize>,
    quiet: bool,
) -> Result<i32> {
    use portcheck::config::vhc;
    use portcheck::safeset::compute::{self, RcisOptions};
    use portcheck::safeset::{self, SafeSet};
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
