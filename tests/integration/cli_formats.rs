//! `--format junit|sarif|json` through the real binary and the real CBMC,
//! each output parsed back with a real parser (quick-xml, serde_json).
//! The UNSAFE verdict of acc-scalar on the box set is the known answer
//! (tests/integration/cli_check.rs); SAFE and INCONCLUSIVE records are rendered through
//! the library from that real record with the verdict replaced.

use crate::common;
use common::*;
use portcheck::results::Results;
use portcheck_results::verdict::Verdict;
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::collections::BTreeMap;

/// (name, attributes, text) of every element in document order.
type Element = (String, BTreeMap<String, String>, String);

fn element(e: &BytesStart) -> Element {
    let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
    let attrs = e
        .attributes()
        .map(|a| {
            let a = a.unwrap();
            (
                String::from_utf8(a.key.as_ref().to_vec()).unwrap(),
                a.normalized_value(quick_xml::XmlVersion::Explicit1_0)
                    .unwrap()
                    .into_owned(),
            )
        })
        .collect();
    (name, attrs, String::new())
}

fn parse_xml(xml: &str) -> Vec<Element> {
    let mut rd = Reader::from_str(xml);
    let mut out: Vec<Element> = Vec::new();
    let mut open: Vec<usize> = Vec::new();
    loop {
        match rd.read_event().expect("well-formed XML") {
            Event::Start(e) => {
                out.push(element(&e));
                open.push(out.len() - 1);
            }
            Event::Empty(e) => out.push(element(&e)),
            Event::Text(t) => {
                if let Some(&i) = open.last() {
                    out[i].2.push_str(&t.decode().unwrap());
                }
            }
            Event::GeneralRef(r) => {
                let c = match r.resolve_char_ref().unwrap() {
                    Some(c) => c.to_string(),
                    None => quick_xml::escape::resolve_predefined_entity(&r.decode().unwrap())
                        .expect("predefined entity")
                        .to_string(),
                };
                if let Some(&i) = open.last() {
                    out[i].2.push_str(&c);
                }
            }
            Event::End(_) => {
                open.pop();
            }
            Event::Eof => break,
            _ => {}
        }
    }
    assert!(open.is_empty(), "unclosed elements");
    out
}

fn all<'a>(els: &'a [Element], name: &str) -> Vec<&'a Element> {
    els.iter().filter(|e| e.0 == name).collect()
}

/// Every schema violation of a SARIF document (the OASIS SARIF 2.1.0 schema,
/// tests/data/sarif-2.1.0-rtm.5.json, from the MIT-licensed npm package
/// @microsoft/jest-sarif).
fn sarif_errors(doc: &serde_json::Value) -> Vec<String> {
    let schema: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/sarif-2.1.0-rtm.5.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let v = jsonschema::draft4::new(&schema).expect("the SARIF schema compiles");
    v.iter_errors(doc)
        .map(|e| format!("{} at {}", e, e.instance_path))
        .collect()
}

