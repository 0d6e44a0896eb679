//! Whether a polytope lies in a union of polytopes, decided rigorously.
//!
//! `R ⊆ Q_1 ∪ ... ∪ Q_m` by recursive set difference: the rows `c_k . x <=
//! d_k` of `Q_1` that are not implied on `R` split what `R` has outside
//! `Q_1` into the *leaves* `L_k = R ∩ {c_k . x >= d_k} ∩ {c_l . x <= d_l, l <
//! k}`, and each leaf must lie in `Q_2 ∪ ... ∪ Q_m`, recursively. A row is
//! implied on `R` when `R` has the same row no looser, or when a rigorous upper bound of its maximum over `R`
//! ([`lp::upper_bound`] from the dual of [`lp::maximize_box`]) is at most
//! `d_k`; a leaf is dropped only when a Farkas ray certifies it empty. No
//! tolerance enters either decision.
//!
//! # Open and closed boundaries
//! `R \ Q_1` is `∪_k R ∩ {c_k . x > d_k} ∩ {c_l . x <= d_l, l < k}`; each
//! leaf is its closure, a superset, so covering every (closed) leaf covers
//! `R \ Q_1`. The price is that a leaf which touches `R` only on a face
//! (`R` meeting `Q_1`'s boundary) must still be covered by the other
//! pieces, or be certified empty: two pieces that merely touch cover a state
//! on their common face only when one of them holds it with a bound that
//! survives the rigorous check. Callers that need a cover across a seam make
//! the pieces overlap (the safe-set certificate targets pieces shrunk by a
//! margin, the iteration twice that margin).

use crate::geometry::lp::{self, Dense};

/// A polytope `{ x : rows x <= rhs }` in the coordinates of the caller.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HRep {
    pub rows: Vec<Vec<f64>>,
    pub rhs: Vec<f64>,
}

