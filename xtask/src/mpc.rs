//! Explicit MPC of the case study (paper section V), exported to C.
//!
//! Design (one controller shipped to every VHC, designed on VHC1's model):
//! * model of DESIGN.md section 1 with VHC1's delay, no disturbance, lead at
//!   `a_T = 0` over the horizon; horizon `N = 5` commands;
//! * cost `sum_{t=1..N} (v_t - r_t)^2 + sum_{t=0..N-1} a_t^2`
//!   with the reference `r = min(v_d, h/t_hd)`. The min() makes the cost
//!   non-convex, so the problem is split into two convex mpQPs by the
//!   *initial* state: gap mode (`h <= t_hd*v_d`, `r_t = h_t/t_hd`) and
//!   speed mode (`h > t_hd*v_d`, `r_t = v_d`); the mode is kept over the
//!   horizon;
//! * constraints: `a_t in [a_min, a_max]` (hard) and the ODD state
//!   constraints `h_t >= h_min`, `h_t >= t_hmin*v_t`, `v_t in [v_min, v_max]`
//!   for `t = 1..N`, softened by one slack `eps >= 0` with an exact
//!   (linear, large) plus a small quadratic penalty, so that the QP is
//!   feasible at every state.
//!
//! Parameters: `theta = [v, v_T, h, a_1]` (the buffered command is known to
//! the controller). The explicit solution is computed by geometric
//! exploration: solve the QP at a point with clarabel, take the strongly
//! active set, derive the affine law and the critical region from the KKT
//! conditions (primal feasibility of the inactive rows, dual sign of the
//! active rows), step across each facet, repeat; a deterministic sampling
//! pass then fills any gap the facet steps missed. All geometry runs in
//! coordinates scaled by the ODD magnitudes. Neighbouring regions with the
//! same law are merged where their union is convex.
//!
//! Export ([`export_c`]): region arrays in SI units, sequential point
//! location after clamping into the design box; regions whose law is full
//! braking are left to the fallback, which is full braking.

use anyhow::{bail, Context, Result};
use nalgebra::{DMatrix, DVector};
use portcheck::config::model::{Model, H, V};
use portcheck::config::vhc::{self, ObjectClass, Vhc};
use portcheck::geometry::lp::{self, Outcome, Problem};
use std::collections::{HashSet, VecDeque};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Desired speed of the case study [m/s] (130 km/h), a compile-time constant of the C.
pub const V_D: f64 = 130.0 / 3.6;
/// Desired time gap of the case study [s].
pub const T_HD: f64 = 1.8;
/// Horizon (number of predicted commands).
pub const HORIZON: usize = 5;
/// Weight of the speed-tracking error.
const Q_SPEED: f64 = 1.0;
/// Weight of the command.
const R_CMD: f64 = 1.0;
/// Linear (exact-penalty) and quadratic weights of the state-constraint slack.
const RHO_LIN: f64 = 1e4;
const RHO_QUAD: f64 = 1e2;
/// A dual above this marks a row as (strongly) active.
const ACTIVE_TOL: f64 = 1e-6;
/// Regions with a smaller inscribed ball (scaled coordinates) are dropped.
const MIN_RADIUS: f64 = 1e-7;
/// Step across a facet (scaled coordinates).
const FACET_STEP: [f64; 3] = [1e-5, 1e-4, 1e-3];
/// Bound on the norm of a scaled parameter in the domain (unit box in 4-D).
const DOMAIN_RADIUS: f64 = 2.0;
/// Tolerance of point location (scaled coordinates; also written to the C).
pub const LOCATE_TOL: f64 = 1e-9;

/// Path of the generated C, relative to the workspace root.
pub const C_PATH: &str = "examples/acc-mpc/c/acc_mpc.c";
/// The VHC the controller is designed for.
pub const DESIGN_VHC: &str = "vhc/vhc1.toml";

/// Which reference the QP tracks (split of `min(v_d, h/t_hd)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// `h <= t_hd * v_d`: reference `h_t / t_hd`.
    Gap,
    /// `h > t_hd * v_d`: reference `v_d`.
    Speed,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Gap => "gap",
            Mode::Speed => "speed",
        }
    }

    pub fn of(theta: &[f64]) -> Mode {
        if theta[H] <= T_HD * V_D {
            Mode::Gap
        } else {
            Mode::Speed
        }
    }
}

/// The MPC design: model and constants.
#[derive(Debug, Clone)]
pub struct Design {
    pub vhc: Vhc,
    pub model: Model,
}

/// One parametric QP `min 1/2 x'Hx + (F th + c)'x  s.t.  G x <= w + S th`
/// with `x = [a_0 .. a_{N-1}, eps]` and `th` in scaled coordinates.
#[derive(Debug, Clone)]
pub struct Mpqp {
    pub mode: Mode,
    pub h: DMatrix<f64>,
    pub h_inv: DMatrix<f64>,
    pub f: DMatrix<f64>,
    pub c: DVector<f64>,
    pub g: DMatrix<f64>,
    pub w: DVector<f64>,
    pub s: DMatrix<f64>,
}

/// A critical region in scaled coordinates with the affine law of `a_0`.
#[derive(Debug, Clone)]
pub struct Region {
    pub mode: Mode,
    pub rows: Vec<Vec<f64>>,
    pub rhs: Vec<f64>,
    pub gain: Vec<f64>,
    pub offset: f64,
    pub active: Vec<usize>,
}

impl Region {
    fn contains(&self, th: &[f64], tol: f64) -> bool {
        self.rows
            .iter()
            .zip(&self.rhs)
            .all(|(r, b)| dot(r, th) <= b + tol)
    }
}

