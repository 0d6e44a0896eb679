//! The command line's types: what `cargo portcheck` accepts (clap).

use crate::config::vhc::ObjectClass;
use crate::controller::metadata::Selection;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "cargo-portcheck",
    bin_name = "cargo portcheck",
    version,
    about = "Prove that one ACC controller keeps the closed loop in the safe set of every VHC it ships to",
    args_conflicts_with_subcommands = true,
    after_help = "Exit status: 0 all SAFE, 10 some UNSAFE, 20 some INCONCLUSIVE (none UNSAFE), 1 error, 2 usage."
)]
pub struct Cli {
    #[command(flatten)]
    pub global: Global,
    #[command(subcommand)]
    pub cmd: Option<Cmd>,
    /// `check` options when no subcommand is given.
    #[command(flatten)]
    pub check: CheckArgs,
}

#[derive(Args, Debug, Clone)]
pub struct Global {
    /// Path to Cargo.toml of the controller crate or workspace.
    #[arg(long, value_name = "PATH", global = true)]
    pub manifest_path: Option<PathBuf>,
    /// Package(s) to check (default: the current package, or every member with a portcheck table).
    #[arg(short = 'p', long = "package", value_name = "SPEC", global = true)]
    pub package: Vec<String>,
    /// Check every workspace member that has a portcheck table.
    #[arg(long, global = true)]
    pub workspace: bool,
    /// Directory for portcheck's builds, harnesses, cache and last results (default: cargo's target directory).
    #[arg(long, value_name = "DIR", global = true)]
    pub target_dir: Option<PathBuf>,
    /// Coloring of the output.
    #[arg(long, value_enum, value_name = "WHEN", global = true, env = "CARGO_TERM_COLOR", default_value_t = Color::Auto)]
    pub color: Color,
    /// More output (every engine message); repeat for more.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// No progress output.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
}

impl Global {
    /// The controller crates these options select.
    pub fn selection(&self) -> Selection {
        Selection {
            manifest_path: self.manifest_path.clone(),
            packages: self.package.clone(),
            workspace: self.workspace,
            target_dir: self.target_dir.clone(),
        }
    }
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Color {
    Auto,
    Always,
    Never,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Human,
    Json,
    /// JUnit XML: a testsuite per (controller, VHC), a testcase per job.
    Junit,
    /// SARIF 2.1.0: a result per UNSAFE or INCONCLUSIVE job.
    Sarif,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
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
    /// Print a page of portcheck's documentation (built into the binary).
    Docs(DocsArgs),
    /// Print a shell completion script (e.g. `cargo portcheck completions bash > ~/.local/share/bash-completion/completions/cargo-portcheck`).
    Completions(CompletionsArgs),
}

#[derive(Args, Debug, Clone)]
pub struct ExplainArgs {
    /// The job: its id as in the JSON (`controller/vhc/class/v_d=../t_hd=..`) or any part of it naming one job.
    #[arg(value_name = "JOB")]
    pub job: String,
    /// Results JSON (default: the last `check` run's, <target>/portcheck/last-results.json).
    #[arg(long, value_name = "FILE")]
    pub results: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
pub struct DocsArgs {
    /// The page.
    #[arg(value_enum)]
    pub topic: Topic,
}

/// A page of the documentation (`docs/<page>.md` of portcheck's source).
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// `cargo portcheck` and its options.
    Cli,
    /// The `[package.metadata.portcheck]` table.
    Metadata,
    /// The build-time gate (`portcheck::gate` in build.rs).
    BuildGate,
    /// Report formats, the verdict cache, shards, CI recipes.
    Ci,
    /// What each refusal and INCONCLUSIVE reason means.
    FailureModes,
    /// The results JSON.
    ResultsSchema,
    /// The HTML report.
    Report,
    /// Generated runtime supervisors.
    Supervisor,
    /// Network controllers: weight files and deployment code.
    NetworkFormat,
    /// The case study: verdicts per controller and VHC beside the paper's Table II.
    CaseStudy,
}

#[derive(Args, Debug, Clone)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// Results of `cargo portcheck --message-format json --output FILE` (default: the last `check` run's,
    /// <target>/portcheck/last-results.json).
    #[arg(value_name = "RESULTS")]
    pub results: Option<PathBuf>,
    /// The HTML file to write.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "target/portcheck/report.html"
    )]
    pub output: PathBuf,
    /// Closed-loop cycles of each counterexample's time series (default: 5 s).
    #[arg(long, value_name = "N")]
    pub cycles: Option<usize>,
}

