//! The machine-readable contract of `cargo portcheck`: verdicts and exit
//! codes ([`verdict`]). Tools that read portcheck's output depend on this
//! crate alone.

pub mod verdict;
