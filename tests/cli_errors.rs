//! The binary on bad input: every case exits 1 (2 for usage) with one
//! paragraph that names the file or field and says what to do.

use portcheck::safeset::{self, Certificate, SafeSet, Stats};
use portcheck::vhc::{self, ObjectClass};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_cargo-portcheck");

/// A copy of a fixture crate in a temporary directory, with its safe sets.
struct Crate {
    dir: tempfile::TempDir,
}

impl Crate {
    fn new(name: &str) -> Crate {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(name);
        let dir = tempfile::tempdir().unwrap();
        copy(&src, dir.path());
        let c = Crate { dir };
        c.write_safe_sets(None);
        c
    }
    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
    fn edit(&self, rel: &str, from: &str, to: &str) {
        let p = self.path(rel);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains(from), "{rel} does not contain {from:?}");
        std::fs::write(&p, text.replace(from, to)).unwrap();
    }
    /// Box-shaped sets over the ODD, consistent with the VHC file (a test
    /// stand-in: only the front end reads them here, nothing is checked against them).
    fn write_safe_sets(&self, source_hash: Option<&str>) {
        let file = vhc::load(&self.path("vhc/vhc1.toml")).unwrap();
        for class in ObjectClass::ALL {
            let v = file.class(class).unwrap();
            let n = 3 + v.k;
            let (lo, hi) = ([v.v_min, v.v_t_min, v.h_min], [v.v_max, v.v_t_max, v.h_max]);
            let mut a = Vec::new();
            let mut b = Vec::new();
            for i in 0..n {
                let (l, h) = if i < 3 {
                    (lo[i], hi[i])
                } else {
                    (v.a_min, v.a_max)
                };
                let mut row = vec![0.0; n];
                row[i] = 1.0;
                a.push(row.clone());
                b.push(h);
                row[i] = -1.0;
                a.push(row);
                b.push(-l);
            }
            let set = SafeSet {
                schema: safeset::SCHEMA.into(),
                vhc: v.name.clone(),
                class,
                lead_model: v.lead_model,
                state: v.state_names(),
                certificate: Certificate {
                    checked: true,
                    margin: 0.0,
                    worst_slack: 0.0,
                    method: "test fixture".into(),
                    set_hash: safeset::set_hash(&a, &b),
                },
                a,
                b,
                params: v
                    .params()
                    .into_iter()
                    .map(|(k, x)| (k.to_string(), x))
                    .collect(),
                source_hash: source_hash
                    .map(str::to_string)
                    .unwrap_or_else(|| v.source_hash()),
                stats: Stats {
                    iterations: 0,
                    seconds: 0.0,
                    inequalities: 2 * n,
                },
            };
            set.write(&self.path(&format!("vhc/{}", safeset::file_name(&v.name, class))))
                .unwrap();
        }
    }
    fn run(&self, args: &[&str], env: &[(&str, &str)]) -> Output {
        let mut cmd = Command::new(BIN);
        cmd.arg("portcheck")
            .args(args)
            .arg("--manifest-path")
            .arg(self.path("Cargo.toml"));
        cmd.env("CARGO_TARGET_DIR", self.path("target"));
        for (k, v) in env {
            cmd.env(k, v);
        }
        cmd.output().unwrap()
    }
}

fn copy(from: &Path, to: &Path) {
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            if e.file_name() == "target" {
                continue;
            }
            std::fs::create_dir_all(&t).unwrap();
            copy(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

/// Exit code 1 and a single-paragraph error containing every `needle`.
fn assert_error(out: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(1),
        "stderr: {err}\nstdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no `error:` line in {err}"));
    assert!(!line.contains("\n\n"));
    for n in needles {
        assert!(line.contains(n), "error does not mention {n:?}: {line}");
    }
    line.to_string()
}

#[test]
fn missing_metadata_table() {
    let c = Crate::new("acc-scalar");
    let text = std::fs::read_to_string(c.path("Cargo.toml")).unwrap();
    let cut = text.find("[package.metadata.portcheck]").unwrap();
    std::fs::write(c.path("Cargo.toml"), &text[..cut]).unwrap();
    assert_error(
        &c.run(&["check"], &[]),
        &[
            "Cargo.toml",
            "no [package.metadata.portcheck] table",
            "add one",
        ],
    );
}

