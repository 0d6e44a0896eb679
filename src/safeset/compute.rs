//! Robust controlled invariant sets (safe sets) and their certificates.
//!
//! # Iteration
//! `S_0 = ODD`, `S_{j+1} = S_j ∩ Pre(S_j)` in scaled coordinates, where
//! `Pre(S)` is the set of states from which *some* saturated command keeps
//! the next state in `S` for *every* admissible lead acceleration and
//! disturbance. On each band of lead speeds ([`Model::bands`]) the exact
//! predecessor is a polytope `P_b` (lift with [`Admissible`], eliminate the
//! command by Fourier-Motzkin). Over all bands it is the union of the pieces
//! `P_b ∩ band_b`, which need not be convex; we use a convex *inner*
//! approximation, so the fixed point stays invariant: starting from
//! `R = S_j`, every row of every `P_b` that `R ∩ band_b` still violates is
//! added to `R` (the middle band first). Then `R ∩ band_b ⊆ P_b` for every
//! band, so `R ⊆ Pre(S_j)`. Rows are only added, never guessed.
//!
//! Only rows that involve a row new in `S_j` can cut: every Fourier-Motzkin
//! combination of two older rows was already imposed (or found implied) in
//! an earlier iteration on a superset of `S_j`. This keeps each iteration
//! proportional to the rows that changed. The iteration stops when an
//! iteration adds nothing: then `S_j ⊆ Pre(S_j)`.
//!
//! # Convexity and the shape row
//! The maximal invariant set is not convex: the lead's braking distance
//! `(v_T^2 - v_Tmin^2)/2|a_Tmin|` is convex in `v_T`, so the gap it allows
//! is a concave function of `v_T`. A polytope must credit the lead's braking
//! linearly, and the band merge above, left alone, keeps re-deriving the
//! free band's rows at the band edges (a lead that "brakes below v_Tmin")
//! and drifts. The optional ODD key `safe_set_t_rel_s` adds the shape row
//! `h - h_min >= t_rel (v - v_T)` to the initial set, which fixes how the
//! lead's speed is credited; with it the iteration converges. It only
//! shrinks the set, so invariance and the certificate are unaffected.
//!
//! # Certificate
//! [`verify`] ([`crate::safeset::certificate`]) re-checks the set from its
//! file alone. The iteration targets `S ⊖ ITER_MARGIN`, twice the certified
//! margin, so that its own LP tolerance leaves slack. No certificate, no
//! file.

use crate::config::model::{Model, VT};
use crate::config::vhc::{Profile, Vhc};
use crate::geometry::admissible::{Admissible, LiftedRow};
use crate::geometry::lp::{self, Solution};
use crate::geometry::polytope::{self, Polytope, Row};
use crate::safeset::{self, reacquisition, Certificate, SafeSet, Semantics, Stats};
use rayon::prelude::*;
use std::time::Instant;

/// Tolerance (scaled units) below which a candidate row is treated as implied.
const CUT_TOL: f64 = 1e-9;

pub use crate::safeset::certificate::{verify, verify_cached, CERT_MARGIN};

/// The iteration aims at twice the certified robustness, so that its own LP
/// tolerance ([`CUT_TOL`]) and the rounding of the stored rows leave the
/// certificate about `CERT_MARGIN` of slack (Rungger and Tabuada: iterate on
/// a shrunk target).
pub(crate) const ITER_MARGIN: f64 = 2.0 * CERT_MARGIN;

#[derive(Debug, Clone)]
pub struct RcisOptions {
    /// Give up (error, no file) after this many iterations.
    pub max_iterations: usize,
}

impl Default for RcisOptions {
    fn default() -> Self {
        RcisOptions {
            max_iterations: 400,
        }
    }
}

pub use crate::safeset::error::RcisError;

/// One finished iteration of [`compute_observed`], for progress output.
#[derive(Debug, Clone, Copy)]
pub struct Iteration {
    pub iteration: usize,
    /// Inequalities of the working set after the iteration.
    pub rows: usize,
    /// Inequalities the iteration added.
    pub added: usize,
    pub seconds: f64,
}

/// The ratchet rule: the iteration cannot converge when the rows it adds
/// grew from one iteration to the next at least [`RATCHET_GROWS`] times
/// within the last [`RATCHET_WINDOW`] iterations. A converging iteration adds
/// one row per binding face and cycle of look-ahead, a count that only falls
/// (the six case-study sets: 6 or 8 rows in the first iteration, then 3, 2,
/// 1, 0, never more than the iteration before); a set that shrinks without
/// end adds one more row nearly every iteration (a copy of vhc1 with
/// `delay_steps = 3`: 5, 7, 8, 9, ... 59).
pub const RATCHET_WINDOW: usize = 8;
/// See [`RATCHET_WINDOW`].
pub const RATCHET_GROWS: usize = 6;

