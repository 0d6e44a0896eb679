//! Linear and quadratic programs: clarabel (general LPs and QPs) and one
//! dense dual simplex ([`maximize_box`], [`maximize_dense`]) for the many
//! small LPs of the safe-set engine and the network verifier.
//!
//! Interior-point and simplex optima are approximate. Decisions that soundness rests on
//! use [`upper_bound`]: a bound on `max c.x` that is valid whatever the
//! solver's accuracy, built from any dual vector and a bounding box of the
//! feasible set (weak duality with the residual charged to the box).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

/// Solution of an LP or QP.
#[derive(Debug, Clone, PartialEq)]
pub enum Solution {
    /// An (approximate) optimum: primal point, objective value, duals of the
    /// inequality rows (then of the equality rows).
    Optimal {
        x: Vec<f64>,
        value: f64,
        dual: Vec<f64>,
    },
    Infeasible,
    Unbounded,
    /// The solver gave up (iteration limit, numerical trouble).
    Failed(String),
}

impl Solution {
    pub fn optimal(&self) -> Option<(&[f64], f64)> {
        match self {
            Solution::Optimal { x, value, .. } => Some((x, *value)),
            _ => None,
        }
    }

    /// What the solver found, in words (for messages).
    pub fn describe(&self) -> String {
        match self {
            Solution::Optimal { value, .. } => format!("optimal (value {value:e})"),
            Solution::Infeasible => "infeasible".into(),
            Solution::Unbounded => "unbounded".into(),
            Solution::Failed(m) => format!("failed: {m}"),
        }
    }
}

/// A convex QP `min 1/2 x'Px + q'x  s.t.  G x <= h,  E x = f` (dense rows).
#[derive(Debug, Clone, Default)]
pub struct Problem<'a> {
    pub n: usize,
    /// Upper triangle of `P` is read; empty for an LP.
    pub p: Vec<Vec<f64>>,
    pub q: Vec<f64>,
    pub g: &'a [Vec<f64>],
    pub h: &'a [f64],
    pub e: &'a [Vec<f64>],
    pub f: &'a [f64],
}

fn csc(rows: &[&[f64]], ncols: usize) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(ncols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..ncols {
        for (i, r) in rows.iter().enumerate() {
            let x = r[j];
            if x != 0.0 {
                rowval.push(i);
                nzval.push(x);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), ncols, colptr, rowval, nzval)
}

pub fn solve(pb: &Problem) -> Solution {
    let n = pb.n;
    let mut rows: Vec<&[f64]> = pb.g.iter().map(|r| r.as_slice()).collect();
    rows.extend(pb.e.iter().map(|r| r.as_slice()));
    let mut b: Vec<f64> = pb.h.to_vec();
    b.extend_from_slice(pb.f);
    let a = csc(&rows, n);
    let p = if pb.p.is_empty() {
        CscMatrix::zeros((n, n))
    } else {
        // clarabel wants the upper triangle.
        let upper: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if j >= i { pb.p[i][j] } else { 0.0 })
                    .collect()
            })
            .collect();
        let refs: Vec<&[f64]> = upper.iter().map(|r| r.as_slice()).collect();
        csc(&refs, n)
    };
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if !pb.g.is_empty() {
        cones.push(NonnegativeConeT(pb.g.len()));
    }
    if !pb.e.is_empty() {
        cones.push(ZeroConeT(pb.e.len()));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("valid clarabel settings");
    let mut solver = match DefaultSolver::new(&p, &pb.q, &a, &b, &cones, settings) {
        Ok(s) => s,
        Err(e) => return Solution::Failed(format!("clarabel rejected the problem: {e}")),
    };
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Solution::Optimal {
            x: sol.x.clone(),
            value: sol.obj_val,
            dual: sol.z.clone(),
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Solution::Infeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => Solution::Unbounded,
        other => Solution::Failed(format!("clarabel stopped with {other}")),
    }
}

