//! The generated adapter compiles with the controller and returns exactly the
//! command the controller computes, for scalar arguments with a returned
//! command, and for a float struct in / double struct out through pointers.

use portcheck::config::vhc::ObjectClass;
use portcheck::controller::adapter;
use portcheck::controller::metadata;
use portcheck::controller::prototype;
use portcheck::controller::Params;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Compile adapter + controller + a driver that prints `portcheck_command(z)`
/// as a hex float for each z given on the command line.
fn build(unit: &portcheck::controller::CUnit, dir: &Path) -> PathBuf {
    let adapter = dir.join("adapter.c");
    std::fs::write(&adapter, &unit.adapter).unwrap();
    let main = dir.join("main.c");
    std::fs::write(
        &main,
        "#include <stdio.h>\n#include <stdlib.h>\ndouble portcheck_command(const double *z);\n\
         int main(int argc, char **argv) { double z[8] = {0}; for (int i = 1; i < argc && i <= 8; i++) z[i-1] = strtod(argv[i], 0);\n\
         printf(\"%a\\n\", portcheck_command(z)); return 0; }\n",
    )
    .unwrap();
    let exe = dir.join("driver");
    let mut cmd = Command::new(adapter::c_compiler());
    cmd.args(["-std=c11", "-Wall", "-Werror", "-O0", "-o"])
        .arg(&exe)
        .arg(&adapter)
        .arg(&main);
    cmd.args(&unit.sources);
    for d in &unit.include_dirs {
        cmd.arg(format!("-I{}", d.display()));
    }
    for (n, v) in &unit.defines {
        cmd.arg(match v {
            Some(v) => format!("-D{n}={v}"),
            None => format!("-D{n}"),
        });
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "adapter does not compile:\n{}\n{}",
        String::from_utf8_lossy(&out.stderr),
        unit.adapter
    );
    exe
}

fn call(exe: &Path, z: &[f64]) -> f64 {
    let out = Command::new(exe)
        .args(z.iter().map(|x| format!("{x:e}")))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    parse_hex(text.trim())
}

/// Parse C's `%a` output (normal numbers and zero).
fn parse_hex(s: &str) -> f64 {
    let (neg, s) = s.strip_prefix('-').map(|r| (true, r)).unwrap_or((false, s));
    let s = s.strip_prefix("0x").unwrap();
    let (mant, exp) = s.split_once('p').unwrap();
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    let mut m = u64::from_str_radix(int, 16).unwrap() as f64;
    let mut scale = 1.0 / 16.0;
    for c in frac.chars() {
        m += c.to_digit(16).unwrap() as f64 * scale;
        scale /= 16.0;
    }
    let x = m * 2f64.powi(exp.parse::<i32>().unwrap());
    if neg {
        -x
    } else {
        x
    }
}

fn params(v_d: f64, t_hd: f64, class: ObjectClass) -> Params {
    Params {
        v_d,
        t_hd,
        class,
        extra: BTreeMap::new(),
    }
}

#[test]
fn scalar_arguments_and_returned_command() {
    let c = metadata::read("acc-scalar", &fixture("acc-scalar/Cargo.toml")).unwrap();
    let b = prototype::load(&c).unwrap();
    let p = params(130.0 / 3.6, 1.8, ObjectClass::Car);
    let unit = adapter::generate(&c, &b, &p, 1, "vhc1").unwrap();
    assert!(
        unit.adapter
            .contains("double portcheck_command(const double *z)"),
        "{}",
        unit.adapter
    );
    assert!(
        unit.adapter.contains(&adapter::hex_float(130.0 / 3.6)),
        "parameters are exact hex literals"
    );
    assert!(!unit.reads_previous);
    let dir = tempfile::tempdir().unwrap();
    let exe = build(&unit, dir.path());
    let expect = |v: f64, vt: f64, h: f64| {
        let a_gap = 0.25 * (h - 5.0 - 1.8 * v) + 0.5 * (vt - v);
        let a_speed = 0.5 * (130.0 / 3.6 - v);
        if a_gap < a_speed {
            a_gap
        } else {
            a_speed
        }
    };
    for z in [
        [20.0, 25.0, 60.0, 0.0],
        [35.0, 1.0, 5.5, 1.0],
        [0.3, 0.7, 219.9, -4.0],
    ] {
        assert_eq!(
            call(&exe, &z).to_bits(),
            expect(z[0], z[1], z[2]).to_bits(),
            "z = {z:?}"
        );
    }
}

#[test]
fn float_struct_in_pointer_out_class_and_previous_command() {
    let c = metadata::read("acc-struct", &fixture("acc-struct/Cargo.toml")).unwrap();
    let b = prototype::load(&c).unwrap();
    assert_eq!(b.zeroed, vec!["out.status".to_string()]);
    let dir = tempfile::tempdir().unwrap();
    for (class, code) in [(ObjectClass::Car, 3.0), (ObjectClass::Pedestrian, 7.0)] {
        let v_d = 100.0 / 3.6;
        let unit = adapter::generate(&c, &b, &params(v_d, 1.8, class), 1, "vhc1").unwrap();
        assert!(unit.reads_previous);
        let sub = dir.path().join(class.as_str());
        std::fs::create_dir_all(&sub).unwrap();
        let exe = build(&unit, &sub);
        // The controller computes in float: the adapter converts z and v_d to float first.
        let expect = |z: [f64; 4]| {
            let (v, vt, h) = (z[0] as f32, z[1] as f32, z[2] as f32);
            let a = (h - 2.0 * v) * 0.125 + (v_d as f32 - vt) * 0.0625;
            a as f64 + 0.5 * z[3] + code
        };
        for z in [[20.1, 25.3, 60.7, 0.1], [0.1, 36.0, 5.000001, -3.3]] {
            let got = call(&exe, &z);
            assert_eq!(
                got.to_bits(),
                expect(z).to_bits(),
                "z = {z:?}: {got} vs {}",
                expect(z)
            );
        }
    }
}

#[test]
fn delay_shorter_than_the_previous_commands_read_is_an_error() {
    let c = metadata::read("acc-struct", &fixture("acc-struct/Cargo.toml")).unwrap();
    let b = prototype::load(&c).unwrap();
    let e = adapter::generate(&c, &b, &params(30.0, 1.8, ObjectClass::Car), 0, "vhc0")
        .unwrap_err()
        .to_string();
    assert!(e.contains("a_1") && e.contains("delay of 0"), "{e}");
}
