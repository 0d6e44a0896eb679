//! The geometry of a cell proof, shared by the C checker ([`crate::check`])
//! and the Rust branch and bound ([`crate::rust::bnb`]): the initial boxes that
//! cover `S`, the rigorous emptiness test of a box, and the range of
//! saturated commands that is admissible on the whole of a box intersected
//! with `S` (rigorous LP bounds on the lifted rows of [`Admissible`]). See
//! the module docs of [`crate::check`] for why the boxes cover `S` and why
//! the state-only rows need no check.

use crate::check::harness;
use crate::config::model::{Model, VT};
use crate::geometry::admissible::LiftedRow;
use crate::geometry::lp;
use crate::geometry::target::Target;
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Relative bound on the rounding of the lifted rows (each entry is a sum of
/// at most `2n + 4` double products of model and set coefficients, an error
/// below `(2n + 6) u` relative to the row's magnitude, i.e. < 1e-14 for
/// `n <= 11`); 1e-12 leaves a wide margin.
pub const ROW_REL: f64 = 1e-12;

/// Why a cell is not proved when no piece of a union holds the successors
/// of all its states ([`Requirement::target`]).
pub const NO_PIECE: &str =
    "no piece of the safe set holds the next states of the whole cell whatever the command \
     (its state-only rows fail somewhere on it)";

/// What the LPs say about a cell.
/// Every saturated command in `[lo, hi]` is admissible on the whole cell;
/// `binding` are the band rows that some command in `[a_min, a_max]`
/// violates somewhere in the cell, with `bounds` the bound of each (every
/// saturated command above it, below for a row that limits the command
/// from above, satisfies the row on the whole cell), `points` the LP
/// maximisers (the worst states of those rows, for the native pre-screen).
pub struct Requirement {
    pub lo: f64,
    pub hi: f64,
    /// The piece of the target the range keeps `z+` in (0 for a
    /// polytope); `None` when no piece holds the successors of every state
    /// of the cell whatever the command (a union's state-only rows): then
    /// nothing is proved on the cell, `lo > hi` and nothing binds.
    pub target: Option<usize>,
    pub binding: Vec<usize>,
    pub bounds: Vec<f64>,
    pub points: Vec<Vec<f64>>,
}

/// The ODD box of the state (DESIGN.md section 2).
pub fn odd_box(model: &Model) -> (Vec<f64>, Vec<f64>) {
    let v = &model.vhc;
    let mut lo = vec![v.v_min, v.v_t_min, v.h_min];
    let mut hi = vec![v.v_max, v.v_t_max, v.h_max];
    lo.extend(std::iter::repeat_n(v.a_min, v.k));
    hi.extend(std::iter::repeat_n(v.a_max, v.k));
    (lo, hi)
}

/// Interval bound on `max coef.z` over a box, with a rounding guard.
pub fn box_max(coef: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    let mut s = 0.0;
    let mut mag = 0.0;
    for ((c, l), h) in coef.iter().zip(lo).zip(hi) {
        let t = if *c >= 0.0 { c * h } else { c * l };
        s += t;
        mag += t.abs();
    }
    s + (coef.len() + 2) as f64 * f64::EPSILON * mag + f64::MIN_POSITIVE
}

/// The box's bound on `c.z`, or a row parallel to `c` ([`lp::parallel_bound`]).
fn parallel_max(c: &[f64], lo: &[f64], hi: &[f64], rows: &[Vec<f64>], rhs: &[f64]) -> f64 {
    box_max(c, lo, hi).min(lp::parallel_bound(c, rows, rhs, lo, hi))
}

/// `max(|lo_j|, |hi_j|)` per coordinate: a bound on `|z|` over the box.
pub fn abs_max(lo: &[f64], hi: &[f64]) -> Vec<f64> {
    lo.iter()
        .zip(hi)
        .map(|(l, h)| l.abs().max(h.abs()))
        .collect()
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Which maximisers of the binding rows a [`Requirement`] carries (any
/// dual bounds rigorously; only the states screened natively differ).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Maximisers {
    /// Clarabel's interior-point optimum: the cell engine pre-screens them.
    Interior,
    /// The dense simplex's vertex (clarabel where it stalls): no set-up
    /// per problem, for the branch and bound's thousands of boxes.
    Vertex,
}

/// The rows of `S` that cut one box ([`Geometry::cut`]).
pub struct Cut {
    pub rows: Vec<Vec<f64>>,
    pub rhs: Vec<f64>,
}

/// The polytope the boxes cover (`set`: `S`, or one piece of a union),
/// where the next state must lie ([`Target`]), the ODD box, and an LP
/// counter.
pub struct Geometry<'a> {
    pub model: &'a Model,
    pub set: &'a SafeSet,
    pub target: Target,
    pub odd_lo: Vec<f64>,
    pub odd_hi: Vec<f64>,
    /// LPs solved so far.
    pub lps: AtomicUsize,
}

impl<'a> Geometry<'a> {
    /// `S` into itself.
    pub fn new(model: &'a Model, set: &'a SafeSet) -> Geometry<'a> {
        Geometry::into_target(model, set, Target::itself(model, &set.a, &set.b))
    }

    /// The polytope `set` into what `reach` says: itself, or the union
    /// of which it is one piece.
    pub fn reaching(model: &'a Model, set: &'a SafeSet, reach: &Reach) -> Geometry<'a> {
        Geometry::into_target(model, set, Target::reaching(model, set, reach))
    }

    fn into_target(model: &'a Model, set: &'a SafeSet, target: Target) -> Geometry<'a> {
        let (odd_lo, odd_hi) = odd_box(model);
        Geometry {
            model,
            set,
            target,
            odd_lo,
            odd_hi,
            lps: AtomicUsize::new(0),
        }
    }

    /// `z` is in `S` and in the ODD box.
    pub fn in_set(&self, z: &[f64]) -> bool {
        self.set.violation(z).1 <= 0.0
            && z.iter()
                .zip(self.odd_lo.iter().zip(&self.odd_hi))
                .all(|(x, (l, h))| x >= l && x <= h)
    }

    /// The ODD box tightened to `S` (rigorous bounds), cut at the band borders.
    pub fn initial_boxes(&self) -> Vec<(usize, Vec<f64>, Vec<f64>)> {
        let n = self.model.n;
        let set = &self.set;
        let (mut lo, mut hi) = (self.odd_lo.clone(), self.odd_hi.clone());
        for j in 0..n {
            for sign in [1.0, -1.0] {
                let mut c = vec![0.0; n];
                c[j] = sign;
                self.lps.fetch_add(1, Ordering::Relaxed);
                let within = lp::maximize_within(&c, &set.a, &set.b, &self.odd_lo, &self.odd_hi);
                if let lp::Solution::Optimal { dual, .. } = within {
                    let ub = lp::upper_bound(&c, &set.a, &set.b, &dual, &self.odd_lo, &self.odd_hi);
                    if sign > 0.0 {
                        hi[j] = hi[j].min(ub);
                    } else {
                        lo[j] = lo[j].max(-ub);
                    }
                }
            }
        }
        let mut cells = Vec::new();
        for (b, band) in self.target.bands().iter().enumerate() {
            let mut l = lo.clone();
            let mut h = hi.clone();
            l[VT] = l[VT].max(band.band.v_t_lo);
            h[VT] = h[VT].min(band.band.v_t_hi);
            if (0..n).all(|j| l[j] <= h[j]) {
                cells.push((b, l, h));
            }
        }
        cells
    }

    /// The box shrunk to rigorous LP bounds of each coordinate over the box
    /// intersected with `S` (the intersection is unchanged, the box has
    /// fewer rows of `S` cutting it); the box itself if an LP fails or the
    /// bounds cross (then [`Geometry::is_empty`] decides).
    pub fn tighten(&self, lo: &[f64], hi: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.model.n;
        let (rows, rhs) = self.cell_rows(lo, hi);
        let (mut l, mut h) = (lo.to_vec(), hi.to_vec());
        for j in 0..n {
            for sign in [1.0, -1.0] {
                let mut c = vec![0.0; n];
                c[j] = sign;
                self.lps.fetch_add(1, Ordering::Relaxed);
                let lp::Solution::Optimal { dual, .. } =
                    lp::maximize_within(&c, &rows, &rhs, lo, hi)
                else {
                    return (lo.to_vec(), hi.to_vec());
                };
                let ub = lp::upper_bound(&c, &rows, &rhs, &dual, lo, hi);
                if sign > 0.0 {
                    h[j] = h[j].min(ub);
                } else {
                    l[j] = l[j].max(-ub);
                }
            }
        }
        if (0..n).all(|j| l[j] <= h[j]) {
            (l, h)
        } else {
            (lo.to_vec(), hi.to_vec())
        }
    }

    /// Rigorous: the cell contains no point of `S`. Maximise `t` subject to
    /// `A z + t <= b` on the box with `t >= -T`; if even the bound is < 0,
    /// no `z` of the box satisfies `A z <= b`.
    pub fn is_empty(&self, lo: &[f64], hi: &[f64]) -> bool {
        let set = &self.set;
        let n = self.model.n;
        let big = set
            .a
            .iter()
            .zip(&set.b)
            .map(|(r, b)| box_max(r, lo, hi) - b)
            .fold(0.0f64, f64::max)
            + 1.0;
        // t <= b_i - A_i z <= b_i - min_box A_i z = b_i + max_box (-A_i) z
        let t_hi = set
            .a
            .iter()
            .zip(&set.b)
            .map(|(r, b)| b + box_max(&r.iter().map(|x| -x).collect::<Vec<_>>(), lo, hi))
            .fold(f64::INFINITY, f64::min);
        if t_hi < 0.0 {
            return true;
        }
        let mut rows: Vec<Vec<f64>> = set
            .a
            .iter()
            .map(|r| r.iter().copied().chain([1.0]).collect())
            .collect();
        let mut rhs = set.b.clone();
        let mut add = |r: Vec<f64>, v: f64| {
            rows.push(r);
            rhs.push(v);
        };
        for j in 0..n {
            let mut e = vec![0.0; n + 1];
            e[j] = 1.0;
            add(e.clone(), hi[j]);
            e[j] = -1.0;
            add(e, -lo[j]);
        }
        let mut e = vec![0.0; n + 1];
        e[n] = -1.0;
        add(e, big);
        let mut obj = vec![0.0; n + 1];
        obj[n] = 1.0;
        let mut l = lo.to_vec();
        l.push(-big);
        let mut h = hi.to_vec();
        h.push(t_hi.max(-big));
        self.lps.fetch_add(1, Ordering::Relaxed);
        let lp::Solution::Optimal { dual, .. } = lp::maximize_within(&obj, &rows, &rhs, &l, &h)
        else {
            return false;
        };
        lp::upper_bound(&obj, &rows, &rhs, &dual, &l, &h) < 0.0
    }

    /// The cell's polytope for the LPs: the box and the rows of `S` that
    /// cut it (a row that holds on the whole box, by a rigorous bound,
    /// leaves box ∩ `S` as it is; on a small box most rows do).
    pub fn cell_rows(&self, lo: &[f64], hi: &[f64]) -> (Vec<Vec<f64>>, Vec<f64>) {
        let Cut { mut rows, mut rhs } = self.cut(lo, hi);
        lp::push_box(&mut rows, &mut rhs, lo, hi);
        (rows, rhs)
    }

    /// The rows of `S` that cut the box (those of [`Self::cell_rows`]
    /// without the box's own), for many questions about one box.
    pub fn cut(&self, lo: &[f64], hi: &[f64]) -> Cut {
        let (rows, rhs) = self
            .set
            .a
            .iter()
            .zip(&self.set.b)
            .filter(|(a, b)| !(box_max(a, lo, hi) <= **b))
            .map(|(a, b)| (a.clone(), *b))
            .unzip();
        Cut { rows, rhs }
    }

    /// An upper bound on `c.z` over the box ∩ `S` ∩ `extra` without an LP:
    /// the box's, or a row parallel to `c` ([`lp::parallel_bound`]), with
    /// the rows of `S` that cut the box given ([`Self::cut`]: found once
    /// for many questions).
    pub fn parallel_max_in(
        &self,
        cut: &Cut,
        c: &[f64],
        lo: &[f64],
        hi: &[f64],
        extra: &[(Vec<f64>, f64)],
    ) -> f64 {
        // The least bound over the cut rows and the extra rows: the bound over both.
        let (rows, rhs): (Vec<Vec<f64>>, Vec<f64>) = extra.iter().cloned().unzip();
        parallel_max(c, lo, hi, &cut.rows, &cut.rhs).min(lp::parallel_bound(c, &rows, &rhs, lo, hi))
    }

    /// [`Self::max_over_cell_with`] with the rows of `S` that cut the box
    /// given: the LP has the box as its bounds.
    pub fn max_over_in(
        &self,
        cut: &Cut,
        c: &[f64],
        lo: &[f64],
        hi: &[f64],
        extra: &[(Vec<f64>, f64)],
    ) -> f64 {
        let u = self.parallel_max_in(cut, c, lo, hi, extra);
        let (mut rows, mut rhs) = (cut.rows.clone(), cut.rhs.clone());
        for (a, e) in extra {
            rows.push(a.clone());
            rhs.push(*e);
        }
        self.lps.fetch_add(1, Ordering::Relaxed);
        match lp::bound_max(c, &rows, &rhs, lo, hi) {
            Some(b) => u.min(b),
            None => f64::NEG_INFINITY,
        }
    }

    /// [`Self::cell_rows`] and each `a.z <= e` of `extra`.
    pub fn cell_rows_with(
        &self,
        lo: &[f64],
        hi: &[f64],
        extra: &[(Vec<f64>, f64)],
    ) -> (Vec<Vec<f64>>, Vec<f64>) {
        let (mut rows, mut rhs) = self.cell_rows(lo, hi);
        for (a, e) in extra {
            rows.push(a.clone());
            rhs.push(*e);
        }
        (rows, rhs)
    }

    /// `[lo_req, hi_req]` for the cell (module docs), or `None` when no
    /// point of `S` is in the cell (rigorous), with the row maximisers
    /// that `maximisers` asks for.
    pub fn requirement(
        &self,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        maximisers: Maximisers,
    ) -> Option<Requirement> {
        let mut lp_rows: Option<(Vec<Vec<f64>>, Vec<f64>)> = None;
        let mut best: Option<Requirement> = None;
        for piece in 0..self.target.len() {
            // A cell that misses `S` misses it whatever the piece.
            let req = self.requirement_into(piece, band, lo, hi, maximisers, &mut lp_rows)?;
            // The widest range; a piece that admits no command ranks last.
            let width = |r: &Requirement| match r.target {
                Some(_) => r.hi - r.lo,
                None => f64::NEG_INFINITY,
            };
            if best.as_ref().is_none_or(|b| width(&req) > width(b)) {
                best = Some(req);
            }
        }
        best
    }

    /// [`Self::requirement`] for `z+` in piece `piece` of the target alone;
    /// for a union, a piece whose state-only rows fail somewhere on the
    /// cell admits no command there (`lo > hi`, nothing binding).
    fn requirement_into(
        &self,
        piece: usize,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        maximisers: Maximisers,
        lp_rows: &mut Option<(Vec<Vec<f64>>, Vec<f64>)>,
    ) -> Option<Requirement> {
        let (a_min, a_max) = (self.target.a_min, self.target.a_max);
        let (mut lo_req, mut hi_req) = (a_min, a_max);
        let zmax = abs_max(lo, hi);
        let mut binding = Vec::new();
        let mut bounds = Vec::new();
        let mut points = Vec::new();
        for (k, row) in self.target.rows(piece, band).iter().enumerate() {
            if row.cmd == 0.0 {
                if !self.target.checks_state_rows() {
                    continue; // covered by the safe set's certificate
                }
                if !self.state_row_holds(row, lo, hi, &zmax, lp_rows) {
                    // No command keeps the cell's successors in this piece.
                    return Some(Requirement {
                        lo: a_max,
                        hi: a_min,
                        target: None,
                        binding: vec![],
                        bounds: vec![],
                        points,
                    });
                }
                continue;
            }
            if self.never_binds(row) {
                continue;
            }
            let margin = self.row_margin(row, &zmax);
            let bound_of = |u: f64| -> f64 {
                // cmd > 0: a <= (rhs - u - m)/cmd ; cmd < 0: a >= (u - rhs + m)/(-cmd)
                if row.cmd > 0.0 {
                    harness::next_down(harness::next_down((row.rhs - u - margin) / row.cmd))
                } else {
                    harness::next_up(harness::next_up((u - row.rhs + margin) / -row.cmd))
                }
            };
            // Binding: some saturated command in [a_min, a_max] violates the row in the cell.
            let binds = |b: f64| if row.cmd > 0.0 { b < a_max } else { b > a_min };
            let mut u = box_max(&row.z, lo, hi);
            if !binds(bound_of(u)) {
                continue;
            }
            // The box alone is not enough: the LP over the cell.
            let (rows, rhs) = lp_rows.get_or_insert_with(|| self.cell_rows(lo, hi));
            self.lps.fetch_add(1, Ordering::Relaxed);
            let solved = match maximisers {
                Maximisers::Interior => lp::maximize(&row.z, rows, rhs),
                Maximisers::Vertex => lp::maximize_within(&row.z, rows, rhs, lo, hi),
            };
            match solved {
                lp::Solution::Optimal { dual, x, .. } => {
                    u = u.min(lp::upper_bound(&row.z, rows, rhs, &dual, lo, hi));
                    points.push(x);
                }
                lp::Solution::Infeasible if self.is_empty(lo, hi) => return None,
                _ => {}
            }
            let b = bound_of(u);
            if !binds(b) {
                continue;
            }
            binding.push(k);
            bounds.push(b);
            if row.cmd > 0.0 {
                hi_req = hi_req.min(b);
            } else {
                lo_req = lo_req.max(b);
            }
        }
        // No command fits: unless the cell misses `S` altogether.
        if lo_req > hi_req && self.is_empty(lo, hi) {
            return None;
        }
        Some(Requirement {
            lo: lo_req,
            hi: hi_req,
            target: Some(piece),
            binding,
            bounds,
            points,
        })
    }

    /// Rigorous: the state-only lifted row holds at every state of the cell.
    fn state_row_holds(
        &self,
        row: &LiftedRow,
        lo: &[f64],
        hi: &[f64],
        zmax: &[f64],
        lp_rows: &mut Option<(Vec<Vec<f64>>, Vec<f64>)>,
    ) -> bool {
        let margin = self.row_margin(row, zmax);
        // A row the polytope has itself bounds exactly (a coordinate the
        // model copies, such as a constant lead speed, lands on its facet).
        let own = parallel_max(&row.z, lo, hi, &self.set.a, &self.set.b);
        if own + margin <= row.rhs {
            return true;
        }
        let (rows, rhs) = lp_rows.get_or_insert_with(|| self.cell_rows(lo, hi));
        self.lps.fetch_add(1, Ordering::Relaxed);
        // No bound: the cell holds no state of `S`, and the row holds vacuously.
        lp::bound_max(&row.z, rows, rhs, lo, hi).is_none_or(|u| u + margin <= row.rhs)
    }

    /// Rigorous upper bound on `c.z` over the box ∩ `S` (the box bound if the LP fails).
    pub fn max_over_cell(&self, c: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
        self.max_over_cell_with(c, lo, hi, &[])
    }

    /// [`Self::max_over_cell`] on the states that also satisfy each
    /// `a.z <= e` of `extra`; `-inf` when that set is proved empty
    /// ([`lp::certify_empty`]: the box holds every point of it).
    pub fn max_over_cell_with(
        &self,
        c: &[f64],
        lo: &[f64],
        hi: &[f64],
        extra: &[(Vec<f64>, f64)],
    ) -> f64 {
        self.max_over_in(&self.cut(lo, hi), c, lo, hi, extra)
    }

    /// The widest `[lo_d, hi_d]` such that every saturated command `u` with
    /// `u - l.z` in it is admissible on the states of the cell that also
    /// satisfy each `a.z <= e` of `extra` (bounds over fewer states: as wide
    /// or wider), for the binding rows (rigorous LP bounds, directed
    /// rounding; the rest admit any command). `l` has one entry per
    /// coordinate of the state (zeros where unused).
    pub fn affine_range(
        &self,
        target: usize,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        l: &[f64],
        binding: &[usize],
        extra: &[(Vec<f64>, f64)],
    ) -> (f64, f64) {
        let zmax = abs_max(lo, hi);
        let lz: f64 = l.iter().zip(&zmax).map(|(a, b)| a.abs() * b).sum();
        let umax = self.target.a_min.abs().max(self.target.a_max.abs());
        // Any d of a saturated command lies within these: bounds that never bind.
        let (mut lo_d, mut hi_d) = (-(umax + lz) * 2.0 - 1.0, (umax + lz) * 2.0 + 1.0);
        let (rows, rhs) = self.cell_rows_with(lo, hi, extra);
        for &k in binding {
            let row = &self.target.rows(target, band)[k];
            let b = self.row_limit(row, lo, hi, l, &zmax, Some((&rows, &rhs)));
            if row.cmd > 0.0 {
                hi_d = hi_d.min(b);
            } else {
                lo_d = lo_d.max(b);
            }
        }
        (lo_d, hi_d)
    }

    /// For the command `u = l.z + d` (saturated where it is in range) and
    /// the lifted row `coef.z + cmd u <= rhs`: the largest `d` that
    /// satisfies the row at every state of the cell (`cmd > 0`; the
    /// smallest for `cmd < 0`), bounding `(coef + cmd l).z` over the box,
    /// and by the rigorous LP over `cell` (rows and right-hand sides, see
    /// [`Self::cell_rows_with`]) when given. Directed rounding; `zmax`
    /// bounds `|z|` on the box ([`abs_max`]).
    pub fn row_limit(
        &self,
        row: &LiftedRow,
        lo: &[f64],
        hi: &[f64],
        l: &[f64],
        zmax: &[f64],
        cell: Option<(&[Vec<f64>], &[f64])>,
    ) -> f64 {
        let lz: f64 = l.iter().zip(zmax).map(|(a, b)| a.abs() * b).sum();
        // row: coef.z + cmd*u <= rhs with u = d + l.z: (coef + cmd l).z + cmd d <= rhs
        let cz: Vec<f64> = row.z.iter().zip(l).map(|(a, b)| a + row.cmd * b).collect();
        let margin = self.row_margin(row, zmax) + ROW_REL * row.cmd.abs() * lz;
        let mut u = box_max(&cz, lo, hi);
        if let Some((rows, rhs)) = cell {
            self.lps.fetch_add(1, Ordering::Relaxed);
            // (No state in the cell: any d holds; the bound says so.)
            u = u.min(lp::bound_max(&cz, rows, rhs, lo, hi).unwrap_or(f64::NEG_INFINITY));
        }
        if row.cmd > 0.0 {
            harness::next_down(harness::next_down((row.rhs - u - margin) / row.cmd))
        } else {
            harness::next_up(harness::next_up((u - row.rhs + margin) / -row.cmd))
        }
    }

    /// Bound on the rounding of a lifted row (see [`ROW_REL`]) over the box `|z| <= zmax`.
    pub fn row_margin(&self, row: &LiftedRow, zmax: &[f64]) -> f64 {
        let amax = self.target.a_min.abs().max(self.target.a_max.abs());
        self.row_margin_to(row, zmax, amax)
    }

    /// [`Self::row_margin`] for commands up to `umax` in magnitude (none
    /// for a row lifted exactly).
    fn row_margin_to(&self, row: &LiftedRow, zmax: &[f64], umax: f64) -> f64 {
        if row.exact {
            return 0.0;
        }
        ROW_REL
            * (row.rhs.abs()
                + dot(&row.z.iter().map(|x| x.abs()).collect::<Vec<_>>(), zmax)
                + row.cmd.abs() * umax)
    }

    /// Whether every saturated command satisfies the lifted row at every
    /// state: a row on the command alone (`cmd u <= rhs`, lifted exactly)
    /// that the actuator limit farthest along `cmd` meets exactly.
    fn never_binds(&self, row: &LiftedRow) -> bool {
        if !row.exact || row.z.iter().any(|c| *c != 0.0) {
            return false;
        }
        let far = if row.cmd > 0.0 {
            self.target.a_max
        } else {
            self.target.a_min
        };
        let p = row.cmd * far;
        row.cmd.mul_add(far, -p) == 0.0 && p <= row.rhs
    }

    /// Whether the lifted row `coef.z + cmd u <= rhs` holds for every `u`
    /// with `u >= l.z + d` for each `(l, d)` of `lower` and `u <= l.z + d`
    /// for each of `upper`, at every state of `cell` (rows and right-hand
    /// sides of [`Self::cell_rows_with`] on the box `lo..hi`): one rigorous
    /// LP in `(z, u)`, with `u` within `u_box` wherever the forms hold. A
    /// row implied by several forms together (a filter that dropped it as
    /// implied by the rows it keeps) holds here and by no single form.
    #[allow(clippy::too_many_arguments)]
    pub fn row_holds_within(
        &self,
        row: &LiftedRow,
        lo: &[f64],
        hi: &[f64],
        cell: (&[Vec<f64>], &[f64]),
        lower: &[(Vec<f64>, f64)],
        upper: &[(Vec<f64>, f64)],
        u_box: (f64, f64),
    ) -> bool {
        let n = lo.len();
        let (mut rows, mut rhs): (Vec<Vec<f64>>, Vec<f64>) = cell
            .0
            .iter()
            .map(|r| r.iter().copied().chain([0.0]).collect())
            .zip(cell.1.iter().copied())
            .unzip();
        for (l, d) in lower {
            rows.push(l.iter().copied().chain([-1.0]).collect());
            rhs.push(-d);
        }
        for (l, d) in upper {
            rows.push(l.iter().map(|x| -x).chain([1.0]).collect());
            rhs.push(*d);
        }
        let c: Vec<f64> = row.z.iter().copied().chain([row.cmd]).collect();
        let (mut blo, mut bhi) = (lo.to_vec(), hi.to_vec());
        blo.push(u_box.0);
        bhi.push(u_box.1);
        debug_assert_eq!(c.len(), n + 1);
        self.lps.fetch_add(1, Ordering::Relaxed);
        // u within its box, so that the LP is bounded.
        rows.push([vec![0.0; n], vec![1.0]].concat());
        rhs.push(u_box.1);
        rows.push([vec![0.0; n], vec![-1.0]].concat());
        rhs.push(-u_box.0);
        // No state with a command within the forms: the row holds.
        let Some(u) = lp::bound_max(&c, &rows, &rhs, &blo, &bhi) else {
            return true;
        };
        let umax = u_box.0.abs().max(u_box.1.abs());
        u + self.row_margin_to(row, &abs_max(lo, hi), umax) <= row.rhs
    }
}