/// `max c.x  s.t.  rows x <= rhs`.
pub fn maximize(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Solution {
    let out = solve(&Problem {
        n: c.len(),
        q: c.iter().map(|x| -x).collect(),
        g: rows,
        h: rhs,
        ..Default::default()
    });
    match out {
        Solution::Optimal { x, value, dual } => Solution::Optimal {
            x,
            value: -value,
            dual,
        },
        o => o,
    }
}

/// [`maximize`] over a feasible set inside the box `[lo, hi]` (the rows
/// imply it, or it is part of the problem): the dense simplex
/// ([`maximize_box`]), whose set-up costs nothing beside clarabel's, with
/// clarabel on the rows and the box where it stalls. `Infeasible` only with
/// a ray that [`upper_bound`] certifies. The dual covers `rows` (the box's
/// duals are left out); like every optimum here it is approximate, so a
/// decision goes through [`upper_bound`] with the same box.
pub fn maximize_within(
    c: &[f64],
    rows: &[Vec<f64>],
    rhs: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> Solution {
    match maximize_box(c, rows, rhs, lo, hi) {
        Dense::Optimal { x, value, dual } => return Solution::Optimal { x, value, dual },
        Dense::Infeasible { ray }
            if upper_bound(&vec![0.0; c.len()], rows, rhs, &ray, lo, hi) < 0.0 =>
        {
            return Solution::Infeasible
        }
        _ => {}
    }
    maximize_boxed(c, rows, rhs, lo, hi)
}

/// Append the box `[lo, hi]` to `rows x <= rhs`, two rows per coordinate.
pub fn push_box(rows: &mut Vec<Vec<f64>>, rhs: &mut Vec<f64>, lo: &[f64], hi: &[f64]) {
    for j in 0..lo.len() {
        let mut e = vec![0.0; lo.len()];
        e[j] = 1.0;
        rows.push(e.clone());
        rhs.push(hi[j]);
        e[j] = -1.0;
        rows.push(e);
        rhs.push(-lo[j]);
    }
}

/// Clarabel on the rows and the box `[lo, hi]`, the dual truncated to the rows.
fn maximize_boxed(c: &[f64], rows: &[Vec<f64>], rhs: &[f64], lo: &[f64], hi: &[f64]) -> Solution {
    let (mut all, mut all_rhs) = (rows.to_vec(), rhs.to_vec());
    push_box(&mut all, &mut all_rhs, lo, hi);
    match maximize(c, &all, &all_rhs) {
        Solution::Optimal { x, value, mut dual } => {
            dual.truncate(rows.len());
            Solution::Optimal { x, value, dual }
        }
        other => other,
    }
}

/// A bound on `max { c.x : rows x <= rhs, lo <= x <= hi }` that holds for the
/// exact optimum whatever the accuracy of `dual` (weak duality: for `y >= 0`,
/// `c.x = y'(rows x) + (c - rows'y).x <= y'rhs + max_box (c - rows'y).x`).
/// The box must contain the feasible set. Rounding in this evaluation is
/// covered by a relative guard.
pub fn upper_bound(
    c: &[f64],
    rows: &[Vec<f64>],
    rhs: &[f64],
    dual: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> f64 {
    let n = c.len();
    let mut resid = c.to_vec();
    let mut bound = 0.0;
    let mut mag = 0.0;
    for (i, (row, r)) in rows.iter().zip(rhs).enumerate() {
        let y = dual.get(i).copied().unwrap_or(0.0).max(0.0);
        if y == 0.0 {
            continue;
        }
        bound += y * r;
        mag += (y * r).abs();
        for j in 0..n {
            resid[j] -= y * row[j];
            mag += (y * row[j]).abs() * lo[j].abs().max(hi[j].abs());
        }
    }
    for j in 0..n {
        let t = if resid[j] >= 0.0 {
            resid[j] * hi[j]
        } else {
            resid[j] * lo[j]
        };
        bound += t;
        mag += t.abs() + c[j].abs() * lo[j].abs().max(hi[j].abs());
    }
    // n-term dot products in f64: error below (n+2) * eps * magnitude.
    bound + (rows.len() + n + 4) as f64 * f64::EPSILON * mag
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x >= 1 and x + y <= 0.5 with y >= 0 has no point; dropping y >= 0
    /// leaves points (x = 1, y = -1), which the box [-2, 2]^2 holds.
    #[test]
    fn empty_region_is_certified_only_when_empty() {
        let (lo, hi) = (vec![-2.0, -2.0], vec![2.0, 2.0]);
        let rows = vec![vec![-1.0, 0.0], vec![1.0, 1.0], vec![0.0, -1.0]];
        let rhs = vec![-1.0, 0.5, 0.0];
        assert!(certify_empty(&rows, &rhs, &lo, &hi));
        assert!(!certify_empty(&rows[..2], &rhs[..2], &lo, &hi));
    }

    /// max 2(x + y) on x + y <= 1 in [0, 1]^2 is 2, on the facet itself: the
    /// parallel row's bound is 2 to rounding (and never below it); a `c`
    /// parallel to no row gets no bound from it.
    #[test]
    fn parallel_row_bounds_a_facet_to_rounding() {
        let (lo, hi) = (vec![0.0, 0.0], vec![1.0, 1.0]);
        let rows = vec![vec![1.0, 1.0], vec![-1.0, 0.0]];
        let rhs = vec![1.0, 0.0];
        let u = parallel_bound(&[2.0, 2.0 + 1e-15], &rows, &rhs, &lo, &hi);
        assert!((2.0..2.0 + 1e-12).contains(&u), "{u}");
        assert_eq!(
            parallel_bound(&[1.0, -1.0], &rows, &rhs, &lo, &hi),
            f64::INFINITY
        );
    }

    #[test]
    fn box_lp_and_rigorous_bound() {
        let rows = vec![
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![-1.0, 0.0],
            vec![0.0, -1.0],
            vec![1.0, 1.0],
        ];
        let rhs = vec![1.0, 1.0, 1.0, 1.0, 1.5];
        let out = maximize(&[1.0, 1.0], &rows, &rhs);
        let Solution::Optimal { value, dual, .. } = out else {
            panic!("{out:?}")
        };
        assert!((value - 1.5).abs() < 1e-7);
        let ub = upper_bound(&[1.0, 1.0], &rows, &rhs, &dual, &[-1.0, -1.0], &[1.0, 1.0]);
        assert!(ub >= 1.5 && ub < 1.5 + 1e-6, "{ub}");
        // A useless dual still gives a valid (box) bound.
        let ub0 = upper_bound(
            &[1.0, 1.0],
            &rows,
            &rhs,
            &[0.0; 5],
            &[-1.0, -1.0],
            &[1.0, 1.0],
        );
        assert!(ub0 >= 2.0);
    }

    #[test]
    fn infeasible_and_unbounded() {
        let rows = vec![vec![1.0], vec![-1.0]];
        assert_eq!(maximize(&[1.0], &rows, &[-1.0, -1.0]), Solution::Infeasible);
        assert_eq!(maximize(&[1.0], &[vec![-1.0]], &[0.0]), Solution::Unbounded);
    }

    #[test]
    fn qp_with_equality() {
        // min x^2 + y^2 s.t. x + y = 1
        let e = vec![vec![1.0, 1.0]];
        let out = solve(&Problem {
            n: 2,
            p: vec![vec![2.0, 0.0], vec![0.0, 2.0]],
            q: vec![0.0, 0.0],
            e: &e,
            f: &[1.0],
            ..Default::default()
        });
        let (x, _) = out.optimal().unwrap();
        assert!((x[0] - 0.5).abs() < 1e-7 && (x[1] - 0.5).abs() < 1e-7);
    }
}

/// Solution of the dense simplex [`maximize_box`].
#[derive(Debug, Clone, PartialEq)]
pub enum Dense {
    /// Vertex, value, duals of `rows` (the box's duals are left out:
    /// [`upper_bound`] charges the residual to the box).
    Optimal {
        x: Vec<f64>,
        value: f64,
        dual: Vec<f64>,
    },
    /// `ray >= 0` over `rows` with `ray' rows ~ 0` on the box and
    /// `ray' rhs < 0`: certify with `upper_bound(0, rows, rhs, ray, lo, hi) < 0`.
    Infeasible { ray: Vec<f64> },
    /// Iteration limit or a singular basis.
    Stalled,
}

/// `max c.x  s.t.  rows x <= rhs,  lo <= x <= hi` by a dense dual simplex,
/// for few variables and many rows (the hot paths of the safe-set engine
/// and of the network verifier, where clarabel's set-up per problem
/// dominates). The box gives a dual-feasible starting vertex, so there is no
/// phase 1. Nothing here is exact: a decision that soundness rests on must go
/// through [`upper_bound`] with the dual (optimum) or the ray (empty).
pub fn maximize_box(c: &[f64], rows: &[Vec<f64>], rhs: &[f64], lo: &[f64], hi: &[f64]) -> Dense {
    simplex::solve(c, rows, rhs, lo, hi, true).0
}

/// [`upper_bound`] with the dual `λ e_i` of each row `a_i` parallel to `c`
/// (`c = λ a_i + δ`, λ > 0, δ of rounding size): `λ b_i + max_box δ.x`.
/// An interior-point dual is only accurate to the solver's tolerance, and
/// its residual, charged to the box, can exceed a margin of 1e-9 when the
/// optimum lies on that very facet (code that tests `z ∈ S` with a small
/// tolerance asks exactly this); the single row gives the facet's bound to
/// rounding. `+inf` when no row is parallel.
pub fn parallel_bound(c: &[f64], rows: &[Vec<f64>], rhs: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let cc = dot(c, c);
    let mut best = f64::INFINITY;
    for (i, a) in rows.iter().enumerate() {
        // The row itself: its right-hand side, exactly.
        if a.as_slice() == c {
            best = best.min(rhs[i]);
            continue;
        }
        let (ca, aa) = (dot(c, a), dot(a, a));
        // cos² of the angle within 1e-12 of 1 (the bound is valid for any λ >= 0)
        if !(ca > 0.0 && ca * ca >= (1.0 - 1e-12) * cc * aa) {
            continue;
        }
        let mut y = vec![0.0; rows.len()];
        y[i] = ca / aa;
        best = best.min(upper_bound(c, rows, rhs, &y, lo, hi));
    }
    best
}

/// Rigorous bound on `max c.x` over `rows x <= rhs` within the box `[lo,
/// hi]`, which must contain every feasible point: the dense simplex's dual
/// (a vertex's, exact to rounding) through [`upper_bound`], clarabel's where
/// the simplex stalls; `None` when the rows are proved empty on the box
/// (a certified ray); `+inf` when neither solver answers.
pub fn bound_max(c: &[f64], rows: &[Vec<f64>], rhs: &[f64], lo: &[f64], hi: &[f64]) -> Option<f64> {
    let zero = vec![0.0; lo.len()];
    match maximize_box(c, rows, rhs, lo, hi) {
        Dense::Optimal { dual, .. } => return Some(upper_bound(c, rows, rhs, &dual, lo, hi)),
        Dense::Infeasible { ray } if upper_bound(&zero, rows, rhs, &ray, lo, hi) < 0.0 => {
            return None
        }
        _ => {}
    }
    match maximize_boxed(c, rows, rhs, lo, hi) {
        Solution::Optimal { dual, .. } => Some(upper_bound(c, rows, rhs, &dual, lo, hi)),
        _ => Some(f64::INFINITY),
    }
}

/// Rigorous: no point of the box `[lo, hi]` satisfies `rows . x <= rhs`
/// (a Farkas ray of the dense simplex, checked by [`upper_bound`]). `false`
/// means "not shown", never "not empty". A caller may use it to accept an
/// empty region only when the box contains every feasible point.
pub fn certify_empty(rows: &[Vec<f64>], rhs: &[f64], lo: &[f64], hi: &[f64]) -> bool {
    let zero = vec![0.0; lo.len()];
    matches!(maximize_box(&zero, rows, rhs, lo, hi),
        Dense::Infeasible { ray } if upper_bound(&zero, rows, rhs, &ray, lo, hi) < 0.0)
}

/// How often [`maximize_dense`] fell back to clarabel (diagnostics).
pub static FALLBACKS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// [`maximize`] by the dense simplex: the box is an artificial one, far
/// outside the rows' scale, that must not matter. An optimum whose dual
/// leans on it (unbounded, or a set beyond the box) and a stalled
/// iteration go to clarabel; `Infeasible` is returned only when the ray
/// certifies (rigorously, [`upper_bound`]) that no point of the artificial
/// box satisfies the rows. Its answers are used to shape a set (no soundness
/// at stake) and, through the dual, in [`upper_bound`].
pub fn maximize_dense(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Solution {
    let n = c.len();
    let reach = rows
        .iter()
        .zip(rhs)
        .map(|(r, b)| b.abs() / r.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300))
        .fold(0.0f64, f64::max);
    let big = 1e6 * (1.0 + reach.min(1e12));
    let (lo, hi) = (vec![-big; n], vec![big; n]);
    let (out, leans) = simplex::solve(c, rows, rhs, &lo, &hi, false);
    let cn = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    match out {
        Dense::Optimal { x, value, dual } if leans <= 1e-9 * (1.0 + cn) => {
            return Solution::Optimal { x, value, dual }
        }
        Dense::Infeasible { ray }
            if upper_bound(&vec![0.0; n], rows, rhs, &ray, &lo, &hi) < 0.0 =>
        {
            return Solution::Infeasible
        }
        _ => {}
    }
    FALLBACKS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    maximize(c, rows, rhs)
}

mod simplex {
    use super::Dense;

    /// Solve `B' y = c` / `B x = r` for an n x n basis by Gaussian elimination
    /// with partial pivoting; `None` when (numerically) singular.
    fn solve_basis(b: &[Vec<f64>], rhs: &[f64], transpose: bool) -> Option<Vec<f64>> {
        let n = rhs.len();
        let mut m: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let mut row: Vec<f64> = (0..n)
                    .map(|j| if transpose { b[j][i] } else { b[i][j] })
                    .collect();
                row.push(rhs[i]);
                row
            })
            .collect();
        for col in 0..n {
            let piv = (col..n).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
            if m[piv][col].abs() < 1e-13 {
                return None;
            }
            m.swap(col, piv);
            for i in 0..n {
                if i != col {
                    let f = m[i][col] / m[col][col];
                    if f != 0.0 {
                        for j in col..=n {
                            m[i][j] -= f * m[col][j];
                        }
                    }
                }
            }
        }
        Some((0..n).map(|i| m[i][n] / m[i][i]).collect())
    }

    /// The dual simplex on `rows` plus the box. Also returns how much the
    /// answer leans on the box: the largest box dual (optimum) or box weight
    /// of the ray (infeasible). `box_scale`: the box is part of the problem's
    /// scale (false for an artificial box, whose size must not loosen the
    /// feasibility tolerance).
    pub fn solve(
        c: &[f64],
        rows: &[Vec<f64>],
        rhs: &[f64],
        lo: &[f64],
        hi: &[f64],
        box_scale: bool,
    ) -> (Dense, f64) {
        let n = c.len();
        let m = rows.len();
        // Constraint k < m is a row; m + j is x_j <= hi_j; m + n + j is -x_j <= -lo_j.
        let row = |k: usize| -> (Vec<f64>, f64) {
            if k < m {
                (rows[k].clone(), rhs[k])
            } else if k < m + n {
                let mut r = vec![0.0; n];
                r[k - m] = 1.0;
                (r, hi[k - m])
            } else {
                let mut r = vec![0.0; n];
                r[k - m - n] = -1.0;
                (r, -lo[k - m - n])
            }
        };
        let norms: Vec<f64> = rows
            .iter()
            .map(|r| r.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300))
            .collect();
        let mut basis: Vec<usize> = (0..n)
            .map(|j| if c[j] >= 0.0 { m + j } else { m + n + j })
            .collect();
        let mut scale = 1.0 + rhs.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        if box_scale {
            scale += hi.iter().chain(lo).fold(0.0f64, |a, b| a.max(b.abs()));
        }
        let feas = 1e-11 * scale;
        for _iter in 0..(50 + 10 * (m + n)) {
            let bm: Vec<Vec<f64>> = basis.iter().map(|&k| row(k).0).collect();
            let bb: Vec<f64> = basis.iter().map(|&k| row(k).1).collect();
            let Some(x) = solve_basis(&bm, &bb, false) else {
                return (Dense::Stalled, 0.0);
            };
            let Some(y) = solve_basis(&bm, c, true) else {
                return (Dense::Stalled, 0.0);
            };
            // Most violated constraint (rows scaled by their norm; box rows have norm 1).
            let mut worst: Option<(usize, f64)> = None;
            let mut consider = |k: usize, v: f64| {
                if v > feas && !basis.contains(&k) && worst.is_none_or(|(_, w)| v > w) {
                    worst = Some((k, v));
                }
            };
            for k in 0..m {
                let v =
                    (rows[k].iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() - rhs[k]) / norms[k];
                consider(k, v);
            }
            for j in 0..n {
                consider(m + j, x[j] - hi[j]);
                consider(m + n + j, lo[j] - x[j]);
            }
            let Some((enter, _)) = worst else {
                let mut dual = vec![0.0; m];
                let mut leans = 0.0f64;
                for (i, &k) in basis.iter().enumerate() {
                    if k < m {
                        dual[k] = y[i].max(0.0);
                    } else {
                        leans = leans.max(y[i].abs());
                    }
                }
                let value = c.iter().zip(&x).map(|(p, q)| p * q).sum();
                return (Dense::Optimal { x, value, dual }, leans);
            };
            // A_enter = sum u_i B_i; dual ratio test keeps y >= 0.
            let (a_enter, _) = row(enter);
            let Some(u) = solve_basis(&bm, &a_enter, true) else {
                return (Dense::Stalled, 0.0);
            };
            let mut leave: Option<(usize, f64)> = None;
            for i in 0..n {
                if u[i] > 1e-12 {
                    let t = y[i].max(0.0) / u[i];
                    if leave.is_none_or(|(_, tb)| t < tb) {
                        leave = Some((i, t));
                    }
                }
            }
            match leave {
                Some((i, _)) => basis[i] = enter,
                None => {
                    // Farkas: e_enter - sum u_i e_{B_i} (all u_i <= 0), box rows folded out.
                    let mut ray = vec![0.0; m];
                    let mut leans = if enter < m { 0.0 } else { 1.0f64 };
                    if enter < m {
                        ray[enter] = 1.0;
                    }
                    for (i, &k) in basis.iter().enumerate() {
                        if k < m {
                            ray[k] += (-u[i]).max(0.0);
                        } else {
                            leans = leans.max((-u[i]).max(0.0));
                        }
                    }
                    return (Dense::Infeasible { ray }, leans);
                }
            }
        }
        (Dense::Stalled, 0.0)
    }
}

