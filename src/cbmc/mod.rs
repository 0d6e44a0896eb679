//! CBMC as a real component, one file per call: `locate` finds it and
//! checks its version, `run` runs a proof under [`crate::process`]'s
//! limits, `statics` scans the symbol table for writable statics; and
//! apart from running, `parse` reads `--json-ui` output into
//! per-property results with traces, each property classified
//! ([`PropertyKind`]) as it is read.
//!
//! Nothing here decides a verdict: [`RunOutcome::proved`] is the one place
//! that says "every property was proved", and it is strict (exit 0, status
//! `success`, at least one property, every property `SUCCESS`, the output
//! fully parsed). Everything else is a refutation ([`RunOutcome::failures`])
//! or a reason why nothing can be concluded.

pub mod calls;
pub mod goto;
mod locate;
mod parse;
pub mod preprocessed;
mod run;
pub mod statics;

pub use locate::{parse_version, Cbmc, CbmcError, INSTALL_HINT, MIN_VERSION};
pub use parse::{
    parse_run, Assignment, Property, PropertyKind, PropertyStatus, RunOutcome, RunStatus,
    HARNESS_PREFIX,
};
pub use run::{default_memory_limit, solver_flags, Checks, Input, RunOptions};
pub use statics::StaticObject;
