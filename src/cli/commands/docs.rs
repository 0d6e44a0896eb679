//! `cargo portcheck docs TOPIC`: the user documentation, built into the
//! binary. An installed `cargo-portcheck` has no source tree to read
//! `docs/` in, so hints name `cargo portcheck docs TOPIC` instead.

use super::super::args::Topic;

/// The Markdown text of a page.
pub fn page(topic: Topic) -> &'static str {
    match topic {
        Topic::Cli => include_str!("../../../docs/cli.md"),
        Topic::Metadata => include_str!("../../../docs/metadata.md"),
        Topic::BuildGate => include_str!("../../../docs/build-gate.md"),
        Topic::Ci => include_str!("../../../docs/ci.md"),
        Topic::FailureModes => include_str!("../../../docs/failure-modes.md"),
        Topic::ResultsSchema => include_str!("../../../docs/results-schema.md"),
        Topic::Report => include_str!("../../../docs/report.md"),
        Topic::Supervisor => include_str!("../../../docs/supervisor.md"),
        Topic::NetworkFormat => include_str!("../../../docs/network-format.md"),
        Topic::CaseStudy => include_str!("../../../docs/case-study.md"),
    }
}