#[cfg(test)]
mod dense_tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The dense LP agrees with clarabel on random bounded LPs, and its
        /// dual gives a valid rigorous bound.
        #[test]
        fn dense_matches_clarabel(
            cuts in prop::collection::vec((prop::array::uniform4(-1.0f64..1.0), -0.2f64..1.0), 0..30),
            c in prop::array::uniform4(-1.0f64..1.0),
        ) {
            let mut rows = Vec::new();
            let mut rhs = Vec::new();
            for i in 0..4 {
                let mut e = vec![0.0; 4]; e[i] = 1.0; rows.push(e.clone()); rhs.push(1.0);
                e[i] = -1.0; rows.push(e); rhs.push(1.0);
            }
            for (r, b) in cuts { rows.push(r.to_vec()); rhs.push(b); }
            let a = maximize(&c, &rows, &rhs);
            let d = maximize_dense(&c, &rows, &rhs);
            match (&a, &d) {
                (Solution::Optimal { value: va, .. }, Solution::Optimal { value: vd, dual, .. }) => {
                    prop_assert!((va - vd).abs() < 1e-6, "{} vs {}", va, vd);
                    let ub = upper_bound(&c, &rows, &rhs, dual, &[-1.0; 4], &[1.0; 4]);
                    prop_assert!(ub >= *va - 1e-7 && ub <= va + 1e-6, "ub {} va {}", ub, va);
                }
                (Solution::Infeasible, Solution::Infeasible) => {}
                _ => prop_assert!(false, "{:?} vs {:?}", a, d),
            }
        }
    }
}

