//! portcheck: prove that one adaptive-cruise controller stays safe on every
//! vehicle hardware configuration (VHC) it is shipped to.
//!
//! Data flows one way, one folder per stage: [`config`] (the VHC file and
//! the model) -> [`geometry`] (LPs, polytopes) -> [`safeset`] (compute,
//! certify, store) -> [`controller`] (the crate under check) -> [`check`],
//! [`rust`], [`network`] (the proofs, with [`cbmc`] and [`codegen`]) ->
//! verdict (`portcheck_results`) -> [`consequence`] (what an UNSAFE leads
//! to, replayed natively) -> [`run`] (plan, cache, shard) ->
//! [`report`]. [`gate`] is the build-script front end, [`cli`] the command
//! line.

pub mod atomic_file;
pub mod cbmc;
pub mod check;
pub mod cli;
pub mod codegen;
pub mod config;
pub mod consequence;
pub mod controller;
pub mod gate;
pub mod geometry;
pub mod goto;
pub mod network;
pub mod process;
pub mod report;
pub mod results;
pub mod run;
pub mod rust;
pub mod safeset;
pub mod setup;
pub mod supervisor;
