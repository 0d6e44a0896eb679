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
//! [`verify`] re-checks a set from its file alone, independent of how it was
//! computed: on every band, *every* Fourier-Motzkin combination of the
//! lifted rows of the target `S ⊖ CERT_MARGIN` (the exact condition "some
//! command in `[a_min, a_max]` keeps `z+` that far inside every facet")
//! holds on `S ∩ ODD ∩ band`, and `S ⊆ ODD`. Each check is an LP whose
//! optimum is bounded rigorously from its dual ([`lp::upper_bound`]) and must
//! show a slack >= 0: no tolerance. The lead-speed bounds are neither shrunk
//! nor checked at `z+`: the speed-limited lead keeps `v_T+` within them by
//! definition ([`lead_keeps`]). The iteration targets `S ⊖ ITER_MARGIN`, twice
//! the certified margin, so that its own LP tolerance leaves slack. No
//! certificate, no file.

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

/// Robustness the certificate proves (scaled units): from every state of
/// `S` some command keeps `z+` at least this far inside every facet of `S`
/// that is not a lead-speed bound, for every admissible disturbance. No
/// tolerance is granted: every check passes with a rigorous slack >= 0.
pub const CERT_MARGIN: f64 = 1e-6;

/// The iteration aims at twice the certified robustness, so that its own LP
/// tolerance ([`CUT_TOL`]) and the rounding of the stored rows leave the
/// certificate about `CERT_MARGIN` of slack (Rungger and Tabuada: iterate on
/// a shrunk target).
const ITER_MARGIN: f64 = 2.0 * CERT_MARGIN;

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

#[derive(Debug, thiserror::Error)]
pub enum RcisError {
    #[error(
        "the safe set of ({vhc}, {class}) is empty: {cause}. No command in [a_min, a_max] keeps any state of the ODD \
         inside it against the worst lead braking and disturbance; widen the ODD (h_max, v bounds), reduce the delay \
         or the disturbance bounds, or allow stronger braking (a_min)"
    )]
    Empty {
        vhc: String,
        class: String,
        cause: String,
    },
    #[error(
        "the iteration for ({vhc}, {class}) did not converge in {iterations} iterations ({rows} inequalities): the set \
         is not invariant and was not written; raise --max-iterations"
    )]
    NotConverged {
        vhc: String,
        class: String,
        iterations: usize,
        rows: usize,
    },
    #[error(
        "the iteration for ({vhc}, {class}) cannot converge: the rows it adds grew from one iteration to the next \
         {grew} times in the last {window} iterations (to {added} rows added at iteration {iteration}, {rows} \
         inequalities), where a converging iteration adds fewer rows each time; stopped, no file written. Each cycle \
         of look-ahead demands a larger gap than the last (the closed loop cannot catch up with the worst lead): in \
         the VHC file reduce `delay_steps` or the disturbance (`w_min_mps2`/`w_max_mps2`) or allow stronger braking \
         (`a_min_mps2`); in the ODD file raise the lead's lowest speed (`v_T_min_kmh`) or `safe_set_t_rel_s`"
    )]
    Ratchet {
        vhc: String,
        class: String,
        iteration: usize,
        added: usize,
        rows: usize,
        grew: usize,
        window: usize,
    },
    #[error("certificate failed for ({vhc}, {class}): {reason}")]
    Certificate {
        vhc: String,
        class: String,
        reason: String,
    },
    #[error("LP failure during {stage}: {detail}")]
    Lp { stage: String, detail: String },
}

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

fn trace() -> bool {
    std::env::var_os("PORTCHECK_RCIS_TRACE").is_some()
}

/// The working set in scaled coordinates, each row tagged with the iteration
/// that introduced it.
struct Working {
    poly: Polytope,
    born: Vec<usize>,
}

struct Scaling {
    s: Vec<f64>,
    s_a: f64,
}