#[test]
fn unknown_field_names_line() {
    let c = Crate::new("acc-scalar");
    c.edit("Cargo.toml", "timeout-s = 60", "timeout = 60");
    assert_error(
        &c.run(&[], &[]),
        &["Cargo.toml:19", "unknown field `timeout`"],
    );
}

#[test]
fn function_not_in_header() {
    let c = Crate::new("acc-scalar");
    c.edit("Cargo.toml", "entry = \"acc_step\"", "entry = \"acc_stop\"");
    assert_error(
        &c.run(&["check"], &[]),
        &[
            "`acc_stop` is not declared in header",
            "acc.h",
            "fix `entry`",
        ],
    );
}

#[test]
fn role_mapped_to_a_missing_argument() {
    let c = Crate::new("acc-scalar");
    c.edit("Cargo.toml", "h = \"gap\"", "h = \"distance\"");
    assert_error(
        &c.run(&["check"], &[]),
        &[
            "Cargo.toml:24",
            "role `h`",
            "no argument `distance`",
            "v_ego, v_lead, gap, v_set, t_gap",
            "fix [package.metadata.portcheck.roles]",
        ],
    );
}

#[test]
fn role_mapped_to_a_missing_field() {
    let c = Crate::new("acc-struct");
    c.edit("Cargo.toml", "h = \"in.gap\"", "h = \"in.distance\"");
    assert_error(
        &c.run(&["check"], &[]),
        &[
            "role `h`",
            "`acc_in_t` has no field `distance`",
            "v, v_lead, gap, cls",
        ],
    );
}

#[test]
fn role_of_a_non_floating_type() {
    let c = Crate::new("acc-scalar");
    c.edit("c/acc.h", "double gap,", "int gap,");
    c.edit("c/acc.c", "double gap,", "int gap,");
    assert_error(
        &c.run(&["check"], &[]),
        &["role `h`", "type `int`", "not a floating type"],
    );
}

#[test]
fn float_in_header_double_in_source() {
    let c = Crate::new("acc-scalar");
    c.edit("c/acc.h", "double v_ego,", "float v_ego,");
    // The source does not include its header: only the forced include catches it.
    c.edit("c/acc.c", "#include \"acc.h\"", "");
    assert_error(
        &c.run(&["check"], &[]),
        &["acc.c does not compile against header", "float vs double"],
    );
}

#[test]
fn command_that_is_not_writable() {
    let c = Crate::new("acc-struct");
    c.edit(
        "Cargo.toml",
        "command = \"out.accel\"",
        "command = \"in.v\"",
    );
    assert_error(
        &c.run(&["check"], &[]),
        &["role `command`", "cannot write", "non-const pointer"],
    );
}

#[test]
fn names_that_are_not_identifiers() {
    let c = Crate::new("acc-scalar");
    c.edit(
        "Cargo.toml",
        "v = \"v_ego\"",
        "v = \"v_ego); system(\\\"x\\\"\"",
    );
    assert_error(&c.run(&["check"], &[]), &["roles.v", "C identifiers"]);
}

#[test]
fn safe_set_of_another_vhc_version() {
    let c = Crate::new("acc-scalar");
    c.write_safe_sets(Some("sha256:0000"));
    assert_error(
        &c.run(&["check"], &[]),
        &[
            "vhc1.car.safeset.json",
            "source_hash",
            "cargo portcheck rcis",
        ],
    );
}

#[test]
fn missing_safe_set() {
    let c = Crate::new("acc-scalar");
    std::fs::remove_file(c.path("vhc/vhc1.car.safeset.json")).unwrap();
    assert_error(
        &c.run(&["check"], &[]),
        &["no safe set for (vhc1, car)", "cargo portcheck rcis"],
    );
}

#[test]
fn missing_cbmc() {
    let c = Crate::new("acc-scalar");
    let out = c.run(&["check"], &[("PORTCHECK_CBMC", "/nonexistent/cbmc")]);
    assert_error(&out, &["cbmc", "install-cbmc.sh"]);
}