/// The explicit solution: regions of both modes (gap mode first).
#[derive(Debug, Clone)]
pub struct Explicit {
    pub regions: Vec<Region>,
    /// Critical regions found before merging.
    pub explored: usize,
    /// Sample points of the final coverage pass that no region contains.
    pub uncovered: usize,
    pub qps: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

impl Design {
    /// The case-study design on VHC1 (car), loaded from the workspace.
    pub fn case_study(root: &Path) -> Result<Design> {
        let path = root.join(DESIGN_VHC);
        let file = vhc::load(&path)
            .with_context(|| format!("loading the design VHC {}", path.display()))?;
        let vhc = file
            .class(ObjectClass::Car)
            .with_context(|| format!("{}: no [class.car]", path.display()))?
            .clone();
        Ok(Design::new(vhc))
    }

    pub fn new(vhc: Vhc) -> Design {
        let model = Model::new(&vhc);
        Design { vhc, model }
    }

    /// Number of parameters `[v, v_T, h, a_1..a_k]`.
    pub fn np(&self) -> usize {
        self.model.n
    }

    /// Scale of each parameter (parameter = scale * scaled coordinate).
    pub fn scale(&self) -> Vec<f64> {
        self.model.scale()
    }

    /// Box of the design domain (physical): ODD bounds of every parameter.
    pub fn domain_box(&self) -> (Vec<f64>, Vec<f64>) {
        let v = &self.vhc;
        let mut lo = vec![v.v_min, v.v_t_min, v.h_min];
        let mut hi = vec![v.v_max, v.v_t_max, v.h_max];
        lo.extend(std::iter::repeat_n(v.a_min, v.k));
        hi.extend(std::iter::repeat_n(v.a_max, v.k));
        (lo, hi)
    }

    /// The design domain of one mode, rows in scaled coordinates: the ODD of
    /// the design VHC and the mode's half-space.
    pub fn domain(&self, mode: Mode) -> (Vec<Vec<f64>>, Vec<f64>) {
        let (rows, rhs) = self.model.odd();
        let s = self.scale();
        let np = self.np();
        let mut out_rows = Vec::new();
        let mut out_rhs = Vec::new();
        let mut push = |row: Vec<f64>, b: f64| {
            let scaled: Vec<f64> = row.iter().zip(&s).map(|(r, s)| r * s).collect();
            let n = norm(&scaled);
            out_rows.push(scaled.iter().map(|x| x / n).collect());
            out_rhs.push(b / n);
        };
        for (r, b) in rows.into_iter().zip(rhs) {
            push(r, b);
        }
        let mut split = vec![0.0; np];
        match mode {
            Mode::Gap => {
                split[H] = 1.0;
                push(split, T_HD * V_D);
            }
            Mode::Speed => {
                split[H] = -1.0;
                push(split, -T_HD * V_D);
            }
        }
        (out_rows, out_rhs)
    }

    /// The rows of the domain box (scaled, as they appear in regions).
    fn box_rows(&self) -> Vec<(Vec<f64>, f64)> {
        let (rows, rhs) = self.domain(Mode::Gap);
        let (lo, hi) = self.domain_box();
        let sc = self.scale();
        rows.into_iter()
            .zip(rhs)
            .filter(|(r, b)| {
                let nz: Vec<usize> = (0..r.len()).filter(|&i| r[i] != 0.0).collect();
                nz.len() == 1 && {
                    let i = nz[0];
                    let bound = if r[i] > 0.0 { hi[i] } else { -lo[i] };
                    (b * sc[i] - bound).abs() <= 1e-12 * bound.abs().max(1.0)
                }
            })
            .collect()
    }