#[derive(Args, Debug, Clone)]
pub struct MergeArgs {
    /// JSON results files (`check --format json --output FILE`), one per shard.
    #[arg(value_name = "FILE", required = true)]
    pub files: Vec<PathBuf>,
    /// Output format (`--format` is the same option).
    #[arg(long = "message-format", visible_alias = "format", value_enum, value_name = "FMT", default_value_t = Format::Human)]
    pub format: Format,
    /// Write the report to FILE instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
pub struct CheckArgs {
    /// Jobs to run at once (default: the number of cores).
    #[arg(short = 'j', long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
    /// Timeout per CBMC run in seconds (default: `timeout-s` of the table, else 300).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub timeout: Option<f64>,
    /// Output format (`--format` is the same option).
    #[arg(long = "message-format", visible_alias = "format", value_enum, value_name = "FMT", default_value_t = Format::Human)]
    pub format: Format,
    /// Write the report to FILE instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Only this VHC (by name); repeatable.
    #[arg(long, value_name = "NAME")]
    pub vhc: Vec<String>,
    /// Only this object class.
    #[arg(long, value_parser = parse_class)]
    pub class: Option<ObjectClass>,
    /// Loop unwinding bound of CBMC (with unwinding assertions).
    #[arg(long, value_name = "N", default_value_t = crate::run::engine::DEFAULT_UNWIND)]
    pub unwind: u32,
    /// External SAT solver for CBMC (e.g. `cadical`, `kissat`).
    #[arg(long, value_name = "NAME")]
    pub solver: Option<String>,
    /// Random states of the native falsification pass.
    #[arg(long, value_name = "N", default_value_t = crate::run::engine::DEFAULT_FALSIFY_SAMPLES)]
    pub falsify_samples: usize,
    /// Validate everything and list the jobs without running them.
    #[arg(long)]
    pub list: bool,
    /// Check every job again instead of answering from target/portcheck/cache (fresh verdicts are still stored).
    #[arg(long)]
    pub no_cache: bool,
    /// Run only shard I of N (1-based) of the planned jobs; merge the shards' JSON with `cargo portcheck merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<crate::run::shard::Shard>,
}

#[derive(Args, Debug, Clone)]
pub struct RcisArgs {
    /// VHC files (default: the VHC files of the selected controllers).
    #[arg(value_name = "VHC")]
    pub vhc: Vec<PathBuf>,
    /// Directory to write `<vhc>.<class>.safeset.json` into (default: beside each VHC file).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Verify this safe-set file against its VHC instead of computing.
    #[arg(long, value_name = "FILE")]
    pub verify: Option<PathBuf>,
    /// Give up (no file written) after this many iterations.
    #[arg(long, value_name = "N")]
    pub max_iterations: Option<usize>,
    /// Write each set as a union of N overlapping lead-speed slabs, one polytope each (physical profile only;
    /// docs/profiles.md).
    #[arg(long, value_name = "N")]
    pub slabs: Option<usize>,
}

#[derive(Args, Debug, Clone)]
pub struct SupervisorArgs {
    /// VHC by name (looked up among the controller crate's VHC files, then `vhc/NAME.toml`) or a VHC file.
    #[arg(long, value_name = "NAME|FILE")]
    pub vhc: String,
    /// Object class.
    #[arg(long, value_parser = parse_class, default_value = "car")]
    pub class: ObjectClass,
    /// Output language.
    #[arg(long, value_enum)]
    pub lang: SupLang,
    /// Directory to write the files into (default: target/portcheck/supervisor).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Relative inward margin of every bound (docs/supervisor.md).
    #[arg(long, value_name = "REL", default_value_t = crate::supervisor::DEFAULT_MARGIN_REL)]
    pub margin: f64,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum SupLang {
    C,
    Rust,
    /// Rust generic over `portcheck_float::Float` (provable by `cargo portcheck`).
    RustGeneric,
}

pub fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("{s:?} is not a positive number of seconds")),
    }
}

pub fn parse_class(s: &str) -> Result<ObjectClass, String> {
    ObjectClass::parse(s).ok_or_else(|| format!("{s:?} is not an object class (car, pedestrian)"))
}
