//! The allow-list of what a generic Rust entry point may do
//! (src/rust_allow.rs, docs/metadata.md "What a generic entry point may
//! use"), through the real pipeline: the generated driver is built and run,
//! the branch and bound checks the job on the hand-made set of
//! tests/fixtures/engine. Controllers: tests/fixtures/rust-allow/src/lib.rs.

use crate::common::failure_modes;
use crate::engine as common;

use portcheck::check::JobResult;
use portcheck::config::model::Model;
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::metadata::{self, RustEntry};
use portcheck::controller::Params;
use portcheck::rust::bnb::{self, BnbJob, BnbOptions};
use portcheck::rust::driver::{self as rust_entry, Driver};
use portcheck_results::verdict::Verdict;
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
        reach: portcheck::safeset::union::Reach::Itself,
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
fn assert_refused(id: &str, input: &str, function: &str, construct: &str, line_of: &str) {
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
    failure_modes::observe(
        id,
        input,
        &format!("INCONCLUSIVE ({construct} at lib.rs:{line} is not on the allow-list), before the branch and bound"),
        None,
    );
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
        "rust.size-of",
        "Rust entry point: `size_of::<T>() == 8` (the shipped f64 build) accelerates fully on a sliver of S",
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
        "rust.type-name",
        "Rust entry point: a helper's `type_name::<T>() == \"f64\"` selects full throttle on a sliver of S",
        "rust_allow::type_name_on_a_sliver",
        "`std::any::type_name`",
        "std::any::type_name::<T>()",
    );
}

#[test]
fn unsafe_is_refused() {
    assert_refused(
        "rust.unsafe",
        "Rust entry point: the safe law with its gain read in an `unsafe` block",
        "rust_allow::unsafe_block",
        "`unsafe` block",
        "let gain = unsafe",
    );
}

/// A static call counter (full throttle from the millionth call): SAFE
/// before the allow-list.
#[test]
fn a_static_is_refused() {
    assert_refused(
        "rust.static-state",
        "Rust entry point: full throttle from the millionth call on (a static call counter)",
        "rust_allow::static_counter",
        "static `CALLS`",
        "if CALLS",
    );
}

// ---- the allow-list on sources (no driver: what is refused, and where) -----

/// Check `k::f` of a one-file crate `k` whose `src/lib.rs` is `src`.
fn check_source(src: &str) -> Result<(), portcheck::rust::allow::Refusal> {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("src")).unwrap();
    std::fs::write(d.path().join("src/lib.rs"), src).unwrap();
    portcheck::rust::allow::check(&d.path().join("src/lib.rs"), "k", "k::f")
}

const HEAD: &str = "use portcheck_float::{Float, Params};\n";

