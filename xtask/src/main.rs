//! Project automation (`cargo xtask <command>`): precomputed safe sets,
//! benchmarks, the case-study demo.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bench;
mod bnb_bench;
/// The hand-made VHCs, sets and controller units of the engine tests (known answers).
#[path = "../../tests/fixtures/engine/common.rs"]
mod common;
mod demo;
mod failure_modes;
mod mpc;
mod nn_train;
mod rcis;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "portcheck project tasks")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Branch-and-bound proof time of Rust entry points per VHC (table).
    BenchBnb(bnb_bench::Args),
    /// The case study: check every example controller on every VHC with a safe set (paper Table II).
    Demo,
    /// Benchmarks that print a table: `check` (C checker: counterexample and proof times), `load` (many generated VHC jobs: memory and CPU use).
    Bench(bench::Args),
    /// Splice the rows the fault/bad-input tests observed into docs/failure-modes.md (or check it).
    FailureModes(failure_modes::Args),
    /// Generate the case-study explicit MPC into examples/acc-mpc/c/ (or check it is current).
    Mpc(mpc::Args),
    /// Train the case-study NN by imitation of the MPC into examples/acc-nn/nn/ (or check it is current).
    NnTrain(nn_train::Args),
    /// Compute the case-study safe sets into vhc/ (or check they are current).
    Rcis(rcis::Args),
}

fn main() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::BenchBnb(a) => bnb_bench::run(a),
        Cmd::Demo => demo::run(),
        Cmd::Bench(a) => bench::run(a),
        Cmd::FailureModes(a) => failure_modes::run(a),
        Cmd::Mpc(a) => mpc::run(a),
        Cmd::NnTrain(a) => nn_train::run(a),
        Cmd::Rcis(a) => rcis::run(a),
    }
}
