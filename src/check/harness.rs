//! CBMC harnesses and the native replay main, rendered from `templates/`.
//!
//! Three harnesses:
//! * [`cell`]: the fast path of [`crate::check`]: on a box (and the rows of
//!   `S` that cut it) the saturated command is finite and within a required
//!   range computed by LPs. No dynamics in the C: code is separated from
//!   geometry.
//! * [`step`] with [`StepState::Polytope`]: the whole closed-loop step of
//!   DESIGN.md section 1 on a region of `S` (the naive monolithic check).
//! * [`step`] with [`StepState::Concrete`]: the same step at one concrete
//!   state, with nondeterministic lead and disturbance; with
//!   [`StepState::Witness`] also the lead acceleration and disturbance are
//!   concrete, so CBMC only evaluates (seconds): counterexample confirmation.
//!
//! Numbers reach C as exact hex-float literals ([`hexf`]), so the C sees the
//! same doubles as Rust.
//!
//! Rounding: an expression `c_1*x_1 + ... + c_m*x_m` evaluated left to right
//! in double differs from its real value by at most
//! `gamma_m * sum |c_j x_j|` with `gamma_m = m u / (1 - m u)`, `u = 2^-53`
//! (Higham, Accuracy and Stability, eq. 3.5). We use the larger
//! `(m + 2) * 2u * sum |c_j| X_j` with `X_j` a bound on `|x_j|` (the
//! [`rounding_margin`]). Assumptions on the state are loosened by it (the
//! assumed set contains the real one), containment assertions are tightened
//! by it (a proved assertion holds in real arithmetic).

use crate::codegen::c_lit::hexf;
use crate::config::model::Model;
use crate::controller::ADAPTER_FN;
use minijinja::{context, Environment, Value};
use serde::Serialize;
use std::sync::OnceLock;

/// Entry point of every harness.
pub const ENTRY: &str = "portcheck_harness";
/// Property description prefixes of the harness assertions (each under
/// [`crate::cbmc::HARNESS_PREFIX`], so CBMC's output names them harness properties).
pub const FINITE: &str = "portcheck.finite";
pub const LOWER: &str = "portcheck.lower";
pub const UPPER: &str = "portcheck.upper";
pub const ROW: &str = "portcheck.row.";
pub const LIFTED: &str = "portcheck.lifted.";

const U: f64 = f64::EPSILON / 2.0;

fn env() -> &'static Environment<'static> {
    static ENV: OnceLock<Environment<'static>> = OnceLock::new();
    ENV.get_or_init(|| {
        let mut env = Environment::new();
        env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
        env.add_template("cell.c.j2", include_str!("../../templates/cell.c.j2"))
            .expect("cell template parses");
        env.add_template("step.c.j2", include_str!("../../templates/step.c.j2"))
            .expect("step template parses");
        env.add_template("replay.c.j2", include_str!("../../templates/replay.c.j2"))
            .expect("replay template parses");
        env.add_template(
            "contract.c.j2",
            include_str!("../../templates/contract.c.j2"),
        )
        .expect("contract template parses");
        env.add_template(
            "program_end.c.j2",
            include_str!("../../templates/program_end.c.j2"),
        )
        .expect("program_end template parses");
        env
    })
}

/// The definitions that make ending the program (`abort`, `exit`, ...) a
/// failure, for a harness that is not one of the templates here.
pub fn program_end() -> String {
    render("program_end.c.j2", minijinja::context! {})
}

fn render(name: &str, ctx: Value) -> String {
    // The templates are fixed and the context is built here: a failure is a bug.
    env()
        .get_template(name)
        .and_then(|t| t.render(ctx))
        .unwrap_or_else(|e| panic!("template {name}: {e:#}"))
}

/// The neighbouring doubles (one implementation for the harness bounds and
/// the interval type).
pub use portcheck_float::interval::{next_down, next_up};

/// Bound on the rounding error of `coef . x` in double for `|x_j| <= xmax_j`
/// (see the module docs), plus the rounding of adding a constant `rhs`.
pub fn rounding_margin(coef: &[f64], rhs: f64, xmax: &[f64]) -> f64 {
    let m = coef.iter().filter(|c| **c != 0.0).count();
    let mag: f64 = coef
        .iter()
        .zip(xmax)
        .map(|(c, x)| c.abs() * x.abs())
        .sum::<f64>()
        + rhs.abs();
    // The magnitude itself was summed in double: 1% extra covers that.
    (m as f64 + 2.0) * 2.0 * U * mag * 1.01 + f64::MIN_POSITIVE
}