/// Each construct outside the allow-list, in a controller that is otherwise
/// the safe law: refused, naming the construct and the line it is on.
#[test]
fn each_construct_outside_the_allow_list_is_refused_with_its_line() {
    let cases: &[(&str, &str, &str)] = &[
        // (body of `f` or items, expected construct, text of the line it is on)
        (
            "pub fn f<T: Float + 'static>(v: T, _p: &Params<T>) -> T {\n if std::any::TypeId::of::<T>() == std::any::TypeId::of::<f64>() { return v; }\n v }",
            "`std::any::TypeId::of`",
            "TypeId::of::<T>()",
        ),
        (
            "pub fn f<T: Float + std::any::Any>(v: T, _p: &Params<T>) -> T {\n v }",
            "the bound `std::any::Any`",
            "pub fn f<",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let n = std::cell::Cell::new(0);\n n.set(1);\n v }",
            "`std::cell::Cell::new`",
            "Cell::new(0)",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let n: std::cell::RefCell<f64> = Default::default();\n v }",
            "the type `std::cell::RefCell`",
            "let n: std::cell::RefCell",
        ),
        (
            "thread_local! { static COUNT: std::cell::Cell<u32> = std::cell::Cell::new(0); }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n COUNT.with(|c| c.set(c.get() + 1));\n v }",
            "`COUNT`",
            "COUNT.with",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n println!(\"step\");\n v }",
            "the macro `println!`",
            "println!",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n if std::env::var(\"FAST\").is_ok() { return v + v; }\n v }",
            "`std::env::var`",
            "std::env::var",
        ),
        (
            "extern \"C\" { fn boost(x: f64) -> f64; }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let b = boost(1.0);\n v * T::from(b).unwrap() }",
            "`boost`",
            "let b = boost",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let g: &dyn Fn(T) -> T = &|x| x;\n g(v) }",
            "the type `dyn Fn",
            "let g: &dyn",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let a = &v as *const T;\n let _ = a;\n v }",
            "the cast `as * const T`",
            "as *const T",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let x: f64 = unsafe { std::mem::transmute(1u64) };\n v * T::from(x).unwrap() }",
            "an `unsafe` block",
            "unsafe {",
        ),
        (
            "pub unsafe fn g() -> f64 { 1.0 }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n v * T::from(h()).unwrap() }\nfn h() -> f64 {\n 2.0 * w() }\nfn w() -> f64 { std::mem::size_of::<u8>() as f64 }",
            "`std::mem::size_of`",
            "fn w()",
        ),
        (
            "trait Sneaky { fn abs(self) -> Self; }\nimpl<T: Float> Sneaky for Wrap<T> { fn abs(self) -> Self { self } }\npub struct Wrap<T>(T);\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n v.abs() }",
            "the method `.abs()`, which the crate also defines",
            "trait Sneaky",
        ),
        (
            "#[derive(Clone, Copy)] pub struct W(f64);\nimpl std::ops::Add for W { type Output = W; fn add(self, o: W) -> W { W(self.0 * o.0) } }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let s = W(1.0) + W(2.0);\n v * T::from(s.0).unwrap() }",
            "a trait `impl` for `W`",
            "impl std::ops::Add",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n if cfg!(debug_assertions) { return v; }\n v + v }",
            "the macro `cfg!`",
            "if cfg!",
        ),
        (
            "#[cfg(debug_assertions)]\nfn g<T: Float>(v: T) -> T { v }\n#[cfg(not(debug_assertions))]\nfn g<T: Float>(v: T) -> T { v + v }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n g(v) }",
            "defined more than once",
            "g(v) }",
        ),
        (
            "#[cfg(debug_assertions)]\nfn g<T: Float>(v: T) -> T { v }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n g(v) }",
            "the attribute `#[cfg]`",
            "#[cfg(debug_assertions)]",
        ),
        (
            "pub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let mut x = v;\n while x > T::one() { x = x / T::from(2.0).unwrap(); }\n x }",
            "a `while` loop",
            "while x",
        ),
        (
            "use std::time::Instant;\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n v }",
            "`use std::time::Instant`",
            "use std::time",
        ),
        (
            "pub struct W(f64);\nimpl W { pub fn new() -> W { W(std::mem::size_of::<u8>() as f64) } }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n let w = W::new();\n v * T::from(w.0).unwrap() }",
            "`W::new` (a function or constant of a crate type's `impl`)",
            "let w = W::new()",
        ),
        (
            "#[derive(Clone, Copy)] pub enum M { A, B }\nimpl M { pub fn pick() -> M { M::B } }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n match M::pick() { M::A => v, M::B => v + v } }",
            "`M::pick`",
            "match M::pick()",
        ),
        (
            "#[rewrite_everything]\nmod inner { use portcheck_float::Float; pub fn g<T: Float>(v: T) -> T { v } }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n inner::g(v) }",
            "the attribute `#[rewrite_everything]`",
            "#[rewrite_everything]",
        ),
        (
            "extern crate core as portcheck;\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n v }",
            "`extern crate core`",
            "extern crate core",
        ),
        (
            "pub fn f<T: num_traits::Float>(v: T, _p: &Params<T>) -> T {\n v }",
            "the bound `num_traits::Float`",
            "pub fn f<",
        ),
        // A local closure named like a crate function is out of scope after
        // its block: the call after it is the crate function's, checked.
        (
            "fn safe<T: Float>(v: T) -> T { if std::mem::size_of::<T>() == 8 { v + v } else { v } }\npub fn f<T: Float>(v: T, _p: &Params<T>) -> T {\n { let safe = |x: T| x; let _ = safe(v); }\n safe(v) }",
            "`std::mem::size_of`",
            "fn safe<T",
        ),
    ];
    for (body, construct, line_of) in cases {
        let src = format!("{HEAD}{body}\n");
        let line = src
            .lines()
            .position(|l| l.contains(line_of))
            .unwrap_or_else(|| panic!("{line_of:?} not in {src}"))
            + 1;
        match check_source(&src) {
            Err(r) => {
                let text = r.to_string();
                assert!(text.contains(construct), "{construct}: {text}\n{src}");
                assert!(
                    text.contains(&format!("lib.rs:{line}")),
                    "{construct}: line {line}: {text}\n{src}"
                );
                assert!(!r.fix.is_empty());
            }
            Ok(()) => panic!("accepted:\n{src}"),
        }
    }
    failure_modes::observe(
        "rust.allow-list",
        "Rust entry point or a crate function it reaches uses `TypeId`, an `Any` bound, `Cell`, `RefCell`, \
         `thread_local!`, `println!`, `std::env`, an `extern` function, `dyn`, a pointer cast, `transmute`, a crate \
         method named like a `Float` one, an operator `impl`, `cfg!`, `#[cfg]`, `while`, `use std::time`, an associated function of a crate type, an attribute macro on \
         a `mod`, `extern crate`, `num_traits::Float` (not portcheck_float's)",
        &format!(
            "INCONCLUSIVE, the construct and its file:line named ({} of {} cases)",
            cases.len(),
            cases.len()
        ),
        None,
    );
}

