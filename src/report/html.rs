//! The report a person reads: one self-contained HTML file with inline SVG
//! plots (made with `plotters`' SVG backend; no fonts or system libraries:
//! text is left to the browser).
//!
//! Per (VHC, class) of the results, slices of the safe set as in the paper's
//! Fig. 3, all with the buffered commands at 0 (and `w` plays no part in a
//! set): cuts of the 3-D set `(v, v_T, h)` at several lead speeds (as `h`
//! over `v`, and stacked in a 3-D view), and the 2-D slice at `v_T = 20 m/s`
//! (mid-range where the class's lead is slower). Each slice is computed
//! exactly by [`crate::geometry::slice`]. A counterexample of the set gets one more
//! slice through its own `v_T` and buffered commands with the state marked,
//! and its closed-loop run ([`crate::report::trajectory`]) as time series of `v`,
//! `v_T`, `h`, the command and the excess over `S`.
//!
//! The document is polyglot (well-formed XML as well as HTML5), so tests and
//! tools can read it with an XML parser. Each slice figure carries its data:
//! `data-vertices="x y;x y;..."` (the polygon), `data-at` (the fixed state)
//! and, when marked, `data-counterexample="v h"`.

use crate::config::model::{Model, H, V, VT};
use crate::config::vhc::ObjectClass;
use crate::config::vhc::Vhc;
use crate::geometry::slice::{slice, Slice};
use crate::report::trajectory::{ending, End, Trajectory};
use crate::results::{describe, Results};
use crate::safeset::SafeSet;
use plotters::coord::Shift;
use plotters::prelude::*;
use portcheck_results::render::exact;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The lead speed of the paper's 2-D slice [m/s].
pub const PAPER_V_T: f64 = 20.0;

/// A safe set as the report shows it.
#[derive(Debug, Clone)]
pub struct SetView {
    pub vhc: String,
    pub class: ObjectClass,
    pub path: PathBuf,
    pub model: Model,
    pub set: SafeSet,
}

/// Everything one report shows.
#[derive(Debug, Clone)]
pub struct Input<'a> {
    pub results: &'a Results,
    pub sets: Vec<SetView>,
    /// Per job of `results` (same order): the closed-loop run of its counterexample.
    pub trajectories: Vec<Option<Shown>>,
    /// Per job: why something is missing (e.g. no time series).
    pub notes: Vec<Vec<String>>,
}

#[derive(Debug, thiserror::Error)]
#[error("drawing {what}: {message}")]
pub struct DrawError {
    what: String,
    message: String,
}

fn draw_err<E: std::fmt::Display>(what: &str) -> impl Fn(E) -> DrawError + '_ {
    move |e| DrawError {
        what: what.to_string(),
        message: format!("{e}"),
    }
}

/// The legend of a chart's labelled series, in a white box at `pos`.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
    title: &str,
) -> Result<(), DrawError> {
    chart
        .configure_series_labels()
        .position(pos)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err(title))
}

/// Text for HTML/XML content and attributes.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];
const CX: RGBColor = RGBColor(214, 39, 40);

/// An SVG of `size` drawn by `f`, without an XML declaration (it is inlined).
fn svg(
    what: &str,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), DrawError>,
) -> Result<String, DrawError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(what))?;
        f(&root)?;
        root.present().map_err(draw_err(what))?;
    }
    Ok(match buf.find("<svg") {
        Some(i) => buf[i..].to_string(),
        None => buf,
    })
}

/// The SVG title of a figure `width` pixels wide: as large as fits, down to
/// 11 px, else cut (the figure's caption below has it in full).
fn caption(title: &str, width: u32) -> (String, u32) {
    let room = (width as f64 - 24.0) / 0.56;
    let size = (room / title.chars().count().max(1) as f64)
        .floor()
        .clamp(11.0, 17.0) as u32;
    let fits = (room / size as f64) as usize;
    if title.chars().count() <= fits {
        (title.to_string(), size)
    } else {
        let cut: String = title.chars().take(fits.saturating_sub(1)).collect();
        (format!("{cut}\u{2026}"), size)
    }
}

/// The lead speeds of the cuts: spread over the class's lead range.
fn cut_speeds(m: &Model) -> Vec<f64> {
    let (lo, hi) = (m.vhc.v_t_min, m.vhc.v_t_max);
    [0.02, 0.25, 0.5, 0.75, 0.98]
        .iter()
        .map(|f| ((lo + (hi - lo) * f) * 10.0).round() / 10.0)
        .collect()
}

