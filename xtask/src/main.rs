//! Project automation (`cargo xtask <command>`): precomputed safe sets,
//! benchmarks, the case-study demo.

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::Command;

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
    /// Benchmarks that print a table: `check` (C checker: counterexample and proof times), `fidelity` (safe sets against the physical need), `load` (many generated VHC jobs: memory and CPU use).
    Bench(bench::Args),
    /// Splice the rows the fault/bad-input tests observed into docs/failure-modes.md (or check it).
    FailureModes(failure_modes::Args),
    /// Generate the case-study explicit MPC into examples/acc-mpc/c/ (or check it is current).
    Mpc(mpc::Args),
    /// Generate the robust explicit MPC (first command kept in a certified safe set) into
    /// examples/acc-mpc-robust/c/ (or check it is current).
    MpcRobust(mpc::RobustArgs),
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
        Cmd::MpcRobust(a) => mpc::run_robust(a),
        Cmd::NnTrain(a) => nn_train::run(a),
        Cmd::Rcis(a) => rcis::run(a),
    }
}

/// Builds the release `cargo-portcheck` (the demo and the benchmarks run the
/// real binary) and returns its path, in `CARGO_TARGET_DIR` if that is set.
pub fn release_binary() -> Result<PathBuf> {
    let root = rcis::root();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let ok = Command::new(&cargo)
        .args(["build", "--release", "--quiet", "--bin", "cargo-portcheck"])
        .current_dir(&root)
        .status()?
        .success();
    if !ok {
        bail!("building cargo-portcheck failed");
    }
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from);
    Ok(target.join("release/cargo-portcheck"))
}