/// How often the rows added grew within the last [`RATCHET_WINDOW`]
/// iterations of `added` (rows added per iteration, oldest first), when that
/// reaches [`RATCHET_GROWS`].
pub fn ratchet(added: &[usize]) -> Option<usize> {
    let recent = &added[added.len().saturating_sub(RATCHET_WINDOW + 1)..];
    let grew = recent.windows(2).filter(|w| w[1] > w[0]).count();
    (grew >= RATCHET_GROWS).then_some(grew)
}

pub(crate) fn trace() -> bool {
    std::env::var_os("PORTCHECK_RCIS_TRACE").is_some()
}

/// The working set in scaled coordinates, each row tagged with the iteration
/// that introduced it.
pub(crate) struct Working {
    pub poly: Polytope,
    pub born: Vec<usize>,
}

pub(crate) struct Scaling {
    pub s: Vec<f64>,
    pub s_a: f64,
}

impl Scaling {
    pub fn to_scaled(&self, row_z: &[f64]) -> Vec<f64> {
        row_z.iter().zip(&self.s).map(|(r, s)| r * s).collect()
    }
    pub fn to_state(&self, row_y: &[f64]) -> Vec<f64> {
        row_y.iter().zip(&self.s).map(|(r, s)| r / s).collect()
    }
}

/// Compute the certified safe set of one (VHC, class).
pub fn compute(vhc: &Vhc, opts: &RcisOptions) -> Result<SafeSet, RcisError> {
    compute_observed(vhc, opts, &mut |_| {})
}

/// [`compute`], calling `progress` after every iteration.
pub fn compute_observed(
    vhc: &Vhc,
    opts: &RcisOptions,
    progress: &mut dyn FnMut(&Iteration),
) -> Result<SafeSet, RcisError> {
    let start = Instant::now();
    let model = Model::new(vhc);
    let sc = Scaling {
        s: model.scale(),
        s_a: vhc.a_min.abs().max(vhc.a_max.abs()),
    };
    let n = model.n;
    let empty = |cause: String| RcisError::Empty {
        vhc: vhc.name.clone(),
        class: vhc.class.to_string(),
        cause,
    };

    let (odd_rows, odd_rhs) = model.odd();
    let mut work = initial(vhc, &sc, &odd_rows, &odd_rhs);
    if work.poly.chebyshev().is_none() {
        return Err(empty("the ODD itself is empty".into()));
    }
    let bands = model.bands();
    // Middle (unrestricted) band first: its rows are the ones most pieces share.
    let mut order: Vec<usize> = (0..bands.len()).collect();
    order.sort_by_key(|&b| {
        if bands[b].lo.c1 == 0.0 && bands[b].hi.c1 == 0.0 {
            0
        } else {
            1
        }
    });

    let mut iterations = 0;
    let mut added_per_iteration: Vec<usize> = Vec::new();
    loop {
        iterations += 1;
        if iterations > opts.max_iterations {
            return Err(RcisError::not_converged(
                vhc,
                opts.max_iterations,
                work.poly.len(),
            ));
        }
        let (rows_z, rhs_z) = state_rows(&work.poly, &sc, vhc, &odd_rows, &odd_rhs);
        let target = model.shrunk_rhs(&rows_z, &rhs_z, ITER_MARGIN);
        let adm = Admissible::new(&model, &rows_z, &target);
        let fresh = |row: usize| work.born[row] + 1 == iterations;
        let mut r = Working {
            poly: work.poly.clone(),
            born: work.born.clone(),
        };
        let mut added = 0usize;
        let (mut n_cands, mut n_lps) = (0usize, 0usize);
        for &b in &order {
            let band = &adm.bands[b];
            let band_poly = lead_slab(n, &sc, band.band.v_t_lo, band.band.v_t_hi);
            let cut = impose(&mut r, &band.rows, &fresh, &sc, vhc, &band_poly, iterations)?
                .ok_or_else(|| {
                    empty(format!(
                        "no command works anywhere on lead-speed band {b} at iteration {iterations}"
                    ))
                })?;
            added += cut.added;
            n_cands += cut.candidates;
            n_lps += cut.lps;
        }
        if trace() {
            eprintln!(
                "rcis {} {}: iteration {iterations}: {} rows, {added} added, {n_cands} candidates, {n_lps} LPs, {} fallbacks, {:.2}s",
                vhc.name,
                vhc.class,
                r.poly.len(),
                lp::FALLBACKS.load(std::sync::atomic::Ordering::Relaxed),
                start.elapsed().as_secs_f64()
            );
        }
        if trace() {
            if let Some((lo, hi)) = r.poly.bounding_box() {
                let b: Vec<String> = lo
                    .iter()
                    .zip(&hi)
                    .zip(&sc.s)
                    .map(|((l, h), s)| format!("[{:.3}, {:.3}]", l * s, h * s))
                    .collect();
                eprintln!("   box: {}", b.join(" "));
            }
        }
        progress(&Iteration {
            iteration: iterations,
            rows: r.poly.len(),
            added,
            seconds: start.elapsed().as_secs_f64(),
        });
        if added == 0 {
            break;
        }
        added_per_iteration.push(added);
        if let Some(grew) = ratchet(&added_per_iteration) {
            return Err(RcisError::Ratchet {
                vhc: vhc.name.clone(),
                class: vhc.class.to_string(),
                iteration: iterations,
                added,
                rows: r.poly.len(),
                grew,
                window: RATCHET_WINDOW,
            });
        }
        remove_redundant(&mut r);
        if r.poly.chebyshev().is_none_or(|(_, radius)| radius <= 1e-9) {
            return Err(empty(format!(
                "it became empty at iteration {iterations} (every state of the ODD is eventually driven out by the \
                 worst-case lead braking or drifting away beyond the sensor range)"
            )));
        }
        work = r;
    }

    let (rows_z, rhs) = exact_odd_rows(&work.poly, &sc, &odd_rows, &odd_rhs);
    let mut set = unchecked(vhc, rows_z, rhs, iterations, work.poly.len());
    set.semantics = reacquisition::semantics(&set.a, &set.b, vhc);
    set.schema = SafeSet::schema_of(&set.semantics).to_string();
    set.certificate = verify(&set, vhc)?;
    set.stats.seconds = (start.elapsed().as_secs_f64() * 1000.0).round() / 1000.0;
    Ok(set)
}