/// The lead speed of the 2-D slice: 20 m/s, or mid-range when the class's lead cannot go that fast.
pub fn paper_speed(m: &Model) -> f64 {
    if PAPER_V_T >= m.vhc.v_t_min && PAPER_V_T <= m.vhc.v_t_max {
        PAPER_V_T
    } else {
        ((m.vhc.v_t_min + m.vhc.v_t_max) / 2.0 * 100.0).round() / 100.0
    }
}

/// The `(v, h)` slice at lead speed `v_t` and buffered commands `buffered`.
pub fn vh_slice(sv: &SetView, v_t: f64, buffered: &[f64]) -> Slice {
    let v = &sv.model.vhc;
    let mut at = vec![0.0; sv.model.n];
    at[VT] = v_t;
    at[3..].copy_from_slice(buffered);
    slice(
        &sv.set.a,
        &sv.set.b,
        (V, H),
        &at,
        (v.v_min, v.h_min.min(0.0)),
        (v.v_max, v.h_max),
    )
}

fn closed(s: &Slice) -> Vec<(f64, f64)> {
    let mut p = s.vertices.clone();
    if let Some(f) = p.first().copied() {
        p.push(f);
    }
    p
}

fn fmt_pts(p: &[(f64, f64)]) -> String {
    p.iter()
        .map(|(x, y)| format!("{} {}", exact(*x), exact(*y)))
        .collect::<Vec<_>>()
        .join(";")
}

fn fmt_vec(z: &[f64]) -> String {
    z.iter().map(|&x| exact(x)).collect::<Vec<_>>().join(" ")
}

/// A slice figure: polygon(s) on a (v, h) chart, an optional marked point.
fn slice_figure(
    sv: &SetView,
    title: &str,
    slices: &[(String, Slice)],
    marker: Option<(f64, f64, String)>,
    class: &str,
) -> Result<String, DrawError> {
    let v = &sv.model.vhc;
    let (x0, x1) = (v.v_min, v.v_max);
    // Headroom above the set for the legend (one line per entry).
    let entries = slices.len() + usize::from(marker.is_some());
    let (y0, y1) = (v.h_min.min(0.0), v.h_max * (1.08 + 0.07 * entries as f64));
    let (cap, size) = caption(title, 640);
    let img = svg(title, (640, 460), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&cap, ("sans-serif", size))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err(title))?;
        chart
            .configure_mesh()
            .x_desc("v [m/s]")
            .y_desc("h [m]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(draw_err(title))?;
        for (k, (label, s)) in slices.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            if s.vertices.len() >= 3 && slices.len() == 1 {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        s.vertices.clone(),
                        c.mix(0.25).filled(),
                    )))
                    .map_err(draw_err(title))?;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    closed(s),
                    c.stroke_width(2),
                )))
                .map_err(draw_err(title))?
                .label(label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        if let Some((mx, my, label)) = &marker {
            chart
                .draw_series(std::iter::once(Circle::new((*mx, *my), 6, CX.filled())))
                .map_err(draw_err(title))?
                .label(label.clone())
                .legend(|(x, y)| Circle::new((x + 9, y), 5, CX.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft, title)?;
        Ok(())
    })?;
    let mut attrs = String::new();
    if slices.len() == 1 {
        let s = &slices[0].1;
        let _ = write!(
            attrs,
            " data-vertices=\"{}\" data-at=\"{}\" data-axes=\"v h\"",
            fmt_pts(&s.vertices),
            fmt_vec(&s.at)
        );
    }
    if let Some((mx, my, _)) = &marker {
        let _ = write!(
            attrs,
            " data-counterexample=\"{} {}\"",
            exact(*mx),
            exact(*my)
        );
    }
    Ok(format!(
        "<figure class=\"{class}\"{attrs}>\n{img}\n<figcaption>{}</figcaption>\n</figure>\n",
        escape(title)
    ))
}

