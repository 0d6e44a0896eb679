//! A small dense dual simplex for the verifier's LPs: `max c.x` subject to
//! `rows x <= rhs` and a bounding box, with few variables (3 + k) and a few
//! hundred rows. The box gives a dual-feasible starting vertex, so there is
//! no phase 1. Nothing here needs to be exact: every decision the verifier
//! makes from it goes through [`crate::lp::upper_bound`] (optimum) or a
//! Farkas ray check (infeasible); if it stalls the caller falls back to
//! clarabel.

pub enum Lp {
    /// Vertex, value, duals of `rows` (box duals are charged to the box by
    /// `upper_bound`).
    Optimal {
        x: Vec<f64>,
        value: f64,
        dual: Vec<f64>,
    },
    /// `ray >= 0` with `ray' rows ~ 0` and `ray' rhs < 0` (box rows folded in).
    Infeasible { ray: Vec<f64> },
    /// Iteration limit or a singular basis.
    Stalled,
}

/// Solve `B' y = c` / `B x = r` for an n x n basis by Gaussian elimination
/// with partial pivoting; `None` when (numerically) singular.
fn solve(b: &[Vec<f64>], rhs: &[f64], transpose: bool) -> Option<Vec<f64>> {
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

/// `max c.x  s.t.  rows x <= rhs,  lo <= x <= hi`.
pub fn maximize(c: &[f64], rows: &[Vec<f64>], rhs: &[f64], lo: &[f64], hi: &[f64]) -> Lp {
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
    let scale = 1.0
        + rhs.iter().fold(0.0f64, |a, b| a.max(b.abs()))
        + hi.iter().chain(lo).fold(0.0f64, |a, b| a.max(b.abs()));
    let feas = 1e-11 * scale;
    for _iter in 0..(50 + 10 * (m + n)) {
        let bm: Vec<Vec<f64>> = basis.iter().map(|&k| row(k).0).collect();
        let bb: Vec<f64> = basis.iter().map(|&k| row(k).1).collect();
        let Some(x) = solve(&bm, &bb, false) else {
            return Lp::Stalled;
        };
        let Some(y) = solve(&bm, c, true) else {
            return Lp::Stalled;
        };
        // Most violated constraint (rows scaled by their norm; box rows have norm 1).
        let mut worst: Option<(usize, f64)> = None;
        let mut consider = |k: usize, v: f64| {
            if v > feas && !basis.contains(&k) && worst.is_none_or(|(_, w)| v > w) {
                worst = Some((k, v));
            }
        };
        for k in 0..m {
            let v = (rows[k].iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() - rhs[k]) / norms[k];
            consider(k, v);
        }
        for j in 0..n {
            consider(m + j, x[j] - hi[j]);
            consider(m + n + j, lo[j] - x[j]);
        }
        let Some((enter, _)) = worst else {
            let mut dual = vec![0.0; m];
            for (i, &k) in basis.iter().enumerate() {
                if k < m {
                    dual[k] = y[i].max(0.0);
                }
            }
            let value = c.iter().zip(&x).map(|(p, q)| p * q).sum();
            return Lp::Optimal { x, value, dual };
        };
        // A_enter = sum u_i B_i; dual ratio test keeps y >= 0.
        let (a_enter, _) = row(enter);
        let Some(u) = solve(&bm, &a_enter, true) else {
            return Lp::Stalled;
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
                if enter < m {
                    ray[enter] = 1.0;
                }
                for (i, &k) in basis.iter().enumerate() {
                    if k < m {
                        ray[k] += (-u[i]).max(0.0);
                    }
                }
                return Lp::Infeasible { ray };
            }
        }
    }
    Lp::Stalled
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_lp_and_infeasible() {
        let rows = vec![vec![1.0, 1.0], vec![-1.0, 2.0]];
        let Lp::Optimal { x, value, dual } =
            maximize(&[1.0, 1.0], &rows, &[1.5, 1.0], &[-1.0, -1.0], &[1.0, 1.0])
        else {
            panic!()
        };
        assert!((value - 1.5).abs() < 1e-12, "{x:?}");
        let ub = crate::lp::upper_bound(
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
        let Lp::Infeasible { ray } =
            maximize(&[0.0, 1.0], &rows, &[-0.5, 0.2], &[-1.0, -1.0], &[1.0, 1.0])
        else {
            panic!()
        };
        assert!(
            crate::lp::upper_bound(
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
    fn agrees_with_clarabel_on_random_polytopes() {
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
            let reference = crate::lp::maximize(&c, &all, &all_rhs);
            match (maximize(&c, &rows, &rhs, &lo, &hi), reference) {
                (Lp::Optimal { value, .. }, crate::lp::Outcome::Optimal { value: v2, .. }) => {
                    assert!((value - v2).abs() < 1e-6, "{value} vs {v2}")
                }
                (Lp::Infeasible { .. }, crate::lp::Outcome::Infeasible) => {}
                (Lp::Stalled, _) => {}
                (_, r) => panic!("disagree with clarabel: {r:?}"),
            }
        }
    }
}
