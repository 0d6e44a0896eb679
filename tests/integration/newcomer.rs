//! A new user's machine: the tools portcheck needs are missing one at a
//! time, or HOME cannot be written. Every case is an error (exit 1) that
//! names the fix, never a panic (exit 101), and `doctor` lists each tool.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common;
use common::*;

/// The real toolchain homes, so that `cargo` (a rustup proxy) still runs
/// when HOME is replaced.
fn toolchain_env(cmd: &mut Command) {
    let home = PathBuf::from(std::env::var_os("HOME").expect("HOME is set for the tests"));
    for (var, default) in [("RUSTUP_HOME", ".rustup"), ("CARGO_HOME", ".cargo")] {
        let dir = std::env::var_os(var).map_or_else(|| home.join(default), PathBuf::from);
        cmd.env(var, dir);
    }
}

/// A HOME in which nothing can be created: `.local` is a file (so even
/// root, for whom permission bits do not count, cannot make a prefix there),
/// and the directory itself is read-only.
fn home_nothing_can_be_created_in(dir: &Path) -> PathBuf {
    let home = dir.join("home");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::write(home.join(".local"), "not a directory\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&home, std::fs::Permissions::from_mode(0o555)).unwrap();
    home
}

fn doctor(env: &[(&str, &str)], home: &Path) -> (Output, String) {
    let mut cmd = Command::new(BIN);
    cmd.args(["portcheck", "doctor"]).env("HOME", home);
    toolchain_env(&mut cmd);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    (out, text)
}

/// `libclang` missing: `doctor` says so with the fix, `check` of a C crate
/// is an error naming the fix (bindgen would panic if it were reached).
#[test]
fn missing_libclang_is_an_error_with_the_fix() {
    let d = tempfile::tempdir().unwrap();
    let empty = d.path().join("no-libclang");
    std::fs::create_dir_all(&empty).unwrap();
    let env = [
        ("LIBCLANG_PATH", empty.to_str().unwrap()),
        ("PORTCHECK_LIBCLANG_PREFIX", empty.to_str().unwrap()),
    ];
    let (out, text) = doctor(&env, d.path());
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("libclang: NOT usable") && text.contains("cargo portcheck setup"),
        "{text}"
    );
    assert!(text.contains("cbmc:") && text.contains("cc:"), "{text}");

    let c = Crate::new("acc-scalar");
    let out = c.run(&["check"], &env);
    assert_error(
        &out,
        &["libclang", "cargo portcheck setup", "LIBCLANG_PATH"],
    );
}

/// No C compiler: `doctor` names it; `check` stops with an error.
#[test]
fn missing_c_compiler_is_an_error_with_the_fix() {
    let d = tempfile::tempdir().unwrap();
    let env = [("CC", "/nonexistent/cc")];
    let (out, text) = doctor(&env, d.path());
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("cc:       NOT found"), "{text}");
    assert!(text.contains("set CC"), "{text}");

    let c = Crate::new("acc-scalar");
    let out = c.run(&["check"], &env);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("error: ") && err.contains("/nonexistent/cc"),
        "{err}"
    );
}