#[test]
fn too_old_cbmc() {
    let c = Crate::new("acc-scalar");
    let fake = c.path("old-cbmc");
    std::fs::write(&fake, "#!/bin/sh\necho 5.10.0\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = c.run(&["check"], &[("PORTCHECK_CBMC", fake.to_str().unwrap())]);
    assert_error(&out, &["5.10.0", "install-cbmc.sh"]);
}

#[test]
fn usage_errors_exit_2() {
    let c = Crate::new("acc-scalar");
    for args in [
        &["--format", "xml"][..],
        &["check", "--jobs", "0"],
        &["frobnicate"],
        &["check", "--timeout", "-3"],
    ] {
        let out = c.run(args, &[]);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = Command::new(BIN)
        .args(["portcheck", "--help"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("doctor"));
}

#[test]
fn doctor_reports_the_tools() {
    let out = Command::new(BIN)
        .args(["portcheck", "doctor"])
        .env("PORTCHECK_CBMC", "/nonexistent/cbmc")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("cbmc:") && text.contains("install-cbmc.sh"),
        "{text}"
    );
    assert!(text.contains("libclang: ok"), "{text}");
    assert!(text.contains("cc:       ok"), "{text}");
}

/// A virtual workspace with two controller members and one plain crate.
fn workspace() -> tempfile::TempDir {
    let root = tempfile::tempdir().unwrap();
    for (member, fixture) in [("ctrl-a", "acc-scalar"), ("ctrl-b", "acc-struct")] {
        let c = Crate::new(fixture);
        let dst = root.path().join(member);
        std::fs::create_dir_all(&dst).unwrap();
        copy(c.dir.path(), &dst);
        let m = dst.join("Cargo.toml");
        let text = std::fs::read_to_string(&m).unwrap();
        std::fs::write(
            &m,
            text.replace("[workspace]\n", "").replace(
                &format!("name = \"{fixture}\""),
                &format!("name = \"{member}\""),
            ),
        )
        .unwrap();
    }
    let plain = root.path().join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    std::fs::write(plain.join("Cargo.toml"), "[package]\nname = \"plain\"\nversion = \"0.1.0\"\nedition = \"2021\"\n[lib]\npath = \"lib.rs\"\n").unwrap();
    std::fs::write(plain.join("lib.rs"), "").unwrap();
    std::fs::write(
        root.path().join("Cargo.toml"),
        "[workspace]\nmembers = [\"ctrl-a\", \"ctrl-b\", \"plain\"]\nresolver = \"2\"\n",
    )
    .unwrap();
    root
}

fn list(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(BIN)
        .arg("portcheck")
        .arg("check")
        .arg("--list")
        .args(args)
        .arg("--manifest-path")
        .arg(dir.join("Cargo.toml"))
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn workspace_members_with_a_table_are_selected() {
    let ws = workspace();
    let (code, out, err) = list(ws.path(), &[]);
    assert_eq!(code, Some(0), "{err}");
    // ctrl-a: 1 VHC x 1 class x 1 combination; ctrl-b: 1 VHC x 2 classes x 2 values of v_d.
    assert_eq!(
        out.lines().filter(|l| l.starts_with("ctrl_a ")).count(),
        1,
        "{out}"
    );
    assert_eq!(
        out.lines().filter(|l| l.starts_with("ctrl_b ")).count(),
        4,
        "{out}"
    );
    assert!(
        out.contains("ctrl_b vhc1 pedestrian [v_d=27.7778 m/s"),
        "{out}"
    );
    let (code, out, _) = list(ws.path(), &["-p", "ctrl-b", "--class", "car"]);
    assert_eq!(code, Some(0));
    assert_eq!(out.lines().count(), 2, "{out}");
    let (code, _, err) = list(ws.path(), &["-p", "plain"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("package `plain` has no [package.metadata.portcheck] table"),
        "{err}"
    );
    let (code, _, err) = list(ws.path(), &["-p", "nope"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("`nope` is not a member") && err.contains("ctrl-a"),
        "{err}"
    );
    // From inside a member, `cargo portcheck` checks that member only.
    let (code, out, _) = list(&ws.path().join("ctrl-a"), &[]);
    assert_eq!(code, Some(0));
    assert_eq!(out.lines().count(), 1, "{out}");
}