impl Scaling {
    fn to_scaled(&self, row_z: &[f64]) -> Vec<f64> {
        row_z.iter().zip(&self.s).map(|(r, s)| r * s).collect()
    }
    fn to_state(&self, row_y: &[f64]) -> Vec<f64> {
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
    let mut work = Working {
        poly: Polytope::empty_rep(),
        born: Vec::new(),
    };
    for (r, b) in odd_rows.iter().zip(&odd_rhs) {
        work.poly.push(&sc.to_scaled(r), *b, 0.0);
        work.born.push(0);
    }
    if let Some(t) = vhc.t_rel {
        // Shape row h - h_min >= t_rel (v - v_T): see the module docs.
        let mut row = vec![0.0; n];
        row[crate::config::model::V] = t;
        row[VT] = -t;
        row[crate::config::model::H] = -1.0;
        work.poly.push(&sc.to_scaled(&row), -vhc.h_min, 0.0);
        work.born.push(0);
    }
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
            return Err(RcisError::NotConverged {
                vhc: vhc.name.clone(),
                class: vhc.class.to_string(),
                iterations: opts.max_iterations,
                rows: work.poly.len(),
            });
        }
        // The physical profile tells its exits and standstill rows by exact
        // comparison with the ODD's (`Model::role`), so those get their exact
        // form; the paper profile's rows stay as scaled.
        let (rows_z, rhs_z) = match vhc.profile {
            Profile::Paper => (
                work.poly.rows.iter().map(|r| sc.to_state(r)).collect(),
                work.poly.rhs.clone(),
            ),
            Profile::Physical => exact_odd_rows(&work.poly, &sc, &odd_rows, &odd_rhs),
        };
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
            let mut band_poly = Polytope::empty_rep();
            let mut e = vec![0.0; n];
            e[VT] = 1.0;
            band_poly.push(&e, band.band.v_t_hi / sc.s[VT], 0.0);
            e[VT] = -1.0;
            band_poly.push(&e, -band.band.v_t_lo / sc.s[VT], 0.0);
            let cands = candidates(&band.rows, &fresh, &sc, vhc, &r.poly.intersect(&band_poly))
                .map_err(|_| {
                    empty(format!(
                    "no command works anywhere on lead-speed band {b} at iteration {iterations}"
                ))
                })?;
            n_cands += cands.len();
            for (row, rhs) in cands {
                if implied_by_parallel(&r.poly, &row, rhs) {
                    continue;
                }
                n_lps += 1;
                let region = r.poly.intersect(&band_poly);
                let cut = match region.maximize(&row) {
                    Solution::Optimal { value, .. } => value > rhs + CUT_TOL,
                    Solution::Infeasible => false,
                    Solution::Unbounded => true,
                    Solution::Failed(detail) => {
                        return Err(RcisError::Lp {
                            stage: format!("iteration {iterations}"),
                            detail,
                        })
                    }
                };
                if cut {
                    r.poly.rows.push(row);
                    r.poly.rhs.push(rhs);
                    r.born.push(iterations);
                    added += 1;
                }
            }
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
    let mut set = SafeSet {
        schema: safeset::SCHEMA.to_string(),
        vhc: vhc.name.clone(),
        class: vhc.class,
        lead_model: vhc.lead_model,
        state: vhc.state_names(),
        a: rows_z,
        b: rhs,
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
            inequalities: work.poly.len(),
        },
        semantics: Semantics::Paper,
    };
    set.semantics = reacquisition::semantics(&set.a, &set.b, vhc);
    set.schema = SafeSet::schema_of(&set.semantics).to_string();
    set.certificate = verify(&set, vhc)?;
    set.stats.seconds = (start.elapsed().as_secs_f64() * 1000.0).round() / 1000.0;
    Ok(set)
}

/// A row `c v_T <= b` (lead speed only) that holds at the next state
/// whatever the command, exactly, so it needs no LP: either the lead's speed
/// can only move away from it (`c a_T <= 0` for every admissible `a_T`, so
/// `c v_T+ <= c v_T <= b` on `S`), or it is no tighter than the ODD's lead
/// bounds, which the speed-limited lead never leaves. Unit coefficients only
/// for the latter, so the comparison is exact.
fn lead_keeps(row: &[f64], b: f64, vhc: &Vhc) -> bool {
    if row.iter().enumerate().any(|(i, x)| i != VT && *x != 0.0) {
        return false;
    }
    let c = row[VT];
    let moves_away = (c > 0.0 && vhc.a_t_max <= 0.0) || (c < 0.0 && vhc.a_t_min >= 0.0);
    let speed_limited = vhc.lead_model == crate::config::vhc::LeadModel::SpeedLimited
        && match c {
            1.0 => vhc.v_t_max <= b,
            -1.0 => -vhc.v_t_min <= b,
            _ => false,
        };
    moves_away || speed_limited
}