#[cfg(test)]
mod box_tests {
    use super::*;

    #[test]
    fn box_lp_and_infeasible() {
        let rows = vec![vec![1.0, 1.0], vec![-1.0, 2.0]];
        let Dense::Optimal { x, value, dual } =
            maximize_box(&[1.0, 1.0], &rows, &[1.5, 1.0], &[-1.0, -1.0], &[1.0, 1.0])
        else {
            panic!()
        };
        assert!((value - 1.5).abs() < 1e-12, "{x:?}");
        let ub = upper_bound(
            &[1.0, 1.0],
            &rows,
            &[1.5, 1.0],
            &dual,
            &[-1.0, -1.0],
            &[1.0, 1.0],
        );
        assert!(ub >= 1.5 && ub < 1.5 + 1e-9, "{ub}");
        // x0 >= 0.5 and x0 <= 0.2: empty
        let rows = vec![vec![-1.0, 0.0], vec![1.0, 0.0]];
        let Dense::Infeasible { ray } =
            maximize_box(&[0.0, 1.0], &rows, &[-0.5, 0.2], &[-1.0, -1.0], &[1.0, 1.0])
        else {
            panic!()
        };
        assert!(
            upper_bound(
                &[0.0, 0.0],
                &rows,
                &[-0.5, 0.2],
                &ray,
                &[-1.0, -1.0],
                &[1.0, 1.0]
            ) < 0.0
        );
    }