/// The file's fields for rows `a z <= b`, not yet certified.
pub(crate) fn unchecked(
    vhc: &Vhc,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
    iterations: usize,
    inequalities: usize,
) -> SafeSet {
    SafeSet {
        schema: safeset::SCHEMA.to_string(),
        vhc: vhc.name.clone(),
        class: vhc.class,
        lead_model: vhc.lead_model,
        state: vhc.state_names(),
        a,
        b,
        params: vhc
            .params()
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        certificate: Certificate {
            checked: false,
            margin: CERT_MARGIN,
            worst_slack: f64::NAN,
            method: String::new(),
            set_hash: String::new(),
        },
        source_hash: vhc.source_hash(),
        stats: Stats {
            iterations,
            seconds: 0.0,
            inequalities,
        },
        semantics: Semantics::Paper,
    }
}

/// `S_0`: the ODD and, when the ODD asks for it, the shape row.
pub(crate) fn initial(vhc: &Vhc, sc: &Scaling, odd_rows: &[Vec<f64>], odd_rhs: &[f64]) -> Working {
    let mut work = Working {
        poly: Polytope::empty_rep(),
        born: Vec::new(),
    };
    for (r, b) in odd_rows.iter().zip(odd_rhs) {
        work.poly.push(&sc.to_scaled(r), *b, 0.0);
        work.born.push(0);
    }
    if let Some(t) = vhc.t_rel {
        // Shape row h - h_min >= t_rel (v - v_T): see the module docs.
        let mut row = vec![0.0; sc.s.len()];
        row[crate::config::model::V] = t;
        row[VT] = -t;
        row[crate::config::model::H] = -1.0;
        work.poly.push(&sc.to_scaled(&row), -vhc.h_min, 0.0);
        work.born.push(0);
    }
    work
}

/// The working set's rows in state coordinates, as a target of `z+`. The
/// physical profile tells its exits and standstill rows by exact comparison
/// with the ODD's (`Model::role`), so the rows of `exact` get their exact
/// form; the paper profile's rows stay as scaled.
pub(crate) fn state_rows(
    poly: &Polytope,
    sc: &Scaling,
    vhc: &Vhc,
    exact: &[Vec<f64>],
    exact_rhs: &[f64],
) -> (Vec<Vec<f64>>, Vec<f64>) {
    match vhc.profile {
        Profile::Paper => (
            poly.rows.iter().map(|r| sc.to_state(r)).collect(),
            poly.rhs.clone(),
        ),
        Profile::Physical => exact_odd_rows(poly, sc, exact, exact_rhs),
    }
}

