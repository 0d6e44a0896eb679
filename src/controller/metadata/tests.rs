//! Unit tests of `metadata`.

use super::*;

fn manifest(dir: &Path, table: &str) -> PathBuf {
    std::fs::create_dir_all(dir.join("c")).unwrap();
    std::fs::write(dir.join("c/acc.h"), "double acc_step(double v);\n").unwrap();
    std::fs::write(dir.join("c/acc.c"), "").unwrap();
    std::fs::write(dir.join("vhc1.toml"), "").unwrap();
    let m = dir.join("Cargo.toml");
    std::fs::write(
        &m,
        format!("[package]\nname = \"acc-demo\"\nversion = \"0.1.0\"\n\n{table}"),
    )
    .unwrap();
    m
}

const TABLE: &str = r#"[package.metadata.portcheck]
entry = "acc_step"
header = "c/acc.h"
sources = ["c/acc.c"]
include-dirs = ["c"]
defines = { ACC_FAST = "1", DEBUG = true }
vhc = ["vhc1.toml"]
classes = ["car", "pedestrian"]
timeout-s = 300
[package.metadata.portcheck.roles]
v = "v_ego"
v_T = "in.v_lead"
h = "gap"
v_d = "v_set"
t_hd = "t_gap"
command = "out.accel"
a_1 = "prev"
[package.metadata.portcheck.params]
v_d_kmh = [130.0, 100.0]
t_hd_s = [1.8]
[package.metadata.portcheck.network]
onnx = "net.onnx"
"#;

#[test]
fn reads_the_documented_table() {
    let d = tempfile::tempdir().unwrap();
    let m = manifest(d.path(), TABLE);
    let c = read("acc-demo", &m).unwrap();
    assert_eq!(c.name, "acc_demo");
    assert_eq!(c.entry, "acc_step");
    assert_eq!(c.classes, vec![ObjectClass::Car, ObjectClass::Pedestrian]);
    assert_eq!(
        c.defines,
        vec![
            ("ACC_FAST".into(), Some("1".into())),
            ("DEBUG".into(), None)
        ]
    );
    assert_eq!(
        c.role(&Role::State(1)).unwrap().target,
        Target::Field("in".into(), "v_lead".into())
    );
    assert_eq!(c.reads_previous(), 1);
    assert!((c.params["v_d"][0] - 130.0 / 3.6).abs() < 1e-12);
    let combos = c.combinations(ObjectClass::Car);
    assert_eq!(combos.len(), 2);
    assert_eq!(combos[1].t_hd, 1.8);
    assert_eq!(c.network.unwrap()["onnx"], "net.onnx");
}

#[test]
fn errors_name_line_and_fix() {
    let d = tempfile::tempdir().unwrap();
    let m = manifest(d.path(), &TABLE.replace("timeout-s", "timeout"));
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(
        e.contains("Cargo.toml:13") && e.contains("unknown field `timeout`"),
        "{e}"
    );
    let m = manifest(d.path(), &TABLE.replace("\"in.v_lead\"", "\"in.v lead\""));
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(
        e.contains("roles.v_T") && e.contains("C identifiers"),
        "{e}"
    );
    let m = manifest(d.path(), "");
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(e.contains("no [package.metadata.portcheck] table"), "{e}");
    let m = manifest(d.path(), &TABLE.replace("t_hd_s = [1.8]\n", ""));
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(e.contains("t_hd_s = [1.8]"), "{e}");
}

proptest::proptest! {
    // Whatever is written in the role and entry fields, the table is either
    // rejected or every name that reaches generated C is an identifier.
    #[test]
    fn names_reaching_c_are_identifiers(entry in "\\PC{0,12}", role in "\\PC{0,16}", key in "[a-zA-Z_.]{1,8}") {
        let d = tempfile::tempdir().unwrap();
        let table = TABLE
            .replace("entry = \"acc_step\"", &format!("entry = {}", toml::Value::String(entry)))
            .replace("h = \"gap\"", &format!("h = {}", toml::Value::String(role.clone())))
            .replace("a_1 = \"prev\"", &format!("{} = \"prev\"", toml::Value::String(key)));
        let m = manifest(d.path(), &table);
        if let Ok(c) = read("acc-demo", &m) {
            proptest::prop_assert!(is_identifier(&c.entry));
            for r in &c.roles {
                match &r.target {
                    Target::Return => {}
                    Target::Arg(a) => proptest::prop_assert!(is_identifier(a)),
                    Target::Field(a, f) => proptest::prop_assert!(is_identifier(a) && is_identifier(f)),
                }
            }
        }
    }
}

