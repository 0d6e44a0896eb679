//! `cargo portcheck setup`: provision CBMC and libclang without root.

use anyhow::Result;

/// `cargo portcheck setup`: provision CBMC and libclang, then check every tool.
pub fn run() -> Result<i32> {
    use portcheck_build::prefix::Tool;
    for tool in [Tool::Cbmc, Tool::Libclang] {
        let prefix = crate::setup::provision(tool)?;
        println!("{}: provisioned in {}", tool.name(), prefix.display());
    }
    super::doctor::run()
}
