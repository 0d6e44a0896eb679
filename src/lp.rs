//! Linear and quadratic programs, solved with clarabel.
//!
//! Interior-point optima are approximate. Decisions that soundness rests on
//! use [`upper_bound`]: a bound on `max c.x` that is valid whatever the
//! solver's accuracy, built from any dual vector and a bounding box of the
//! feasible set (weak duality with the residual charged to the box).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

/// Outcome of an LP or QP.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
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

impl Outcome {
    pub fn optimal(&self) -> Option<(&[f64], f64)> {
        match self {
            Outcome::Optimal { x, value, .. } => Some((x, *value)),
            _ => None,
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

pub fn solve(pb: &Problem) -> Outcome {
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
        Err(e) => return Outcome::Failed(format!("clarabel rejected the problem: {e:?}")),
    };
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Outcome::Optimal {
            x: sol.x.clone(),
            value: sol.obj_val,
            dual: sol.z.clone(),
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Outcome::Infeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => Outcome::Unbounded,
        other => Outcome::Failed(format!("clarabel stopped with {other:?}")),
    }
}

/// `max c.x  s.t.  rows x <= rhs`.
pub fn maximize(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Outcome {
    let out = solve(&Problem {
        n: c.len(),
        q: c.iter().map(|x| -x).collect(),
        g: rows,
        h: rhs,
        ..Default::default()
    });
    match out {
        Outcome::Optimal { x, value, dual } => Outcome::Optimal {
            x,
            value: -value,
            dual,
        },
        o => o,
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
        let Outcome::Optimal { value, dual, .. } = out else {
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
        assert_eq!(maximize(&[1.0], &rows, &[-1.0, -1.0]), Outcome::Infeasible);
        assert_eq!(maximize(&[1.0], &[vec![-1.0]], &[0.0]), Outcome::Unbounded);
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

/// A dense active-set (primal simplex) LP for few variables and many rows,
/// used on the hot paths of the safe-set engine, where clarabel's set-up per
/// problem dominates. Its answers are used in two ways only: to shape a set
/// (no soundness at stake) and, through its dual vector, in [`upper_bound`],
/// which is rigorous whatever the quality of the dual. On failure
/// (iteration cap) it falls back to clarabel.
/// How often [`maximize_dense`] fell back to clarabel (diagnostics).
pub static FALLBACKS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

pub fn maximize_dense(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Outcome {
    match active_set::solve(c, rows, rhs) {
        Some(out) => out,
        None => {
            FALLBACKS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            maximize(c, rows, rhs)
        }
    }
}

mod active_set {
    use super::Outcome;
    use nalgebra::{DMatrix, DVector};

    const EPS: f64 = 1e-11;

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// `None` when the iteration cap is hit (degenerate cycling).
    pub fn solve(c: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> Option<Outcome> {
        let n = c.len();
        // Phase 1: max -t  s.t.  rows x - t <= rhs,  -t <= 1, from x = 0.
        let mut r1: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| {
                let mut x = r.clone();
                x.push(-1.0);
                x
            })
            .collect();
        let mut b1 = rhs.to_vec();
        let mut lim = vec![0.0; n + 1];
        lim[n] = -1.0;
        r1.push(lim);
        b1.push(1.0);
        let t0 = rhs.iter().fold(0.0f64, |m, b| m.max(-b)) + 1.0;
        let mut x1 = vec![0.0; n + 1];
        x1[n] = t0;
        let mut c1 = vec![0.0; n + 1];
        c1[n] = -1.0;
        let (x1, _, _) = walk(&c1, &r1, &b1, x1)?.ok()?;
        if x1[n] > 1e-9 {
            return Some(Outcome::Infeasible);
        }
        let x0 = x1[..n].to_vec();
        Some(match walk(c, rows, rhs, x0)? {
            Ok((x, value, dual)) => Outcome::Optimal { x, value, dual },
            Err(()) => Outcome::Unbounded,
        })
    }

    /// Least-squares multipliers `lam` of `c` on the active rows and the
    /// projected gradient `d = c - A_W' lam` (so `A_W d = 0`).
    fn project(c: &[f64], rows: &[Vec<f64>], active: &[usize]) -> (Vec<f64>, Vec<f64>) {
        let n = c.len();
        if active.is_empty() {
            return (c.to_vec(), Vec::new());
        }
        let awt = DMatrix::from_fn(n, active.len(), |j, i| rows[active[i]][j]);
        let svd = awt.clone().svd(true, true);
        let lam = svd
            .solve(&DVector::from_column_slice(c), 1e-12)
            .unwrap_or_else(|_| DVector::zeros(active.len()));
        let p = &awt * &lam;
        (
            (0..n).map(|j| c[j] - p[j]).collect(),
            lam.iter().copied().collect(),
        )
    }

    /// Primal active-set walk from a feasible `x`. `Err(())` = unbounded.
    /// Bland's rule (lowest index) for both the row that blocks and the row
    /// that leaves, against cycling at degenerate vertices.
    #[allow(clippy::type_complexity)]
    fn walk(
        c: &[f64],
        rows: &[Vec<f64>],
        rhs: &[f64],
        mut x: Vec<f64>,
    ) -> Option<Result<(Vec<f64>, f64, Vec<f64>), ()>> {
        let n = c.len();
        let m = rows.len();
        let mut active: Vec<usize> = Vec::new();
        let mut in_w = vec![false; m];
        let cn = dot(c, c).sqrt().max(1e-300);
        let cap = 20 * (m + n) + 100;
        for _ in 0..cap {
            let (d, lam) = project(c, rows, &active);
            if dot(&d, &d).sqrt() <= 1e-10 * cn {
                match (0..lam.len())
                    .filter(|&i| lam[i] < -1e-10 * cn)
                    .min_by_key(|&i| active[i])
                {
                    None => {
                        let mut dual = vec![0.0; m];
                        for (i, &r) in active.iter().enumerate() {
                            dual[r] = lam[i].max(0.0);
                        }
                        let value = dot(c, &x);
                        return Some(Ok((x, value, dual)));
                    }
                    Some(i) => {
                        in_w[active[i]] = false;
                        active.remove(i);
                        continue;
                    }
                }
            }
            let dn = dot(&d, &d).sqrt();
            let mut step = f64::INFINITY;
            let mut block = None;
            for i in 0..m {
                if in_w[i] {
                    continue;
                }
                let ad = dot(&rows[i], &d) / dn;
                if ad > EPS {
                    let t = (rhs[i] - dot(&rows[i], &x)).max(0.0) / (ad * dn);
                    if t < step {
                        step = t;
                        block = Some(i);
                    }
                }
            }
            let Some(bi) = block else {
                return Some(Err(()));
            };
            for j in 0..n {
                x[j] += step * d[j];
            }
            if active.len() == n {
                return None; // numerically dependent rows: let clarabel decide
            }
            in_w[bi] = true;
            active.push(bi);
        }
        None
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
                (Outcome::Optimal { value: va, .. }, Outcome::Optimal { value: vd, dual, .. }) => {
                    prop_assert!((va - vd).abs() < 1e-6, "{} vs {}", va, vd);
                    let ub = upper_bound(&c, &rows, &rhs, dual, &[-1.0; 4], &[1.0; 4]);
                    prop_assert!(ub >= *va - 1e-7 && ub <= va + 1e-6, "ub {} va {}", ub, va);
                }
                (Outcome::Infeasible, Outcome::Infeasible) => {}
                _ => prop_assert!(false, "{:?} vs {:?}", a, d),
            }
        }
    }
}
