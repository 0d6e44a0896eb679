//! `cargo portcheck merge`: one report and one exit status from `--shard` results.

use super::super::args::{Global, MergeArgs};
use super::super::output::emit;
use anyhow::Result;

/// `cargo portcheck merge`: one report and one exit status from shard results.
pub fn run(g: &Global, a: MergeArgs) -> Result<i32> {
    let inputs = a
        .files
        .iter()
        .map(|f| crate::run::shard::read(f))
        .collect::<Result<Vec<_>, _>>()?;
    let (results, warnings) = crate::run::shard::merge(&inputs)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    emit(g, &results, a.format, a.output.as_deref())?;
    Ok(results.exit_code)
}