/// `lo <= v_T <= hi` in scaled coordinates.
pub(crate) fn lead_slab(n: usize, sc: &Scaling, lo: f64, hi: f64) -> Polytope {
    let mut p = Polytope::empty_rep();
    let mut e = vec![0.0; n];
    e[VT] = 1.0;
    p.push(&e, hi / sc.s[VT], 0.0);
    e[VT] = -1.0;
    p.push(&e, -lo / sc.s[VT], 0.0);
    p
}

/// What one [`impose`] did.
pub(crate) struct Cut {
    pub added: usize,
    pub candidates: usize,
    pub lps: usize,
}

/// Add to `r` every Fourier-Motzkin row of `lifted` (the lifted rows of a
/// target on one band) that `r ∩ slab` violates, so that afterwards
/// `r ∩ slab` lies in the target's predecessor on that band. `None` when a
/// combination holds nowhere (no command works on the band).
pub(crate) fn impose(
    r: &mut Working,
    lifted: &[LiftedRow],
    fresh: &dyn Fn(usize) -> bool,
    sc: &Scaling,
    vhc: &Vhc,
    slab: &Polytope,
    iteration: usize,
) -> Result<Option<Cut>, RcisError> {
    let Ok(cands) = candidates(lifted, fresh, sc, vhc, &r.poly.intersect(slab)) else {
        return Ok(None);
    };
    let mut cut = Cut {
        added: 0,
        candidates: cands.len(),
        lps: 0,
    };
    for (row, rhs) in cands {
        if implied_by_parallel(&r.poly, &row, rhs) {
            continue;
        }
        cut.lps += 1;
        let region = r.poly.intersect(slab);
        let violated = match region.maximize(&row) {
            Solution::Optimal { value, .. } => value > rhs + CUT_TOL,
            Solution::Infeasible => false,
            Solution::Unbounded => true,
            Solution::Failed(detail) => {
                return Err(RcisError::Lp {
                    stage: format!("iteration {iteration}"),
                    detail,
                })
            }
        };
        if violated {
            r.poly.rows.push(row);
            r.poly.rhs.push(rhs);
            r.born.push(iteration);
            cut.added += 1;
        }
    }
    Ok(Some(cut))
}

/// The rows of `S` in state coordinates, with every row that is an ODD row
/// (up to the rounding of scaling and normalising) replaced by that ODD row
/// exactly, so that the certificate sees `S ⊆ ODD` for it without an LP
/// ([`verify`]: an identical row needs no tolerance; an LP bound on a row that
/// `S` touches cannot show a slack of exactly zero).
pub(crate) fn exact_odd_rows(
    poly: &Polytope,
    sc: &Scaling,
    odd_rows: &[Vec<f64>],
    odd_rhs: &[f64],
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let odd_scaled: Vec<(Vec<f64>, f64)> = odd_rows
        .iter()
        .zip(odd_rhs)
        .filter_map(
            |(r, b)| match polytope::normalize(&sc.to_scaled(r), *b, 0.0) {
                Row::Half(r, b) => Some((r, b)),
                _ => None,
            },
        )
        .collect();
    poly.rows
        .iter()
        .zip(&poly.rhs)
        .map(|(r, b)| {
            let same = odd_scaled.iter().position(|(o, ob)| {
                (ob - b).abs() <= 1e-12 * ob.abs().max(1.0)
                    && o.iter().zip(r).all(|(x, y)| (x - y).abs() <= 1e-12)
            });
            match same {
                Some(i) => (odd_rows[i].clone(), odd_rhs[i]),
                None => (sc.to_state(r), *b),
            }
        })
        .unzip()
}

