//! Safe sets that are unions of lead-speed slabs (DESIGN.md section 3.2).
//!
//! # Why slabs
//! The largest safe set is not convex in `v_T` ([`crate::safeset::compute`]):
//! the gap a braking lead leaves is concave in its speed. One polytope must
//! credit it linearly over the whole lead-speed range; with a lead that can
//! stop (`v_Tmin = 0`) that iteration does not converge. Over a narrow range
//! of `v_T` the curvature is small, so the set is written as a union of
//! pieces `P_k = S_k ∩ slab_k`, one polytope `S_k` per slab of lead speeds.
//!
//! # Slabs
//! The range `[v_Tmin, v_Tmax]` is cut at `c_0 < ... < c_N` (equal widths);
//! slab `k` is `[c_k - d, c_{k+1} + d]` clipped to the range, so neighbours
//! overlap by `2d`, with `d` one cycle's whole change of lead speed,
//! `t_s (a_Tmax - a_Tmin)`. The lead's speed moves by at most that much in
//! one cycle, so for every state the successor's lead speeds lie inside one
//! slab: its own away from the slab's edges, the neighbour's near them.
//!
//! # Iteration
//! Each slab is split into *steps*: sub-intervals inside one band of
//! [`Model::bands`] on which the successor's lead speeds (an interval with
//! end points monotone in `v_T`) lie in one fixed slab, the *target* (the
//! slab itself where it can, else a neighbour). Starting from `P_k = ODD ∩
//! slab_k`, an iteration adds to each piece, on each of its steps, every
//! Fourier-Motzkin row of the target's predecessor `Pre_band(P_t ⊖ margin)`
//! that the piece violates on the step ([`compute::impose`], the same convex
//! inner approximation as for one polytope). Every piece is updated from the
//! pieces of the iteration before. Rows are only added, so every piece only
//! shrinks, and only rows involving a row new in the target can cut (the
//! argument of [`crate::safeset::compute`], target by target: a step's
//! target never changes). When an iteration adds nothing, every state of
//! every step of every piece has a command that keeps `z+` inside the
//! step's target shrunk by the iteration margin, for every admissible lead
//! and disturbance: the union is invariant.
//!
//! # Certificate
//! That is what [`verify_pieces`] checks from the pieces alone, with the
//! certificate's smaller margin and no tolerance: on every band each piece
//! maps into itself, or its region lies in the union of the pieces'
//! predecessors. The slab rows are lead-speed rows: never shrunk, and kept
//! exactly as written (their rows are unit rows on `v_T`), so the overlap
//! `2d` leaves the cover at every seam a slack of one cycle's speed change.
//! No certificate, no file.

use crate::config::model::{Model, VT};
use crate::config::vhc::{Profile, Vhc};
use crate::geometry::admissible::Admissible;
use crate::safeset::certificate::verify_pieces;
use crate::safeset::compute::{
    self, impose, initial, lead_slab, remove_redundant, state_rows, Iteration, RcisOptions,
    Scaling, Working, ITER_MARGIN,
};
use crate::safeset::error::RcisError;
use crate::safeset::union::SafeUnion;
use crate::safeset::{reacquisition, Piece, SafeSet};
use rayon::prelude::*;
use std::time::Instant;

/// The most slabs a set may have (each costs a polytope iteration).
pub const MAX_SLABS: usize = 64;

/// Lead speeds within this much (m/s) of a slab's edge count as inside it
/// when a step's target is chosen: the seams are computed in floating point.
/// Soundness does not rest on it (the certificate has no tolerance).
const SEAM_TOL: f64 = 1e-9;

/// A closed interval of lead speeds (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slab {
    pub lo: f64,
    pub hi: f64,
}

/// A part of a slab inside one band, with the slab its successors stay in.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    band: usize,
    lo: f64,
    hi: f64,
    target: usize,
}