/// The threads that judge the cells or boxes of one job; an INCONCLUSIVE
/// verdict naming why when they cannot start.
pub(crate) fn worker_pool(
    threads: usize,
) -> Result<rayon::ThreadPool, portcheck_results::verdict::Verdict> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| portcheck_results::verdict::Verdict::Inconclusive {
            reason: format!("cannot start worker threads: {e}"),
        })
}

/// The outcome of a cell (or of the whole proof), for every engine that
/// covers the safe set with cells.
#[derive(Debug, Clone)]
pub(crate) enum CellVerdict {
    Proved,
    Unsafe(Box<portcheck_results::verdict::Counterexample>),
    Undecided(String),
    /// Not looked at because another cell already decided the job.
    Stopped,
}

impl CellVerdict {
    /// UNSAFE wins over undecided, undecided over stopped, stopped over proved.
    pub(crate) fn join(self, other: CellVerdict) -> CellVerdict {
        match (self, other) {
            (u @ CellVerdict::Unsafe(_), _) | (_, u @ CellVerdict::Unsafe(_)) => u,
            (u @ CellVerdict::Undecided(_), _) | (_, u @ CellVerdict::Undecided(_)) => u,
            (CellVerdict::Stopped, _) | (_, CellVerdict::Stopped) => CellVerdict::Stopped,
            _ => CellVerdict::Proved,
        }
    }

    /// The job's verdict: SAFE only when every cell was proved.
    pub(crate) fn verdict(self) -> portcheck_results::verdict::Verdict {
        use portcheck_results::verdict::Verdict;
        match self {
            CellVerdict::Proved => Verdict::Safe,
            CellVerdict::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
            CellVerdict::Undecided(reason) => Verdict::Inconclusive { reason },
            CellVerdict::Stopped => Verdict::Inconclusive {
                reason: "the proof was stopped".into(),
            },
        }
    }
}
