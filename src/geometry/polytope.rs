//! Polytopes in H-representation `{ y : rows y <= rhs }`.
//!
//! Callers work in *scaled* coordinates (see [`crate::config::model::Model::scale`])
//! so that every tolerance here means the same thing in every direction:
//! rows are normalised to unit Euclidean length, so `rhs - row.y` is the
//! distance of `y` to the facet. Keep-or-drop decisions err on the side of
//! keeping a row: a row is dropped only when an LP shows it cannot cut
//! anything deeper than `tol`. Such decisions shape the set but soundness
//! never rests on them: the safe-set certificate ([`crate::safeset::compute::verify`])
//! re-checks the final set with rigorous LP bounds.

use crate::geometry::lp::{self, Solution};

/// Row-length below which a row is treated as having no direction.
pub const ZERO_ROW: f64 = 1e-12;

#[derive(Debug, Clone, PartialEq)]
pub struct Polytope {
    pub rows: Vec<Vec<f64>>,
    pub rhs: Vec<f64>,
}

/// The row of `rows z <= rhs` that `z` violates most and by how much
/// (`<= 0` inside); a row whose value is NaN counts as the worst.
pub fn worst_row(rows: &[Vec<f64>], rhs: &[f64], z: &[f64]) -> (usize, f64) {
    let mut worst = (0, f64::NEG_INFINITY);
    for (i, (row, r)) in rows.iter().zip(rhs).enumerate() {
        let s = dot(row, z) - r;
        if s > worst.1 || s.is_nan() {
            worst = (i, s);
        }
    }
    worst
}

/// Result of normalising one inequality.
#[derive(Debug, Clone, PartialEq)]
pub enum Row {
    /// A proper half-space with unit normal.
    Half(Vec<f64>, f64),
    /// `0 <= rhs` with `rhs >= -tol`: holds everywhere.
    Always,
    /// `0 <= rhs` with `rhs < -tol`: holds nowhere.
    Never,
}

