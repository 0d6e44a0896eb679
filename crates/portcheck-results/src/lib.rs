//! The machine-readable contract of `cargo portcheck`: verdicts and exit
//! codes ([`verdict`]), the consequence of an UNSAFE ([`consequence`]), what
//! a safe-set row protects ([`label`]), and how their values read for a
//! person ([`render`]). Tools that read
//! portcheck's output depend on this crate alone.

pub mod consequence;
pub mod label;
pub mod render;
pub mod verdict;
