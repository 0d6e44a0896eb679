//! What a path knows of the order of its values, when paths are kept
//! apart ([`super::keep_paths`]).
//!
//! Every [`Affine`] carries a number: copies share it, every operation
//! makes a new one, so equal numbers are the same `f64` at every state of
//! the path. Two kinds of facts are kept by number:
//!
//! * **extrema**: the value `max(x, y)` is at least each operand, `min(x,
//!   y)` at most each, whichever operand the `f64` run returns;
//! * **order**: a comparison the path decided (by the box, the region or
//!   the script) orders its two sides at every state that follows the path
//!   (`x < y` taken: `x <= y`; not taken: `y <= x`, the values being
//!   known not to be NaN).
//!
//! From them [`Known::at_most`] decides `a <= b` without the script (a
//! maximum is at most `b` when each operand is, ...; at the leaves the
//! range or a rigorous region LP of the difference of the two forms), and
//! [`Known::bounds`] gives the forms a value is known to be at least or at
//! most: a filter's command, the larger of its lower rows, is at least
//! every one of them. Every fact holds at each state of the path, so any
//! conclusion drawn from them does.

use super::{difference, Affine, Constraint, Region};
use std::collections::{HashMap, HashSet};

/// Operand levels [`Known::at_most`] descends (a running maximum over a
/// table of rows is one level per row) and the pairs it may compare.
const MAX_DEPTH: usize = 4096;
const MAX_PAIRS: usize = 200_000;
/// Region LPs one comparison may spend on the order of extrema.
pub(super) const LPS_PER_ORDER: usize = 256;
/// Forms [`Known::bounds`] returns per side.
const MAX_BOUNDS: usize = 4096;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Extremum {
    Max,
    Min,
}

/// What `at_most` may still spend.
struct Budget {
    lps: usize,
    pairs: usize,
}

/// The facts of the path under way.
#[derive(Default)]
pub(super) struct Known {
    /// The values the facts name, by number.
    values: HashMap<u64, Affine>,
    /// Values made by an extremum of their own (the relaxation of an open
    /// one): at least (at most) each operand.
    extrema: HashMap<u64, (Extremum, u64, u64)>,
    /// Values some extremum returned (an operand, or one of `extrema`).
    results: HashMap<u64, Extremum>,
    /// `(x, y)`: `x <= y` at every state of the path.
    order: Vec<(u64, u64)>,
    ordered: HashSet<(u64, u64)>,
}

/// Bounds in the form [`Region`] answers, for `l.z + [d_lo, d_hi]` on the
/// path's states.
pub(super) type Ask<'a> = &'a dyn Fn(&[f64], f64, f64) -> Option<(f64, f64)>;

impl Known {
    pub(super) fn clear(&mut self) {
        *self = Known::default();
    }

    /// A value usable in facts: a finite form, not NaN.
    fn usable(x: &Affine) -> bool {
        !x.may_be_nan() && x.is_finite_form()
    }

    fn remember(&mut self, x: &Affine) {
        self.values.entry(x.id).or_insert(*x);
    }

    /// `v` is `kind(x, y)` on the path.
    pub(super) fn extremum(&mut self, kind: Extremum, x: &Affine, y: &Affine, v: &Affine) {
        self.result(kind, v);
        if !(Known::usable(x) && Known::usable(y) && Known::usable(v)) {
            return;
        }
        self.remember(x);
        self.remember(y);
        self.remember(v);
        self.extrema.insert(v.id, (kind, x.id, y.id));
    }

    /// `v` is what an extremum of `kind` returned.
    pub(super) fn result(&mut self, kind: Extremum, v: &Affine) {
        self.results.insert(v.id, kind);
    }

    /// `x` is what an extremum of `kind` returned.
    pub(super) fn is(&self, kind: Extremum, x: &Affine) -> bool {
        self.results.get(&x.id) == Some(&kind)
    }

    fn is_extremum(&self, x: &Affine) -> bool {
        self.extrema.contains_key(&x.id)
    }

    /// `x <= y` at every state of the path.
    pub(super) fn learn(&mut self, x: &Affine, y: &Affine) {
        if !(Known::usable(x) && Known::usable(y)) || x.id == y.id {
            return;
        }
        self.remember(x);
        self.remember(y);
        if self.ordered.insert((x.id, y.id)) {
            self.order.push((x.id, y.id));
        }
    }