    /// The parametric QP of one mode.
    pub fn mpqp(&self, mode: Mode) -> Mpqp {
        let m = &self.model;
        let v = &self.vhc;
        let (n, np) = (m.n, m.n);
        let nx = HORIZON + 1;
        let eps = HORIZON;
        let sc = self.scale();
        // Prediction z_t = Phi_t th_phys + Gamma_t x (a_T = 0, w = 0).
        let mut phi = DMatrix::<f64>::identity(n, np);
        let mut gam = DMatrix::<f64>::zeros(n, nx);
        let mut hmat = DMatrix::<f64>::zeros(nx, nx);
        let mut fmat = DMatrix::<f64>::zeros(nx, np);
        let mut cvec = DVector::<f64>::zeros(nx);
        let mut g_rows: Vec<(DVector<f64>, f64, DVector<f64>)> = Vec::new(); // (G_i, w_i, S_i phys)
        for t in 0..HORIZON {
            // Hard command bounds.
            let mut e = DVector::zeros(nx);
            e[t] = 1.0;
            g_rows.push((e.clone(), v.a_max, DVector::zeros(np)));
            g_rows.push((-e, -v.a_min, DVector::zeros(np)));
        }
        for t in 1..=HORIZON {
            phi = &m.a * &phi;
            gam = &m.a * &gam;
            for i in 0..n {
                gam[(i, t - 1)] += m.b[i];
            }
            // Tracking error e_t = c'z_t - d.
            let mut cz = DVector::<f64>::zeros(n);
            cz[V] = 1.0;
            let d = match mode {
                Mode::Gap => {
                    cz[H] = -1.0 / T_HD;
                    0.0
                }
                Mode::Speed => V_D,
            };
            let gt = gam.transpose() * &cz; // nx
            let ft = phi.transpose() * &cz; // np
            hmat += &gt * gt.transpose() * (2.0 * Q_SPEED);
            fmat += &gt * ft.transpose() * (2.0 * Q_SPEED);
            cvec += &gt * (-2.0 * Q_SPEED * d);
            // Soft state constraints: coef'z_t >= lo - eps  <=>  -coef'Gam x - eps <= -lo + coef'Phi th.
            let mut soft = |coef: DVector<f64>, lo: f64| {
                let mut gi = -(gam.transpose() * &coef);
                gi[eps] = -1.0;
                let si = phi.transpose() * &coef;
                g_rows.push((gi, -lo, si));
            };
            let unit = |i: usize, x: f64| {
                let mut c = DVector::zeros(n);
                c[i] = x;
                c
            };
            soft(unit(H, 1.0), v.h_min);
            let mut gap = unit(H, 1.0);
            gap[V] = -v.t_hmin;
            soft(gap, 0.0);
            soft(unit(V, 1.0), v.v_min);
            soft(unit(V, -1.0), -v.v_max);
        }
        let mut e = DVector::zeros(nx);
        e[eps] = -1.0;
        g_rows.push((e, 0.0, DVector::zeros(np)));
        for t in 0..HORIZON {
            hmat[(t, t)] += 2.0 * R_CMD;
        }
        hmat[(eps, eps)] += 2.0 * RHO_QUAD;
        cvec[eps] += RHO_LIN;
        let hmat = (&hmat + hmat.transpose()) * 0.5;
        let h_inv = hmat
            .clone()
            .try_inverse()
            .expect("the QP Hessian is positive definite");
        let mrows = g_rows.len();
        let mut g = DMatrix::zeros(mrows, nx);
        let mut w = DVector::zeros(mrows);
        let mut s = DMatrix::zeros(mrows, np);
        for (i, (gi, wi, si)) in g_rows.into_iter().enumerate() {
            g.set_row(i, &gi.transpose());
            w[i] = wi;
            s.set_row(i, &si.transpose());
        }
        // Scaled parameters: th_phys = diag(sc) th.
        let dsc = DMatrix::from_diagonal(&DVector::from_vec(sc));
        Mpqp {
            mode,
            h: hmat,
            h_inv,
            f: fmat * &dsc,
            c: cvec,
            g,
            w,
            s: s * &dsc,
        }
    }

    /// The command of the MPC solved online at a physical state (mode from the state).
    pub fn online(&self, theta: &[f64]) -> Result<f64> {
        let qp = self.mpqp(Mode::of(theta));
        let th = self.to_scaled(theta);
        let (x, _) = qp.solve(&th)?;
        Ok(x[0])
    }

    pub fn to_scaled(&self, theta: &[f64]) -> Vec<f64> {
        theta.iter().zip(self.scale()).map(|(x, s)| x / s).collect()
    }
}

impl Mpqp {
    fn m(&self) -> usize {
        self.g.nrows()
    }

    /// Solve at a scaled parameter: primal solution and duals of the rows.
    pub fn solve(&self, th: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let th = DVector::from_column_slice(th);
        let q = &self.f * &th + &self.c;
        let rhs = &self.w + &self.s * &th;
        let p: Vec<Vec<f64>> = self
            .h
            .row_iter()
            .map(|r| r.iter().copied().collect())
            .collect();
        let g: Vec<Vec<f64>> = self
            .g
            .row_iter()
            .map(|r| r.iter().copied().collect())
            .collect();
        let out = lp::solve(&Problem {
            n: self.h.nrows(),
            p,
            q: q.iter().copied().collect(),
            g: &g,
            h: rhs.as_slice(),
            ..Default::default()
        });
        match out {
            Outcome::Optimal { x, dual, .. } => Ok((x, dual)),
            other => bail!("MPC QP not solved at {:?}: {other:?}", th.as_slice()),
        }
    }

    /// Critical region and law of the active set `act` (rows of G, LICQ assumed checked).
    fn region(&self, act: &[usize], domain: &(Vec<Vec<f64>>, Vec<f64>)) -> Option<Region> {
        let np = self.f.ncols();
        let ga = self.g.select_rows(act);
        let m = &ga * &self.h_inv * ga.transpose();
        let m_inv = m.try_inverse()?;
        let wa = self.w.select_rows(act);
        let sa = self.s.select_rows(act);
        // lambda = L th + l, x = K th + k.
        let l_mat = -&m_inv * (&sa + &ga * &self.h_inv * &self.f);
        let l_vec = -&m_inv * (&wa + &ga * &self.h_inv * &self.c);
        let k_mat = -&self.h_inv * (&self.f + ga.transpose() * &l_mat);
        let k_vec = -&self.h_inv * (&self.c + ga.transpose() * &l_vec);
        let mut rows = Vec::new();
        let mut rhs = Vec::new();
        let mut push = |row: Vec<f64>, b: f64| {
            // The scaled domain lies in the unit box, where |row.th| <= |row| * 2:
            // a row with a larger normalised rhs always holds (or never does).
            let n = norm(&row);
            if b.abs() > DOMAIN_RADIUS * n {
                return b >= 0.0;
            }
            rows.push(row.iter().map(|x| x / n).collect::<Vec<_>>());
            rhs.push(b / n);
            true
        };
        for i in 0..self.m() {
            if act.contains(&i) {
                continue;
            }
            // G_i (K th + k) <= w_i + S_i th
            let gi = self.g.row(i);
            let row: Vec<f64> = (0..np)
                .map(|j| (gi * k_mat.column(j))[0] - self.s[(i, j)])
                .collect();
            let b = self.w[i] - (gi * &k_vec)[0];
            if !push(row, b) {
                return None;
            }
        }
        for (a, _) in act.iter().enumerate() {
            // lambda_a >= 0
            let row: Vec<f64> = (0..np).map(|j| -l_mat[(a, j)]).collect();
            if !push(row, l_vec[a]) {
                return None;
            }
        }
        for (r, b) in domain.0.iter().zip(&domain.1) {
            push(r.clone(), *b);
        }
        let (rows, rhs) = prune(rows, rhs)?;
        // With a bound of a_0 active (rows 0: a_0 <= a_max, 1: -a_0 <= -a_min)
        // the law is that bound exactly; the KKT solve would add rounding noise.
        let (gain, offset) = if act.contains(&0) {
            (vec![0.0; np], self.w[0])
        } else if act.contains(&1) {
            (vec![0.0; np], -self.w[1])
        } else {
            ((0..np).map(|j| k_mat[(0, j)]).collect(), k_vec[0])
        };
        Some(Region {
            mode: self.mode,
            rows,
            rhs,
            gain,
            offset,
            active: act.to_vec(),
        })
    }

