//! JUnit XML of a run, as CI systems (GitLab, Jenkins, GitHub test reporters) read it.
//!
//! One `<testsuite>` per (controller, VHC), one `<testcase>` per job
//! (name: class and parameters, classname: `controller.vhc`). SAFE passes;
//! UNSAFE is a `<failure>` whose message is the violated constraint and
//! whose text is the counterexample; INCONCLUSIVE is an `<error>` with the
//! reason: it is not a pass (nothing was proved), and `skipped` would show
//! green in most CI front ends.

use crate::results::{describe, Record, Results};
use portcheck_results::verdict::Violated;
use quick_xml::events::{BytesDecl, BytesText, Event};
use quick_xml::Writer;
use std::io;

/// XML 1.0 cannot carry most control characters, even escaped.
fn clean(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c < ' ' && !matches!(c, '\t' | '\n' | '\r') {
                '?'
            } else {
                c
            }
        })
        .collect()
}

/// The violated constraint in one line (the failure message).
pub fn violated(r: &Record) -> String {
    match r.counterexample.as_ref().map(|c| &c.violated) {
        Some(v @ Violated::Containment { .. }) => format!(
            "closed-loop step leaves the safe set {}: {}",
            r.safe_set.display(),
            portcheck_results::render::violated(v)
        ),
        Some(v) => portcheck_results::render::violated(v),
        None => r.reason.clone().unwrap_or_default(),
    }
}

fn secs(x: f64) -> String {
    format!("{x:.3}")
}

fn case(w: &mut Writer<Vec<u8>>, r: &Record) -> io::Result<()> {
    let name = format!("{} [{}]", r.class, r.params.label());
    let classname = format!("{}.{}", r.controller, r.vhc);
    let mut el = w
        .create_element("testcase")
        .with_attribute(("name", clean(&name).as_str()))
        .with_attribute(("classname", clean(&classname).as_str()))
        .with_attribute(("time", secs(r.seconds).as_str()));
    let line;
    let file;
    if let Some(loc) = &r.entry_location {
        file = loc.file.display().to_string();
        line = loc.line.to_string();
        el = el
            .with_attribute(("file", clean(&file).as_str()))
            .with_attribute(("line", line.as_str()));
    }
    el.write_inner_content(|w| {
        match r.verdict.as_str() {
            "SAFE" => {}
            "UNSAFE" => {
                let kind = match r.counterexample.as_ref().map(|c| &c.violated) {
                    Some(Violated::Containment { .. }) => "UNSAFE containment",
                    Some(Violated::NonFiniteCommand) => "UNSAFE non-finite-command",
                    _ => "UNSAFE runtime-error",
                };
                let body = match &r.counterexample {
                    Some(c) => format!(
                        "{}\ncounterexample: {}\n",
                        describe(c),
                        serde_json::to_string(c).unwrap_or_default()
                    ),
                    None => String::new(),
                };
                let message = match &r.consequence {
                    Some(c) => format!("{}: {}; {}", c.label(), c.describe(), violated(r)),
                    None => violated(r),
                };
                w.create_element("failure")
                    .with_attribute(("type", kind))
                    .with_attribute(("message", clean(&message).as_str()))
                    .write_text_content(BytesText::new(&clean(&body)))?;
            }
            _ => {
                let reason = r.reason.clone().unwrap_or_default();
                w.create_element("error")
                    .with_attribute(("type", "INCONCLUSIVE"))
                    .with_attribute(("message", clean(&reason).as_str()))
                    .write_text_content(BytesText::new(&clean(&format!(
                        "INCONCLUSIVE (not proved): {reason}\n"
                    ))))?;
            }
        }
        let mut out = format!(
            "verdict: {}\ncached: {}\ncbmc: {}\ncbmc_runs: {}\ncells: {}\n",
            r.verdict, r.cached, r.cbmc_version, r.cbmc_runs, r.cells
        );
        for n in &r.notes {
            out.push_str(n);
            out.push('\n');
        }
        w.create_element("system-out")
            .write_text_content(BytesText::new(&clean(&out)))?;
        Ok(())
    })?;
    Ok(())
}

/// The JUnit XML document of `results`.
pub fn render(results: &Results) -> String {
    let mut suites: Vec<((String, String), Vec<&Record>)> = Vec::new();
    for r in &results.jobs {
        let k = (r.controller.clone(), r.vhc.clone());
        match suites.iter_mut().find(|(s, _)| *s == k) {
            Some((_, v)) => v.push(r),
            None => suites.push((k, vec![r])),
        }
    }
    let count = |rs: &[&Record], v: &str| rs.iter().filter(|r| r.verdict == v).count();
    let all: Vec<&Record> = results.jobs.iter().collect();
    let total: f64 = all.iter().map(|r| r.seconds).sum();
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    let res: io::Result<()> = (|| {
        w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        w.create_element("testsuites")
            .with_attribute(("name", "cargo-portcheck"))
            .with_attribute(("tests", all.len().to_string().as_str()))
            .with_attribute(("failures", count(&all, "UNSAFE").to_string().as_str()))
            .with_attribute(("errors", count(&all, "INCONCLUSIVE").to_string().as_str()))
            .with_attribute(("time", secs(total).as_str()))
            .write_inner_content(|w| {
                for ((controller, vhc), rs) in &suites {
                    let t: f64 = rs.iter().map(|r| r.seconds).sum();
                    w.create_element("testsuite")
                        .with_attribute(("name", clean(&format!("{controller} on {vhc}")).as_str()))
                        .with_attribute(("tests", rs.len().to_string().as_str()))
                        .with_attribute(("failures", count(rs, "UNSAFE").to_string().as_str()))
                        .with_attribute(("errors", count(rs, "INCONCLUSIVE").to_string().as_str()))
                        .with_attribute(("skipped", "0"))
                        .with_attribute(("time", secs(t).as_str()))
                        .write_inner_content(|w| {
                            w.create_element("properties").write_inner_content(|w| {
                                for (k, v) in [
                                    ("vhc_file", rs[0].vhc_file.display().to_string()),
                                    ("portcheck", results.tool.version.clone()),
                                    ("cbmc", results.cbmc_version.clone().unwrap_or_default()),
                                ] {
                                    w.create_element("property")
                                        .with_attribute(("name", k))
                                        .with_attribute(("value", clean(&v).as_str()))
                                        .write_empty()?;
                                }
                                Ok(())
                            })?;
                            for r in rs {
                                case(w, r)?;
                            }
                            Ok(())
                        })?;
                }
                Ok(())
            })?;
        Ok(())
    })();
    res.expect("writing XML to memory cannot fail");
    let mut s = String::from_utf8(w.into_inner()).expect("the XML writer writes UTF-8");
    s.push('\n');
    s
}
