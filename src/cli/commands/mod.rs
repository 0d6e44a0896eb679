//! One module per subcommand, each with the function that runs it.

pub mod check;
pub mod completions;
pub mod docs;
pub mod doctor;
pub mod explain;
pub mod merge;
pub mod rcis;
pub mod report;
pub mod setup;
pub mod supervisor;
