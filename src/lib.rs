//! portcheck: prove that one adaptive-cruise controller stays safe on every
//! vehicle hardware configuration (VHC) it is shipped to.
//!
//! Data flows one way: configuration ([`vhc`]) -> model ([`model`]) -> safe
//! set ([`rcis`], stored by [`safeset`]) -> harness -> verdict -> report.

pub mod admissible;
pub mod controller;
pub mod lp;
pub mod model;
pub mod netverify;
pub mod network;
pub mod polytope;
pub mod rcis;
pub mod safeset;
pub mod verdict;
pub mod vhc;
