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

mod export;
pub mod regions;
pub mod robust;

use anyhow::{bail, Context, Result};
use export::*;
use nalgebra::{DMatrix, DVector};
use portcheck::config::model::{Model, H, V, VT};
use portcheck::config::vhc::{self, ObjectClass, Vhc};
use portcheck::geometry::lp::{self, Problem, Solution};
use regions::*;
use robust::Robust;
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

/// Which MPC the generator builds.
#[derive(Debug, Clone)]
pub enum Variant {
    /// examples/acc-mpc: the case study's MPC.
    Nominal,
    /// examples/acc-mpc-robust: plus the robust one-step constraint of a
    /// certified safe set, one mpQP per (mode, band of lead speeds).
    Robust(Box<Robust>),
}

/// The part of the parameter space one mpQP covers: a mode and (robust
/// variant) a band of lead speeds of the safe set's lifted rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Piece {
    pub mode: Mode,
    pub band: usize,
}

/// The MPC design: model and constants.
#[derive(Debug, Clone)]
pub struct Design {
    pub vhc: Vhc,
    pub model: Model,
    pub variant: Variant,
}

/// One parametric QP `min 1/2 x'Hx + (F th + c)'x  s.t.  G x <= w + S th`
/// with `x = [a_0 .. a_{N-1}, eps]` and `th` in scaled coordinates.
#[derive(Debug, Clone)]
pub struct Mpqp {
    pub piece: Piece,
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
    pub band: usize,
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
        Ok(Design::new(vhc, Variant::Nominal))
    }

    /// The robust design on the safe set at `set` (designed on the set's VHC).
    pub fn robust(root: &Path, set: &Path) -> Result<Design> {
        let (r, vhc) = Robust::load(root, set)?;
        Ok(Design::new(vhc, Variant::Robust(Box::new(r))))
    }

    pub fn new(vhc: Vhc, variant: Variant) -> Design {
        let model = Model::new(&vhc);
        Design {
            vhc,
            model,
            variant,
        }
    }

    /// The mpQPs of the design, in export order (gap mode first).
    pub fn pieces(&self) -> Vec<Piece> {
        let bands = match &self.variant {
            Variant::Nominal => 1,
            Variant::Robust(r) => r.bands(),
        };
        [Mode::Gap, Mode::Speed]
            .into_iter()
            .flat_map(|mode| (0..bands).map(move |band| Piece { mode, band }))
            .collect()
    }

    /// The piece a physical state belongs to (the first band at a border).
    pub fn piece_of(&self, theta: &[f64]) -> Piece {
        let band = match &self.variant {
            Variant::Nominal => 0,
            Variant::Robust(r) => r.band_of(theta),
        };
        Piece {
            mode: Mode::of(theta),
            band,
        }
    }

    /// States the design is meant for: the ODD, and (robust) the safe set.
    fn designed_for(&self, theta: &[f64]) -> bool {
        match &self.variant {
            Variant::Nominal => true,
            Variant::Robust(r) => r.set.contains(theta, 0.0),
        }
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

    /// The design domain of one piece, rows in scaled coordinates: the ODD of
    /// the design VHC, the mode's half-space and (robust) the band's slab.
    pub fn domain(&self, piece: Piece) -> (Vec<Vec<f64>>, Vec<f64>) {
        let mode = piece.mode;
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
        if let Variant::Robust(r) = &self.variant {
            let band = r.band(piece.band);
            let mut e = vec![0.0; np];
            if band.v_t_lo > self.vhc.v_t_min {
                e[VT] = -1.0;
                push(e.clone(), -band.v_t_lo);
            }
            if band.v_t_hi < self.vhc.v_t_max {
                e[VT] = 1.0;
                push(e, band.v_t_hi);
            }
        }
        (out_rows, out_rhs)
    }

    /// The rows of the domain box (scaled, as they appear in regions).
    fn box_rows(&self) -> Vec<(Vec<f64>, f64)> {
        let (rows, rhs) = self.domain(self.pieces()[0]);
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

    /// The parametric QP of one piece.
    pub fn mpqp(&self, piece: Piece) -> Mpqp {
        let mode = piece.mode;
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
        if let Variant::Robust(r) = &self.variant {
            g_rows.extend(r.qp_rows(piece.band, nx, &sc, &self.domain(piece)));
        }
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
            piece,
            h: hmat,
            h_inv,
            f: fmat * &dsc,
            c: cvec,
            g,
            w,
            s: s * &dsc,
        }
    }

    /// The command of the MPC solved online at a physical state (piece from the state).
    pub fn online(&self, theta: &[f64]) -> Result<f64> {
        let qp = self.mpqp(self.piece_of(theta));
        let th = self.to_scaled(theta);
        match qp.solve(&th)? {
            Some((x, _)) => Ok(x[0]),
            None => bail!("MPC QP infeasible at {theta:?}"),
        }
    }

    pub fn to_scaled(&self, theta: &[f64]) -> Vec<f64> {
        theta.iter().zip(self.scale()).map(|(x, s)| x / s).collect()
    }
}