/// Fourier-Motzkin candidates of one band that involve a fresh row, in
/// scaled coordinates, normalised. `Err` when a combination holds nowhere.
///
/// A pair is skipped without its own LP when the two rows' maxima over
/// `region` (one LP per row, not per pair) already show that the
/// combination holds there: `max(p) + max(q) <= rhs` bounds `max(p + q)`.
fn candidates(
    lifted: &[LiftedRow],
    fresh: &dyn Fn(usize) -> bool,
    sc: &Scaling,
    vhc: &Vhc,
    region: &Polytope,
) -> Result<Vec<(Vec<f64>, f64)>, ()> {
    let n = sc.s.len();
    // (row in (y, alpha), rhs, fresh); alpha = a / s_a
    let mut rows: Vec<(Vec<f64>, f64, bool)> = lifted
        .iter()
        .map(|l| {
            let mut r = sc.to_scaled(&l.z);
            r.push(l.cmd * sc.s_a);
            (r, l.rhs, fresh(l.row))
        })
        .collect();
    let mut e = vec![0.0; n + 1];
    e[n] = 1.0;
    rows.push((e.clone(), vhc.a_max / sc.s_a, false));
    e[n] = -1.0;
    rows.push((e, -vhc.a_min / sc.s_a, false));
    let mut out = Vec::new();
    let mut emit = |row: Vec<f64>, rhs: f64| -> Result<(), ()> {
        match polytope::normalize(&row[..n], rhs, CUT_TOL) {
            Row::Half(r, b) => out.push((r, b)),
            Row::Always => {}
            Row::Never => return Err(()),
        }
        Ok(())
    };
    let (mut pos, mut neg) = (Vec::new(), Vec::new());
    for (r, b, f) in &rows {
        if r[n] > polytope::ZERO_ROW {
            pos.push((r, *b, *f));
        } else if r[n] < -polytope::ZERO_ROW {
            neg.push((r, *b, *f));
        } else if *f {
            emit(r.clone(), *b)?;
        }
    }
    // Max over the region of each row's state part, per unit of command
    // (+inf where no fresh pair needs it).
    let zmax = |list: &[(&Vec<f64>, f64, bool)], other_fresh: bool| -> Vec<f64> {
        list.par_iter()
            .map(|(r, _, f)| {
                if !(*f || other_fresh) {
                    return f64::INFINITY;
                }
                let c = r[n].abs();
                match region.maximize(&r[..n]) {
                    Solution::Optimal { value, .. } => value / c,
                    Solution::Infeasible => f64::NEG_INFINITY,
                    _ => f64::INFINITY,
                }
            })
            .collect()
    };
    let any_fresh = |list: &[(&Vec<f64>, f64, bool)]| list.iter().any(|(_, _, f)| *f);
    let n_fresh = |list: &[(&Vec<f64>, f64, bool)]| list.iter().filter(|(_, _, f)| *f).count();
    let pairs = n_fresh(&pos) * neg.len() + (pos.len() - n_fresh(&pos)) * n_fresh(&neg);
    // Worth it only when the pairs outnumber the rows (early iterations).
    let (pos_max, neg_max) = if pairs > 2 * (pos.len() + neg.len()) {
        (zmax(&pos, any_fresh(&neg)), zmax(&neg, any_fresh(&pos)))
    } else {
        (
            vec![f64::INFINITY; pos.len()],
            vec![f64::INFINITY; neg.len()],
        )
    };
    for (i, (p, bp, fp)) in pos.iter().enumerate() {
        for (j, (q, bq, fq)) in neg.iter().enumerate() {
            if !(*fp || *fq) {
                continue;
            }
            let (cp, cq) = (p[n], -q[n]);
            if pos_max[i] + neg_max[j] <= bp / cp + bq / cq + CUT_TOL {
                continue;
            }
            let row: Vec<f64> = p
                .iter()
                .zip(q.iter())
                .map(|(x, y)| x / cp + y / cq)
                .collect();
            emit(row, bp / cp + bq / cq)?;
        }
    }
    Ok(out)
}

/// A candidate parallel to an existing row with a looser bound cuts nothing.
fn implied_by_parallel(p: &Polytope, row: &[f64], rhs: f64) -> bool {
    p.rows
        .iter()
        .zip(&p.rhs)
        .any(|(r, b)| *b <= rhs + CUT_TOL && r.iter().zip(row).all(|(x, y)| (x - y).abs() <= 1e-12))
}

/// Redundancy removal that keeps the birth tags aligned with the rows.
pub(crate) fn remove_redundant(w: &mut Working) {
    let keep = w.poly.irredundant(CUT_TOL);
    w.poly.retain(&keep);
    let mut it = keep.iter();
    w.born.retain(|_| *it.next().unwrap());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratchet_fires_on_growing_additions_only() {
        // The case-study pattern: falling counts never fire.
        let converging = [6, 3, 3, 3, 3, 3, 3, 3, 3, 2, 2, 2, 1, 1, 1, 1, 1, 1, 1, 1];
        for n in 1..=converging.len() {
            assert_eq!(ratchet(&converging[..n]), None);
        }
        // vhc1 with delay_steps = 3 (measured): fires at the 11th iteration.
        let growing = [10, 8, 6, 5, 6, 5, 7, 8, 9, 11, 12, 13, 14, 15];
        let first = (1..=growing.len()).find(|&n| ratchet(&growing[..n]).is_some());
        assert_eq!(first, Some(11));
        // Growth that stops: the old growth leaves the window.
        let mut settles = growing.to_vec();
        settles.extend([15; 8]);
        assert_eq!(ratchet(&settles), None);
    }
}