    /// Region of the optimum at `th`: strongly active set, LICQ enforced.
    fn region_at(&self, th: &[f64], domain: &(Vec<Vec<f64>>, Vec<f64>)) -> Result<Option<Region>> {
        let (x, dual) = self.solve(th)?;
        let thv = DVector::from_column_slice(th);
        let slack = &self.w + &self.s * &thv - &self.g * DVector::from_column_slice(&x);
        // Interior-point complementarity: slack * dual ~ mu, the larger one tells.
        let mut cand: Vec<usize> = (0..self.m())
            .filter(|&i| dual[i] > ACTIVE_TOL && dual[i] > slack[i])
            .collect();
        cand.sort_by(|&a, &b| dual[b].total_cmp(&dual[a]));
        // Keep a linearly independent subset, largest duals first.
        let mut act: Vec<usize> = Vec::new();
        for i in cand {
            let mut trial = act.clone();
            trial.push(i);
            let ga = self.g.select_rows(&trial);
            let sv = (&ga * ga.transpose()).symmetric_eigenvalues();
            if sv.iter().cloned().fold(f64::INFINITY, f64::min) > 1e-10 {
                act = trial;
            }
        }
        act.sort_unstable();
        Ok(self.region(&act, domain))
    }
}

/// Laws closer than this (scaled coordinates) are the same law.
const LAW_TOL: f64 = 1e-10;
/// LP tolerance of the merge tests (scaled coordinates).
const MERGE_TOL: f64 = 1e-9;

fn max_over(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Option<f64> {
    match lp::maximize(c, rows, rhs) {
        Outcome::Optimal { value, .. } => Some(value),
        Outcome::Infeasible => Some(f64::NEG_INFINITY),
        _ => None,
    }
}

/// `P u Q` as one polytope when the union is convex (Bemporad, Fukuda and
/// Torrisi 2001: the union is convex iff it equals its envelope, the rows of
/// each set that hold on the other), within the domain.
fn convex_union(
    p: &Region,
    q: &Region,
    domain: &(Vec<Vec<f64>>, Vec<f64>),
) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
    let holds_on = |row: &[f64], b: f64, other: &Region| {
        max_over(row, &other.rows, &other.rhs).is_some_and(|m| m <= b + MERGE_TOL)
    };
    let (mut env_rows, mut env_rhs) = (domain.0.clone(), domain.1.clone());
    let (mut out_p, mut out_q) = (Vec::new(), Vec::new());
    for (a, b) in [(p, q), (q, p)] {
        for (row, r) in a.rows.iter().zip(&a.rhs) {
            if holds_on(row, *r, b) {
                env_rows.push(row.clone());
                env_rhs.push(*r);
            } else if std::ptr::eq(a, p) {
                out_p.push((row.clone(), *r));
            } else {
                out_q.push((row.clone(), *r));
            }
        }
    }
    // Every point of the envelope outside P (it violates a row of P that Q
    // does not satisfy) must lie in Q.
    for (row, r) in &out_p {
        let mut pr = env_rows.clone();
        let mut pb = env_rhs.clone();
        pr.push(row.iter().map(|x| -x).collect());
        pb.push(-r);
        for (qrow, qr) in &out_q {
            if max_over(qrow, &pr, &pb)? > qr + MERGE_TOL {
                return None;
            }
        }
    }
    prune(env_rows, env_rhs)
}

/// Greedy merging of neighbouring regions with the same law whose union is
/// convex (the explicit law is unchanged; fewer regions to locate).
fn merge(regions: Vec<Region>, domain: &(Vec<Vec<f64>>, Vec<f64>)) -> Vec<Region> {
    let same_law = |a: &Region, b: &Region| {
        (a.offset - b.offset).abs() <= LAW_TOL
            && a.gain
                .iter()
                .zip(&b.gain)
                .all(|(x, y)| (x - y).abs() <= LAW_TOL)
    };
    // Neighbours share a facet plane with opposite normals.
    let adjacent = |a: &Region, b: &Region| {
        a.rows.iter().zip(&a.rhs).any(|(ra, ba)| {
            b.rows.iter().zip(&b.rhs).any(|(rb, bb)| {
                (ba + bb).abs() <= 1e-7 && ra.iter().zip(rb).all(|(x, y)| (x + y).abs() <= 1e-7)
            })
        })
    };
    let mut out: Vec<Region> = regions;
    loop {
        let mut merged_any = false;
        let mut i = 0;
        while i < out.len() {
            let mut j = i + 1;
            while j < out.len() {
                if same_law(&out[i], &out[j]) && adjacent(&out[i], &out[j]) {
                    if let Some((rows, rhs)) = convex_union(&out[i], &out[j], domain) {
                        out[i].rows = rows;
                        out[i].rhs = rhs;
                        out.remove(j);
                        merged_any = true;
                        continue;
                    }
                }
                j += 1;
            }
            i += 1;
        }
        if !merged_any {
            return out;
        }
    }
}

/// Remove duplicate and redundant rows; `None` when the region is not full-dimensional.
fn prune(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
    let (_, radius) = chebyshev(&rows, &rhs, None)?;
    if radius < MIN_RADIUS {
        return None;
    }
    let mut keep: Vec<bool> = vec![true; rows.len()];
    // Near-duplicates: keep the tighter one.
    for i in 0..rows.len() {
        for j in 0..i {
            if keep[j]
                && keep[i]
                && rows[i]
                    .iter()
                    .zip(&rows[j])
                    .all(|(a, b)| (a - b).abs() < 1e-12)
            {
                if rhs[i] < rhs[j] {
                    keep[j] = false;
                } else {
                    keep[i] = false;
                }
            }
        }
    }
    for j in 0..rows.len() {
        if !keep[j] {
            continue;
        }
        let mut r: Vec<Vec<f64>> = Vec::new();
        let mut b: Vec<f64> = Vec::new();
        for i in 0..rows.len() {
            if keep[i] {
                r.push(rows[i].clone());
                b.push(if i == j { rhs[i] + 1.0 } else { rhs[i] });
            }
        }
        if let Outcome::Optimal { value, .. } = lp::maximize(&rows[j], &r, &b) {
            if value <= rhs[j] + 1e-9 {
                keep[j] = false;
            }
        }
    }
    let rows_k: Vec<Vec<f64>> = rows
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(r, _)| r.clone())
        .collect();
    let rhs_k: Vec<f64> = rhs
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(r, _)| *r)
        .collect();
    Some((rows_k, rhs_k))
}