/// The rows of `S` in state coordinates, with every row that is an ODD row
/// (up to the rounding of scaling and normalising) replaced by that ODD row
/// exactly, so that the certificate sees `S ⊆ ODD` for it without an LP
/// ([`verify`]: an identical row needs no tolerance; an LP bound on a row that
/// `S` touches cannot show a slack of exactly zero).
fn exact_odd_rows(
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
fn remove_redundant(w: &mut Working) {
    let keep = w.poly.irredundant(CUT_TOL);
    w.poly.retain(&keep);
    let mut it = keep.iter();
    w.born.retain(|_| *it.next().unwrap());
}

/// [`verify`] before a set is checked against, run once per set content:
/// a file whose inequalities were edited and its `set_hash` recomputed
/// passes [`SafeSet::load`], so only the certificate itself shows whether it
/// is invariant. On the case-study sets it takes 1-40 s (vhc2 car, 372 rows),
/// so a pass is remembered in `dir` (under `target/`) as a file named by a
/// hash of the whole set, the VHC's `source_hash` and portcheck's version,
/// holding that same key. A missing, unreadable or different marker means
/// "verify again"; a failure is never remembered. Failing to write the marker
/// (a full disk) only costs the next run the verification.
pub fn verify_cached(set: &SafeSet, vhc: &Vhc, dir: &std::path::Path) -> Result<(), RcisError> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(b"portcheck.certified/1\0");
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update(b"\0");
    h.update(vhc.source_hash().as_bytes());
    h.update(b"\0");
    h.update(set.to_json().as_bytes());
    let key: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let marker = dir.join(format!("{key}.ok"));
    if std::fs::read_to_string(&marker).is_ok_and(|t| t.trim() == key) {
        return Ok(());
    }
    verify(set, vhc)?;
    let _ = std::fs::create_dir_all(dir).and_then(|_| std::fs::write(&marker, format!("{key}\n")));
    Ok(())
}