    #[test]
    fn box_lp_agrees_with_clarabel_on_random_polytopes() {
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..200 {
            let n = 4;
            let rows: Vec<Vec<f64>> = (0..30).map(|_| (0..n).map(|_| rnd()).collect()).collect();
            let rhs: Vec<f64> = (0..30).map(|_| 0.3 + rnd()).collect();
            let c: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let (lo, hi) = (vec![-10.0; n], vec![10.0; n]);
            let mut all = rows.clone();
            let mut all_rhs = rhs.clone();
            for j in 0..n {
                let mut r = vec![0.0; n];
                r[j] = 1.0;
                all.push(r.clone());
                all_rhs.push(10.0);
                r[j] = -1.0;
                all.push(r);
                all_rhs.push(10.0);
            }
            match (
                maximize_box(&c, &rows, &rhs, &lo, &hi),
                maximize(&c, &all, &all_rhs),
            ) {
                (Dense::Optimal { value, .. }, Solution::Optimal { value: v2, .. }) => {
                    assert!((value - v2).abs() < 1e-6, "{value} vs {v2}")
                }
                (Dense::Infeasible { .. }, Solution::Infeasible) => {}
                (Dense::Stalled, _) => {}
                (_, r) => panic!("disagree with clarabel: {r:?}"),
            }
        }
    }