/// Chebyshev centre and radius of `{rows th <= rhs}` (rows of unit norm);
/// with `on = Some(j)`, of the facet `row_j th = rhs_j` within it.
fn chebyshev(rows: &[Vec<f64>], rhs: &[f64], on: Option<usize>) -> Option<(Vec<f64>, f64)> {
    let np = rows[0].len();
    let mut g = Vec::new();
    let mut h = Vec::new();
    let (mut e, mut f) = (Vec::new(), Vec::new());
    for (i, (r, b)) in rows.iter().zip(rhs).enumerate() {
        let mut row = r.clone();
        if Some(i) == on {
            row.push(0.0);
            e.push(row);
            f.push(*b);
            continue;
        }
        let nrm = match on {
            // Norm of the row projected onto the facet's plane.
            Some(j) => {
                let c = dot(r, &rows[j]);
                norm(
                    &r.iter()
                        .zip(&rows[j])
                        .map(|(x, y)| x - c * y)
                        .collect::<Vec<_>>(),
                )
            }
            None => 1.0,
        };
        row.push(nrm);
        g.push(row);
        h.push(*b);
    }
    let mut cap = vec![0.0; np + 1];
    cap[np] = 1.0;
    g.push(cap);
    h.push(1.0);
    let mut q = vec![0.0; np + 1];
    q[np] = -1.0;
    match lp::solve(&Problem {
        n: np + 1,
        q,
        g: &g,
        h: &h,
        e: &e,
        f: &f,
        ..Default::default()
    }) {
        Outcome::Optimal { x, .. } => {
            let r = x[np];
            Some((x[..np].to_vec(), r))
        }
        _ => None,
    }
}

/// Deterministic generator (splitmix64) for the coverage samples.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

impl Design {
    /// A deterministic sample of physical states in the ODD of the design VHC.
    pub fn sample_states(&self, rng: &mut Rng, n: usize) -> Vec<Vec<f64>> {
        let (lo, hi) = self.domain_box();
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let th: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| rng.range(*l, *h)).collect();
            if th[H] >= self.vhc.t_hmin * th[V] {
                out.push(th);
            }
        }
        out
    }

    /// Compute the explicit solution of both modes.
    pub fn explicit(&self, log: &mut dyn FnMut(&str)) -> Result<Explicit> {
        let mut regions = Vec::new();
        let mut qps = 0;
        let mut uncovered = 0;
        let mut explored = 0;
        for mode in [Mode::Gap, Mode::Speed] {
            let qp = self.mpqp(mode);
            let domain = self.domain(mode);
            let (c0, _) = chebyshev(&domain.0, &domain.1, None).context("empty design domain")?;
            let mut found: Vec<Region> = Vec::new();
            let mut seen: HashSet<Vec<usize>> = HashSet::new();
            let mut queue: VecDeque<Vec<f64>> = VecDeque::from([c0]);
            let mut explore = |queue: &mut VecDeque<Vec<f64>>,
                               found: &mut Vec<Region>,
                               qps: &mut usize|
             -> Result<()> {
                while let Some(th) = queue.pop_front() {
                    if found.iter().any(|r| r.contains(&th, 0.0)) {
                        continue;
                    }
                    *qps += 1;
                    let Some(reg) = qp.region_at(&th, &domain)? else {
                        continue;
                    };
                    if !seen.insert(reg.active.clone()) || !reg.contains(&th, 1e-7) {
                        continue;
                    }
                    for j in 0..reg.rows.len() {
                        // Facets on the domain boundary lead nowhere.
                        let on_domain = domain.0.iter().zip(&domain.1).any(|(r, b)| {
                            r.iter()
                                .zip(&reg.rows[j])
                                .all(|(x, y)| (x - y).abs() < 1e-12)
                                && (b - reg.rhs[j]).abs() < 1e-12
                        });
                        if on_domain {
                            continue;
                        }
                        let Some((cf, rf)) = chebyshev(&reg.rows, &reg.rhs, Some(j)) else {
                            continue;
                        };
                        if rf < MIN_RADIUS {
                            continue;
                        }
                        for step in FACET_STEP {
                            let p: Vec<f64> = cf
                                .iter()
                                .zip(&reg.rows[j])
                                .map(|(c, n)| c + step * n)
                                .collect();
                            queue.push_back(p);
                        }
                    }
                    found.push(reg);
                }
                Ok(())
            };
            explore(&mut queue, &mut found, &mut qps)?;
            // Coverage pass: sampled states that no region contains seed more exploration.
            let mut rng = Rng::new(0x5EED_0000 + mode as u64);
            let mut left = 0;
            for round in 0..4 {
                let pts: Vec<Vec<f64>> = self
                    .sample_states(&mut rng, 20_000)
                    .into_iter()
                    .filter(|th| Mode::of(th) == mode)
                    .map(|th| self.to_scaled(&th))
                    .filter(|th| !found.iter().any(|r| r.contains(th, LOCATE_TOL)))
                    .collect();
                left = pts.len();
                log(&format!(
                    "  {mode:?} mode: {} regions, round {round}: {left} uncovered samples",
                    found.len()
                ));
                if pts.is_empty() {
                    break;
                }
                queue.extend(pts);
                explore(&mut queue, &mut found, &mut qps)?;
            }
            uncovered += left;
            let before = found.len();
            let merged = merge(found, &domain);
            log(&format!(
                "  {mode:?} mode: {before} regions merged into {}",
                merged.len()
            ));
            explored += before;
            regions.extend(merged);
        }
        Ok(Explicit {
            explored,
            regions,
            uncovered,
            qps,
        })
    }
}