/// `c0 * v0 + c1 * v1 + ...` over the non-zero coefficients (`0` if none).
fn linear_expr(coef: &[f64], var: impl Fn(usize) -> String) -> String {
    let terms: Vec<String> = coef
        .iter()
        .enumerate()
        .filter(|(_, c)| **c != 0.0)
        .map(|(j, c)| {
            if *c == 1.0 {
                var(j)
            } else {
                format!("{} * {}", hexf(*c), var(j))
            }
        })
        .collect();
    if terms.is_empty() {
        "0.0".into()
    } else {
        terms.join(" + ")
    }
}

fn z(j: usize) -> String {
    format!("pc_z{j}")
}

/// Names that end up in C comments: only identifiers get through.
fn safe_name(s: &str) -> String {
    if crate::config::vhc::is_identifier(s) {
        s.to_string()
    } else {
        "?".into()
    }
}

/// Who the harness is for (comments only).
#[derive(Debug, Clone)]
pub struct Meta {
    pub unit: String,
    pub vhc: String,
    pub class: String,
}

#[derive(Serialize)]
struct Coord {
    name: String,
    lo: String,
    hi: String,
    value: Option<String>,
    dec: String,
}

#[derive(Serialize)]
struct RowCtx {
    index: usize,
    expr: String,
    rhs: String,
    margin: String,
}

/// The nondeterministic coordinates of a box `[lo, hi]`.
fn box_coords(names: &[String], lo: &[f64], hi: &[f64]) -> Vec<Coord> {
    (0..lo.len())
        .map(|j| Coord {
            name: safe_name(&names[j]),
            lo: hexf(lo[j]),
            hi: hexf(hi[j]),
            value: None,
            dec: String::new(),
        })
        .collect()
}

/// A row `coef . z <= rhs` of the safe set, by its index in `S`.
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    pub index: usize,
    pub coef: &'a [f64],
    pub rhs: f64,
}

/// `row` as a loosened assumption over `pc_z*` with `|z_j| <= zmax_j`.
fn assumed_row(row: &Row, zmax: &[f64]) -> RowCtx {
    let margin = rounding_margin(row.coef, row.rhs, zmax);
    RowCtx {
        index: row.index,
        expr: linear_expr(row.coef, z),
        rhs: hexf(next_up(row.rhs + margin)),
        margin: format!("{margin:.3e}"),
    }
}

/// Inputs of a cell harness.
#[derive(Debug, Clone)]
pub struct Cell<'a> {
    pub id: String,
    pub band: usize,
    pub names: &'a [String],
    pub lo: &'a [f64],
    pub hi: &'a [f64],
    /// Rows of `S` that cut the box (assumed, loosened).
    pub rows: Vec<Row<'a>>,
    pub a_min: f64,
    pub a_max: f64,
    /// Range mode: assert `lo_req <= sat(a) - affine.z <= hi_req` (in real
    /// arithmetic: the double evaluation is tightened by its rounding bound;
    /// no affine part: `lo_req <= sat(a) <= hi_req`, exact comparisons).
    pub range: Option<(f64, f64)>,
    pub affine: Option<&'a [f64]>,
    /// Row mode: assert these lifted rows `z.coef + cmd*sat(a) <= rhs`
    /// (tightened by their rounding bound plus `extra_margin`).
    pub lifted: Vec<Lifted<'a>>,
    pub finite: Finite,
}

/// Who proves that the command is a finite number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finite {
    /// The harness asserts it (CBMC proves it).
    Asserted,
    /// The caller proved it on the harness's states (the goto evaluator's
    /// enclosures): no assertion.
    Proved,
}

/// A lifted row of [`crate::geometry::admissible`] to assert in a cell harness.
#[derive(Debug, Clone, Copy)]
pub struct Lifted<'a> {
    pub index: usize,
    pub z: &'a [f64],
    pub cmd: f64,
    pub rhs: f64,
    /// Added to the rounding bound (e.g. the rounding of the row itself).
    pub extra_margin: f64,
}