const RUST_TABLE: &str = r#"[package.metadata.portcheck]
vhc = ["vhc1.toml"]
[package.metadata.portcheck.rust]
function = "acc_demo::control"
[package.metadata.portcheck.params]
v_d_kmh = [130.0]
t_hd_s = [1.8]
"#;

#[test]
fn reads_a_rust_entry_point() {
    let d = tempfile::tempdir().unwrap();
    let c = read("acc-demo", &manifest(d.path(), RUST_TABLE)).unwrap();
    let r = c.rust.as_ref().unwrap();
    assert_eq!(
        (r.function.as_str(), r.generic, r.line),
        ("acc_demo::control", true, 8)
    );
    assert_eq!(c.entry, "acc_demo::control");
    assert!(c.roles.is_empty() && c.sources.is_empty());
    let m = manifest(
        d.path(),
        &RUST_TABLE.replace(
            "function = \"acc_demo::control\"",
            "function = \"acc_demo::control\"\ngeneric = false",
        ),
    );
    assert!(!read("acc-demo", &m).unwrap().rust.unwrap().generic);
    assert_eq!(c.rust.as_ref().unwrap().previous, 0);
    let with = |p: &str| {
        manifest(
            d.path(),
            &RUST_TABLE.replace(
                "function = \"acc_demo::control\"",
                &format!("function = \"acc_demo::control\"\nprevious = {p}"),
            ),
        )
    };
    assert_eq!(
        read("acc-demo", &with("2")).unwrap().rust.unwrap().previous,
        2
    );
    for bad in ["-1", "10"] {
        let e = read("acc-demo", &with(bad)).unwrap_err().to_string();
        assert!(
            e.contains("Cargo.toml:9") && e.contains("rust.previous") && e.contains("prev: &[T]"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn rust_entry_errors_name_line_and_fix() {
    let d = tempfile::tempdir().unwrap();
    for (bad, needle) in [
        ("\"control\"", "\"acc_demo::function\""),
        (
            "\"other::control\"",
            "not a path to a function of this crate",
        ),
        ("\"acc_demo::fn\"", "Rust identifiers"),
        ("\"acc_demo::a b\"", "Rust identifiers"),
    ] {
        let m = manifest(d.path(), &RUST_TABLE.replace("\"acc_demo::control\"", bad));
        let e = read("acc-demo", &m).unwrap_err().to_string();
        assert!(
            e.contains("Cargo.toml:8") && e.contains(needle),
            "{bad}: {e}"
        );
    }
    let m = manifest(
        d.path(),
        &RUST_TABLE.replace("vhc = ", "entry = \"acc_step\"\nvhc = "),
    );
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(
        e.contains("field `entry` belongs to a C entry point"),
        "{e}"
    );
    let m = manifest(d.path(), &format!("{RUST_TABLE}gain = [0.5]\n"));
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(
        e.contains("parameter `gain`") && e.contains("Params"),
        "{e}"
    );
    let m = manifest(
        d.path(),
        &RUST_TABLE.replace(
            "[package.metadata.portcheck.rust]\nfunction = \"acc_demo::control\"\n",
            "",
        ),
    );
    let e = read("acc-demo", &m).unwrap_err().to_string();
    assert!(
        e.contains("missing field `entry`") && e.contains("portcheck.rust"),
        "{e}"
    );
}

#[test]
fn parameter_units() {
    assert_eq!(param_name("v_d_kmh").0, "v_d");
    assert_eq!(param_name("t_hd_s"), ("t_hd", 1.0));
    assert_eq!(param_name("v_d"), ("v_d", 1.0));
}