impl Explicit {
    /// Evaluate like the generated C (scaled input, first region wins); `None` = fallback.
    pub fn eval(&self, design: &Design, theta: &[f64]) -> Option<f64> {
        let th = design.to_scaled(theta);
        self.regions
            .iter()
            .find(|r| r.contains(&th, LOCATE_TOL))
            .map(|r| dot(&r.gain, &th) + r.offset)
    }
}

/// A double as a C literal with 17 significant digits (round-trips exactly).
fn c_num(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x }; // no "-0"
    format!("{x:.16e}")
}

/// The generated C source.
pub fn export_c(design: &Design, ex: &Explicit) -> String {
    let v = &design.vhc;
    let np = design.np();
    let sc = design.scale();
    // Regions whose law is full braking are left to the fallback, which is
    // full braking (check_header keeps ACC_MPC_FALLBACK == a_min).
    let full_brake = |r: &Region| {
        (r.offset - v.a_min).abs() <= LAW_TOL && r.gain.iter().all(|g| g.abs() <= LAW_TOL)
    };
    let listed: Vec<&Region> = ex.regions.iter().filter(|r| !full_brake(r)).collect();
    let nr = listed.len();
    let n_brake = ex.regions.len() - nr;
    // Inputs are clamped into the domain box first, so its rows hold by
    // construction and are left out of the export.
    let boxed = design.box_rows();
    let kept: Vec<Vec<usize>> = listed
        .iter()
        .map(|r| {
            (0..r.rows.len())
                .filter(|&i| !boxed.iter().any(|(b, c)| *b == r.rows[i] && *c == r.rhs[i]))
                .collect()
        })
        .collect();
    let nc_total: usize = kept.iter().map(|k| k.len()).sum();
    let nc_max = kept.iter().map(|k| k.len()).max().unwrap_or(0);
    let (lo, hi) = design.domain_box();
    let mut s = String::new();
    let list = |xs: &[f64]| xs.iter().map(|x| c_num(*x)).collect::<Vec<_>>().join(", ");
    // Rows and gains in physical units: no division at run time.
    let phys = |row: &[f64]| {
        row.iter()
            .zip(&sc)
            .map(|(r, s)| r / s)
            .collect::<Vec<f64>>()
    };
    writeln!(
        s,
        "/* GENERATED by `cargo xtask mpc` from {DESIGN_VHC} (source hash {}). Do not edit.\n\
         *\n\
         * Explicit MPC of the portcheck case study: {nr} regions of the state\n\
         * x = [v, v_T, h, a_1] (SI units, clamped into the design box), each\n\
         * {{ x : MPC_H x <= MPC_K }} with the law a = MPC_F x + MPC_G.\n\
         * Sequential point location, first region wins. The {n_brake} further regions\n\
         * whose law is full braking are not listed: the fallback brakes fully.\n\
         * Fixed design constants:\n\
         * v_d = 130 km/h, t_hd = 1.8 s, horizon N = {HORIZON}. See ../README.md.\n\
         */",
        v.source_hash()
    )
    .unwrap();
    s.push_str("#include \"acc_mpc.h\"\n\n");
    writeln!(s, "#define MPC_NR {nr}\n#define MPC_NX {np}\n#define MPC_NC_TOTAL {nc_total}\n#define MPC_NC_MAX {nc_max}").unwrap();
    writeln!(
        s,
        "/* Point-location tolerance (rows are unit vectors in coordinates scaled\n * by the ODD magnitudes [v_max, v_T_max, h_max, |a|max]). */\n#define MPC_TOL {}\n",
        c_num(LOCATE_TOL)
    )
    .unwrap();
    writeln!(
        s,
        "/* Design domain box (physical units); inputs are clamped into it. */"
    )
    .unwrap();
    writeln!(s, "static const double MPC_LO[MPC_NX] = {{{}}};", list(&lo)).unwrap();
    writeln!(
        s,
        "static const double MPC_HI[MPC_NX] = {{{}}};\n",
        list(&hi)
    )
    .unwrap();
    writeln!(
        s,
        "/* Number of inequalities of each region. */\nstatic const int MPC_NC[MPC_NR] = {{"
    )
    .unwrap();
    for chunk in kept.chunks(20) {
        let line: Vec<String> = chunk.iter().map(|k| k.len().to_string()).collect();
        writeln!(s, "    {},", line.join(", ")).unwrap();
    }
    s.push_str("};\n\n/* Region inequalities, one row per line, regions in order. */\n");
    s.push_str("static const double MPC_H[MPC_NC_TOTAL][MPC_NX] = {\n");
    for (i, (r, k)) in listed.iter().zip(&kept).enumerate() {
        writeln!(s, "    /* region {i}, {} mode */", r.mode.name()).unwrap();
        for &j in k {
            writeln!(s, "    {{{}}},", list(&phys(&r.rows[j]))).unwrap();
        }
    }
    s.push_str("};\n\nstatic const double MPC_K[MPC_NC_TOTAL] = {\n");
    for (i, (r, k)) in listed.iter().zip(&kept).enumerate() {
        let rhs: Vec<f64> = k.iter().map(|&j| r.rhs[j]).collect();
        writeln!(s, "    /* region {i} */ {},", list(&rhs)).unwrap();
    }
    s.push_str("};\n\n/* Affine law of each region: gain row and offset. */\n");
    s.push_str("static const double MPC_F[MPC_NR][MPC_NX] = {\n");
    for r in &listed {
        writeln!(s, "    {{{}}},", list(&phys(&r.gain))).unwrap();
    }
    s.push_str("};\n\nstatic const double MPC_G[MPC_NR] = {\n");
    for r in &listed {
        writeln!(s, "    {},", c_num(r.offset)).unwrap();
    }
    s.push_str("};\n\n");
    s.push_str(
        r#"/* x - x is 0 for finite x and NaN for NaN and infinities. */
static int mpc_finite(double x)
{
    double d = x - x;
    return d == d;
}

static double mpc_clamp(double x, double lo, double hi)
{
    if (x < lo)
        return lo;
    if (x > hi)
        return hi;
    return x;
}

double acc_mpc_step(double v, double v_T, double h, double a_1)
{
    double theta[MPC_NX];
    double x[MPC_NX];
    int i, r, c, ic;

    theta[0] = v;
    theta[1] = v_T;
    theta[2] = h;
    theta[3] = a_1;
    for (i = 0; i < MPC_NX; i++) {
        if (!mpc_finite(theta[i]))
            return ACC_MPC_FALLBACK;
        x[i] = mpc_clamp(theta[i], MPC_LO[i], MPC_HI[i]);
    }
    ic = 0;
    for (r = 0; r < MPC_NR; r++) {
        int inside = 1;
        for (c = 0; c < MPC_NC_MAX; c++) {
            const double *row;
            double lhs = 0.0;
            if (c >= MPC_NC[r])
                break;
            row = MPC_H[ic + c];
            for (i = 0; i < MPC_NX; i++)
                lhs += row[i] * x[i];
            if (lhs > MPC_K[ic + c] + MPC_TOL) {
                inside = 0;
                break;
            }
        }
        if (inside) {
            double a = MPC_G[r];
            for (i = 0; i < MPC_NX; i++)
                a += MPC_F[r][i] * x[i];
            return mpc_clamp(a, ACC_MPC_A_MIN, ACC_MPC_A_MAX);
        }
        ic += MPC_NC[r];
    }
    /* No region contains the (clamped) state: it is outside the design
     * domain (h < t_hmin * v). Brake fully. */
    return ACC_MPC_FALLBACK;
}
"#,
    );
    s
}