pub fn cell(meta: &Meta, c: &Cell) -> String {
    let zmax: Vec<f64> =
        c.lo.iter()
            .zip(c.hi)
            .map(|(l, h)| l.abs().max(h.abs()))
            .collect();
    let coords = box_coords(c.names, c.lo, c.hi);
    let rows: Vec<RowCtx> = c.rows.iter().map(|r| assumed_row(r, &zmax)).collect();
    let umax = c.a_min.abs().max(c.a_max.abs());
    let lifted: Vec<RowCtx> = c
        .lifted
        .iter()
        .map(|l| {
            let mut coef = l.z.to_vec();
            coef.push(l.cmd);
            let mut xmax = zmax.clone();
            xmax.push(umax);
            let margin = rounding_margin(&coef, l.rhs, &xmax) + l.extra_margin;
            RowCtx {
                index: l.index,
                expr: linear_expr(&coef, |j| if j < l.z.len() { z(j) } else { "pc_u".into() }),
                rhs: hexf(next_down(l.rhs - margin)),
                margin: format!("{margin:.3e}"),
            }
        })
        .collect();
    let (mut lo_req, mut hi_req) = c.range.unwrap_or((c.a_min, c.a_max));
    let mut affine_margin = 0.0;
    let affine = c.affine.filter(|l| l.iter().any(|x| *x != 0.0)).map(|l| {
        let mut coef = l.to_vec();
        coef.push(1.0);
        let mut xmax = zmax.clone();
        xmax.push(umax);
        affine_margin = rounding_margin(&coef, 0.0, &xmax);
        lo_req = next_up(lo_req + affine_margin);
        hi_req = next_down(hi_req - affine_margin);
        linear_expr(l, z)
    });
    render(
        "cell.c.j2",
        context! {
            cell_id => safe_name(&c.id), unit => safe_name(&meta.unit), vhc => safe_name(&meta.vhc),
            class => safe_name(&meta.class), band => c.band, adapter => ADAPTER_FN, n => c.lo.len(),
            coords => Value::from(minijinja::value::Serde(&coords)), rows => Value::from(minijinja::value::Serde(&rows)), a_min => hexf(c.a_min), a_max => hexf(c.a_max),
            a_min_dec => c.a_min.to_string(), a_max_dec => c.a_max.to_string(),
            assert_finite => c.finite == Finite::Asserted, range => c.range.is_some(), affine => affine.clone().unwrap_or_default(), affine_margin => format!("{affine_margin:.3e}"), lifted => Value::from(minijinja::value::Serde(&lifted)),
            lo_req => hexf(lo_req), hi_req => hexf(hi_req),
            lo_req_dec => format!("{lo_req:.17e}"), hi_req_dec => format!("{hi_req:.17e}"),
        },
    )
}