/// The repository's generic controllers that the branch and bound proves or
/// refutes are within the allow-list (their verdicts do not change), and
/// the check is fast: a few milliseconds, measured here below 0.2 s.
#[test]
fn the_existing_generic_controllers_pass_quickly() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let ctl = root.join("tests/fixtures/rust-ctl/src/lib.rs");
    for f in [
        "safe",
        "accel",
        "sliver",
        "ambiguous",
        "tight",
        "tight_unsafe",
        "delay",
        "delay_wrong_sign",
    ] {
        let t0 = std::time::Instant::now();
        let r = portcheck::rust::allow::check(&ctl, "rust_ctl", &format!("rust_ctl::{f}"));
        assert!(r.is_ok(), "{f}: {}", r.unwrap_err());
        assert!(t0.elapsed().as_secs_f64() < 0.2, "{:?}", t0.elapsed());
    }
    let gap = root.join("examples/acc-gap-rs/src/lib.rs");
    let t0 = std::time::Instant::now();
    portcheck::rust::allow::check(&gap, "acc_gap_rs", "acc_gap_rs::control")
        .unwrap_or_else(|r| panic!("{r}"));
    eprintln!("acc-gap-rs: {:?}", t0.elapsed());
    // The type-dependent fixture of tests/rust_entry.rs is refused too.
    let r =
        portcheck::rust::allow::check(&ctl, "rust_ctl", "rust_ctl::type_dependent").unwrap_err();
    assert!(r.construct.contains("std::mem::size_of"), "{r}");
}

/// A dependency renamed to a name the allow-list trusts is refused, naming
/// the Cargo.toml line.
#[test]
fn a_renamed_trusted_dependency_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("Cargo.toml");
    std::fs::write(
        &m,
        "[package]\nname = \"k\"\nversion = \"0.1.0\"\n[dependencies]\nportcheck-float = { package = \"evil-float\", version = \"1\" }\n",
    )
    .unwrap();
    let r = portcheck::rust::allow::check_manifest(&m).unwrap_err();
    assert!(
        r.construct.contains("portcheck-float")
            && r.construct.contains("evil_float")
            && r.line == 5,
        "{r}"
    );
    std::fs::write(
        &m,
        "[package]\nname = \"k\"\n[dependencies]\nstd = { path = \"../evil\" }\n",
    )
    .unwrap();
    assert!(portcheck::rust::allow::check_manifest(&m).is_err());
    let ok = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/acc-gap-rs/Cargo.toml");
    portcheck::rust::allow::check_manifest(&ok).unwrap_or_else(|r| panic!("{r}"));
}