/// The 3-D view: the cuts stacked at their lead speeds.
fn cuts_3d(sv: &SetView, cuts: &[(f64, Slice)]) -> Result<String, DrawError> {
    let v = &sv.model.vhc;
    let title = format!(
        "{} / {}: S at zero buffered commands, 3-D",
        sv.vhc, sv.class
    );
    let (cap, size) = caption(&title, 640);
    let img = svg(&title, (640, 480), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&cap, ("sans-serif", size))
            .margin(12)
            .build_cartesian_3d(v.v_min..v.v_max, 0.0..v.h_max, v.v_t_min..v.v_t_max)
            .map_err(draw_err(&title))?;
        chart.with_projection(|mut p| {
            p.pitch = 0.45;
            p.yaw = 0.7;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .x_labels(5)
            .y_labels(5)
            .z_labels(5)
            .draw()
            .map_err(draw_err(&title))?;
        for (k, (vt, s)) in cuts.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let pts: Vec<(f64, f64, f64)> = closed(s).iter().map(|(x, y)| (*x, *y, *vt)).collect();
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(draw_err(&title))?
                .label(format!("v_T = {vt} m/s"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, &title)?;
        Ok(())
    })?;
    Ok(format!(
        "<figure class=\"cuts-3d\">\n{img}\n<figcaption>{} (x: v [m/s], vertical: h [m], depth: v_T [m/s])</figcaption>\n</figure>\n",
        escape(&title)
    ))
}

/// A closed-loop run as the report shows it.
#[derive(Debug, Clone)]
pub struct Shown {
    /// The lead and disturbance sequence, in words.
    pub scenario: String,
    pub trajectory: Trajectory,
}

/// The scenario of a run with the counterexample's inputs held.
pub const HELD: &str = "the counterexample's lead acceleration and disturbance held";

/// One panel of the time series: lines of data, and limit lines.
struct Panel<'s> {
    title: &'s str,
    desc: &'s str,
    data: Vec<(String, Vec<(f64, f64)>)>,
    limits: Vec<(String, Vec<(f64, f64)>)>,
    /// y range forced to the violation (the excess panel).
    range: Option<(f64, f64)>,
}

const LIMIT: RGBColor = RGBColor(200, 30, 30);
const ZERO: RGBColor = RGBColor(90, 90, 90);

