//! portcheck: prove that one adaptive-cruise controller stays safe on every
//! vehicle hardware configuration (VHC) it is shipped to.
//!
//! Data flows one way: configuration ([`vhc`]) -> model ([`model`]) -> safe
//! set ([`rcis`], stored by [`safeset`]) -> harness -> verdict -> report.

pub mod adapter;
pub mod admissible;
pub mod bnb;
pub mod cache;
pub mod cbmc;
pub mod cells;
pub mod check;
pub mod controller;
pub mod engine;
pub mod explain;
pub mod falsify;
pub mod gate;
pub mod harness;
pub mod html_report;
pub mod jobs;
pub mod junit;
pub mod kani;
pub mod location;
pub mod lp;
pub mod metadata;
pub mod model;
pub mod netverify;
pub mod network;
pub mod polytope;
pub mod prototype;
pub mod rcis;
pub mod replay;
pub mod report;
pub mod rust_allow;
pub mod rust_entry;
pub mod safeset;
pub mod sarif;
pub mod session;
pub mod shard;
pub mod slice;
pub mod supervisor;
pub mod trajectory;
pub mod verdict;
pub mod vhc;
