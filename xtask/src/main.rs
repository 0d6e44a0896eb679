//! Project automation (`cargo xtask <command>`): precomputed safe sets,
//! benchmarks, the case-study demo.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod rcis;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "portcheck project tasks")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Compute the case-study safe sets into vhc/ (or check they are current).
    Rcis(rcis::Args),
}

fn main() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::Rcis(a) => rcis::run(a),
    }
}
