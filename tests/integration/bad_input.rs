//! Bad input, systematically: fuzzed parsers (VHC files, safe-set files,
//! the metadata table, CBMC's JSON output), tampered safe-set files, and
//! hostile names. Nothing panics; every rejection names the file (and line
//! or field) and exits 1 before any verdict; nothing is checked against a
//! set that is not certified. Rows go to docs/failure-modes.md.

use crate::common;
use crate::engine;

use common::failure_modes::observe;
use common::*;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::safeset::{self, SafeSet};
use proptest::prelude::*;
use std::path::Path;

/// Cases per fuzz test; `PORTCHECK_FUZZ_CASES=N` for a longer hunt (the rows
/// of docs/failure-modes.md name the default).
const CASES: u32 = 200;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PORTCHECK_FUZZ_CASES")
            .ok()
            .and_then(|n| n.parse().ok())
            .unwrap_or(CASES),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// One edit of a text: cut it, overwrite a span with printable junk, or
/// replace a number with an extreme one.
#[derive(Debug, Clone)]
enum Edit {
    Truncate(usize),
    Splice(usize, usize, String),
    Number(usize, String),
}

fn edit() -> impl Strategy<Value = Edit> {
    let extreme = prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("1e-320".to_string()),
        Just("99999999999999999999".to_string()),
        Just("-1".to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<i64>().prop_map(|x| x.to_string()),
    ];
    prop_oneof![
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), 0usize..12, "[ -~\\n\u{e9}\u{1F600}]{0,12}")
            .prop_map(|(a, n, s)| Edit::Splice(a, n, s)),
        (any::<usize>(), extreme).prop_map(|(a, s)| Edit::Number(a, s)),
    ]
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut t = text.to_string();
    for e in edits {
        match e {
            Edit::Truncate(i) => {
                let i = floor_boundary(&t, i % (t.len() + 1));
                t.truncate(i);
            }
            Edit::Splice(at, n, s) => {
                let a = floor_boundary(&t, at % (t.len() + 1));
                let b = floor_boundary(&t, (a + n).min(t.len()));
                t.replace_range(a..b.max(a), s);
            }
            Edit::Number(at, s) => {
                // The k-th number-like token of the text.
                let spans: Vec<(usize, usize)> = t
                    .char_indices()
                    .filter(|(_, c)| c.is_ascii_digit())
                    .map(|(i, _)| i)
                    .fold(Vec::<(usize, usize)>::new(), |mut v, i| {
                        match v.last_mut() {
                            Some(l) if l.1 == i => l.1 = i + 1,
                            _ => v.push((i, i + 1)),
                        }
                        v
                    });
                if !spans.is_empty() {
                    let (a, b) = spans[at % spans.len()];
                    t.replace_range(a..b, s);
                }
            }
        }
    }
    t
}