/// The header's design constants must match the design VHC.
fn check_header(root: &Path, design: &Design) -> Result<()> {
    let path = root.join("examples/acc-mpc/c/acc_mpc.h");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    for (name, want) in [
        ("ACC_MPC_A_MIN", design.vhc.a_min),
        ("ACC_MPC_A_MAX", design.vhc.a_max),
        ("ACC_MPC_FALLBACK", design.vhc.a_min),
    ] {
        let found = text
            .lines()
            .find_map(|l| l.strip_prefix(&format!("#define {name} ")))
            .and_then(|v| {
                v.trim()
                    .trim_matches(|c| c == '(' || c == ')')
                    .parse::<f64>()
                    .ok()
            });
        if found != Some(want) {
            bail!(
                "{}: `#define {name}` must be ({want}) to match {DESIGN_VHC}; found {found:?}",
                path.display()
            );
        }
    }
    Ok(())
}

/// States at which the generator compares its law with the online QP.
const SELF_CHECK_STATES: usize = 2000;
/// Largest accepted difference between explicit and online command [m/s^2].
/// The explicit law is exact KKT algebra; the bound is the interior-point
/// accuracy of the online QP at near-degenerate states (a bound weakly
/// active while the 1e4-weighted slack is active: errors up to ~4e-5 seen).
pub const AGREE_TOL: f64 = 1e-4;