impl Mpqp {
    fn m(&self) -> usize {
        self.g.nrows()
    }

    /// Solve at a scaled parameter: primal solution and duals of the rows
    /// (`None`: infeasible, outside the parameters the QP is defined on).
    pub fn solve(&self, th: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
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
            Solution::Optimal { x, dual, .. } => Ok(Some((x, dual))),
            Solution::Infeasible => Ok(None),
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
            mode: self.piece.mode,
            band: self.piece.band,
            rows,
            rhs,
            gain,
            offset,
            active: act.to_vec(),
        })
    }

    /// Region of the optimum at `th`: strongly active set, LICQ enforced.
    fn region_at(&self, th: &[f64], domain: &(Vec<Vec<f64>>, Vec<f64>)) -> Result<Option<Region>> {
        let Some((x, dual)) = self.solve(th)? else {
            return Ok(None);
        };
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

impl Design {
    /// A deterministic sample of physical states in the ODD of the design VHC.
    pub fn sample_states(&self, rng: &mut Rng, n: usize) -> Vec<Vec<f64>> {
        let (lo, hi) = self.domain_box();
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let th: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| rng.range(*l, *h)).collect();
            if th[H] >= self.vhc.t_hmin * th[V] && self.designed_for(&th) {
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
        for piece in self.pieces() {
            let mode = piece.mode;
            let qp = self.mpqp(piece);
            let domain = self.domain(piece);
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
            let mut rng = Rng::new(0x5EED_0000 + mode as u64 + 16 * piece.band as u64);
            let mut left = 0;
            for round in 0..4 {
                let pts: Vec<Vec<f64>> = self
                    .sample_states(&mut rng, 20_000)
                    .into_iter()
                    .filter(|th| self.piece_of(th) == piece)
                    .map(|th| self.to_scaled(&th))
                    .filter(|th| !found.iter().any(|r| r.contains(th, LOCATE_TOL)))
                    .collect();
                left = pts.len();
                log(&format!(
                    "  {mode:?} mode, band {}: {} regions, round {round}: {left} uncovered samples",
                    piece.band,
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
                "  {mode:?} mode, band {}: {before} regions merged into {}",
                piece.band,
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

#[derive(Debug, clap::Args)]
pub struct RobustArgs {
    /// The certified safe set the first command must keep the next state in
    /// (its VHC file beside it is the design VHC).
    #[arg(long, default_value = robust::DEFAULT_SET)]
    pub set: PathBuf,
    /// Regenerate in memory and fail if the committed file is stale.
    #[arg(long)]
    pub check: bool,
}

/// `cargo xtask mpc [--check]`.
pub fn run(args: Args) -> Result<()> {
    let root = workspace_root();
    let design = Design::case_study(&root)?;
    generate(&root, &design, args.check)
}

/// `cargo xtask mpc-robust [--set FILE] [--check]`.
pub fn run_robust(args: RobustArgs) -> Result<()> {
    let root = workspace_root();
    // A relative path names a file under the current directory, else under the workspace root.
    let set = [
        std::env::current_dir()?.join(&args.set),
        root.join(&args.set),
    ]
    .into_iter()
    .find(|p| p.exists())
    .with_context(|| format!("{}: no such safe-set file", args.set.display()))?;
    let design = Design::robust(&root, &set)?;
    generate(&root, &design, args.check)
}

/// Compute, self-check and write (or compare) a variant's C.
fn generate(root: &Path, design: &Design, check: bool) -> Result<()> {
    let design = design.clone();
    let target = design.target();
    check_header(root, &design)?;
    let t0 = std::time::Instant::now();
    let ex = design.explicit(&mut |m| eprintln!("{m}"))?;
    let worst = self_check(&design, &ex)?;
    let code = export_c(&design, &ex);
    let path: PathBuf = root.join(target.c_path);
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
                "{} is stale: run `{}` and commit the result",
                path.display(),
                target.command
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

    /// The committed robust C is what `cargo xtask mpc-robust --check`
    /// regenerates from the committed vhc1 car set.
    #[test]
    fn robust_c_is_current() {
        let root = workspace_root();
        let d = Design::robust(&root, &root.join(robust::DEFAULT_SET)).unwrap();
        let ex = d.explicit(&mut |_| {}).unwrap();
        assert_eq!(ex.uncovered, 0);
        let path = d.target().c_path;
        let committed = std::fs::read_to_string(root.join(path)).unwrap();
        assert!(
            committed == export_c(&d, &ex),
            "{path} is stale: run `cargo xtask mpc-robust`"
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
