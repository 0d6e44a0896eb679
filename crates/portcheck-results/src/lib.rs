//! The machine-readable contract of `cargo portcheck`: verdicts and exit
//! codes ([`verdict`]), and how their values read for a person
//! ([`render`]). Tools that read portcheck's output depend on this crate
//! alone.

pub mod render;
pub mod verdict;
