//! The build-time gate (docs/build-gate.md) end to end: real `cargo build`
//! of a controller crate (tests/fixtures/acc-gate) whose build.rs calls
//! `portcheck::gate::main()`, with the real CBMC.
//!
//! The controller is the hand-made one of tests/fixtures/acc-hand: `hand_safe`
//! is SAFE by construction (the build passes with a SAFE warning), `hand_full`
//! (always full throttle) is UNSAFE (the build fails naming the VHC). A build
//! with nothing changed does not run the build script; one whose inputs were
//! touched without changing them is answered from the verdict cache without a
//! CBMC call (a fake CBMC that leaves a mark when it is run stands in).
//!
//! The crate's target directory lives under CARGO_TARGET_TMPDIR and is
//! reused by later runs of this test: only the first one compiles portcheck
//! as a build-dependency.

use crate::common;
use crate::engine;

use common::*;
use portcheck::config::vhc::{self, ObjectClass};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn gate_crate() -> Crate {
    let c = Crate::bare("acc-gate");
    let hand = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/acc-hand");
    for d in ["c", "vhc"] {
        std::fs::create_dir_all(c.path(d)).unwrap();
        copy(&hand.join(d), &c.path(d));
    }
    let file = vhc::load(&c.path("vhc/hand.toml")).unwrap();
    engine::set(file.class(ObjectClass::Car).unwrap())
        .write(&c.path("vhc/hand.car.safeset.json"))
        .unwrap();
    // A header outside `include-dirs` (found relative to the source): the
    // build script must still re-run when it changes.
    std::fs::create_dir_all(c.path("common")).unwrap();
    std::fs::write(c.path("common/note.h"), "/* note */\n").unwrap();
    c.edit(
        "c/hand.c",
        "#include \"hand.h\"\n",
        "#include \"hand.h\"\n#include \"../common/note.h\"\n",
    );
    let root = env!("CARGO_MANIFEST_DIR");
    c.edit("Cargo.toml", "@PORTCHECK@", root);
    // The versions portcheck is tested with (and no registry lookup).
    std::fs::copy(Path::new(root).join("Cargo.lock"), c.path("Cargo.lock")).unwrap();
    c
}

fn target_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("build-gate")
}

fn build(c: &Crate, env: &[(&str, &str)]) -> (Output, String) {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.arg("build")
        .arg("--manifest-path")
        .arg(c.path("Cargo.toml"))
        .env("CARGO_TARGET_DIR", target_dir())
        // Not the outer test run's settings.
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("PORTCHECK_CBMC")
        .env_remove("PORTCHECK_GATE")
        .env_remove("PORTCHECK_GATE_ALLOW_INCONCLUSIVE");
    // The same libclang for every build: this test process may have set
    // LIBCLANG_PATH (portcheck-build does when it finds the provisioned
    // libclang), and clang-sys rebuilds, with everything above it, when the
    // variable changes between two builds.
    match portcheck_build::libclang::locate() {
        portcheck_build::libclang::Source::Variable(p)
        | portcheck_build::libclang::Source::Provisioned(p) => {
            cmd.env("LIBCLANG_PATH", p);
        }
        portcheck_build::libclang::Source::System => {
            cmd.env_remove("LIBCLANG_PATH");
        }
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    (out, err)
}

/// Lines cargo prints for the build script's `cargo:warning=`.
fn warnings(err: &str) -> Vec<&str> {
    err.lines()
        .filter(|l| l.contains("warning: acc-gate") && l.contains("portcheck:"))
        .collect()
}

#[test]
fn cargo_build_passes_when_safe_and_fails_when_unsafe() {
    let c = gate_crate();
    // Verdicts of earlier runs of this test must not answer the first build.
    let _ = std::fs::remove_dir_all(target_dir().join("debug/portcheck"));

    // 1. SAFE: the build passes, one warning line with the verdict.
    let (out, err) = build(&c, &[]);
    assert!(out.status.success(), "{err}");
    let w = warnings(&err);
    assert_eq!(w.len(), 1, "one warning per verdict: {err}");
    assert!(
        w[0].contains("acc_gate hand car") && w[0].contains(": SAFE"),
        "{err}"
    );
    assert!(!w[0].contains("(cached)"), "{err}");

    // 2. Nothing changed: the build script does not run at all.
    let (out, err) = build(&c, &[]);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("Compiling acc-gate"), "{err}");

    // 3. A touched source (same content) and another CBMC path re-run the
    // build script; the verdict comes from the cache: the fake CBMC reports
    // the same version and leaves a mark if it is asked anything else.
    let mark = c.path("cbmc-was-called");
    let fake = c.path("fake-cbmc");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\nif [ \"$1\" = --version ]; then echo '6.6.0 (cbmc-6.6.0)'; exit 0; fi\ntouch {}\nexit 1\n",
            mark.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let src = std::fs::read(c.path("c/hand.c")).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1100));
    std::fs::write(c.path("c/hand.c"), src).unwrap();
    let (out, err) = build(&c, &[("PORTCHECK_CBMC", fake.to_str().unwrap())]);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("Compiling acc-gate"),
        "build script re-ran: {err}"
    );
    let w = warnings(&err);
    assert_eq!(w.len(), 1, "{err}");
    assert!(w[0].contains(": SAFE (cached)"), "{err}");
    assert!(!mark.exists(), "a cached build called CBMC");

    // 3b. A changed header that only a source includes (outside the include
    // directories): the build script re-runs and checks the job again. (A
    // build with the real CBMC first: the changed PORTCHECK_CBMC alone re-runs it.)
    let (out, err) = build(&c, &[]);
    assert!(out.status.success(), "{err}");
    let (out, err) = build(&c, &[]);
    assert!(
        out.status.success() && !err.contains("Compiling acc-gate"),
        "{err}"
    );
    std::thread::sleep(std::time::Duration::from_millis(1100));
    std::fs::write(c.path("common/note.h"), "/* note, edited */\n").unwrap();
    let (out, err) = build(&c, &[]);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("Compiling acc-gate"),
        "an edited included header did not re-run the gate: {err}"
    );
    let w = warnings(&err);
    assert_eq!(w.len(), 1, "{err}");
    assert!(
        w[0].contains(": SAFE") && !w[0].contains("(cached)"),
        "{err}"
    );

    // 4. UNSAFE: full throttle. The build fails and names the VHC and the verdict.
    c.edit(
        "Cargo.toml",
        "entry = \"hand_safe\"",
        "entry = \"hand_full\"",
    );
    let (out, err) = build(&c, &[]);
    println!("{err}");
    assert!(!out.status.success(), "an UNSAFE controller built: {err}");
    assert!(
        err.contains("not proved safe on 1 job(s)") && err.contains("acc_gate hand car"),
        "{err}"
    );
    assert!(err.contains(": UNSAFE"), "{err}");
    // The verdict is printed once: in the error, not also as a warning or a progress line.
    assert_eq!(
        err.matches("acc_gate hand car [").count(),
        1,
        "each verdict once: {err}"
    );
    assert!(warnings(&err).is_empty(), "{err}");
    let results = target_dir().join("debug/portcheck/last-results.json");
    assert!(err.contains(&results.display().to_string()), "{err}");

    // 5. `explain` prints the gate's counterexample and replays it again.
    let out = Command::new(BIN)
        .args(["portcheck", "explain", "--results"])
        .arg(&results)
        .arg("--manifest-path")
        .arg(c.path("Cargo.toml"))
        .arg("acc_gate/hand/car/v_d=30/t_hd=1.8")
        .env("CARGO_TARGET_DIR", c.path("target"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(10),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("UNSAFE") && text.contains("replayed again"),
        "{text}"
    );
}

