//! The binary on bad input: every case exits 1 (2 for usage) with one
//! paragraph that names the file or field and says what to do.

use std::process::Command;

use crate::common;
use common::*;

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
    assert_error(&out, &["cbmc", "cargo portcheck setup"]);
}

#[test]

fn too_old_cbmc() {
    let c = Crate::new("acc-scalar");
    let fake = c.path("old-cbmc");
    std::fs::write(&fake, "#!/bin/sh\necho 5.10.0\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = c.run(&["check"], &[("PORTCHECK_CBMC", fake.to_str().unwrap())]);
    assert_error(&out, &["5.10.0", "cargo portcheck setup"]);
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
    // Run directly (not through cargo) the first argument is not stripped.
    let out = Command::new(BIN)
        .args(["check", "--format", "xml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(BIN).args(["--version"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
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
        text.contains("cbmc:") && text.contains("cargo portcheck setup"),
        "{text}"
    );
    assert!(text.contains("libclang: ok"), "{text}");
    assert!(text.contains("cc:       ok"), "{text}");
}

#[test]
fn workspace_members_with_a_table_are_selected() {
    let ws = workspace();
    let (code, out, err) = list(ws.path(), &[]);
    assert_eq!(code, Some(0), "{err}");
    // ctrl-a: 1 VHC x 1 class x 1 combination; ctrl-b: 1 VHC x 2 classes x 2 values of v_d.
    assert_eq!(
        out.lines().filter(|l| l.starts_with("ctrl_a/")).count(),
        1,
        "{out}"
    );
    assert_eq!(
        out.lines().filter(|l| l.starts_with("ctrl_b/")).count(),
        4,
        "{out}"
    );
    assert!(
        out.contains("ctrl_b vhc1 pedestrian [v_d=27.8 m/s (100.0 km/h) t_hd="),
        "{out}"
    );
    // 100 km/h is 27.777777777777779 m/s: the ids carry 6 significant digits.
    assert!(
        out.contains("/v_d=27.7778/") && !out.contains("27.77777"),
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

#[test]
fn header_without_include_guards_is_accepted() {
    let c = Crate::new("acc-struct");
    c.edit("c/acc.h", "#ifndef ACC_H\n#define ACC_H\n", "");
    c.edit("c/acc.h", "#endif\n", "");
    let out = c.run(&["check", "--list"], &[]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 4);
}

#[test]
fn rcis_that_does_not_converge_writes_nothing() {
    let c = Crate::new("acc-scalar");
    std::fs::remove_file(c.path("vhc/vhc1.car.safeset.json")).unwrap();
    let out = Command::new(BIN)
        .args(["portcheck", "rcis", "--max-iterations", "1", "-q"])
        .arg(c.path("vhc/vhc1.toml"))
        .output()
        .unwrap();
    assert_error(&out, &["vhc1", "did not converge", "not written"]);
    assert!(!c.path("vhc/vhc1.car.safeset.json").exists());
}

#[test]
fn rcis_verify_rejects_a_set_of_another_vhc_version() {
    let c = Crate::new("acc-scalar");
    c.write_safe_sets(Some("sha256:0000"));
    let set = c.path("vhc/vhc1.car.safeset.json");
    let out = Command::new(BIN)
        .args(["portcheck", "rcis", "--verify"])
        .arg(&set)
        .output()
        .unwrap();
    assert_error(&out, &["source_hash", "cargo portcheck rcis"]);
}