/// The independent certificate check of a safe set against its VHC.
pub fn verify(set: &SafeSet, vhc: &Vhc) -> Result<Certificate, RcisError> {
    let fail = |reason: String| RcisError::Certificate {
        vhc: vhc.name.clone(),
        class: vhc.class.to_string(),
        reason,
    };
    if set.state != vhc.state_names() {
        return Err(fail(format!(
            "state [{}] does not match the VHC's [{}]",
            set.state.join(", "),
            vhc.state_names().join(", ")
        )));
    }
    if set.semantics != reacquisition::semantics(&set.a, &set.b, vhc) {
        return Err(fail(format!(
            "the set is of the {} profile (exits and re-acquisition as in its file), the VHC's ODD declares \
             the {} profile (re-acquisition recomputed from the set's rows); recompute it with `cargo portcheck rcis`",
            set.semantics.profile(),
            vhc.profile
        )));
    }
    if set.lead_model != vhc.lead_model {
        return Err(fail(format!(
            "lead model {} does not match the VHC's {}",
            set.lead_model.as_str(),
            vhc.lead_model.as_str()
        )));
    }
    let model = Model::new(vhc);
    let n = model.n;
    let s = model.scale();
    let s_a = vhc.a_min.abs().max(vhc.a_max.abs());
    let (odd_rows, odd_rhs) = model.odd();
    // Boxes: the ODD, and one twice its size for the containment argument.
    let mut lo = vec![vhc.v_min, vhc.v_t_min, vhc.h_min];
    let mut hi = vec![vhc.v_max, vhc.v_t_max, vhc.h_max];
    lo.extend(std::iter::repeat_n(vhc.a_min, vhc.k));
    hi.extend(std::iter::repeat_n(vhc.a_max, vhc.k));
    let (big_lo, big_hi): (Vec<f64>, Vec<f64>) = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| {
            let w = h - l;
            (l - w - 1.0, h + w + 1.0)
        })
        .unzip();
    let scaled_norm = |row: &[f64]| crate::config::model::scaled_norm(row, &s);

    // Every check: rigorous max of `row` over `rows`, compared with `rhs`
    // relative to the row's scaled length. Returns the slack (>= 0 passes).
    let check = |row: &[f64],
                 rhs: f64,
                 rows: &[Vec<f64>],
                 rhs_v: &[f64],
                 blo: &[f64],
                 bhi: &[f64]|
     -> Result<f64, String> {
        let norm = scaled_norm(row);
        if norm < polytope::ZERO_ROW {
            return Ok(rhs);
        }
        let ub = match lp::maximize_dense(row, rows, rhs_v) {
            Solution::Optimal { dual, .. } => lp::upper_bound(row, rows, rhs_v, &dual, blo, bhi),
            // The clarabel fallback's "infeasible" carries no certificate:
            // an empty region passes only with one (the box holds the region).
            Solution::Infeasible if lp::certify_empty(rows, rhs_v, blo, bhi) => {
                return Ok(f64::INFINITY)
            }
            other => {
                return Err(format!(
                    "LP {} (an empty region needs a certificate)",
                    other.describe()
                ))
            }
        };
        Ok((rhs - ub) / norm)
    };

    // 1. S is not empty and S ⊆ ODD (via S ∩ BigBox ⊆ ODD and convexity).
    let big = Polytope::from_box(&big_lo, &big_hi);
    let mut sb = big.clone();
    sb.rows.extend(set.a.iter().cloned());
    sb.rhs.extend(set.b.iter().copied());
    let mut worst = f64::INFINITY;
    let mut sp = Polytope::empty_rep();
    for (r, b) in set.a.iter().zip(&set.b) {
        sp.push(
            &s.iter().zip(r).map(|(si, x)| x * si).collect::<Vec<_>>(),
            *b,
            0.0,
        );
    }
    match sp.chebyshev() {
        Some((_, radius)) if radius > 1e-9 => {}
        _ => return Err(fail("the set is empty or has no interior".into())),
    }
    for (r, b) in odd_rows.iter().zip(&odd_rhs) {
        // A row of S identical to the ODD row, no looser: exact.
        if let Some(bs) = set
            .a
            .iter()
            .zip(&set.b)
            .filter(|(a, _)| *a == r)
            .map(|(_, bs)| *bs)
            .reduce(f64::min)
        {
            if bs <= *b {
                continue;
            }
        }
        let slack = check(r, *b, &sb.rows, &sb.rhs, &big_lo, &big_hi)
            .map_err(|e| fail(format!("S ⊆ ODD: {e}")))?;
        worst = worst.min(slack);
        if slack < 0.0 {
            return Err(fail(format!(
                "S leaves the ODD ({}) by {:.3e} (scaled)",
                portcheck_results::render::inequality(r, *b),
                -slack
            )));
        }
    }

    // 2. On every band: every FM combination of the lifted rows holds on S ∩ ODD ∩ band.
    let adm = Admissible::new(
        &model,
        &set.a,
        &model.shrunk_rhs(&set.a, &set.b, CERT_MARGIN),
    );
    let mut checks = 0usize;
    for (bi, band) in adm.bands.iter().enumerate() {
        let mut rows: Vec<Vec<f64>> = set.a.clone();
        let mut rhs: Vec<f64> = set.b.clone();
        rows.extend(odd_rows.iter().cloned());
        rhs.extend(odd_rhs.iter().copied());
        let mut e = vec![0.0; n];
        e[VT] = 1.0;
        rows.push(e.clone());
        rhs.push(band.band.v_t_hi);
        e[VT] = -1.0;
        rows.push(e);
        rhs.push(-band.band.v_t_lo);
        // (z part, rhs) of every condition: state-only rows, and each
        // (upper, lower) pair including the actuator bounds.
        let mut conds: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut ups: Vec<(Vec<f64>, f64)> = vec![(vec![0.0; n], vhc.a_max)];
        let mut downs: Vec<(Vec<f64>, f64)> = vec![(vec![0.0; n], -vhc.a_min)];
        for l in &band.rows {
            if lead_keeps(&set.a[l.row], set.b[l.row], vhc) {
                continue;
            }
            let c = l.cmd * s_a;
            if c.abs() <= polytope::ZERO_ROW * scaled_norm(&l.z).max(1.0) {
                conds.push((l.z.clone(), l.rhs));
            } else if l.cmd > 0.0 {
                // a <= (rhs - z.coef) / cmd
                ups.push((l.z.iter().map(|x| x / l.cmd).collect(), l.rhs / l.cmd));
            } else {
                // -a <= (rhs - z.coef) / (-cmd)
                let m = -l.cmd;
                downs.push((l.z.iter().map(|x| x / m).collect(), l.rhs / m));
            }
        }
        // Cheap sufficient test first: max(u.z) + max(d.z) <= bu + bd implies
        // the pair; only pairs it cannot decide get their own LP.
        let row_max = |r: &Vec<f64>| -> f64 {
            if r.iter().all(|x| *x == 0.0) {
                return 0.0;
            }
            match lp::maximize_dense(r, &rows, &rhs) {
                Solution::Optimal { dual, .. } => lp::upper_bound(r, &rows, &rhs, &dual, &lo, &hi),
                Solution::Infeasible if lp::certify_empty(&rows, &rhs, &lo, &hi) => {
                    f64::NEG_INFINITY
                }
                _ => f64::INFINITY,
            }
        };
        let up_max: Vec<f64> = ups.par_iter().map(|(u, _)| row_max(u)).collect();
        let down_max: Vec<f64> = downs.par_iter().map(|(d, _)| row_max(d)).collect();
        let mut prefiltered = 0usize;
        for (i, (u, bu)) in ups.iter().enumerate() {
            for (j, (d, bd)) in downs.iter().enumerate() {
                if up_max[i] + down_max[j] <= bu + bd {
                    prefiltered += 1;
                    continue;
                }
                conds.push((u.iter().zip(d).map(|(x, y)| x + y).collect(), bu + bd));
            }
        }
        checks += conds.len() + prefiltered;
        let results: Vec<Result<f64, String>> = conds
            .par_iter()
            .map(|(r, b)| check(r, *b, &rows, &rhs, &lo, &hi))
            .collect();
        for (res, (r, b)) in results.into_iter().zip(&conds) {
            let slack = res.map_err(|e| fail(format!("band {bi}: {e}")))?;
            worst = worst.min(slack);
            if slack < 0.0 {
                return Err(fail(format!(
                    "on lead-speed band {bi} ([{:.3}, {:.3}] m/s) some state of S has no admissible command: \
                     condition {} fails by {:.3e} (scaled); the set is not invariant",
                    band.band.v_t_lo,
                    band.band.v_t_hi,
                    portcheck_results::render::inequality(r, *b),
                    -slack
                )));
            }
        }
    }
    Ok(Certificate {
        checked: true,
        margin: CERT_MARGIN,
        worst_slack: worst,
        method: format!(
            "S ⊆ ODD and, on each of {} lead-speed bands ({}), all {checks} Fourier-Motzkin conditions for a command keeping z+ \
             in S shrunk by margin (scaled units; lead-speed bounds kept by the lead model) hold on S ∩ ODD ∩ band; \
             LP optima bounded rigorously from dual solutions; no tolerance",
            adm.bands.len(),
            vhc.lead_model.as_str()
        ),
        set_hash: safeset::set_hash(&set.a, &set.b),
    })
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

    #[test]
    fn certificate_rejects_a_set_that_is_not_invariant() {
        // The ODD itself is not invariant: at h = h_min the lead can brake.
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("vhc/vhc1.toml");
        let vhc = crate::config::vhc::load(&path).unwrap().classes
            [&crate::config::vhc::ObjectClass::Car]
            .clone();
        let model = Model::new(&vhc);
        let (a, b) = model.odd();
        let set = SafeSet {
            schema: safeset::SCHEMA.into(),
            vhc: vhc.name.clone(),
            class: vhc.class,
            lead_model: vhc.lead_model,
            state: vhc.state_names(),
            a,
            b,
            params: Default::default(),
            certificate: Certificate {
                checked: false,
                margin: 0.0,
                worst_slack: 0.0,
                method: String::new(),
                set_hash: String::new(),
            },
            source_hash: vhc.source_hash(),
            stats: Stats {
                iterations: 0,
                seconds: 0.0,
                inequalities: 0,
            },
            semantics: Semantics::Paper,
        };
        let err = verify(&set, &vhc).unwrap_err().to_string();
        assert!(
            err.contains("not invariant") || err.contains("no admissible command"),
            "{err}"
        );
    }
}