impl HRep {
    pub fn new(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> HRep {
        HRep { rows, rhs }
    }

    /// A row of `self` bit-identical to `row` and no looser than `rhs`: the
    /// implication is exact (an LP bound on a row the polytope touches
    /// cannot show a slack of exactly zero).
    pub fn has_row(&self, row: &[f64], rhs: f64) -> bool {
        self.rows
            .iter()
            .zip(&self.rhs)
            .any(|(r, b)| r == row && *b <= rhs)
    }

    fn with(&self, row: Vec<f64>, rhs: f64) -> HRep {
        let mut out = self.clone();
        out.rows.push(row);
        out.rhs.push(rhs);
        out
    }
}

/// The outcome of [`covers`].
#[derive(Debug, Clone, PartialEq)]
pub enum Cover {
    /// Proved: every point of the region lies in some target.
    Covered,
    /// A leaf of the region that no target covers, with a point of it
    /// (the LP's vertex: approximately in the leaf).
    Uncovered { point: Vec<f64> },
    /// The work bound ([`MAX_LEAVES`]) was reached or an LP failed: nothing
    /// proved.
    Undecided(String),
}

/// Leaves visited before [`covers`] gives up (each costs one LP per row of
/// the target it is tested against).
pub const MAX_LEAVES: usize = 20_000;

/// Rigorous bound on `max row . x` over `region ∩ [lo, hi]`:
/// `-inf` when the region is certified empty, `None` when the LP gave no
/// bound.
pub fn max_over(row: &[f64], region: &HRep, lo: &[f64], hi: &[f64]) -> Option<f64> {
    match lp::maximize_box(row, &region.rows, &region.rhs, lo, hi) {
        Dense::Optimal { dual, .. } => Some(lp::upper_bound(
            row,
            &region.rows,
            &region.rhs,
            &dual,
            lo,
            hi,
        )),
        Dense::Infeasible { ray } => {
            let zero = vec![0.0; lo.len()];
            (lp::upper_bound(&zero, &region.rows, &region.rhs, &ray, lo, hi) < 0.0)
                .then_some(f64::NEG_INFINITY)
        }
        Dense::Stalled => None,
    }
}

/// Whether `region ∩ [lo, hi]` lies in the union of `targets` (module
/// docs). The box must contain the region (it bounds the LPs rigorously).
pub fn covers(region: &HRep, targets: &[HRep], lo: &[f64], hi: &[f64]) -> Cover {
    let mut leaves = 0usize;
    cover_from(region, targets, lo, hi, &mut leaves)
}

fn cover_from(
    region: &HRep,
    targets: &[HRep],
    lo: &[f64],
    hi: &[f64],
    leaves: &mut usize,
) -> Cover {
    *leaves += 1;
    if *leaves > MAX_LEAVES {
        return Cover::Undecided(format!("more than {MAX_LEAVES} leaves"));
    }
    let zero = vec![0.0; lo.len()];
    let point = match lp::maximize_box(&zero, &region.rows, &region.rhs, lo, hi) {
        Dense::Optimal { x, .. } => x,
        Dense::Infeasible { ray }
            if lp::upper_bound(&zero, &region.rows, &region.rhs, &ray, lo, hi) < 0.0 =>
        {
            return Cover::Covered
        }
        _ => return Cover::Undecided("an LP of the region did not solve".into()),
    };
    let Some((q, rest)) = targets.split_first() else {
        return Cover::Uncovered { point };
    };
    // The rows of `q` that cut the region; none: the region lies in `q`.
    let mut cutting = Vec::new();
    for (row, d) in q.rows.iter().zip(&q.rhs) {
        if region.has_row(row, *d) {
            continue;
        }
        match max_over(row, region, lo, hi) {
            Some(m) if m == f64::NEG_INFINITY => return Cover::Covered,
            Some(m) if m <= *d => {}
            _ => cutting.push((row, *d)),
        }
    }
    let mut inside = region.clone();
    for (row, d) in cutting {
        let neg: Vec<f64> = row.iter().map(|x| -x).collect();
        match cover_from(&inside.with(neg, -d), rest, lo, hi, leaves) {
            Cover::Covered => {}
            other => return other,
        }
        inside = inside.with(row.clone(), d);
    }
    Cover::Covered
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interval(a: f64, b: f64) -> HRep {
        HRep::new(vec![vec![1.0], vec![-1.0]], vec![b, -a])
    }

    fn bx(x0: f64, x1: f64, y0: f64, y1: f64) -> HRep {
        HRep::new(
            vec![
                vec![1.0, 0.0],
                vec![-1.0, 0.0],
                vec![0.0, 1.0],
                vec![0.0, -1.0],
            ],
            vec![x1, -x0, y1, -y0],
        )
    }

    #[test]
    fn an_interval_in_two_overlapping_or_touching_ones() {
        let (lo, hi) = (vec![-10.0], vec![10.0]);
        // [0, 4] lies in neither [0, 2.5] nor [2, 4] but in their union.
        let r = interval(0.0, 4.0);
        let two = [interval(0.0, 2.5), interval(2.0, 4.0)];
        assert_eq!(covers(&r, &two, &lo, &hi), Cover::Covered);
        assert!(matches!(
            covers(&r, &two[..1], &lo, &hi),
            Cover::Uncovered { .. }
        ));
        // Touching at 2 exactly: the leaf [2, 4] lies in [2, 4] with a bound
        // that is exact (slack 0 on the unit row): covered.
        let touching = [interval(0.0, 2.0), interval(2.0, 4.0)];
        assert_eq!(covers(&r, &touching, &lo, &hi), Cover::Covered);
        // A gap of 1e-7 between the pieces: the points of (2, 2 + 1e-7) are
        // outside both.
        let gap = [interval(0.0, 2.0), interval(2.0 + 1e-7, 4.0)];
        let Cover::Uncovered { point } = covers(&r, &gap, &lo, &hi) else {
            panic!("a gap was covered")
        };
        assert!(
            point[0] >= 2.0 - 1e-9 && point[0] <= 2.0 + 1e-7 + 1e-9,
            "{point:?}"
        );
    }

    #[test]
    fn a_square_in_three_boxes_and_with_a_corner_missing() {
        let (lo, hi) = (vec![-5.0; 2], vec![5.0; 2]);
        let r = bx(0.0, 2.0, 0.0, 2.0);
        let three = [
            bx(0.0, 1.2, 0.0, 2.0),
            bx(1.0, 2.0, 0.0, 1.1),
            bx(1.0, 2.0, 0.9, 2.0),
        ];
        assert_eq!(covers(&r, &three, &lo, &hi), Cover::Covered);
        // Without the upper right box the corner (2, 2) is left out.
        let Cover::Uncovered { point } = covers(&r, &three[..2], &lo, &hi) else {
            panic!("corner covered")
        };
        assert!(
            point[0] >= 1.2 - 1e-9 && point[1] >= 1.1 - 1e-9,
            "{point:?}"
        );
        // An empty region is covered by nothing at all.
        assert_eq!(
            covers(&bx(1.0, 0.0, 0.0, 1.0), &[], &lo, &hi),
            Cover::Covered
        );
    }
}
