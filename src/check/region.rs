//! Rigorous bounds of an affine form over the states a decision path of an
//! evaluation stands for: the box of the branch and bound intersected with
//! `S` and with the path's constraints (each `c.z <= e`). The evaluators
//! that keep paths apart (the goto evaluator, the Rust driver) ask it at
//! each comparison the box leaves open: where the difference of the two
//! sides has one sign on the region the comparison is decided without a
//! branch (the states outside the region are not asked about), and a
//! region proved empty drops the path.

use super::cells::{Cut, Geometry};
use super::harness;
use portcheck_float::affine::Constraint;
use std::collections::HashMap;
use std::sync::Mutex;

/// The questions of one box: the rows of `S` that cut it found once, and
/// each question answered once (paths share the comparisons before their
/// first different decision).
pub struct Region<'g, 'b> {
    geo: &'g Geometry<'g>,
    lo: &'b [f64],
    hi: &'b [f64],
    cut: Cut,
    asked: Mutex<HashMap<Vec<u64>, Option<(f64, f64)>>>,
}

impl<'g, 'b> Region<'g, 'b> {
    pub fn new(geo: &'g Geometry<'g>, lo: &'b [f64], hi: &'b [f64]) -> Region<'g, 'b> {
        Region {
            geo,
            lo,
            hi,
            cut: geo.cut(lo, hi),
            asked: Mutex::new(HashMap::new()),
        }
    }

    /// Bounds of `l.z + [d_lo, d_hi]` over box ∩ S ∩ `path` (full states
    /// only): `None`, not known; `lo > hi`, the region is empty.
    pub fn bounds(
        &self,
        l: &[f64],
        d_lo: f64,
        d_hi: f64,
        path: &[Constraint],
    ) -> Option<(f64, f64)> {
        if l.len() != self.geo.model.n || self.lo.len() != l.len() {
            return None;
        }
        let key: Vec<u64> = l
            .iter()
            .chain([d_lo, d_hi].iter())
            .chain(
                path.iter()
                    .flat_map(|(a, e)| a.iter().chain(std::iter::once(e))),
            )
            .map(|x| x.to_bits())
            .collect();
        if let Some(r) = self.asked.lock().expect("not poisoned").get(&key) {
            return *r;
        }
        let r = self.solve(l, d_lo, d_hi, path);
        self.asked.lock().expect("not poisoned").insert(key, r);
        r
    }

    fn solve(&self, l: &[f64], d_lo: f64, d_hi: f64, path: &[Constraint]) -> Option<(f64, f64)> {
        let (geo, cut, lo, hi) = (self.geo, &self.cut, self.lo, self.hi);
        let neg: Vec<f64> = l.iter().map(|x| -x).collect();
        let zero = l.iter().all(|x| *x == 0.0);
        // The box and the rows parallel to l first: where they give the
        // sign (a state coordinate against a bound of S), no LP.
        if !zero {
            let (up, down) = (
                geo.parallel_max_in(cut, l, lo, hi, path),
                geo.parallel_max_in(cut, &neg, lo, hi, path),
            );
            let (lo_r, hi_r) = rounded(up, down, d_lo, d_hi);
            if lo_r > 0.0 || hi_r < 0.0 {
                return Some((lo_r, hi_r));
            }
        }
        let up = geo.max_over_in(cut, l, lo, hi, path);
        // A zero objective (is any state on the path?) is one LP, not two.
        let down = if zero {
            up
        } else {
            geo.max_over_in(cut, &neg, lo, hi, path)
        };
        if up == f64::NEG_INFINITY || down == f64::NEG_INFINITY {
            return Some((f64::INFINITY, f64::NEG_INFINITY)); // proved empty
        }
        let (lo_r, hi_r) = rounded(up, down, d_lo, d_hi);
        (lo_r.is_finite() && hi_r.is_finite()).then_some((lo_r, hi_r))
    }
}

/// `[d_lo - down, d_hi + up]` rounded outward (adding an exact 0 needs no
/// rounding: the bound itself).
fn rounded(up: f64, down: f64, d_lo: f64, d_hi: f64) -> (f64, f64) {
    let hi_r = if d_hi == 0.0 {
        up
    } else {
        harness::next_up(d_hi + up)
    };
    let lo_r = if d_lo == 0.0 {
        -down
    } else {
        harness::next_down(d_lo - down)
    };
    (lo_r, hi_r)
}