fn run_format(c: &Crate, format: &str) -> String {
    let path = c.path(&format!("report.{format}"));
    let out = c.run(
        &[
            "check",
            "-q",
            "--format",
            format,
            "--output",
            path.to_str().unwrap(),
            "--timeout",
            "60",
        ],
        &[],
    );
    assert_eq!(
        out.status.code(),
        Some(10),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn junit_sarif_and_json_of_a_real_unsafe_job() {
    let c = Crate::new("acc-scalar");
    let r = check_json(&c, &[], &[], 10);
    assert_eq!(r.schema, "portcheck.results/1");
    let job = &r.jobs[0];
    let loc = job.entry_location.as_ref().expect("entry point located");
    // `double acc_step(` is line 4 of c/acc.c.
    assert!(loc.file.ends_with("c/acc.c"), "{loc:?}");
    assert_eq!((loc.line, loc.column), (4, 8));

    // JUnit (answered from the cache: the same verdict).
    let xml = run_format(&c, "junit");
    let els = parse_xml(&xml);
    assert_eq!(els[0].0, "testsuites");
    assert_eq!(els[0].1["failures"], "1");
    let suites = all(&els, "testsuite");
    assert_eq!(suites.len(), 1);
    assert_eq!(suites[0].1["name"], "acc_scalar on vhc1");
    assert_eq!(
        (&suites[0].1["tests"][..], &suites[0].1["failures"][..]),
        ("1", "1")
    );
    let cases = all(&els, "testcase");
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0].1["classname"], "acc_scalar.vhc1");
    assert_eq!(cases[0].1["line"], "4");
    let f = all(&els, "failure");
    assert_eq!(f.len(), 1);
    let cex = job.counterexample.as_ref().unwrap();
    let want = match &cex.violated {
        v @ portcheck_results::verdict::Violated::Containment { row, .. } => {
            let text = portcheck_results::render::violated(v);
            assert!(text.contains(&format!("safe-set row {row}")), "{text}");
            text
        }
        other => panic!("box-set counterexample should be a containment violation: {other:?}"),
    };
    assert!(f[0].1["message"].contains(&want), "{:?}", f[0].1);
    assert!(f[0].2.contains("replayed natively"), "{}", f[0].2);
    let in_text: serde_json::Value = serde_json::from_str(
        f[0].2
            .lines()
            .find_map(|l| l.strip_prefix("counterexample: "))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(in_text["state"], serde_json::to_value(&cex.state).unwrap());
    assert!(all(&els, "system-out")[0].2.contains("cached: true"));

    // SARIF: one result, the rule of a containment violation, the entry point's line.
    let text = run_format(&c, "sarif");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["version"], "2.1.0");
    assert_eq!(v["$schema"], portcheck::report::sarif::SCHEMA_URI);
    let run = &v["runs"][0];
    assert_eq!(run["tool"]["driver"]["name"], "cargo-portcheck");
    let res = run["results"].as_array().unwrap();
    assert_eq!(res.len(), 1);
    assert_eq!(res[0]["ruleId"], "portcheck/unsafe/containment");
    assert!(res[0]["message"]["text"].as_str().unwrap().contains(&want));
    let pl = &res[0]["locations"][0]["physicalLocation"];
    assert_eq!(pl["region"]["startLine"], 4);
    assert!(pl["artifactLocation"]["uri"]
        .as_str()
        .unwrap()
        .ends_with("c/acc.c"));
    assert_eq!(
        res[0]["locations"][0]["logicalLocations"][0]["name"],
        "acc_step"
    );
    assert_eq!(run["invocations"][0]["exitCode"], 10);
    assert_eq!(sarif_errors(&v), Vec::<String>::new());
    // The validator does reject a broken log (so the check above can fail).
    let mut broken = v.clone();
    broken["runs"][0]["results"][0]["level"] = "fatal".into();
    broken["runs"][0]["results"][0]["locations"][0]["physicalLocation"]["region"]["startLine"] =
        0.into();
    assert_eq!(
        sarif_errors(&broken).len(),
        2,
        "{:?}",
        sarif_errors(&broken)
    );

    // SAFE and INCONCLUSIVE records of the same job.
    let mut safe = job.clone();
    safe.set_verdict(&Verdict::Safe);
    let mut inc = job.clone();
    inc.set_verdict(&Verdict::Inconclusive {
        reason: "CBMC timeout after 60 s <&> \"quoted\"".into(),
    });
    inc.vhc = "vhc2".into();
    let both = Results::new(vec![safe, inc], r.cbmc_version.clone());
    let els = parse_xml(&portcheck::report::junit::render(&both));
    assert_eq!(all(&els, "testsuite").len(), 2);
    assert!(all(&els, "failure").is_empty());
    let e = all(&els, "error");
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].1["type"], "INCONCLUSIVE");
    assert_eq!(e[0].1["message"], "CBMC timeout after 60 s <&> \"quoted\"");
    assert_eq!(els[0].1["errors"], "1");
    let v: serde_json::Value = serde_json::from_str(&portcheck::report::sarif::render(
        &both,
        std::path::Path::new("/"),
    ))
    .unwrap();
    let res = v["runs"][0]["results"].as_array().unwrap();
    assert_eq!(res.len(), 1, "SAFE jobs give no SARIF result");
    assert_eq!(res[0]["ruleId"], "portcheck/inconclusive");
    assert_eq!(sarif_errors(&v), Vec::<String>::new());
    assert_eq!(v["runs"][0]["invocations"][0]["exitCode"], 20);
}