pub fn normalize(row: &[f64], rhs: f64, tol: f64) -> Row {
    let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm < ZERO_ROW {
        if rhs >= -tol {
            Row::Always
        } else {
            Row::Never
        }
    } else {
        Row::Half(row.iter().map(|x| x / norm).collect(), rhs / norm)
    }
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Polytope {
    pub fn empty_rep() -> Self {
        Polytope {
            rows: Vec::new(),
            rhs: Vec::new(),
        }
    }

    /// The box `lo <= y <= hi`.
    pub fn from_box(lo: &[f64], hi: &[f64]) -> Self {
        let n = lo.len();
        let mut p = Polytope {
            rows: Vec::new(),
            rhs: Vec::new(),
        };
        for i in 0..n {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            p.rows.push(e.clone());
            p.rhs.push(hi[i]);
            e[i] = -1.0;
            p.rows.push(e);
            p.rhs.push(-lo[i]);
        }
        p
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty_rep(&self) -> bool {
        self.rows.is_empty()
    }

    pub fn dim(&self) -> usize {
        self.rows.first().map_or(0, |r| r.len())
    }

    /// Add a row, normalised; `false` if the row can hold nowhere.
    pub fn push(&mut self, row: &[f64], rhs: f64, tol: f64) -> bool {
        match normalize(row, rhs, tol) {
            Row::Half(r, b) => {
                self.rows.push(r);
                self.rhs.push(b);
                true
            }
            Row::Always => true,
            Row::Never => false,
        }
    }

    pub fn intersect(&self, other: &Polytope) -> Polytope {
        let mut p = self.clone();
        p.rows.extend(other.rows.iter().cloned());
        p.rhs.extend(other.rhs.iter().copied());
        p
    }

    pub fn maximize(&self, c: &[f64]) -> Solution {
        lp::maximize_dense(c, &self.rows, &self.rhs)
    }

    /// Largest violation of the rows at `y`.
    pub fn excess(&self, y: &[f64]) -> f64 {
        self.rows
            .iter()
            .zip(&self.rhs)
            .map(|(r, b)| dot(r, y) - b)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Chebyshev centre and radius (rows must be normalised); `None` when empty.
    pub fn chebyshev(&self) -> Option<(Vec<f64>, f64)> {
        let n = self.dim();
        let rows: Vec<Vec<f64>> = self
            .rows
            .iter()
            .map(|r| {
                let mut x = r.clone();
                x.push(dot(r, r).sqrt());
                x
            })
            .chain(std::iter::once({
                // cap the radius so that unbounded sets still give a centre
                let mut x = vec![0.0; n];
                x.push(1.0);
                x
            }))
            .collect();
        let mut rhs = self.rhs.clone();
        rhs.push(1e3);
        let mut c = vec![0.0; n];
        c.push(1.0);
        match lp::maximize_dense(&c, &rows, &rhs) {
            Solution::Optimal { x, value, .. } if value >= 0.0 => Some((x[..n].to_vec(), value)),
            _ => None,
        }
    }

    /// Bounding box `(lo, hi)` by 2n LPs; `None` if empty or unbounded.
    pub fn bounding_box(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        let n = self.dim();
        let mut lo = vec![0.0; n];
        let mut hi = vec![0.0; n];
        for i in 0..n {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            hi[i] = self.maximize(&e).optimal()?.1;
            e[i] = -1.0;
            lo[i] = -self.maximize(&e).optimal()?.1;
        }
        Some((lo, hi))
    }

    /// Is `row.y <= rhs + tol` for every `y` in `self`? (approximate LP)
    pub fn implies(&self, row: &[f64], rhs: f64, tol: f64) -> bool {
        match self.maximize(row) {
            Solution::Optimal { value, .. } => value <= rhs + tol,
            Solution::Infeasible => true,
            _ => false,
        }
    }

    /// Is `other` inside `self` (up to `tol`)?
    pub fn contains(&self, other: &Polytope, tol: f64) -> bool {
        self.rows
            .iter()
            .zip(&self.rhs)
            .all(|(r, b)| other.implies(r, *b, tol))
    }

    /// Drop exact and near duplicates (same normal within `tol`), keeping the tighter.
    pub fn dedup(&mut self, tol: f64) {
        let mut keep: Vec<usize> = Vec::new();
        for i in 0..self.rows.len() {
            let dup = keep.iter().position(|&j| {
                self.rows[i]
                    .iter()
                    .zip(&self.rows[j])
                    .all(|(a, b)| (a - b).abs() <= tol)
            });
            match dup {
                Some(k) => {
                    let j = keep[k];
                    if self.rhs[i] < self.rhs[j] {
                        keep[k] = i;
                    }
                }
                None => keep.push(i),
            }
        }
        keep.sort_unstable();
        self.rows = keep.iter().map(|&i| self.rows[i].clone()).collect();
        self.rhs = keep.iter().map(|&i| self.rhs[i]).collect();
    }

    /// Remove rows that no point of the polytope can violate by more than
    /// `tol` once they are dropped.
    /// The result describes the same set up to `tol`.
    pub fn remove_redundant(&mut self, tol: f64) {
        self.dedup(1e-12);
        let keep = self.irredundant(tol);
        self.retain(&keep);
    }

    /// Which rows to keep, deciding row by row against the rows kept so far
    /// (so of two duplicates one stays): row `i` goes when its maximum over
    /// the others, with itself relaxed by 1 to stay bounded, is within `tol`.
    pub fn irredundant(&self, tol: f64) -> Vec<bool> {
        let mut keep = vec![true; self.len()];
        for i in 0..self.len() {
            let mut others = Polytope::empty_rep();
            for j in (0..self.len()).filter(|&j| j != i && keep[j]) {
                others.rows.push(self.rows[j].clone());
                others.rhs.push(self.rhs[j]);
            }
            others.rows.push(self.rows[i].clone());
            others.rhs.push(self.rhs[i] + 1.0);
            // An infeasible or failed LP keeps the row: keeping errs on the safe side.
            if let Solution::Optimal { value, .. } = others.maximize(&self.rows[i]) {
                keep[i] = value > self.rhs[i] + tol;
            }
        }
        keep
    }

    /// Keep the rows whose flag is set.
    pub fn retain(&mut self, keep: &[bool]) {
        let mut it = keep.iter();
        self.rows.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.rhs.retain(|_| *it.next().unwrap());
    }

    /// Fourier-Motzkin elimination of coordinate `k` (exact projection).
    pub fn eliminate(&self, k: usize, tol: f64) -> Option<Polytope> {
        let mut pos = Vec::new();
        let mut neg = Vec::new();
        let mut out = Polytope {
            rows: Vec::new(),
            rhs: Vec::new(),
        };
        let drop_k = |r: &[f64]| -> Vec<f64> {
            r.iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .map(|(_, x)| *x)
                .collect()
        };
        for (r, b) in self.rows.iter().zip(&self.rhs) {
            if r[k] > ZERO_ROW {
                pos.push((r, *b));
            } else if r[k] < -ZERO_ROW {
                neg.push((r, *b));
            } else if !out.push(&drop_k(r), *b, tol) {
                return None;
            }
        }
        for (p, bp) in &pos {
            for (n, bn) in &neg {
                let (cp, cn) = (p[k], -n[k]);
                let row: Vec<f64> = p
                    .iter()
                    .zip(n.iter())
                    .map(|(x, y)| x / cp + y / cn)
                    .collect();
                if !out.push(&drop_k(&row), bp / cp + bn / cn, tol) {
                    return None;
                }
            }
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unit_box(n: usize) -> Polytope {
        Polytope::from_box(&vec![-1.0; n], &vec![1.0; n])
    }

    #[test]
    fn box_bounding_box_and_centre() {
        let p = Polytope::from_box(&[0.0, -2.0, 1.0], &[1.0, 2.0, 5.0]);
        let (lo, hi) = p.bounding_box().unwrap();
        for (a, b) in lo.iter().zip([0.0, -2.0, 1.0]) {
            assert!((a - b).abs() < 1e-7);
        }
        for (a, b) in hi.iter().zip([1.0, 2.0, 5.0]) {
            assert!((a - b).abs() < 1e-7);
        }
        let (c, r) = p.chebyshev().unwrap();
        assert!((r - 0.5).abs() < 1e-6, "{r}");
        assert!((c[0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn empty_polytope_has_no_centre() {
        let mut p = unit_box(2);
        p.push(&[1.0, 1.0], -3.0, 1e-9);
        assert!(p.chebyshev().is_none());
    }

    #[test]
    fn redundancy_removal_keeps_the_simplex() {
        // simplex x,y >= 0, x + y <= 1 plus redundant rows
        let mut p = Polytope {
            rows: vec![],
            rhs: vec![],
        };
        p.push(&[-1.0, 0.0], 0.0, 0.0);
        p.push(&[0.0, -1.0], 0.0, 0.0);
        p.push(&[1.0, 1.0], 1.0, 0.0);
        p.push(&[1.0, 0.0], 2.0, 0.0); // redundant
        p.push(&[1.0, 1.0], 1.5, 0.0); // redundant (parallel, looser)
        p.push(&[2.0, 2.0], 2.0, 0.0); // duplicate of x + y <= 1
        p.push(&[1.0, 2.0], 2.0, 0.0); // redundant: max is 2 at (0,1)... equal: kept or dropped, set unchanged
        p.remove_redundant(1e-9);
        assert!(p.len() <= 4 && p.len() >= 3, "{p:?}");
        for y in [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.3, 0.3]] {
            assert!(p.excess(&y) <= 1e-9);
        }
        for y in [[0.6, 0.6], [-0.1, 0.0], [0.0, -0.1]] {
            assert!(p.excess(&y) > 1e-9);
        }
    }

    #[test]
    fn projection_of_a_box_is_a_box() {
        let p = Polytope::from_box(&[0.0, -1.0, 2.0], &[1.0, 1.0, 3.0]);
        let mut q = p.eliminate(1, 1e-12).unwrap();
        q.remove_redundant(1e-9);
        let (lo, hi) = q.bounding_box().unwrap();
        assert!((lo[0] - 0.0).abs() < 1e-7 && (hi[0] - 1.0).abs() < 1e-7);
        assert!((lo[1] - 2.0).abs() < 1e-7 && (hi[1] - 3.0).abs() < 1e-7);
    }

    fn arb_polytope() -> impl Strategy<Value = Polytope> {
        // random cuts of the box [-1,1]^3 that keep the origin inside
        prop::collection::vec((prop::array::uniform3(-1.0f64..1.0), 0.05f64..1.0), 1..8).prop_map(
            |cuts| {
                let mut p = unit_box(3);
                for (r, b) in cuts {
                    p.push(&r, b, 0.0);
                }
                p
            },
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Projection by FM agrees with projection by LP: a point of the
        /// shadow lifts (LP feasible) iff it satisfies the FM rows.
        #[test]
        fn fm_projection_matches_lp(p in arb_polytope(), pts in prop::collection::vec(prop::array::uniform2(-1.2f64..1.2), 10)) {
            let q = p.eliminate(2, 1e-12).unwrap();
            for y in pts {
                let in_fm = q.excess(&y) <= 1e-9;
                // Is there t with p([y, t]) feasible? min slack LP over t.
                let rows: Vec<Vec<f64>> = p.rows.iter().map(|r| vec![r[2], -1.0]).collect();
                let rhs: Vec<f64> = p.rows.iter().zip(&p.rhs).map(|(r, b)| b - r[0]*y[0] - r[1]*y[1]).collect();
                // maximise -s  s.t. r2*t - s <= rhs : feasible with s <= 0 iff lifts
                let out = crate::geometry::lp::maximize(&[0.0, -1.0], &rows, &rhs);
                let lifts = match out { Solution::Optimal { value, .. } => -value <= 1e-7, _ => false };
                prop_assert_eq!(in_fm, lifts, "y={:?}", y);
            }
        }

        /// Redundancy removal never changes membership (beyond tolerance).
        #[test]
        fn redundancy_removal_preserves_the_set(p in arb_polytope(), pts in prop::collection::vec(prop::array::uniform3(-1.1f64..1.1), 20)) {
            let mut q = p.clone();
            q.remove_redundant(1e-9);
            prop_assert!(q.len() <= p.len());
            for y in pts {
                let a = p.excess(&y);
                let b = q.excess(&y);
                prop_assert!((a <= -1e-6) <= (b <= 1e-8) && (b <= -1e-6) <= (a <= 1e-8), "{a} vs {b}");
            }
        }

        /// Containment by LP agrees with sampling: a polytope contains its own shrunk copy.
        #[test]
        fn contains_shrunk_copy(p in arb_polytope()) {
            let mut inner = p.clone();
            for b in &mut inner.rhs { *b -= 0.01; }
            prop_assert!(p.contains(&inner, 1e-9));
            let big = Polytope::from_box(&[-1.5; 3], &[1.5; 3]);
            prop_assert!(!p.contains(&big, 1e-9));
        }
    }
}
