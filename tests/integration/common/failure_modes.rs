//! Rows of docs/failure-modes.md, produced by the tests that observe them.
//!
//! Each fault or bad-input test calls [`observe`] with what it saw (the
//! verdict or error and the exit code, taken from the run, never typed in).
//! `observe` writes the row to `target/tmp/failure-modes/<id>.md` and fails
//! the test when the committed doc does not contain exactly that row (the
//! doc is stale). To refresh the doc after a change: run the tests with
//! `PORTCHECK_BLESS=1` (rows are written, not compared), then
//! `cargo xtask failure-modes` splices every written row into the doc in id
//! order (`--check` compares only, and also reports doc rows that no test
//! produced). Checking each row in its own test keeps this independent of
//! which tests run and in what order.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

pub const DOC: &str = "docs/failure-modes.md";

pub fn rows_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("failure-modes")
}

/// The table row of one observation (`|` in the texts is escaped); `exit`
/// is `None` for library-level tests (the fuzzers), which have no exit code.
pub fn row(id: &str, input: &str, observed: &str, exit: Option<i32>) -> String {
    let cell = |s: &str| s.replace('|', "\\|").replace('\n', " ");
    let exit = exit.map_or("- (library)".to_string(), |c| c.to_string());
    format!(
        "| {} | {} | {} | {} |",
        cell(id),
        cell(input),
        cell(observed),
        exit
    )
}

/// Record one observation and check that the committed doc shows it.
pub fn observe(id: &str, input: &str, observed: &str, exit: Option<i32>) {
    assert!(
        id.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.'),
        "row id {id:?}"
    );
    let line = row(id, input, observed, exit);
    let dir = rows_dir();
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("{id}.md")), format!("{line}\n")).unwrap();
    if std::env::var_os("PORTCHECK_BLESS").is_some() {
        return;
    }
    let doc = Path::new(env!("CARGO_MANIFEST_DIR")).join(DOC);
    let text = std::fs::read_to_string(&doc).unwrap_or_default();
    assert!(
        text.lines().any(|l| l == line),
        "{DOC} is stale: it does not contain the observed row\n{line}\n\
         refresh it: PORTCHECK_BLESS=1 cargo test --test integration -- fail_closed:: bad_input:: soundness:: rust_allow::; \
         cargo xtask failure-modes"
    );
}
