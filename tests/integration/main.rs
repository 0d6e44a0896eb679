//! The integration tests of portcheck: one test binary (linked once), one
//! module per area. Shared helpers live in [`common`] and [`network_support`];
//! the hand-made engine fixtures in `tests/fixtures/engine`.

mod common;
#[path = "../fixtures/engine/common.rs"]
mod engine;
mod network_support;

mod bad_input;
mod build_gate;
mod c_front;
mod ci_docs;
mod cli_adapter;
mod cli_cache;
mod cli_check;
mod cli_errors;
mod cli_explain;
mod cli_formats;
mod cli_network;
mod cli_shard;
mod completions;
mod consequence;
mod engine_harness;
mod engine_verdicts;
mod fail_closed;
mod goto_proofs;
mod html_report;
mod internal_state;
mod network_deploy;
mod network_format;
mod network_three_step;
mod network_verify;
mod newcomer;
mod no_secrets;
mod physical_sets;
mod readable;
mod robust_mpc;
mod rust_allow;
mod rust_entry;
mod safeset;
mod soundness;
mod supervisor;
mod supervisor_proof;
mod union_check;
mod union_sets;