/// Compare the explicit law with the QP solved online at sampled ODD states
/// (off the mode switch, where the law is discontinuous); the worst difference.
fn self_check(design: &Design, ex: &Explicit) -> Result<f64> {
    let mut rng = Rng::new(0xC4EC);
    let mut worst = 0.0_f64;
    for th in design.sample_states(&mut rng, SELF_CHECK_STATES) {
        if (th[H] - T_HD * V_D).abs() < 1e-6 {
            continue;
        }
        let online = design.online(&th)?;
        let explicit = ex.eval(design, &th).unwrap_or(design.vhc.a_min);
        let err = (online - explicit).abs();
        if err > AGREE_TOL {
            bail!("explicit MPC disagrees with the online QP at {th:?}: {explicit} vs {online}");
        }
        worst = worst.max(err);
    }
    Ok(worst)
}

/// The workspace root (parent of the xtask crate).
pub fn workspace_root() -> PathBuf {
    let xtask = Path::new(env!("CARGO_MANIFEST_DIR"));
    xtask
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Regenerate in memory and fail if the committed file is stale.
    #[arg(long)]
    pub check: bool,
}

/// `cargo xtask mpc [--check]`.
pub fn run(args: Args) -> Result<()> {
    let (root, check) = (workspace_root(), args.check);
    let root = root.as_path();
    let design = Design::case_study(root)?;
    check_header(root, &design)?;
    let t0 = std::time::Instant::now();
    let ex = design.explicit(&mut |m| eprintln!("{m}"))?;
    let worst = self_check(&design, &ex)?;
    let code = export_c(&design, &ex);
    let path: PathBuf = root.join(C_PATH);
    eprintln!(
        "explicit MPC: {} regions ({} critical regions before merging), {} lines of C, {} QPs, {} uncovered samples, \
         worst |explicit - online| {worst:.1e} m/s^2 at {SELF_CHECK_STATES} states, {:.1} s",
        ex.regions.len(),
        ex.explored,
        code.lines().count(),
        ex.qps,
        ex.uncovered,
        t0.elapsed().as_secs_f64()
    );
    if ex.uncovered > 0 {
        eprintln!(
            "warning: {} sampled ODD states are in no region (they get the fallback)",
            ex.uncovered
        );
    }
    if check {
        let old = std::fs::read_to_string(&path).unwrap_or_default();
        if old != code {
            bail!(
                "{} is stale: run `cargo xtask mpc` and commit the result",
                path.display()
            );
        }
        eprintln!("{} is up to date", path.display());
    } else {
        std::fs::write(&path, &code).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design() -> Design {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .unwrap()
            .to_path_buf();
        Design::case_study(&root).unwrap()
    }

    /// The committed C, compiled into the acc-mpc crate, gives the command of
    /// the QP solved online (same formulation, clarabel) at sampled ODD states.
    #[test]
    fn exported_c_matches_online_qp() {
        let d = design();
        let mut rng = Rng::new(7);
        let mut worst = 0.0_f64;
        let mut n = 0;
        for th in d.sample_states(&mut rng, 3000) {
            // The explicit law is discontinuous at the mode switch: keep off it.
            if (th[H] - T_HD * V_D).abs() < 1e-6 {
                continue;
            }
            let online = d.online(&th).unwrap();
            let c = acc_mpc::acc_mpc_step(th[0], th[1], th[2], th[3]);
            let err = (online - c).abs();
            assert!(
                err <= AGREE_TOL,
                "at {th:?}: online QP {online}, exported C {c}"
            );
            worst = worst.max(err);
            n += 1;
        }
        eprintln!("{n} states, worst |online - explicit| = {worst:.2e}");
    }

    /// Both modes are explored and boundary cases of the design hold.
    #[test]
    fn explicit_solution_covers_domain_and_brakes_when_needed() {
        let d = design();
        let ex = d.explicit(&mut |_| {}).unwrap();
        assert_eq!(ex.uncovered, 0);
        assert!(
            ex.regions.iter().any(|r| r.mode == Mode::Gap)
                && ex.regions.iter().any(|r| r.mode == Mode::Speed)
        );
        // Closing at 20 m/s on a near-standing lead at 30 m: full braking.
        let a = ex.eval(&d, &[25.0, 1.0, 30.0, 0.0]).unwrap();
        assert!((a - d.vhc.a_min).abs() < 1e-9, "{a}");
        // Free road below the set speed: accelerate.
        assert!(ex.eval(&d, &[20.0, 36.0, 219.0, 0.0]).unwrap() > 0.0);
        // The committed file is what the generator writes now (same as `cargo xtask mpc --check`).
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .unwrap()
            .to_path_buf();
        let committed = std::fs::read_to_string(root.join(C_PATH)).unwrap();
        assert!(
            committed == export_c(&d, &ex),
            "{C_PATH} is stale: run `cargo xtask mpc`"
        );
    }

    /// Closed loop on the design model (a_T = 0, w = 0): the MPC settles
    /// behind a slower lead near the desired time gap without leaving the ODD.
    #[test]
    fn closed_loop_follows_a_slower_lead() {
        let d = design();
        let mut z = vec![30.0, 20.0, 150.0, 0.0];
        let mut min_gap = f64::INFINITY;
        for _ in 0..(120.0 / d.vhc.t_s) as usize {
            let a = acc_mpc::acc_mpc_step(z[0], z[1], z[2], z[3]);
            z = d.model.step(&z, d.model.sat(a), 0.0, 0.0);
            min_gap = min_gap.min(z[H] - d.vhc.t_hmin * z[V]);
            assert!(z[H] >= d.vhc.h_min, "{z:?}");
        }
        assert!(min_gap >= 0.0, "time gap below t_hmin: {min_gap}");
        eprintln!("final state {z:?}, time gap {:.3} s", z[H] / z[V]);
        assert!((z[V] - 20.0).abs() < 0.05, "{z:?}");
        assert!((z[H] / z[V] - T_HD).abs() < 0.1, "{z:?}");
    }
}
