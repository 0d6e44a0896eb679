//! Project tasks: `cargo xtask <task>`.

mod mpc;
mod nn_train;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "xtask", about = "portcheck project tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Generate the explicit MPC of the case study (examples/acc-mpc/c/acc_mpc.c).
    Mpc {
        /// Regenerate in memory and fail if the committed file is stale.
        #[arg(long)]
        check: bool,
    },
    /// Train the NN ACC by imitation of the MPC (examples/acc-nn/nn/weights.json).
    NnTrain {
        /// Retrain in memory and fail if the committed weights are stale.
        #[arg(long)]
        check: bool,
    },
}

/// The workspace root (parent of the xtask crate).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().task {
        Task::Mpc { check } => mpc::run(&root(), check),
        Task::NnTrain { check } => nn_train::run(&root(), nn_train::Config::DEFAULT, check),
    }
}