/// Where the state of a step harness comes from.
#[derive(Debug, Clone)]
pub enum StepState<'a> {
    /// One concrete state, any admissible lead acceleration and disturbance.
    Concrete(&'a [f64]),
    /// One concrete state, lead acceleration and disturbance (a witness to
    /// confirm: nothing is left for the solver to search).
    Witness { z: &'a [f64], a_t: f64, w: f64 },
    /// Any state in the box `[lo, hi]` that satisfies every row of `S`.
    Polytope { lo: &'a [f64], hi: &'a [f64] },
}

/// The closed-loop step of DESIGN.md section 1 with one assertion per row of
/// `S = {z : a z <= b}`.
pub fn step(meta: &Meta, model: &Model, a: &[Vec<f64>], b: &[f64], state: &StepState) -> String {
    let n = model.n;
    let v = &model.vhc;
    let names = v.state_names();
    let (zmax, coords, state_kind): (Vec<f64>, Vec<Coord>, String) = match state {
        StepState::Concrete(zc) | StepState::Witness { z: zc, .. } => (
            zc.iter().map(|x| x.abs()).collect(),
            (0..n)
                .map(|j| Coord {
                    name: safe_name(&names[j]),
                    lo: String::new(),
                    hi: String::new(),
                    value: Some(hexf(zc[j])),
                    dec: format!("{:.17e}", zc[j]),
                })
                .collect(),
            "Concrete state (counterexample confirmation).".into(),
        ),
        StepState::Polytope { lo, hi } => (
            lo.iter()
                .zip(hi.iter())
                .map(|(l, h)| l.abs().max(h.abs()))
                .collect(),
            box_coords(&names[..n], lo, hi),
            "Nondeterministic state in a box and in S (every row assumed).".into(),
        ),
    };
    let assumed: Vec<RowCtx> = match state {
        StepState::Concrete(_) | StepState::Witness { .. } => vec![],
        StepState::Polytope { .. } => a
            .iter()
            .zip(b)
            .enumerate()
            .map(|(i, (row, r))| {
                assumed_row(
                    &Row {
                        index: i,
                        coef: row,
                        rhs: *r,
                    },
                    &zmax,
                )
            })
            .collect(),
    };
    // Inputs: z (n), the saturated command, a_T, w; with magnitude bounds.
    let at_max = v.a_t_min.abs().max(v.a_t_max.abs());
    let w_max = v.w_min.abs().max(v.w_max.abs());
    let cmd_max = v.a_min.abs().max(v.a_max.abs());
    let mut next = Vec::with_capacity(n);
    let mut nmax = Vec::with_capacity(n); // bound on |z+_i| (incl. its own rounding)
    let mut nerr = Vec::with_capacity(n); // rounding bound of pc_n_i
    for i in 0..n {
        let mut coef: Vec<f64> = (0..n).map(|j| model.a[(i, j)]).collect();
        coef.extend([model.b[i], model.bf[i], model.e[i]]);
        let mut xmax = zmax.clone();
        xmax.extend([cmd_max, at_max, w_max]);
        let expr = linear_expr(&coef, |j| match j {
            j if j < n => z(j),
            j if j == n => "pc_s".into(),
            j if j == n + 1 => "pc_aT".into(),
            _ => "pc_w".into(),
        });
        let mag: f64 = coef.iter().zip(&xmax).map(|(c, x)| c.abs() * x).sum();
        let err = rounding_margin(&coef, 0.0, &xmax);
        next.push(expr);
        nmax.push(mag * 1.01 + err);
        nerr.push(err);
    }
    let asserted: Vec<RowCtx> = a
        .iter()
        .zip(b)
        .enumerate()
        .map(|(i, (row, r))| {
            let own = rounding_margin(row, *r, &nmax);
            let inherited: f64 =
                row.iter().zip(&nerr).map(|(c, e)| c.abs() * e).sum::<f64>() * 1.01;
            let margin = own + inherited;
            RowCtx {
                index: i,
                expr: linear_expr(row, |j| format!("pc_n{j}")),
                rhs: hexf(next_down(*r - margin)),
                margin: format!("{margin:.3e}"),
            }
        })
        .collect();
    let speed_limited = v.lead_model == crate::config::vhc::LeadModel::SpeedLimited;
    let vt_max_abs = v
        .v_t_min
        .abs()
        .max(v.v_t_max.abs())
        .max(zmax[crate::config::model::VT]);
    let (a_t_value, w_value) = match state {
        StepState::Witness { a_t, w, .. } => (hexf(*a_t), hexf(*w)),
        _ => (String::new(), String::new()),
    };
    let lead_tol = 4.0 * 2.0 * U * (vt_max_abs + v.t_s * at_max) + f64::MIN_POSITIVE;
    render(
        "step.c.j2",
        context! {
            unit => safe_name(&meta.unit), vhc => safe_name(&meta.vhc), class => safe_name(&meta.class),
            adapter => ADAPTER_FN, n, coords => Value::from(minijinja::value::Serde(&coords)), assumed => Value::from(minijinja::value::Serde(&assumed)),
            asserted => Value::from(minijinja::value::Serde(&asserted)), next, state_kind, speed_limited, a_t_value, w_value,
            a_t_min => hexf(v.a_t_min), a_t_max => hexf(v.a_t_max), t_s => hexf(v.t_s),
            v_t_min_loose => hexf(next_down(v.v_t_min - lead_tol)), v_t_max_loose => hexf(next_up(v.v_t_max + lead_tol)),
            lead_tol => format!("{lead_tol:.3e}"),
            w_min => hexf(v.w_min), w_max => hexf(v.w_max), a_min => hexf(v.a_min), a_max => hexf(v.a_max),
        },
    )
}

/// The modular harness of a controller that wraps a generated supervisor
/// ([`crate::check::contract::Contract`]): over the box `[lo, hi]` (it contains
/// `S`), the controller calls the supervisor's filter once with the current
/// state and returns its result unmodified. The supervisor's file is left
/// out of the build; this file defines its functions as the contract.
pub fn contract(
    meta: &Meta,
    names: &[String],
    lo: &[f64],
    hi: &[f64],
    a: (f64, f64),
    c: &crate::check::contract::Contract,
) -> String {
    let coords = box_coords(names, lo, hi);
    render(
        "contract.c.j2",
        context! {
            unit => safe_name(&meta.unit), vhc => safe_name(&meta.vhc), class => safe_name(&meta.class),
            adapter => ADAPTER_FN, n => lo.len(), coords => Value::from(minijinja::value::Serde(&coords)),
            prefix => safe_name(&c.prefix), header => c.header.clone(),
            supervisor_file => c.file.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
            a_min => hexf(a.0), a_max => hexf(a.1),
        },
    )
}

/// The replay main for states of dimension `n`.
pub fn replay_main(unit: &str, n: usize) -> String {
    render(
        "replay.c.j2",
        context! { unit => safe_name(unit), adapter => ADAPTER_FN, n },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harness_assertions_are_classified_as_harness_properties() {
        for d in [FINITE, LOWER, UPPER, ROW, LIFTED] {
            assert_eq!(
                crate::cbmc::PropertyKind::of("portcheck_harness.assertion.1", d),
                crate::cbmc::PropertyKind::Harness,
                "{d}"
            );
        }
    }

    #[test]
    fn margin_bounds_actual_rounding() {
        // Random sums: the double result is within the margin of an exact
        // (f64-pair compensated) evaluation.
        let mut s = 7u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let c: Vec<f64> = (0..4).map(|_| rnd() * 10.0).collect();
            let x: Vec<f64> = (0..4).map(|_| rnd() * 200.0).collect();
            let naive = c.iter().zip(&x).fold(0.0, |acc, (a, b)| acc + a * b);
            // exact-enough reference in i128 fixed point is overkill: use two-sum compensated.
            let (mut hi, mut lo) = (0.0f64, 0.0f64);
            for (a, b) in c.iter().zip(&x) {
                let p = a * b;
                let pe = a.mul_add(*b, -p);
                let t = hi + p;
                let e = if hi.abs() >= p.abs() {
                    (hi - t) + p
                } else {
                    (p - t) + hi
                };
                hi = t;
                lo += e + pe;
            }
            let exact = hi + lo;
            let m = rounding_margin(&c, 0.0, &x.iter().map(|v| v.abs()).collect::<Vec<_>>());
            assert!((naive - exact).abs() <= m, "{naive} {exact} {m}");
        }
    }

    #[test]
    fn templates_render() {
        let meta = Meta {
            unit: "ctl".into(),
            vhc: "vhc1".into(),
            class: "car".into(),
        };
        let names = vec!["v".to_string(), "v_T".into(), "h".into()];
        let row = [1.0, 0.0, -0.5];
        let c = cell(
            &meta,
            &Cell {
                id: "c0".into(),
                band: 0,
                names: &names,
                lo: &[1.0, 1.0, 5.0],
                hi: &[2.0, 2.0, 6.0],
                rows: vec![Row {
                    index: 3,
                    coef: &row,
                    rhs: 1.0,
                }],
                a_min: -4.0,
                a_max: 2.0,
                range: Some((-1.0, 0.5)),
                affine: None,
                lifted: vec![Lifted {
                    index: 2,
                    z: &row,
                    cmd: 0.25,
                    rhs: 3.0,
                    extra_margin: 0.0,
                }],
                finite: Finite::Asserted,
            },
        );
        assert!(
            c.contains("__CPROVER_assume(pc_z0 + -0x1p-1 * pc_z2 <= 0x1.0000000000"),
            "{c}"
        );
        assert!(
            c.contains("pc_d = pc_u;")
                && c.contains("pc_d >= -0x1p+0")
                && c.contains("portcheck_command(z)")
        );
        assert!(
            c.contains("pc_z0 + -0x1p-1 * pc_z2 + 0x1p-2 * pc_u <= 0x1.7ffffffff"),
            "{c}"
        );
        let r = replay_main("ctl", 4);
        assert!(r.contains("double z[4]"));
    }
}