    /// `x <= y` (`strict`: `x < y`) decided by the facts: the same value,
    /// a decided order, or where either side is an extremum (elsewhere the
    /// region's LP on the difference already said what it can) its
    /// operands. `x < y` is only ever refuted (`y <= x`), `x <= y` only
    /// ever established.
    pub(super) fn decide(
        &self,
        x: &Affine,
        y: &Affine,
        strict: bool,
        lps: usize,
        ask: Ask,
    ) -> Option<bool> {
        if !(Known::usable(x) && Known::usable(y)) {
            return None;
        }
        // The same value; an order the path decided.
        if x.id == y.id {
            return Some(!strict);
        }
        if strict && self.ordered.contains(&(y.id, x.id)) {
            return Some(false);
        }
        if !strict && self.ordered.contains(&(x.id, y.id)) {
            return Some(true);
        }
        if !(self.is_extremum(x) || self.is_extremum(y)) {
            return None;
        }
        let mut budget = Budget {
            lps,
            pairs: MAX_PAIRS,
        };
        let (x, y) = (Some(*x), Some(*y));
        if strict {
            self.at_most(y, x, &mut budget, ask, 0).then_some(false)
        } else {
            self.at_most(x, y, &mut budget, ask, 0).then_some(true)
        }
    }

    fn value(&self, id: u64) -> Option<Affine> {
        self.values.get(&id).copied()
    }

    /// Whether `a <= b` at every state of the path: `a` a maximum, each of
    /// its operands; `b` a minimum, each of its; `a` a minimum or `b` a
    /// maximum, one operand suffices; otherwise the path's order, the range
    /// of the difference, or its region LP while the budget lasts.
    fn at_most(
        &self,
        a: Option<Affine>,
        b: Option<Affine>,
        budget: &mut Budget,
        ask: Ask,
        depth: usize,
    ) -> bool {
        let (Some(x), Some(y)) = (a, b) else {
            return false;
        };
        if x.id == y.id || self.ordered.contains(&(x.id, y.id)) {
            return true;
        }
        if budget.pairs == 0 {
            return false;
        }
        budget.pairs -= 1;
        let (l, u) = x.diff_range(&y);
        if !l.is_nan() && u <= 0.0 {
            return true;
        }
        let (ex, ey) = (self.extrema.get(&x.id), self.extrema.get(&y.id));
        if ex.is_none() && ey.is_none() {
            if budget.lps == 0 {
                return false;
            }
            budget.lps -= 1;
            let Some((l, d_lo, d_hi)) = difference(&x, &y) else {
                return false;
            };
            return matches!(ask(&l, d_lo, d_hi), Some((_, hi)) if hi <= 0.0);
        }
        if depth > MAX_DEPTH {
            return false;
        }
        let d = depth + 1;
        let v = |id: u64| self.value(id);
        match (ex, ey) {
            (Some(&(Extremum::Max, p, q)), _) => {
                self.at_most(v(p), b, budget, ask, d) && self.at_most(v(q), b, budget, ask, d)
            }
            (_, Some(&(Extremum::Min, p, q))) => {
                self.at_most(a, v(p), budget, ask, d) && self.at_most(a, v(q), budget, ask, d)
            }
            (Some(&(Extremum::Min, p, q)), _) => {
                self.at_most(v(p), b, budget, ask, d) || self.at_most(v(q), b, budget, ask, d)
            }
            (_, Some(&(Extremum::Max, p, q))) => {
                self.at_most(a, v(p), budget, ask, d) || self.at_most(a, v(q), budget, ask, d)
            }
            (None, None) => false,
        }
    }

    /// The forms `(l, d)` of the values `x` is known to be at least
    /// (`lower`: `x >= l.z + d`) or at most (`x <= l.z + d`) on the path,
    /// `x`'s own excluded: maxima give their operands (lower), minima
    /// theirs (upper), the path's order the values on the other side,
    /// transitively.
    pub(super) fn bounds(&self, x: &Affine, lower: bool) -> Vec<Constraint> {
        let mut seen = HashSet::from([x.id]);
        let mut todo = vec![x.id];
        let mut out = vec![];
        while let Some(k) = todo.pop() {
            let mut next = vec![];
            if let Some(&(kind, p, q)) = self.extrema.get(&k) {
                if (kind == Extremum::Max) == lower {
                    next.extend([p, q]);
                }
            }
            for &(s, t) in &self.order {
                match lower {
                    true if t == k => next.push(s),
                    false if s == k => next.push(t),
                    _ => {}
                }
            }
            for n in next {
                if !seen.insert(n) {
                    continue;
                }
                todo.push(n);
                if let Some((l, d_lo, d_hi)) = self.value(n).and_then(|v| v.linear()) {
                    out.push((l, if lower { d_lo } else { d_hi }));
                    if out.len() >= MAX_BOUNDS {
                        return out;
                    }
                }
            }
        }
        out
    }
}

/// The region of the path as an [`Ask`] (`None`: no region).
pub(super) fn ask<'a>(
    region: &'a Option<Region>,
    constraints: &'a [Constraint],
) -> impl Fn(&[f64], f64, f64) -> Option<(f64, f64)> + 'a {
    move |l, d_lo, d_hi| region.as_ref()?(l, d_lo, d_hi, constraints)
}