fn repo(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// `path:line: message` with a message, or `path: message`.
fn names_the_file(e: &str, path: &Path) -> bool {
    e.starts_with(&path.display().to_string()) && e.len() > path.display().to_string().len() + 3
}

#[test]
fn fuzz_vhc_files() {
    let dir = tempfile::tempdir().unwrap();
    let (vhc_text, odd_text) = (repo("vhc/vhc1.toml"), repo("vhc/odd.toml"));
    let (vp, op) = (dir.path().join("v.toml"), dir.path().join("odd.toml"));
    let rejected = std::cell::Cell::new(0usize);
    proptest!(config(), |(ev in proptest::collection::vec(edit(), 1..4),
                          eo in proptest::collection::vec(edit(), 0..3))| {
        std::fs::write(&vp, apply(&vhc_text, &ev)).unwrap();
        std::fs::write(&op, apply(&odd_text, &eo)).unwrap();
        match vhc::load(&vp) {
            Ok(f) => {
                prop_assert!(vhc::is_identifier(&f.name));
                for v in f.classes.values() {
                    // Accepted values are usable: finite, ordered, and a model builds.
                    prop_assert!(v.t_s > 0.0 && v.a_min < v.a_max && v.v_min < v.v_max);
                    let m = portcheck::config::model::Model::new(v);
                    prop_assert_eq!(m.n, 3 + v.k);
                    let _ = v.source_hash();
                }
            }
            Err(e) => {
                rejected.set(rejected.get() + 1);
                let e = e.to_string();
                prop_assert!(names_the_file(&e, &vp) || names_the_file(&e, &op), "{}", e);
            }
        }
    });
    assert!(
        rejected.get() > config().cases as usize / 4,
        "{}",
        rejected.get()
    );
    observe(
        "fuzz.vhc",
        &format!(
            "{CASES} random edits of vhc/vhc1.toml and odd.toml (cuts, junk, extreme numbers)"
        ),
        "no panic; rejections name file and line",
        None,
    );
}

#[test]
fn fuzz_safe_set_files() {
    let path = Path::new("vhc/vhc1.pedestrian.safeset.json");
    let text = repo("vhc/vhc1.pedestrian.safeset.json");
    let original = SafeSet::from_json(path, &text).unwrap();
    proptest!(config(), |(edits in proptest::collection::vec(edit(), 1..4))| {
        let t = apply(&text, &edits);
        match SafeSet::from_json(path, &t) {
            // Only an edit that leaves the certified inequalities as they were is accepted.
            Ok(s) => prop_assert!(s.a == original.a && s.b == original.b && s.certificate.checked),
            Err(e) => {
                let e = e.to_string();
                prop_assert!(names_the_file(&e, path), "{}", e);
            }
        }
    });
    observe(
        "fuzz.safeset",
        &format!("{CASES} random edits of vhc/vhc1.pedestrian.safeset.json"),
        "no panic; accepted only with the certified A, b; rejections name the file",
        None,
    );
}

#[test]
fn fuzz_metadata_table() {
    let c = Crate::bare("acc-struct");
    let manifest = c.path("Cargo.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    portcheck::controller::metadata::parse("acc-struct", &manifest, &text).unwrap();
    let table = text.find("[package.metadata.portcheck]").unwrap();
    let (head, tail) = text.split_at(table);
    proptest!(config(), |(edits in proptest::collection::vec(edit(), 1..4),
                          role in "a_[0-9]{1,4}|[a-z_]{1,6}",
                          target in "[ -~]{0,10}")| {
        // Edit the table only (the package section is cargo's business).
        let mut t = format!("{head}{}", apply(tail, &edits));
        if t.contains("[package.metadata.portcheck.roles]") {
            t = t.replace(
                "[package.metadata.portcheck.roles]\n",
                &format!("[package.metadata.portcheck.roles]\n{role} = {target:?}\n"),
            );
        }
        match portcheck::controller::metadata::parse("acc-struct", &manifest, &t) {
            Ok(ctl) => {
                prop_assert!(vhc::is_identifier(&ctl.entry));
                for (n, v) in &ctl.defines {
                    prop_assert!(vhc::is_identifier(n));
                    prop_assert!(v.as_deref().is_none_or(|v| !v.chars().any(char::is_control)));
                }
            }
            Err(e) => {
                let e = e.to_string();
                prop_assert!(names_the_file(&e, &manifest), "{}", e);
            }
        }
    });
    observe(
        "fuzz.metadata",
        &format!("{CASES} random edits of the [package.metadata.portcheck] table, random roles"),
        "no panic; accepted names are C identifiers; rejections name Cargo.toml and line",
        None,
    );
}

const CBMC_OK: &str = r#"[{"program":"CBMC 6.6.0"},
  {"messageText":"converting","messageType":"STATUS-MESSAGE"},
  {"result":[{"property":"h.assertion.1","description":"portcheck.upper","status":"SUCCESS"},
    {"property":"h.assertion.2","description":"portcheck.lower","status":"FAILURE","trace":[
      {"stepType":"assignment","lhs":"pc_z0","sourceLocation":{"function":"portcheck_harness"},
       "value":{"name":"float","width":64,"data":"0.1","binary":"0011111110111001100110011001100110011001100110011001100110011010"}}]}]},
  {"cProverStatus":"failure"}]"#;

/// What a proof needs to see: valid JSON, every property SUCCESS, status success.
fn really_all_success(text: &str) -> bool {
    let Ok(serde_json::Value::Array(items)) = serde_json::from_str::<serde_json::Value>(text)
    else {
        return false;
    };
    let mut props = 0;
    let mut ok = false;
    for i in &items {
        if let Some(r) = i.get("result").and_then(|r| r.as_array()) {
            for p in r {
                props += 1;
                if p.get("status").and_then(|s| s.as_str()) != Some("SUCCESS") {
                    return false;
                }
            }
        }
        if i.get("cProverStatus").and_then(|s| s.as_str()) == Some("success") {
            ok = true;
        }
    }
    ok && props > 0
}

#[test]
fn fuzz_cbmc_output() {
    let success = CBMC_OK
        .replace("\"FAILURE\"", "\"SUCCESS\"")
        .replace("\"failure\"", "\"success\"");
    proptest!(config(), |(edits in proptest::collection::vec(edit(), 1..4),
                          base in prop_oneof![Just(CBMC_OK), Just(success.as_str())],
                          code in prop_oneof![Just(Some(0)), Just(Some(10)), Just(Some(6)), Just(None)],
                          stderr in "[ -~]{0,30}")| {
        let out = apply(base, &edits);
        let r = portcheck::cbmc::parse_run(code, 9, out.as_bytes(), stderr.as_bytes());
        if r.proved() {
            prop_assert!(code == Some(0) && really_all_success(&out), "{}", out);
        } else {
            // Neither proved nor refuted: there is a reason for INCONCLUSIVE.
            prop_assert!(!r.failures().is_empty() || r.problem().is_some_and(|p| !p.is_empty()));
        }
        for p in r.failures() {
            let _ = p.last_double("portcheck_harness", "pc_z0");
        }
    });
    observe(
        "fuzz.cbmc-json",
        &format!("{CASES} random edits of CBMC's JSON output with exit 0/10/6/signal"),
        "no panic; proved only for valid all-SUCCESS output with exit 0, else a reason",
        None,
    );
}

// ---- tampered safe-set files, through the binary --------------------------

fn hand_crate() -> Crate {
    let c = Crate::bare("acc-hand");
    let file = vhc::load(&c.path("vhc/hand.toml")).unwrap();
    let v = file.class(ObjectClass::Car).unwrap();
    engine::set(v).write(&c.path(SET)).unwrap();
    c
}

const SET: &str = "vhc/hand.car.safeset.json";

fn tampered(id: &str, what: &str, change: impl Fn(&mut serde_json::Value), needles: &[&str]) {
    let c = hand_crate();
    let p = c.path(SET);
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    change(&mut j);
    std::fs::write(&p, serde_json::to_string_pretty(&j).unwrap()).unwrap();
    // A CBMC that would prove anything: the set must be rejected before it is reached.
    let out = c.run(
        &["check", "-q"],
        &[("PORTCHECK_CBMC", "/nonexistent/never-reached")],
    );
    let mut n = vec!["hand.car.safeset.json"];
    n.extend_from_slice(needles);
    // Checked before CBMC is looked for: the error is about the set.
    let line = assert_error(&out, &n);
    assert!(!line.contains("never-reached"), "{line}");
    observe(
        id,
        what,
        &format!("error: \"{}\"", needles.join("\", \"")),
        out.status.code(),
    );
}

#[test]
fn edited_inequality_is_rejected() {
    tampered(
        "safeset.edited-row",
        "safe-set file: one entry of b edited (hash not updated)",
        |j| j["b"][0] = serde_json::json!(5.0),
        &["do not match the certified set_hash"],
    );
}

#[test]
fn edited_set_with_recomputed_hash_fails_its_certificate() {
    // A set reaching beyond the ODD is never certified; one with |e| <= 40
    // holds states from which no command in [-8, 8] keeps |e+| <= 40 and
    // h+ >= h_min (closing at 40 m/s). Both pass the hash, fail the certificate.
    tampered(
        "safeset.rehashed-outside-odd",
        "safe-set file: v_T <= 10.25 edited to v_T <= 40 (beyond the ODD), set_hash recomputed",
        |j| {
            j["b"][2] = serde_json::json!(40.0);
            rehash(j)
        },
        &["not a safe set", "certificate failed"],
    );
    tampered(
        "safeset.rehashed-not-invariant",
        "safe-set file: |v - v_T| <= 4 edited to <= 40, set_hash recomputed",
        |j| {
            j["b"][0] = serde_json::json!(40.0);
            j["b"][1] = serde_json::json!(40.0);
            rehash(j)
        },
        &["not a safe set", "certificate failed"],
    );
}

fn rehash(j: &mut serde_json::Value) {
    let a: Vec<Vec<f64>> = serde_json::from_value(j["A"].clone()).unwrap();
    let b: Vec<f64> = serde_json::from_value(j["b"].clone()).unwrap();
    j["certificate"]["set_hash"] = serde_json::json!(safeset::set_hash(&a, &b));
}

#[test]
fn wrong_source_hash_is_rejected() {
    tampered(
        "safeset.source-hash",
        "safe-set file: source_hash of another VHC",
        |j| j["source_hash"] = serde_json::json!("sha256:0000"),
        &["source_hash", "does not match VHC hand"],
    );
}

#[test]
fn missing_or_unchecked_certificate_is_rejected() {
    tampered(
        "safeset.no-certificate",
        "safe-set file: `certificate` removed",
        |j| {
            j.as_object_mut().unwrap().remove("certificate");
        },
        &["not a safe-set file", "missing field `certificate`"],
    );
    tampered(
        "safeset.unchecked",
        "safe-set file: certificate.checked = false",
        |j| j["certificate"]["checked"] = serde_json::json!(false),
        &["certificate is not checked"],
    );
    tampered(
        "safeset.other-vhc",
        "safe-set file: `vhc` renamed (the set of another VHC)",
        |j| j["vhc"] = serde_json::json!("vhc1"),
        &["not of (hand, car)"],
    );
    tampered(
        "safeset.nan",
        "safe-set file: an entry of A is a string \"NaN\"",
        |j| j["A"][0][0] = serde_json::json!("NaN"),
        &["not a safe-set file"],
    );
}

#[test]
fn certificate_pass_is_remembered_but_not_trusted_when_forged() {
    let c = hand_crate();
    let cache = c.path("target/portcheck/certified");
    let out = c.run(&["check", "--list"], &[]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let markers: Vec<_> = std::fs::read_dir(&cache).unwrap().collect();
    assert_eq!(markers.len(), 1);
    // A marker with the wrong content, and one for a tampered set, change nothing.
    let m = markers[0].as_ref().unwrap().path();
    std::fs::write(&m, "forged").unwrap();
    let p = c.path(SET);
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    j["b"][0] = serde_json::json!(40.0);
    j["b"][1] = serde_json::json!(40.0);
    rehash(&mut j);
    std::fs::write(&p, serde_json::to_string_pretty(&j).unwrap()).unwrap();
    let out = c.run(&["check", "--list"], &[]);
    assert_error(&out, &["not a safe set", "certificate failed"]);
    observe(
        "safeset.forged-cache",
        "certificate cache: marker overwritten, set edited with a recomputed set_hash",
        "error: \"certificate failed\"",
        out.status.code(),
    );
}

// ---- hostile names ----------------------------------------------------------

/// Names that must never reach a template, a file name or a command line.
const HOSTILE: &[&str] = &[
    "../x",
    "a;rm -rf /",
    "$(touch pwned)",
    "`touch pwned`",
    "a\"b",
    "a'b",
    "a b",
    "-rf",
    "",
    "x\ny",
];

fn toml_str(s: &str) -> String {
    format!("{s:?}")
}

fn rejected(c: &Crate, needles: &[&str]) -> String {
    let out = c.run(&["check", "--list"], &[]);
    let line = assert_error(&out, needles);
    assert!(!c.path("pwned").exists());
    line
}

#[test]
fn hostile_names_are_rejected() {
    for h in HOSTILE {
        let q = toml_str(h);
        // VHC name (a file name and a C comment/identifier later).
        let c = Crate::new("acc-scalar");
        c.edit("vhc/vhc1.toml", "name = \"vhc1\"", &format!("name = {q}"));
        rejected(&c, &["vhc1.toml:", "field `name`", "not an identifier"]);
        // Entry point (a C call in the adapter, a file name).
        let c = Crate::new("acc-scalar");
        c.edit(
            "Cargo.toml",
            "entry = \"acc_step\"",
            &format!("entry = {q}"),
        );
        rejected(&c, &["Cargo.toml:", "field `entry`", "not a C identifier"]);
        // Role target (an argument or field name in the adapter).
        let c = Crate::new("acc-scalar");
        c.edit("Cargo.toml", "h = \"gap\"", &format!("h = {q}"));
        rejected(&c, &["Cargo.toml:", "roles.h"]);
        // Parameter name (an identifier in the adapter).
        let c = Crate::new("acc-scalar");
        c.edit(
            "Cargo.toml",
            "t_hd_s = [1.8]",
            &format!("t_hd_s = [1.8]\n{q} = [1.0]"),
        );
        rejected(&c, &["Cargo.toml:", "params."]);
        // Define name (a -D argument).
        let c = Crate::new("acc-scalar");
        c.edit(
            "Cargo.toml",
            "timeout-s = 60",
            &format!("timeout-s = 60\ndefines = {{ {q} = \"1\" }}"),
        );
        rejected(
            &c,
            &["Cargo.toml:", "field `defines`", "not a C identifier"],
        );
        // Object class.
        let c = Crate::new("acc-scalar");
        c.edit(
            "Cargo.toml",
            "timeout-s = 60",
            &format!("timeout-s = 60\nclasses = [{q}]"),
        );
        rejected(
            &c,
            &["Cargo.toml:", "field `classes`", "unknown object class"],
        );
        let c = Crate::new("acc-scalar");
        c.edit("vhc/vhc1.toml", "[class.car]", &format!("[class.{q}]"));
        rejected(&c, &["vhc1.toml"]);
    }
    observe(
        "names.hostile",
        &format!(
            "names {} as VHC name, entry, role target, parameter, define name, class (Cargo.toml and VHC)",
            HOSTILE.iter().map(|h| format!("{h:?}")).collect::<Vec<_>>().join(", ")
        ),
        "error naming the file, line and field",
        Some(1),
    );
}

#[test]
fn define_values_and_paths_with_control_characters_or_quotes_are_rejected() {
    let c = Crate::new("acc-scalar");
    c.edit(
        "Cargo.toml",
        "timeout-s = 60",
        "timeout-s = 60\ndefines = { GAIN = \"1\\n#include </etc/passwd>\" }",
    );
    rejected(&c, &["Cargo.toml:", "defines.GAIN", "control character"]);
    let c = Crate::new("acc-scalar");
    std::fs::create_dir_all(c.path("c\"q")).unwrap();
    c.edit(
        "Cargo.toml",
        "include-dirs = [\"c\"]",
        "include-dirs = [\"c\", 'c\"q']",
    );
    rejected(&c, &["Cargo.toml:", "include-dirs", "quote"]);
    observe(
        "names.define-newline-path-quote",
        "define value with a newline and `#include`; include dir with a `\"` in its name",
        "error naming Cargo.toml, line and field",
        Some(1),
    );
}

/// Through the real pipeline up to CBMC: every argument CBMC gets is one
/// argv entry (a define value with spaces, `$( )` and `;` arrives intact and
/// runs nothing), every file it reads that portcheck generated is under
/// `target/`, and nothing is written outside `target/`.
#[test]
fn commands_are_argument_vectors_and_generated_files_stay_under_target() {
    use std::os::unix::fs::PermissionsExt;
    let c = hand_crate();
    c.edit(
        "Cargo.toml",
        "timeout-s = 60",
        "timeout-s = 60\ndefines = { HOSTILE = \"1 ; touch pwned $(touch pwned) `touch pwned`\" }",
    );
    let log = c.path("argv.log");
    let fake = c.path("cbmc-argv");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\nif [ \"$1\" = --version ]; then echo '6.6.0 (cbmc-6.6.0)'; exit 0; fi\n\
             for a in \"$@\"; do printf '%s\\n' \"$a\" >> {log:?}; done\necho '-- end' >> {log:?}\necho 'not json'\n",
        ),
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let before = tree(c.dir.path());
    let out = c.run(
        &["check", "-q", "--falsify-samples", "0"],
        &[("PORTCHECK_CBMC", fake.to_str().unwrap())],
    );
    assert_eq!(
        out.status.code(),
        Some(20),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!c.path("pwned").exists() && !Path::new("pwned").exists());
    let args = std::fs::read_to_string(&log).unwrap();
    // CBMC reads natively preprocessed files: the define went to `cc -E` as
    // one argument (nothing ran) and CBMC gets no -D at all.
    assert!(!args.lines().any(|l| l == "-D"), "{args}");
    assert!(args.lines().any(|l| l.ends_with(".i")), "{args}");
    let target = c.path("target").canonicalize().unwrap();
    let crate_dir = c.dir.path().canonicalize().unwrap();
    for a in args
        .lines()
        .filter(|l| l.ends_with(".c") || l.ends_with(".i"))
    {
        let p = Path::new(a).canonicalize().unwrap();
        assert!(
            p.starts_with(&target) || p == crate_dir.join("c/hand.c"),
            "{a} is neither generated under target/ nor a source of the crate"
        );
    }
    let after = tree(c.dir.path());
    let new: Vec<_> = after
        .difference(&before)
        .filter(|p| !p.starts_with("target") && p.as_str() != "argv.log")
        .collect();
    assert!(new.is_empty(), "written outside target/: {new:?}");
    observe(
        "names.argv-and-target",
        "define value `1 ; touch pwned $(touch pwned) ...` through the pipeline to CBMC",
        "one argv entry, nothing run, files only under target/; INCONCLUSIVE (fake CBMC)",
        out.status.code(),
    );
}

fn tree(root: &Path) -> std::collections::BTreeSet<String> {
    let mut out = std::collections::BTreeSet::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            out.insert(p.strip_prefix(root).unwrap().display().to_string());
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out
}