/// Time series of a closed-loop run, up to what ended it, with the limits of
/// the ODD (`h_min`, the headway line `t_hmin * v`, `v = 0`, `v_max`) and of
/// the actuators (`a_min`, `a_max`); the excess over `S` scaled to the violation.
fn trajectory_figure(title: &str, tr: &Trajectory, v: &Vhc) -> Result<String, DrawError> {
    let t_end = tr.duration().max(1e-6);
    let series = |f: &dyn Fn(&[f64]) -> f64| -> Vec<(f64, f64)> {
        tr.t.iter().zip(&tr.z).map(|(t, z)| (*t, f(z))).collect()
    };
    let flat = |y: f64| vec![(0.0, y), (t_end, y)];
    let cmd: Vec<(f64, f64)> =
        tr.t.iter()
            .zip(&tr.command)
            .map(|(t, a)| (*t, *a))
            .collect();
    let excess: Vec<(f64, f64)> = tr.t.iter().zip(&tr.excess).map(|(t, e)| (*t, *e)).collect();
    // The violation's scale: the largest excess (and what S's own states show of it).
    let worst = tr
        .excess
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .fold(0.0f64, f64::max);
    let span = worst.max(1e-9);
    let mut limits_h = vec![
        (format!("h_min = {} m", v.h_min), flat(v.h_min)),
        (
            format!("headway t_hmin*v (t_hmin = {} s)", v.t_hmin),
            series(&|z| v.t_hmin * z[V]),
        ),
    ];
    if tr.end == End::LeadOutOfRange {
        limits_h.push((format!("h_max = {} m", v.h_max), flat(v.h_max)));
    }
    let panels = [
        Panel {
            title: "speeds",
            desc: "speed [m/s]",
            data: vec![
                ("v".into(), series(&|z| z[V])),
                ("v_T".into(), series(&|z| z[VT])),
            ],
            limits: vec![
                ("v = 0".into(), flat(0.0)),
                (format!("v_max = {:.1} m/s", v.v_max), flat(v.v_max)),
            ],
            range: None,
        },
        Panel {
            title: "gap",
            desc: "h [m]",
            data: vec![("h".into(), series(&|z| z[H]))],
            limits: limits_h,
            range: None,
        },
        Panel {
            title: "command (before saturation)",
            desc: "a [m/s^2]",
            data: vec![("command".into(), cmd)],
            limits: vec![
                (format!("a_min = {}", v.a_min), flat(v.a_min)),
                (format!("a_max = {}", v.a_max), flat(v.a_max)),
            ],
            range: None,
        },
        Panel {
            title: "excess over S (> 0: outside)",
            desc: "max(A z - b)",
            data: vec![("excess".into(), excess)],
            limits: vec![("boundary of S".into(), flat(0.0))],
            range: Some((-1.5 * span, 1.3 * span)),
        },
    ];
    let img = svg(title, (1000, 720), |root| {
        let areas = root.split_evenly((2, 2));
        for (area, p) in areas.iter().zip(&panels) {
            let ys = p
                .data
                .iter()
                .chain(&p.limits)
                .flat_map(|(_, l)| l.iter().map(|q| q.1))
                .filter(|y| y.is_finite());
            let (lo, hi) = match p.range {
                Some(r) => r,
                None => {
                    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                        (a.min(y), b.max(y))
                    });
                    if lo.is_finite() {
                        let pad = ((hi - lo) * 0.06).max(1e-6);
                        // Headroom above the data for the legend.
                        (lo - pad, hi + (hi - lo).max(1e-6) * 0.45)
                    } else {
                        (-1.0, 1.0)
                    }
                }
            };
            let clip = |l: &[(f64, f64)]| -> Vec<(f64, f64)> {
                l.iter().map(|&(t, y)| (t, y.clamp(lo, hi))).collect()
            };
            let mut chart = ChartBuilder::on(area)
                .caption(p.title, ("sans-serif", 17))
                .margin(10)
                .x_label_area_size(42)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..t_end, lo..hi)
                .map_err(draw_err(title))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(p.desc)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .draw()
                .map_err(draw_err(title))?;
            for (k, (label, line)) in p.limits.iter().enumerate() {
                let c = if label.starts_with("v = 0") || label.starts_with("boundary") {
                    ZERO
                } else {
                    LIMIT
                };
                let style = c.mix(1.0 - 0.3 * k as f64).stroke_width(2);
                chart
                    .draw_series(DashedLineSeries::new(clip(line), 7, 5, style))
                    .map_err(draw_err(title))?
                    .label(label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            }
            for (k, (label, line)) in p.data.iter().enumerate() {
                let c = COLORS[k % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(clip(line), c.stroke_width(2)))
                    .map_err(draw_err(title))?
                    .label(label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
            }
            if let (End::Hazard { .. }, Some(&(t, y))) = (&tr.end, p.data[0].1.last()) {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (t, y.clamp(lo, hi)),
                        6,
                        CX.filled(),
                    )))
                    .map_err(draw_err(title))?;
            }
            let pos = if p.range.is_some() {
                SeriesLabelPosition::LowerRight
            } else {
                SeriesLabelPosition::UpperRight
            };
            legend(&mut chart, pos, title)?;
        }
        Ok(())
    })?;
    let end = match &tr.end {
        End::Hazard { hazard } => format!(
            "hazard {}",
            serde_json::to_value(hazard)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default()
        ),
        End::LeadOutOfRange => "lead-out-of-range".into(),
        End::NoCommand { .. } => "no-command".into(),
        End::Horizon => "horizon".into(),
    };
    Ok(format!(
        "<figure class=\"trajectory\" data-cycles=\"{}\" data-t-end=\"{}\" data-end=\"{}\" data-limits=\"h_min headway v=0 v_max a_min a_max\">\n{img}\n<figcaption>{}</figcaption>\n</figure>\n",
        tr.command.len(),
        exact(t_end),
        escape(&end),
        escape(title)
    ))
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:left}\
.SAFE{color:#1a7f37;font-weight:bold}.UNSAFE{color:#cf222e;font-weight:bold}.INCONCLUSIVE{color:#9a6700;font-weight:bold}\
figure{margin:1em 0}figcaption{font-size:.9em;color:#555}code{font-size:.9em}";

/// Render the whole document.
pub fn render(input: &Input) -> Result<String, DrawError> {
    let r = input.results;
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n");
    h.push_str("<title>portcheck report</title>\n");
    let _ = writeln!(h, "<style>{STYLE}</style>\n</head>\n<body>");
    let s = &r.summary;
    let _ = writeln!(
        h,
        "<h1>portcheck report</h1>\n<p>{} {} · CBMC {} · {} jobs: {} SAFE, {} UNSAFE, {} INCONCLUSIVE · exit status {}</p>",
        escape(&r.tool.name),
        escape(&r.tool.version),
        escape(r.cbmc_version.as_deref().unwrap_or("-")),
        s.jobs,
        s.safe,
        s.unsafe_,
        s.inconclusive,
        r.exit_code
    );
    h.push_str("<table>\n<tr><th>controller</th><th>VHC</th><th>class</th><th>parameters</th><th>verdict</th><th>time</th></tr>\n");
    for (i, j) in r.jobs.iter().enumerate() {
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#job-{i}\">{}</a></td><td>{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td><td>{:.1} s</td></tr>",
            escape(&j.controller),
            escape(&j.vhc),
            j.class,
            escape(&j.params.label()),
            escape(&j.verdict),
            escape(&j.verdict),
            j.seconds
        );
    }
    h.push_str("</table>\n");

    for sv in &input.sets {
        let id = format!("set-{}-{}", sv.vhc, sv.class);
        let k = sv.model.vhc.k;
        let _ = writeln!(
            h,
            "<section class=\"safe-set\" id=\"{}\" data-vhc=\"{}\" data-class=\"{}\">\n<h2>Safe set of {} / {}</h2>\n<p><code>{}</code>: {} inequalities over z = [{}], certificate margin {:.1e}.</p>",
            escape(&id),
            escape(&sv.vhc),
            sv.class,
            escape(&sv.vhc),
            sv.class,
            escape(&sv.path.display().to_string()),
            sv.set.a.len(),
            escape(&sv.model.vhc.state_names().join(", ")),
            sv.set.certificate.margin
        );
        let zero = vec![0.0; k];
        let cuts: Vec<(f64, Slice)> = cut_speeds(&sv.model)
            .into_iter()
            .map(|vt| (vt, vh_slice(sv, vt, &zero)))
            .collect();
        let labelled: Vec<(String, Slice)> = cuts
            .iter()
            .map(|(vt, s)| (format!("v_T = {vt} m/s"), s.clone()))
            .collect();
        h.push_str(&slice_figure(
            sv,
            &format!(
                "{} / {}: cuts of S at zero buffered commands (h over v)",
                sv.vhc, sv.class
            ),
            &labelled,
            None,
            "cuts",
        )?);
        h.push_str(&cuts_3d(sv, &cuts)?);
        let pv = paper_speed(&sv.model);
        let note = if pv == PAPER_V_T {
            String::new()
        } else {
            format!(" (the lead of this class is slower than {PAPER_V_T} m/s: mid-range)")
        };
        let s20 = vh_slice(sv, pv, &zero);
        h.push_str(&slice_figure(
            sv,
            &format!(
                "{} / {}: slice at v_T = {pv} m/s, buffered commands 0{note}",
                sv.vhc, sv.class
            ),
            &[(format!("S at v_T = {pv} m/s"), s20)],
            None,
            "slice paper",
        )?);
        // The counterexamples of this set, each in the slice through it.
        for (i, j) in r.jobs.iter().enumerate() {
            let Some(cx) = &j.counterexample else {
                continue;
            };
            if j.vhc != sv.vhc || j.class != sv.class || cx.state.len() != sv.model.n {
                continue;
            }
            let z = &cx.state;
            let s = vh_slice(sv, z[VT], &z[3..]);
            h.push_str(&slice_figure(
                sv,
                &format!(
                    "{} / {}: slice through the counterexample of {} (v_T = {:.3} m/s{})",
                    sv.vhc,
                    sv.class,
                    j.controller,
                    z[VT],
                    if k > 0 {
                        let a: Vec<String> = z[3..].iter().map(|x| format!("{x:.3}")).collect();
                        format!(", a_1..a_k = {}", a.join(" "))
                    } else {
                        String::new()
                    }
                ),
                &[("S".into(), s)],
                Some((z[V], z[H], format!("counterexample (job {i})"))),
                "slice counterexample",
            )?);
        }
        h.push_str("</section>\n");
    }

    for (i, j) in r.jobs.iter().enumerate() {
        let _ = writeln!(
            h,
            "<section class=\"job\" id=\"job-{i}\" data-verdict=\"{}\">\n<h2>{} on {} / {} [{}]: <span class=\"{}\">{}</span></h2>",
            escape(&j.verdict),
            escape(&j.controller),
            escape(&j.vhc),
            j.class,
            escape(&j.params.label()),
            escape(&j.verdict),
            escape(&j.verdict)
        );
        // The consequence of an UNSAFE first (DESIGN.md 4.1), then its
        // counterexample; an UNSAFE's reason is that counterexample's text.
        if let Some(c) = &j.consequence {
            let _ = writeln!(
                h,
                "<p class=\"consequence\">Consequence: <strong>{}</strong>: {}</p>",
                escape(&c.label()),
                escape(&c.describe())
            );
        }
        match (&j.counterexample, &j.reason) {
            (Some(cx), _) => {
                let _ = writeln!(h, "<p>Counterexample: {}</p>", escape(&describe(cx)));
            }
            (None, Some(reason)) => {
                let _ = writeln!(h, "<p>{}</p>", escape(reason));
            }
            (None, None) => {}
        }
        let vhc = input
            .sets
            .iter()
            .find(|s| s.vhc == j.vhc && s.class == j.class)
            .map(|s| &s.model.vhc);
        if let (Some(Some(shown)), Some(vhc)) = (input.trajectories.get(i), vhc) {
            let tr = &shown.trajectory;
            let leaves = match tr.leaves_at(0.0) {
                Some(c) => format!("; leaves S at t = {:.1} s", tr.t[c]),
                None => String::new(),
            };
            h.push_str(&trajectory_figure(
                &format!(
                    "{} on {} / {}: closed loop from the counterexample, {}{leaves}; ends at t = {:.1} s: {}",
                    j.controller,
                    j.vhc,
                    j.class,
                    shown.scenario,
                    tr.duration(),
                    ending(&tr.end)
                ),
                tr,
                vhc,
            )?);
        }
        for n in input.notes.get(i).into_iter().flatten() {
            let _ = writeln!(h, "<p class=\"note\">{}</p>", escape(n));
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

/// Closed-loop cycles of a counterexample's time series: 5 s of driving.
pub fn default_cycles(m: &Model) -> usize {
    ((5.0 / m.vhc.t_s).ceil() as usize).clamp(10, 200)
}

/// Load the safe set of every (VHC, class) of the results and replay each
/// counterexample in closed loop with the controller of `planned` that made
/// it (matched by controller, VHC, class and parameters). What cannot be
/// loaded or replayed is a note in the report, not an error.
pub fn prepare<'a>(
    results: &'a Results,
    planned: &[crate::report::replayable::Replayable],
    cycles: Option<usize>,
) -> Input<'a> {
    let mut sets: Vec<SetView> = Vec::new();
    let mut notes: Vec<Vec<String>> = vec![Vec::new(); results.jobs.len()];
    for (i, j) in results.jobs.iter().enumerate() {
        if sets.iter().any(|s| s.vhc == j.vhc && s.class == j.class) {
            continue;
        }
        let loaded = crate::config::vhc::load(&j.vhc_file)
            .map_err(|e| e.to_string())
            .and_then(|f| {
                f.class(j.class)
                    .cloned()
                    .ok_or_else(|| format!("{} has no `{}` class", j.vhc_file.display(), j.class))
            })
            .and_then(|v| {
                SafeSet::load_for(&j.safe_set, &v)
                    .map(|s| (v, s))
                    .map_err(|e| e.to_string())
            });
        match loaded {
            Ok((v, set)) => sets.push(SetView {
                vhc: j.vhc.clone(),
                class: j.class,
                path: j.safe_set.clone(),
                model: Model::new(&v),
                set,
            }),
            Err(e) => notes[i].push(format!("safe set not shown: {e}")),
        }
    }
    let mut trajectories = vec![None; results.jobs.len()];
    for (i, j) in results.jobs.iter().enumerate() {
        let Some(cx) = &j.counterexample else {
            continue;
        };
        if let Some(w) = j.consequence.as_ref().and_then(|c| c.witness.as_ref()) {
            trajectories[i] = Some(Shown {
                scenario: w.scenario.clone(),
                trajectory: w.trajectory.clone(),
            });
            continue;
        }
        let Some(p) = planned.iter().find(|p| {
            p.controller == j.controller
                && p.vhc.name == j.vhc
                && p.vhc.class == j.class
                && *p.params == j.params
        }) else {
            notes[i].push(
                "no time series: the controller crate of this job was not found (run `cargo portcheck report` in it, \
                 or pass --manifest-path)"
                    .into(),
            );
            continue;
        };
        if cx.state.len() != p.model.n {
            notes[i].push("no time series: the counterexample does not fit the model".into());
            continue;
        }
        let n = cycles.unwrap_or_else(|| default_cycles(&p.model));
        match crate::report::trajectory::run(
            p.model,
            (p.set, p.reach),
            p.code,
            cx,
            n,
            &p.work_dir.join(format!("report-{i}")),
            std::time::Duration::from_secs(30),
        ) {
            Ok(tr) => {
                trajectories[i] = Some(Shown {
                    scenario: HELD.to_string(),
                    trajectory: tr,
                })
            }
            Err(e) => notes[i].push(format!("no time series: {e}")),
        }
    }
    Input {
        results,
        sets,
        trajectories,
        notes,
    }
}
