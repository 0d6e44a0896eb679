//! The HTML report read back with an XML parser: the slices are the safe
//! set's (vertices in S and on its boundary, drawn as the SVG polygon), the
//! counterexample is marked where it is, and its closed-loop run is drawn.
//!
//! The counterexample is real: the native falsifier finds it for the
//! conventional ACC of examples/acc-gap on vhc1 / car (no CBMC needed).

use crate::common;

use portcheck::config::vhc::ObjectClass;
use portcheck::geometry::target::Target;
use portcheck::results::{Record, Results};
use portcheck::safeset::SafeSet;
use portcheck_results::verdict::{Counterexample, Verdict};
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

fn acc_gap_counterexample() -> (Results, SafeSet) {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/acc-gap/Cargo.toml");
    let planned = common::plan_of(manifest, &["vhc1"], Some(ObjectClass::Car));
    let p = &planned[0];
    let dir = tempfile::tempdir().unwrap();
    let replay = portcheck::check::replay::Replay::build(
        p.subject.c_unit().unwrap(),
        p.model.n,
        dir.path(),
        false,
    )
    .unwrap();
    let adm = Target::itself(&p.model, &p.set.a, &p.set.b);
    let states = portcheck::check::falsify::samples(&p.model, &p.set.a, &p.set.b, 2000, 0x5eed);
    let found = portcheck::check::falsify::search(
        &p.model,
        &adm,
        &replay,
        &states,
        1e-9,
        Duration::from_secs(60),
    )
    .unwrap()
    .expect("acc-gap violates the vhc1 car set (README)");
    let portcheck::check::falsify::Finding::Violation {
        state,
        command,
        judgement: portcheck::check::replay::Judgement::Violated { violated, a_t, w },
    } = found
    else {
        panic!("{found:?}");
    };
    let cx = Counterexample {
        state,
        a_t,
        w,
        command,
        violated,
        replayed: true,
    };
    let mut r = Record {
        controller: p.controller.clone(),
        package: p.package.clone(),
        entry: p.entry.clone(),
        vhc: p.vhc.name.clone(),
        vhc_file: p.vhc_file.clone(),
        safe_set: p.set_path.clone(),
        class: p.vhc.class,
        params: p.params.clone(),
        verdict: String::new(),
        reason: None,
        counterexample: None,
        seconds: 1.0,
        cbmc_runs: 0,
        cells: 0,
        notes: vec![],
        cbmc_version: "6.6.0".into(),
        cached: false,
        entry_location: None,
        plan_index: 0,
        consequence: None,
    };
    // Its consequence, searched natively as `check` does after the verdict.
    r.consequence = Some(portcheck::consequence::search(
        &p.model,
        (&p.set, &p.reach),
        p.code(),
        &cx,
        &dir.path().join("consequence"),
        &portcheck::consequence::Options::default(),
    ));
    r.set_verdict(&Verdict::Unsafe {
        counterexample: Box::new(cx),
    });
    (Results::new(vec![r], Some("6.6.0".into())), p.set.clone())
}

fn pts(s: &str) -> Vec<(f64, f64)> {
    s.split(';')
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            let mut it = p.split_whitespace().map(|x| x.parse::<f64>().unwrap());
            (it.next().unwrap(), it.next().unwrap())
        })
        .collect()
}