/// The `count` overlapping slabs of `vhc`'s lead-speed range (module docs).
pub fn slabs(vhc: &Vhc, count: usize) -> Result<Vec<Slab>, RcisError> {
    if count == 0 || count > MAX_SLABS {
        return Err(layout(
            vhc,
            count,
            format!("the number of slabs must be 1 to {MAX_SLABS}"),
        ));
    }
    let d = vhc.t_s * (vhc.a_t_max - vhc.a_t_min);
    let width = (vhc.v_t_max - vhc.v_t_min) / count as f64;
    let cut = |k: usize| vhc.v_t_min + width * k as f64;
    Ok((0..count)
        .map(|k| Slab {
            // Clipped: with more slabs than the range has cycles of speed
            // change, `d` exceeds a slab's width.
            lo: if k == 0 {
                vhc.v_t_min
            } else {
                (cut(k) - d).max(vhc.v_t_min)
            },
            hi: if k + 1 == count {
                vhc.v_t_max
            } else {
                (cut(k + 1) + d).min(vhc.v_t_max)
            },
        })
        .collect())
}

fn layout(vhc: &Vhc, count: usize, reason: String) -> RcisError {
    RcisError::Slabs {
        vhc: vhc.name.clone(),
        class: vhc.class.to_string(),
        count,
        reason,
    }
}

/// The steps of slab `k` (module docs).
fn steps(model: &Model, slabs: &[Slab], k: usize) -> Result<Vec<Step>, String> {
    let v = &model.vhc;
    let s = slabs[k];
    let mut cuts = vec![
        s.lo,
        s.hi,
        s.lo - v.t_s * v.a_t_min,
        s.hi - v.t_s * v.a_t_max,
    ];
    let bands = model.bands();
    cuts.extend(bands.iter().flat_map(|b| [b.v_t_lo, b.v_t_hi]));
    cuts.retain(|c| *c >= s.lo && *c <= s.hi);
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut out = Vec::new();
    for w in cuts.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        if hi - lo <= SEAM_TOL {
            continue;
        }
        let mid = 0.5 * (lo + hi);
        let band = bands
            .iter()
            .position(|b| mid >= b.v_t_lo && mid <= b.v_t_hi)
            .expect("the bands cover the lead-speed range");
        let b = &bands[band];
        // v_T + t_s a_T at either end of a_T's interval is nondecreasing in v_T.
        let next_lo = lo + v.t_s * b.lo.at(lo);
        let next_hi = hi + v.t_s * b.hi.at(hi);
        let holds =
            |j: usize| slabs[j].lo <= next_lo + SEAM_TOL && next_hi <= slabs[j].hi + SEAM_TOL;
        let target = [k, k + 1, k.wrapping_sub(1)]
            .into_iter()
            .filter(|&j| j < slabs.len())
            .find(|&j| holds(j))
            .ok_or_else(|| {
                format!(
                    "from lead speeds [{lo:.3}, {hi:.3}] m/s the lead reaches [{next_lo:.3}, {next_hi:.3}] m/s in one \
                     cycle, which no slab holds whole; use fewer slabs"
                )
            })?;
        out.push(Step {
            band,
            lo,
            hi,
            target,
        });
    }
    Ok(out)
}