/// An unwritable HOME: `setup` fails at once naming the variable that
/// moves the prefix; with the tools given explicitly, checking writes
/// nothing into HOME and works.
#[test]
fn an_unwritable_home_is_an_error_for_setup_only() {
    let d = tempfile::tempdir().unwrap();
    let home = home_nothing_can_be_created_in(d.path());
    let mut cmd = Command::new(BIN);
    cmd.args(["portcheck", "setup"])
        .env("HOME", &home)
        .env_remove("PORTCHECK_CBMC_PREFIX")
        .env_remove("PORTCHECK_LIBCLANG_PREFIX");
    toolchain_env(&mut cmd);
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("PORTCHECK_CBMC_PREFIX"), "{err}");

    // The tools of this machine, named explicitly.
    let cbmc =
        portcheck::cbmc::Cbmc::locate().expect("CBMC is provisioned (cargo portcheck setup)");
    let libclang = match portcheck_build::libclang::locate() {
        portcheck_build::libclang::Source::Variable(p)
        | portcheck_build::libclang::Source::Provisioned(p) => p,
        portcheck_build::libclang::Source::System => {
            panic!("libclang is provisioned for the tests (cargo portcheck setup)")
        }
    };
    let c = Crate::new("acc-scalar");
    let mut cmd = Command::new(BIN);
    cmd.arg("portcheck")
        .args(["check", "--manifest-path"])
        .arg(c.path("Cargo.toml"))
        .env("CARGO_TARGET_DIR", c.path("target"))
        .env("HOME", &home)
        .env("PORTCHECK_CBMC", &cbmc.path)
        .env("LIBCLANG_PATH", &libclang);
    toolchain_env(&mut cmd);
    let out = cmd.output().unwrap();
    let code = out.status.code();
    assert!(
        matches!(code, Some(0 | 10 | 20)),
        "a verdict, not an error: {code:?}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// An entry point that the header declares and no source defines is an
/// input error naming the declaration, before any checker runs.
#[test]
fn a_declared_but_undefined_entry_is_an_input_error() {
    let c = Crate::new("acc-scalar");
    c.edit(
        "c/acc.c",
        "double acc_step(double v_ego",
        "double acc_step_impl(double v_ego",
    );
    let line = assert_error(
        &c.run(&["check"], &[]),
        &["`acc_step`", "c/acc.h:4", "sources"],
    );
    assert!(line.contains("defined in none of the sources"), "{line}");
}

/// The same for a function the entry point calls: declared in a project
/// header, defined nowhere.
#[test]
fn a_called_but_undefined_function_is_an_input_error() {
    let c = Crate::new("acc-scalar");
    c.edit("c/acc.h", "#endif", "double acc_limit(double a);\n#endif");
    c.edit(
        "c/acc.c",
        "return a_gap < a_speed ? a_gap : a_speed;",
        "return acc_limit(a_gap < a_speed ? a_gap : a_speed);",
    );
    assert_error(&c.run(&["check"], &[]), &["`acc_limit`", "c/acc.h:5"]);
}

/// A VHC whose safe-set iteration cannot converge (vhc1 with a three-cycle
/// actuation delay, which ran to the cap for 18 minutes): `rcis` stops at
/// the ratchet, long before `--max-iterations`, with an error that names
/// the sign, the iteration and what to change; no file is written. `-v`
/// shows every iteration (plain lines, stderr is not a terminal), and
/// without `-v` nothing but the error.
#[test]
fn rcis_that_cannot_converge_stops_early_and_says_why() {
    let d = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("vhc");
    std::fs::copy(root.join("odd.toml"), d.path().join("odd.toml")).unwrap();
    let v1 = std::fs::read_to_string(root.join("vhc1.toml")).unwrap();
    assert!(v1.contains("delay_steps = 1"));
    let file = d.path().join("vhc1.toml");
    std::fs::write(&file, v1.replace("delay_steps = 1", "delay_steps = 3")).unwrap();
    let rcis = |extra: &[&str]| {
        Command::new(BIN)
            .args(["portcheck", "rcis", "--max-iterations", "400"])
            .args(extra)
            .arg(&file)
            .output()
            .unwrap()
    };
    let out = rcis(&["-v"]);
    let err = assert_error(
        &out,
        &[
            "(vhc1, car) cannot converge",
            "the rows it adds grew",
            "at iteration",
            "no file written",
            "`delay_steps`",
            "`v_T_min_kmh`",
        ],
    );
    let at: usize = err
        .split("at iteration ")
        .nth(1)
        .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .expect("the error names the iteration");
    assert!(at <= 40, "stopped at iteration {at} of the cap 400:\n{err}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines = stderr
        .lines()
        .filter(|l| l.starts_with("rcis (vhc1, car): iteration "))
        .count();
    assert_eq!(lines, at, "-v prints each iteration:\n{stderr}");
    assert!(!d.path().join("vhc1.car.safeset.json").exists());

    let quiet_progress = rcis(&[]);
    let err = String::from_utf8_lossy(&quiet_progress.stderr);
    assert!(
        !err.contains("iteration 1,") && err.contains("cannot converge"),
        "no per-iteration lines when stderr is not a terminal:\n{err}"
    );
}

/// Every step of a running job shows the job's elapsed time (`-v` prints
/// each step; on a terminal the live line is redrawn every second).
#[test]
fn job_steps_show_elapsed_time() {
    let c = Crate::new("acc-scalar");
    let out = c.run(&["check", "-v", "--no-cache", "--timeout", "60"], &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(10), "{err}");
    let steps: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("[0/1] acc_scalar"))
        .collect();
    assert!(steps.len() >= 2, "{err}");
    for l in &steps {
        let secs = l.rsplit_once(", ").map(|(_, t)| t);
        assert!(
            secs.is_some_and(|t| t
                .strip_suffix(" s")
                .is_some_and(|n| n.parse::<u64>().is_ok())),
            "a step without its elapsed time: {l}"
        );
    }
}

/// Cargo's conventions: `--message-format` (with `--format` as its alias),
/// `--list` leads with the job id, `report` without a file reads the last
/// results.
#[test]
fn message_format_list_ids_and_report_of_the_last_run() {
    let c = Crate::new("acc-scalar");
    let out = c.run(&["check", "--list"], &[]);
    assert_eq!(out.status.code(), Some(0));
    let listed = String::from_utf8_lossy(&out.stdout).into_owned();
    let id = listed.split('\t').next().unwrap().to_string();
    assert!(id.starts_with("acc_scalar/vhc1/car/"), "{listed}");

    let out = c.run(
        &["check", "-q", "--message-format", "json", "--timeout", "60"],
        &[],
    );
    assert_eq!(out.status.code(), Some(10));
    let r = portcheck::results::Results::from_json(&String::from_utf8_lossy(&out.stdout)).unwrap();
    assert_eq!(r.jobs[0].id(), id, "--list shows the id of the JSON");
    let out = c.run(&["check", "-q", "--format", "json"], &[]);
    assert!(portcheck::results::Results::from_json(&String::from_utf8_lossy(&out.stdout)).is_ok());

    let html = c.path("r.html");
    let out = c.run(&["report", "--output", html.to_str().unwrap()], &[]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::read_to_string(&html)
        .unwrap()
        .contains("acc_scalar"));
}

/// A CBMC timeout is INCONCLUSIVE with the one fix that applies: more time
/// (not a change to the controller).
#[test]
fn a_cbmc_timeout_says_to_raise_the_timeout() {
    let manifest =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/acc-gap-supervised/Cargo.toml");
    let d = tempfile::tempdir().unwrap();
    let json = d.path().join("r.json");
    let out = Command::new(BIN)
        .args([
            "portcheck",
            "check",
            "-q",
            "--no-cache",
            "--vhc",
            "vhc1",
            "--timeout",
            "0.02",
        ])
        .args(["--message-format", "json", "--output"])
        .arg(&json)
        .arg("--manifest-path")
        .arg(&manifest)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(20),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for j in &r.jobs {
        let reason = j.reason.as_deref().unwrap_or("");
        assert!(
            reason.contains("timed out") && reason.contains("raise `--timeout`"),
            "{reason}"
        );
        assert!(!reason.contains("unmodified"), "{reason}");
    }
}

/// The human table marks a verdict answered from the cache.
#[test]
fn cached_verdicts_are_marked_in_the_human_table() {
    let c = Crate::new("acc-scalar");
    let table = |extra: &[&str]| {
        let mut args = vec!["check", "-q", "--timeout", "60"];
        args.extend_from_slice(extra);
        let out = c.run(&args, &[]);
        assert_eq!(out.status.code(), Some(10));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let fresh = table(&["--no-cache"]);
    assert!(!fresh.contains("cached"), "{fresh}");
    let again = table(&[]);
    let row = again
        .lines()
        .find(|l| l.contains("UNSAFE") && l.starts_with("acc_scalar"))
        .unwrap_or_else(|| panic!("no row in {again}"));
    assert!(row.ends_with(" s, cached"), "{row}");
}

/// `--target-dir DIR` (as cargo's): the run's builds, harnesses, cache and
/// last results go to DIR, not to cargo's target directory, and the
/// commands that read the last results (`explain`, `report`) find them there.
#[test]
fn target_dir_holds_the_runs_files() {
    let c = Crate::new("acc-scalar");
    let d = tempfile::tempdir().unwrap();
    // Relative to the current directory, as cargo reads it.
    let out = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "portcheck",
            "check",
            "-q",
            "--timeout",
            "60",
            "--target-dir",
            "elsewhere",
        ])
        .arg("--manifest-path")
        .arg(c.path("Cargo.toml"))
        .env("CARGO_TARGET_DIR", c.path("target"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(10), "{}", terminal(&out));
    let dir = d.path().join("elsewhere");
    let last = dir.join("portcheck/last-results.json");
    assert!(
        last.is_file(),
        "no last results in --target-dir: {}",
        terminal(&out)
    );
    assert!(dir.join("portcheck/cache").is_dir());
    assert!(
        !c.path("target/portcheck").exists(),
        "portcheck wrote into cargo's target directory"
    );
    let r =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&last).unwrap()).unwrap();
    let out = c.run(
        &[
            "explain",
            "--target-dir",
            dir.to_str().unwrap(),
            &r.jobs[0].id(),
        ],
        &[],
    );
    assert_eq!(out.status.code(), Some(10), "{}", terminal(&out));
    // Without it, the last results are looked for in cargo's target directory.
    let out = c.run(&["explain", &r.jobs[0].id()], &[]);
    assert_eq!(out.status.code(), Some(1), "{}", terminal(&out));
}

