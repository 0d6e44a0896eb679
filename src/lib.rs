//! portcheck: prove that one adaptive-cruise controller stays safe on every
//! vehicle hardware configuration (VHC) it is shipped to.
//!
//! Data flows one way: configuration ([`vhc`]) -> model ([`model`]) -> safe
//! set ([`rcis`], stored by [`safeset`]) -> harness -> verdict -> report.

pub mod admissible;
pub mod cbmc;
pub mod check;
pub mod controller;
pub mod falsify;
pub mod harness;
pub mod lp;
pub mod model;
pub mod polytope;
pub mod rcis;
pub mod replay;
pub mod safeset;
pub mod verdict;
pub mod vhc;
