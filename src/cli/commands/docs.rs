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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    /// Every topic `cargo portcheck docs` accepts prints a page with a title.
    #[test]
    fn every_topic_has_a_titled_page() {
        for t in Topic::value_variants() {
            let text = page(*t);
            assert!(text.starts_with("# "), "{t:?}: no title");
            assert!(text.lines().count() > 5, "{t:?}: a stub page");
        }
    }
}
