//! The command line of `cargo portcheck`: [`args`] (what it accepts),
//! [`commands`] (one module per subcommand), [`output`] (where a report
//! goes). `anyhow` is used here only: the library below returns typed errors.
//!
//! Exit status (DESIGN.md section 4): 0 all SAFE, 10 some UNSAFE, 20 some
//! INCONCLUSIVE and none UNSAFE, 1 an error before any verdict, 2 usage.

pub mod args;
pub mod commands;
pub mod output;

use anyhow::Result;
use args::{Cli, Cmd};
use clap::Parser;
use portcheck_results::verdict::exit;
use std::process::ExitCode;

/// Parse the process's arguments, run the command, and map the outcome to
/// the exit status.
pub fn main() -> ExitCode {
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
    use commands::*;
    let g = cli.global;
    match cli.cmd {
        Some(Cmd::Doctor) => doctor::run(),
        Some(Cmd::Setup) => setup::run(),
        Some(Cmd::Rcis(a)) => rcis::run(&g, a),
        Some(Cmd::Supervisor(a)) => supervisor::run(&g, a),
        Some(Cmd::Report(a)) => report::run(&g, a),
        Some(Cmd::Check(a)) => check::run(&g, a),
        Some(Cmd::Merge(a)) => merge::run(&g, a),
        Some(Cmd::Explain(a)) => explain::run(&g, a),
        Some(Cmd::Docs(a)) => {
            output::print_out(docs::page(a.topic))?;
            Ok(exit::SAFE)
        }
        Some(Cmd::Completions(a)) => {
            output::print_out(&completions::script(a.shell))?;
            Ok(exit::SAFE)
        }
        None => check::run(&g, cli.check),
    }
}
