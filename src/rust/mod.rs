//! Rust controllers: the generated driver crate ([`driver`]), the
//! branch-and-bound engine over it ([`bnb`]) and the Kani back end ([`kani`]).

pub mod allow;
pub mod bnb;
pub mod driver;
pub mod evaluator;
pub mod kani;
