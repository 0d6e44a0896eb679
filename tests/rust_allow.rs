//! The allow-list of what a generic Rust entry point may do
//! (src/rust_allow.rs, docs/metadata.md "What a generic entry point may
//! use"), through the real pipeline: the generated driver is built and run,
//! the branch and bound checks the job on the hand-made set of
//! tests/fixtures/engine. Controllers: tests/fixtures/rust-allow/src/lib.rs.

#[path = "fixtures/engine/common.rs"]
mod common;

use portcheck::bnb::{self, BnbJob, BnbOptions};
use portcheck::check::JobResult;
use portcheck::controller::Params;
use portcheck::metadata::{self, RustEntry};
use portcheck::model::Model;
use portcheck::rust_entry::{self, Driver};
use portcheck::verdict::Verdict;
use portcheck::vhc::ObjectClass;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rust-allow")
}

fn driver(function: &str) -> Driver {
    static BUILD: Mutex<()> = Mutex::new(());
    let _one_at_a_time = BUILD.lock().unwrap_or_else(|e| e.into_inner());
    let mut c = metadata::read("rust-allow", &fixture().join("Cargo.toml")).unwrap();
    c.target_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rust-allow");
    c.name = format!("rust_allow_{}", function.rsplit("::").next().unwrap());
    c.rust = Some(RustEntry {
        function: function.into(),
        generic: true,
        previous: 0,
        line: 1,
    });
    rust_entry::build(&c).unwrap_or_else(|e| panic!("{e}"))
}

fn run(function: &str) -> JobResult {
    let v = common::vhc();
    let job = BnbJob {
        driver: driver(function),
        model: Model::new(&v),
        set: common::set(&v),
        params: Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        },
    };
    let opts = BnbOptions {
        threads: 2,
        falsify_samples: 200,
        ..BnbOptions::default()
    };
    let r = bnb::check(&job, &opts, &|m| eprintln!("[{function}] {m}"));
    eprintln!("[{function}] {:?} {:?}", r.verdict, r.notes);
    r
}

/// INCONCLUSIVE, and the reason names the construct, where it is (file and
/// line of the fixture) and the fix.
fn assert_refused(function: &str, construct: &str, line_of: &str) {
    let r = run(function);
    let src = std::fs::read_to_string(fixture().join("src/lib.rs")).unwrap();
    let line = src
        .lines()
        .position(|l| l.contains(line_of))
        .unwrap_or_else(|| panic!("{line_of:?} not in the fixture"))
        + 1;
    match &r.verdict {
        Verdict::Inconclusive { reason } => {
            assert!(reason.contains(construct), "{reason}");
            assert!(reason.contains(&format!("lib.rs:{line}")), "{reason}");
            assert!(
                reason.contains("allow-list") && reason.contains("fix:"),
                "{reason}"
            );
        }
        v => panic!("{function}: {v:?}"),
    }
    // Refused before the branch and bound: no box was evaluated.
    assert!(r.cells == 0, "{:?}", r.notes);
}

/// Every construct of the allow-list at once: the proof runs and closes.
#[test]
fn a_controller_within_the_allow_list_is_proved() {
    let r = run("rust_allow::uses_only_the_allow_list");
    assert!(matches!(r.verdict, Verdict::Safe), "{:?}", r.verdict);
}

/// `size_of::<T>()` tells the shipped f64 build from the enclosure types.
/// The branch and bound proved the enclosure types: SAFE, for a controller
/// whose f64 build accelerates fully on a sliver of S.
#[test]
fn size_of_t_is_refused() {
    assert_refused(
        "rust_allow::size_of_on_a_sliver",
        "`std::mem::size_of`",
        "std::mem::size_of::<T>() == 8",
    );
}

/// `type_name::<T>()` in a helper the entry point calls: the helper is
/// checked too, and the refusal names the helper's line.
#[test]
fn type_name_in_a_helper_is_refused() {
    assert_refused(
        "rust_allow::type_name_on_a_sliver",
        "`std::any::type_name`",
        "std::any::type_name::<T>()",
    );
}

#[test]
fn unsafe_is_refused() {
    assert_refused(
        "rust_allow::unsafe_block",
        "`unsafe` block",
        "let gain = unsafe",
    );
}

/// A static call counter (full throttle from the millionth call): SAFE
/// before the allow-list.
#[test]
fn a_static_is_refused() {
    assert_refused("rust_allow::static_counter", "static `CALLS`", "if CALLS");
}
