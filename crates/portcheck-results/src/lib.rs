//! The machine-readable contract of `cargo portcheck`: verdicts and exit
//! codes ([`verdict`]) and the consequence of an UNSAFE ([`consequence`]).
//! Tools that read portcheck's output depend on this crate alone.

pub mod consequence;
pub mod verdict;