/// Hints name what a user of an installed `cargo-portcheck` has: the pages
/// built into the binary (`cargo portcheck docs TOPIC`), never a path of
/// portcheck's source tree (`docs/...`, `DESIGN.md`, `.ci/`, `tests/`,
/// `examples/`). Every page a hint names prints.
#[test]
fn hints_name_built_in_docs_not_source_paths() {
    fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                rs_files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rs_files(&root.join("src"), &mut files);
    rs_files(&root.join("crates/portcheck-build/src"), &mut files);
    let mut topics = std::collections::BTreeSet::new();
    let mut bad = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        // The library code, not its unit tests.
        let code = text.split("#[cfg(test)]").next().unwrap();
        for (i, line) in code.lines().enumerate() {
            let t = line.trim_start();
            if t.starts_with("//")
                || t.contains("include_str!")
                || !t.contains('"') && !t.ends_with('\\')
            {
                continue;
            }
            for needle in ["docs/", "DESIGN.md", ".ci/", "tests/", "examples/"] {
                if t.contains(needle) {
                    bad.push(format!("{}:{}: {t}", f.display(), i + 1));
                }
            }
            for (j, _) in t.match_indices("cargo portcheck docs ") {
                let topic: String = t[j + 21..]
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '-')
                    .collect();
                topics.insert(topic);
            }
        }
    }
    assert!(
        bad.is_empty(),
        "hints with paths of the source tree:\n{}",
        bad.join("\n")
    );
    assert!(topics.contains("metadata"), "{topics:?}");
    for topic in topics {
        let out = Command::new(BIN)
            .args(["portcheck", "docs", &topic])
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "docs {topic}: {}",
            terminal(&out)
        );
        assert!(
            String::from_utf8_lossy(&out.stdout).starts_with("# "),
            "docs {topic}"
        );
    }
}