/// The certified union of `count` slab pieces of one (VHC, class) of the
/// physical profile (module docs), calling `progress` after every iteration.
pub fn compute(
    vhc: &Vhc,
    count: usize,
    opts: &RcisOptions,
    progress: &mut dyn FnMut(&Iteration),
) -> Result<SafeUnion, RcisError> {
    let start = Instant::now();
    if vhc.profile != Profile::Physical {
        return Err(layout(
            vhc,
            count,
            "a union of pieces is a schema-2 file, which the paper profile does not write; \
             remove `profile = \"paper\"` from the ODD file (physical profile) or drop the slabs"
                .into(),
        ));
    }
    let model = Model::new(vhc);
    let sc = Scaling {
        s: model.scale(),
        s_a: vhc.a_min.abs().max(vhc.a_max.abs()),
    };
    let n = model.n;
    let slabs = slabs(vhc, count)?;
    let steps: Vec<Vec<Step>> = (0..slabs.len())
        .map(|k| steps(&model, &slabs, k))
        .collect::<Result<_, _>>()
        .map_err(|why| layout(vhc, count, why))?;
    let empty = |cause: String| RcisError::Empty {
        vhc: vhc.name.clone(),
        class: vhc.class.to_string(),
        cause,
    };

    // The ODD's rows and every slab row, written exactly (module docs).
    let (odd_rows, odd_rhs) = model.odd();
    let (mut exact, mut exact_rhs) = (odd_rows.clone(), odd_rhs.clone());
    let mut work: Vec<Working> = Vec::new();
    for s in &slabs {
        let mut w = initial(vhc, &sc, &odd_rows, &odd_rhs);
        let mut e = vec![0.0; n];
        for (c, b, tighter) in [
            (1.0, s.hi, s.hi < vhc.v_t_max),
            (-1.0, -s.lo, s.lo > vhc.v_t_min),
        ] {
            if tighter {
                e[VT] = c;
                w.poly.push(&sc.to_scaled(&e), b, 0.0);
                w.born.push(0);
                exact.push(e.clone());
                exact_rhs.push(b);
            }
        }
        if w.poly.chebyshev().is_none() {
            return Err(empty("the ODD itself is empty".into()));
        }
        work.push(w);
    }

    let mut iterations = 0;
    loop {
        iterations += 1;
        if iterations > opts.max_iterations {
            return Err(RcisError::not_converged(
                vhc,
                opts.max_iterations,
                work.iter().map(|w| w.poly.len()).sum(),
            ));
        }
        let targets: Vec<Admissible> = work
            .iter()
            .map(|w| {
                let (rows, rhs) = state_rows(&w.poly, &sc, vhc, &exact, &exact_rhs);
                let shrunk = model.shrunk_rhs(&rows, &rhs, ITER_MARGIN);
                Admissible::new(&model, &rows, &shrunk)
            })
            .collect();
        let next: Vec<Result<(Working, usize), RcisError>> = (0..work.len())
            .into_par_iter()
            .map(|k| {
                let mut r = Working {
                    poly: work[k].poly.clone(),
                    born: work[k].born.clone(),
                };
                let mut added = 0;
                for st in &steps[k] {
                    let born = &work[st.target].born;
                    let fresh = |row: usize| born[row] + 1 == iterations;
                    let slab = lead_slab(n, &sc, st.lo, st.hi);
                    let rows = &targets[st.target].bands[st.band].rows;
                    let cut = impose(&mut r, rows, &fresh, &sc, vhc, &slab, iterations)?
                        .ok_or_else(|| {
                            empty(format!(
                                "no command works anywhere on lead speeds [{:.3}, {:.3}] m/s at iteration {iterations}",
                                st.lo, st.hi
                            ))
                        })?;
                    added += cut.added;
                }
                Ok((r, added))
            })
            .collect();
        let mut added = 0;
        let mut pieces = Vec::with_capacity(next.len());
        for res in next {
            let (r, a) = res?;
            added += a;
            pieces.push(r);
        }
        let rows: usize = pieces.iter().map(|w| w.poly.len()).sum();
        if compute::trace() {
            eprintln!(
                "rcis {} {} slabs: iteration {iterations}: {rows} rows, {added} added, {:.2}s",
                vhc.name,
                vhc.class,
                start.elapsed().as_secs_f64()
            );
        }
        progress(&Iteration {
            iteration: iterations,
            rows,
            added,
            seconds: start.elapsed().as_secs_f64(),
        });
        if added == 0 {
            break;
        }
        for (k, r) in pieces.iter_mut().enumerate() {
            remove_redundant(r);
            if r.poly.chebyshev().is_none_or(|(_, radius)| radius <= 1e-9) {
                return Err(empty(format!(
                    "its piece on lead speeds [{:.3}, {:.3}] m/s became empty at iteration {iterations}",
                    slabs[k].lo, slabs[k].hi
                )));
            }
        }
        work = pieces;
    }

    let pieces: Vec<Piece> = work
        .iter()
        .map(|w| {
            let (a, b) = compute::exact_odd_rows(&w.poly, &sc, &exact, &exact_rhs);
            Piece { a, b }
        })
        .collect();
    let rows = pieces.iter().map(|p| p.a.len()).sum();
    let mut set: SafeSet = compute::unchecked(
        vhc,
        pieces[0].a.clone(),
        pieces[0].b.clone(),
        iterations,
        rows,
    );
    set.semantics = reacquisition::semantics_of_union(&pieces, vhc);
    set.schema = SafeSet::schema_of(&set.semantics).to_string();
    set.certificate = verify_pieces(&pieces, &set, vhc)?;
    set.stats.seconds = (start.elapsed().as_secs_f64() * 1000.0).round() / 1000.0;
    Ok(SafeUnion::new(set, pieces))
}