    /// On the LPs above, `maximize_within` over the rows alone and the box
    /// gives clarabel's optimum over the rows and the box, a dual whose
    /// `upper_bound` holds that optimum, and `Infeasible` only where
    /// clarabel finds none; its clarabel branch (rows and box, the dual cut
    /// to the rows) bounds the optimum too.
    #[test]
    fn maximize_within_agrees_with_clarabel_and_bounds_rigorously() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut optimal, mut infeasible) = (0, 0);
        for i in 0..200 {
            let n = 4;
            // Mostly feasible for even i, mostly empty for odd i.
            let offset = if i % 2 == 0 { 0.45 } else { 0.1 };
            let rows: Vec<Vec<f64>> = (0..30).map(|_| (0..n).map(|_| rnd()).collect()).collect();
            let rhs: Vec<f64> = (0..30).map(|_| offset + rnd()).collect();
            let c: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let (lo, hi) = (vec![-10.0; n], vec![10.0; n]);
            let reference = maximize_boxed(&c, &rows, &rhs, &lo, &hi);
            match (maximize_within(&c, &rows, &rhs, &lo, &hi), &reference) {
                (
                    Solution::Optimal { value, dual, .. },
                    Solution::Optimal {
                        value: v2,
                        dual: d2,
                        ..
                    },
                ) => {
                    assert!((value - v2).abs() < 1e-6, "{value} vs {v2}");
                    assert_eq!((dual.len(), d2.len()), (rows.len(), rows.len()));
                    for d in [&dual, d2] {
                        assert!(upper_bound(&c, &rows, &rhs, d, &lo, &hi) >= v2 - 1e-7);
                    }
                    optimal += 1;
                }
                (Solution::Infeasible, Solution::Infeasible) => infeasible += 1,
                (got, r) => panic!("{got:?} where clarabel finds {r:?}"),
            }
        }
        assert!(
            optimal > 20 && infeasible > 20,
            "{optimal} optimal, {infeasible} infeasible"
        );
    }

    #[test]
    fn dense_without_box_detects_unbounded_and_infeasible() {
        // max x s.t. -x <= 0: unbounded (the artificial box must not answer).
        assert_eq!(
            maximize_dense(&[1.0], &[vec![-1.0]], &[0.0]),
            Solution::Unbounded
        );
        let rows = vec![vec![1.0], vec![-1.0]];
        assert_eq!(
            maximize_dense(&[1.0], &rows, &[-1.0, -1.0]),
            Solution::Infeasible
        );
        // Bounded in the objective's direction only: an optimum.
        let out = maximize_dense(&[1.0, 0.0], &[vec![1.0, 0.0]], &[2.0]);
        assert!(
            matches!(out, Solution::Optimal { value, .. } if (value - 2.0).abs() < 1e-12),
            "{out:?}"
        );
    }
}