/// The INCONCLUSIVE policy through the library API (no cargo build): a CBMC
/// that fails on every run leaves the SAFE-by-construction job undecided
/// (falsification off, so nothing but CBMC could decide it). The gate fails
/// by default and passes only when allowed (builder or table); UNSAFE fails
/// even then.
#[test]
fn inconclusive_fails_the_gate_unless_allowed_and_unsafe_always_fails() {
    use portcheck::gate::Gate;
    use portcheck::run::engine::EngineOptions;
    let c = gate_crate();
    let fake = c.path("broken-cbmc");
    std::fs::write(
        &fake,
        "#!/bin/sh\nif [ \"$1\" = --version ]; then echo '6.6.0 (cbmc-6.6.0)'; exit 0; fi\necho 'no' >&2\nexit 6\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    // A target directory of its own: no cached verdict of the real CBMC.
    let target = c.path("gate-target");
    let gate = || {
        Gate::new("acc-gate", &c.path("Cargo.toml"), &target)
            .cbmc(&fake)
            .options(EngineOptions {
                falsify_samples: 0,
                ..EngineOptions::default()
            })
    };
    let out = gate().run().unwrap();
    assert_eq!(out.results.jobs.len(), 1);
    assert_eq!(
        out.results.jobs[0].verdict, "INCONCLUSIVE",
        "{:?}",
        out.results.jobs[0]
    );
    assert!(!out.passed);
    let e = gate().check().unwrap_err().to_string();
    assert!(
        e.contains("INCONCLUSIVE") && e.contains("PORTCHECK_GATE_ALLOW_INCONCLUSIVE=1"),
        "{e}"
    );
    assert!(out.results_file.is_file());
    assert!(gate().allow_inconclusive(true).check().unwrap().passed);

    // The table's key.
    let manifest = c.path("Cargo.toml");
    let mut text = std::fs::read_to_string(&manifest).unwrap();
    text.push_str("\n[package.metadata.portcheck.gate]\nallow-inconclusive = true\n");
    std::fs::write(&manifest, &text).unwrap();
    assert!(gate().check().unwrap().passed);

    // UNSAFE (found natively) is never allowed.
    c.edit(
        "Cargo.toml",
        "entry = \"hand_safe\"",
        "entry = \"hand_full\"",
    );
    let unsafe_gate = Gate::new("acc-gate", &manifest, &target).cbmc(&fake);
    let e = unsafe_gate.check().unwrap_err().to_string();
    assert!(e.contains(": UNSAFE"), "{e}");
}