fn svg_points(s: &str) -> Vec<(f64, f64)> {
    s.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

/// Per-axis affine map data -> pixels fitted on the extreme vertices; `None`
/// if the pixel points are not an affine image of the data points.
fn affine(data: &[(f64, f64)], px: &[(f64, f64)]) -> Option<[(f64, f64); 2]> {
    let mut maps = [(0.0, 0.0); 2];
    for (axis, map) in maps.iter_mut().enumerate() {
        let get = |p: &(f64, f64)| if axis == 0 { p.0 } else { p.1 };
        let (i, j) = (0..data.len()).fold((0, 0), |(lo, hi), k| {
            (
                if get(&data[k]) < get(&data[lo]) {
                    k
                } else {
                    lo
                },
                if get(&data[k]) > get(&data[hi]) {
                    k
                } else {
                    hi
                },
            )
        });
        let s = (get(&px[j]) - get(&px[i])) / (get(&data[j]) - get(&data[i]));
        let o = get(&px[i]) - s * get(&data[i]);
        for (d, p) in data.iter().zip(px) {
            if (s * get(d) + o - get(p)).abs() > 1.5 {
                return None;
            }
        }
        *map = (s, o);
    }
    Some(maps)
}

#[test]
fn report_svgs_show_the_safe_set_and_the_counterexample() {
    let (results, set) = acc_gap_counterexample();
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("results.json");
    std::fs::write(&json, results.to_json()).unwrap();
    let html_path = dir.path().join("report.html");
    let out = Command::new(common::BIN)
        .args(["portcheck", "report"])
        .arg(&json)
        .arg("--output")
        .arg(&html_path)
        .arg("--manifest-path")
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/acc-gap/Cargo.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    let html = std::fs::read_to_string(&html_path).unwrap();
    if let Some(keep) = std::env::var_os("PORTCHECK_KEEP_REPORT") {
        std::fs::write(keep, &html).unwrap();
    }
    // Self-contained: no external references.
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    let opt = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc =
        roxmltree::Document::parse_with_options(&html, opt).expect("the report is well-formed XML");
    let cx = results.jobs[0].counterexample.as_ref().unwrap();
    let scale = 1e-9 * (1.0 + set.b.iter().fold(0.0f64, |m, b| m.max(b.abs())));
    let mut slices = 0;
    let mut paper = false;
    let mut marked = false;
    for fig in doc.descendants().filter(|n| n.has_tag_name("figure")) {
        let class = fig.attribute("class").unwrap_or("");
        let svg = fig
            .children()
            .find(|n| n.has_tag_name("svg"))
            .expect("every figure holds an inline SVG");
        assert_eq!(
            svg.tag_name().namespace(),
            Some("http://www.w3.org/2000/svg")
        );
        if !class.starts_with("slice") {
            continue;
        }
        slices += 1;
        let vertices = pts(fig.attribute("data-vertices").unwrap());
        let at: Vec<f64> = fig
            .attribute("data-at")
            .unwrap()
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert!(vertices.len() >= 3, "{class}: {vertices:?}");
        for &(v, h) in &vertices {
            let mut z = at.clone();
            z[0] = v;
            z[2] = h;
            let (_, worst) = set.violation(&z);
            assert!(worst <= scale, "{class}: vertex {z:?} outside S by {worst}");
            // On the boundary: some row of S is active there.
            assert!(
                worst >= -1e-7,
                "{class}: vertex {z:?} is interior ({worst})"
            );
        }
        if (at[1] - 20.0).abs() < 1e-12 && at[3..].iter().all(|a| *a == 0.0) {
            paper = true;
        }
        // The SVG polygon is the slice polygon (pixels an affine image of the vertices).
        let poly = svg
            .descendants()
            .find(|n| n.has_tag_name("polygon"))
            .expect("the slice is a filled polygon");
        let px = svg_points(poly.attribute("points").unwrap());
        assert_eq!(px.len(), vertices.len(), "{class}");
        let map =
            affine(&vertices, &px).expect("polygon pixels are an affine image of the vertices");
        if let Some(m) = fig.attribute("data-counterexample") {
            let m = pts(m)[0];
            assert_eq!((m.0, m.1), (cx.state[0], cx.state[2]));
            assert_eq!(at[1], cx.state[1]);
            assert!(
                set.contains(&cx.state, scale),
                "the counterexample is a state of S"
            );
            let (cxp, cyp) = (map[0].0 * m.0 + map[0].1, map[1].0 * m.1 + map[1].1);
            let hit = svg
                .descendants()
                .filter(|n| n.has_tag_name("circle"))
                .any(|c| {
                    let x: f64 = c.attribute("cx").unwrap().parse().unwrap();
                    let y: f64 = c.attribute("cy").unwrap().parse().unwrap();
                    (x - cxp).abs() <= 1.5 && (y - cyp).abs() <= 1.5
                });
            assert!(hit, "no marker at ({cxp}, {cyp}) for the counterexample");
            marked = true;
        }
    }
    assert!(
        slices >= 2 && paper && marked,
        "slices {slices}, paper {paper}, marked {marked}"
    );
    // The run of the consequence: it ends at its hazard, with the limits drawn.
    let traj = doc
        .descendants()
        .find(|n| n.has_tag_name("figure") && n.attribute("class") == Some("trajectory"))
        .unwrap_or_else(|| {
            let notes: Vec<&str> = html
                .lines()
                .filter(|l| l.contains("class=\"note\""))
                .collect();
            panic!("no time series of the counterexample: {notes:?}")
        });
    let q = results.jobs[0].consequence.as_ref().unwrap();
    let portcheck::consequence::Kind::Hazard { hazard, t, .. } = &q.kind else {
        panic!("acc-gap on vhc1 reaches a hazard: {}", q.describe());
    };
    let hazard = serde_json::to_value(hazard).unwrap();
    assert_eq!(
        traj.attribute("data-end"),
        Some(format!("hazard {}", hazard.as_str().unwrap()).as_str())
    );
    let t_end: f64 = traj.attribute("data-t-end").unwrap().parse().unwrap();
    assert_eq!(t_end, *t);
    let w = q.witness.as_ref().unwrap();
    assert_eq!(
        traj.attribute("data-cycles"),
        Some(w.trajectory.command.len().to_string().as_str())
    );
    let text: String = traj
        .descendants()
        .filter(|n| n.is_text())
        .filter_map(|n| n.text())
        .collect::<Vec<_>>()
        .join("|");
    for limit in [
        "h_min = 5 m",
        "headway t_hmin*v",
        "v = 0",
        "v_max = ",
        "a_min = -4",
        "a_max = 2",
        "boundary of S",
    ] {
        assert!(
            text.contains(limit),
            "no {limit:?} in the time series: {text}"
        );
    }
    let lines = traj
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .count();
    assert!(lines >= 12, "{lines} polylines");
    assert!(
        html.contains(&format!(
            "Consequence: <strong>hazard: {} at {t:.1} s",
            hazard.as_str().unwrap().replace('-', " ")
        )),
        "no consequence line"
    );
    // The job's section shows the consequence first and its counterexample once.
    let cx = portcheck::results::describe(results.jobs[0].counterexample.as_ref().unwrap());
    let escaped = cx
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    let section = &html[html.find("id=\"job-0\"").unwrap()..];
    let section = &section[..section.find("</section>").unwrap()];
    assert_eq!(section.matches(escaped.as_str()).count(), 1, "{section}");
    assert!(section.find("Consequence:").unwrap() < section.find("Counterexample:").unwrap());
    // The 3-D view and the cuts are there too.
    for class in ["cuts", "cuts-3d"] {
        assert!(doc
            .descendants()
            .any(|n| n.has_tag_name("figure") && n.attribute("class") == Some(class)));
    }
}
