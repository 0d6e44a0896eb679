//! The certificate of a safe set: an independent re-check from the file
//! alone, whatever computed it (DESIGN.md section 3).
//!
//! `S` is the union of its pieces `P_1, ..., P_m` (one piece: a polytope).
//! Every piece is non-empty and inside the ODD, and on every band of lead
//! speeds ([`Model::bands`]) every state of `P_i ∩ ODD ∩ band` has a command
//! in `[a_min, a_max]` that keeps `z+` inside *some* piece shrunk by
//! [`CERT_MARGIN`] for every admissible disturbance (or takes it to a benign
//! exit). For a target piece `P_j` those states form the polytope
//! `Q_j = Pre_band(P_j ⊖ margin)`, whose rows are *every* Fourier-Motzkin
//! combination of the lifted rows of `P_j ⊖ margin` ([`Admissible`]: "some
//! command keeps `z+` that far inside every facet"). First `P_i`'s own
//! `Q_i` is tried: every row an LP whose optimum over the region is
//! bounded rigorously from its dual ([`lp::upper_bound`]) and must show a
//! slack >= 0, no tolerance. A region that `Q_i` alone does not hold must lie
//! in `Q_1 ∪ ... ∪ Q_m`, proved by [`union::covers`] (rigorous too). The
//! lead-speed bounds are neither shrunk nor checked at `z+` where the
//! speed-limited lead keeps `v_T+` within them by definition
//! ([`lead_keeps`]). No certificate, no file.

use crate::config::model::{Model, VT};
use crate::config::vhc::Vhc;
use crate::geometry::admissible::{Admissible, BandRows};
use crate::geometry::lp::{self, Solution};
use crate::geometry::polytope::{self, Polytope};
use crate::geometry::union::{self, Cover, HRep};
use crate::safeset::error::RcisError;
use crate::safeset::{self, reacquisition, Certificate, Piece, SafeSet};
use rayon::prelude::*;

/// Robustness the certificate proves (scaled units): from every state of
/// `S` some command keeps `z+` at least this far inside every facet of a
/// piece of `S` that is not a lead-speed bound, for every admissible
/// disturbance. No tolerance is granted: every check passes with a rigorous
/// slack >= 0.
pub const CERT_MARGIN: f64 = 1e-6;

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
    verify_cached_json(&set.to_json(), vhc, dir, || verify(set, vhc).map(drop))
}

/// [`verify_cached`] of a union (one piece or several: [`verify_pieces`]).
pub fn verify_union_cached(
    union: &crate::safeset::union::SafeUnion,
    vhc: &Vhc,
    dir: &std::path::Path,
) -> Result<(), RcisError> {
    verify_cached_json(&union.to_json(), vhc, dir, || {
        match union.pieces.as_slice() {
            [_] => verify(&union.set, vhc).map(drop),
            pieces => verify_pieces(pieces, &union.set, vhc).map(drop),
        }
    })
}

/// Run `verify` unless a marker under `dir` says this file (`json`) was
/// verified for these VHC inputs by this version.
fn verify_cached_json(
    json: &str,
    vhc: &Vhc,
    dir: &std::path::Path,
    verify: impl FnOnce() -> Result<(), RcisError>,
) -> Result<(), RcisError> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(b"portcheck.certified/1\0");
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update(b"\0");
    h.update(vhc.source_hash().as_bytes());
    h.update(b"\0");
    h.update(json.as_bytes());
    let key: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let marker = dir.join(format!("{key}.ok"));
    if std::fs::read_to_string(&marker).is_ok_and(|t| t.trim() == key) {
        return Ok(());
    }
    verify()?;
    let _ = std::fs::create_dir_all(dir).and_then(|_| std::fs::write(&marker, format!("{key}\n")));
    Ok(())
}

/// The independent certificate check of a one-polytope safe set.
pub fn verify(set: &SafeSet, vhc: &Vhc) -> Result<Certificate, RcisError> {
    let piece = Piece {
        a: set.a.clone(),
        b: set.b.clone(),
    };
    verify_pieces(std::slice::from_ref(&piece), set, vhc)
}

/// The certificate of the union of `pieces`; `meta` gives the file's state,
/// semantics and lead model (its own `a`, `b` are not read).
pub fn verify_pieces(
    pieces: &[Piece],
    meta: &SafeSet,
    vhc: &Vhc,
) -> Result<Certificate, RcisError> {
    let fail = |reason: String| RcisError::Certificate {
        vhc: vhc.name.clone(),
        class: vhc.class.to_string(),
        reason,
    };
    if meta.state != vhc.state_names() {
        return Err(fail(format!(
            "state [{}] does not match the VHC's [{}]",
            meta.state.join(", "),
            vhc.state_names().join(", ")
        )));
    }
    if meta.semantics != reacquisition::semantics_of_union(pieces, vhc) {
        return Err(fail(format!(
            "the set is of the {} profile (exits and re-acquisition as in its file), the VHC's ODD declares \
             the {} profile (re-acquisition recomputed from the set's rows); recompute it with `cargo portcheck rcis`",
            meta.semantics.profile(),
            vhc.profile
        )));
    }
    if meta.lead_model != vhc.lead_model {
        return Err(fail(format!(
            "lead model {} does not match the VHC's {}",
            meta.lead_model.as_str(),
            vhc.lead_model.as_str()
        )));
    }
    let frame = Frame::new(vhc);
    let union = pieces.len() > 1;
    let name = |i: usize| {
        if union {
            format!("piece {i}: ")
        } else {
            String::new()
        }
    };

    // 1. Every piece is non-empty and inside the ODD.
    let mut worst = f64::INFINITY;
    for (i, p) in pieces.iter().enumerate() {
        worst = worst.min(
            frame
                .inside_odd(p)
                .map_err(|e| fail(format!("{}{e}", name(i))))?,
        );
    }

    // 2. On every band, every state of every piece has a command into the union.
    let shrunk: Vec<Admissible> = pieces
        .iter()
        .map(|p| {
            Admissible::new(
                &frame.model,
                &p.a,
                &frame.model.shrunk_rhs(&p.a, &p.b, CERT_MARGIN),
            )
        })
        .collect();
    let (mut checks, mut by_union) = (0usize, 0usize);
    for bi in 0..shrunk[0].bands.len() {
        for (i, p) in pieces.iter().enumerate() {
            let band = &shrunk[i].bands[bi];
            let region = frame.band_region(p, band);
            let (conds, prefiltered) = frame.conditions(&region, band, p, true);
            checks += conds.len() + prefiltered;
            let results: Vec<Result<f64, String>> = conds
                .par_iter()
                .map(|(r, b)| frame.check(r, *b, &region.rows, &region.rhs, &frame.lo, &frame.hi))
                .collect();
            let mut own = Ok(());
            for (res, (r, b)) in results.into_iter().zip(&conds) {
                let slack = res.map_err(|e| fail(format!("{}band {bi}: {e}", name(i))))?;
                if slack < 0.0 {
                    own = Err((r, *b, slack));
                    break;
                }
                worst = worst.min(slack);
            }
            let Err((r, b, slack)) = own else { continue };
            let not_invariant = || {
                fail(format!(
                    "{}on lead-speed band {bi} ([{:.3}, {:.3}] m/s) some state of S has no admissible command: \
                     condition {} fails by {:.3e} (scaled); the set is not invariant",
                    name(i),
                    band.band.v_t_lo,
                    band.band.v_t_hi,
                    portcheck_results::render::inequality(r, b),
                    -slack
                ))
            };
            if !union {
                return Err(not_invariant());
            }
            // The piece alone does not hold the region: the union must.
            let mut targets = vec![HRep::new(
                conds.iter().map(|c| c.0.clone()).collect(),
                conds.iter().map(|c| c.1).collect(),
            )];
            for (j, q) in pieces.iter().enumerate().filter(|(j, _)| *j != i) {
                let (c, _) = frame.conditions(&region, &shrunk[j].bands[bi], q, false);
                targets.push(HRep::new(
                    c.iter().map(|c| c.0.clone()).collect(),
                    c.iter().map(|c| c.1).collect(),
                ));
            }
            match union::covers(&region, &targets, &frame.lo, &frame.hi) {
                Cover::Covered => by_union += 1,
                Cover::Uncovered { point } => {
                    return Err(fail(format!(
                        "piece {i} on lead-speed band {bi} ([{:.3}, {:.3}] m/s): the state z = ({}) has no admissible \
                         command keeping z+ inside one piece of S shrunk by the margin; the set is not invariant",
                        band.band.v_t_lo,
                        band.band.v_t_hi,
                        point.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ")
                    )))
                }
                Cover::Undecided(why) => {
                    return Err(fail(format!(
                        "piece {i} on lead-speed band {bi}: whether the union covers it was not decided ({why}); \
                         the set is not certified"
                    )))
                }
            }
        }
    }
    let bands = shrunk[0].bands.len();
    let lead = vhc.lead_model.as_str();
    let method = if union {
        format!(
            "each of {} pieces ⊆ ODD and, on each of {bands} lead-speed bands ({lead}), every state of each piece has a \
             command keeping z+ in some piece shrunk by margin (scaled units; lead-speed bounds kept by the lead model): \
             {checks} Fourier-Motzkin conditions of the piece itself, and for {by_union} (piece, band) regions a \
             polytope-in-union proof by recursive set difference; LP optima bounded rigorously from dual solutions; \
             no tolerance",
            pieces.len()
        )
    } else {
        format!(
            "S ⊆ ODD and, on each of {bands} lead-speed bands ({lead}), all {checks} Fourier-Motzkin conditions for a \
             command keeping z+ in S shrunk by margin (scaled units; lead-speed bounds kept by the lead model) hold on \
             S ∩ ODD ∩ band; LP optima bounded rigorously from dual solutions; no tolerance"
        )
    };
    Ok(Certificate {
        checked: true,
        margin: CERT_MARGIN,
        worst_slack: worst,
        method,
        set_hash: safeset::pieces_hash(pieces),
    })
}

/// What every check of one VHC shares: its model, scale and boxes.
struct Frame<'a> {
    vhc: &'a Vhc,
    model: Model,
    s: Vec<f64>,
    s_a: f64,
    odd_rows: Vec<Vec<f64>>,
    odd_rhs: Vec<f64>,
    /// The ODD's box.
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// A box twice the ODD's size, for the containment argument.
    big_lo: Vec<f64>,
    big_hi: Vec<f64>,
}

impl<'a> Frame<'a> {
    fn new(vhc: &'a Vhc) -> Frame<'a> {
        let model = Model::new(vhc);
        let s = model.scale();
        let (odd_rows, odd_rhs) = model.odd();
        let mut lo = vec![vhc.v_min, vhc.v_t_min, vhc.h_min];
        let mut hi = vec![vhc.v_max, vhc.v_t_max, vhc.h_max];
        lo.extend(std::iter::repeat_n(vhc.a_min, vhc.k));
        hi.extend(std::iter::repeat_n(vhc.a_max, vhc.k));
        let (big_lo, big_hi) = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| {
                let w = h - l;
                (l - w - 1.0, h + w + 1.0)
            })
            .unzip();
        Frame {
            vhc,
            model,
            s,
            s_a: vhc.a_min.abs().max(vhc.a_max.abs()),
            odd_rows,
            odd_rhs,
            lo,
            hi,
            big_lo,
            big_hi,
        }
    }

    fn scaled_norm(&self, row: &[f64]) -> f64 {
        crate::config::model::scaled_norm(row, &self.s)
    }

    /// Rigorous max of `row` over `rows`, compared with `rhs` relative to
    /// the row's scaled length: the slack (>= 0 passes).
    fn check(
        &self,
        row: &[f64],
        rhs: f64,
        rows: &[Vec<f64>],
        rhs_v: &[f64],
        blo: &[f64],
        bhi: &[f64],
    ) -> Result<f64, String> {
        let norm = self.scaled_norm(row);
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
    }

    /// The piece is not empty and lies in the ODD (via `P ∩ BigBox ⊆ ODD`
    /// and convexity); the smallest slack.
    fn inside_odd(&self, p: &Piece) -> Result<f64, String> {
        let big = Polytope::from_box(&self.big_lo, &self.big_hi);
        let mut sb = big.clone();
        sb.rows.extend(p.a.iter().cloned());
        sb.rhs.extend(p.b.iter().copied());
        let mut sp = Polytope::empty_rep();
        for (r, b) in p.a.iter().zip(&p.b) {
            sp.push(
                &self
                    .s
                    .iter()
                    .zip(r)
                    .map(|(si, x)| x * si)
                    .collect::<Vec<_>>(),
                *b,
                0.0,
            );
        }
        match sp.chebyshev() {
            Some((_, radius)) if radius > 1e-9 => {}
            _ => return Err("the set is empty or has no interior".into()),
        }
        let mut worst = f64::INFINITY;
        for (r, b) in self.odd_rows.iter().zip(&self.odd_rhs) {
            // A row of the piece identical to the ODD row, no looser: exact.
            if let Some(bs) =
                p.a.iter()
                    .zip(&p.b)
                    .filter(|(a, _)| *a == r)
                    .map(|(_, bs)| *bs)
                    .reduce(f64::min)
            {
                if bs <= *b {
                    continue;
                }
            }
            let slack = self
                .check(r, *b, &sb.rows, &sb.rhs, &self.big_lo, &self.big_hi)
                .map_err(|e| format!("S ⊆ ODD: {e}"))?;
            worst = worst.min(slack);
            if slack < 0.0 {
                return Err(format!(
                    "S leaves the ODD ({}) by {:.3e} (scaled)",
                    portcheck_results::render::inequality(r, *b),
                    -slack
                ));
            }
        }
        Ok(worst)
    }

    /// `P ∩ ODD ∩ band`.
    fn band_region(&self, p: &Piece, band: &BandRows) -> HRep {
        let n = self.model.n;
        let mut rows = p.a.clone();
        let mut rhs = p.b.clone();
        rows.extend(self.odd_rows.iter().cloned());
        rhs.extend(self.odd_rhs.iter().copied());
        let mut e = vec![0.0; n];
        e[VT] = 1.0;
        rows.push(e.clone());
        rhs.push(band.band.v_t_hi);
        e[VT] = -1.0;
        rows.push(e);
        rhs.push(-band.band.v_t_lo);
        HRep::new(rows, rhs)
    }

    /// The rows `(z part, rhs)` of `Pre_band(target ⊖ margin)` that the
    /// region does not satisfy already: the state-only lifted rows and each
    /// (upper, lower) pair of command bounds including the actuator limits.
    /// A pair whose two bounds' maxima over the region (one rigorous LP per
    /// row, not per pair) already show that it holds is left out, with its
    /// count: on the region, and on every part of it, the rows returned
    /// describe `Pre_band(target ⊖ margin)` exactly. `same`: the region
    /// lies in the target, so a lead-speed row the lead only moves away from
    /// holds at `z+` ([`lead_keeps`]).
    fn conditions(
        &self,
        region: &HRep,
        band: &BandRows,
        target: &Piece,
        same: bool,
    ) -> (Vec<(Vec<f64>, f64)>, usize) {
        let (n, vhc) = (self.model.n, self.vhc);
        let mut conds: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut ups: Vec<(Vec<f64>, f64)> = vec![(vec![0.0; n], vhc.a_max)];
        let mut downs: Vec<(Vec<f64>, f64)> = vec![(vec![0.0; n], -vhc.a_min)];
        for l in &band.rows {
            if lead_keeps(&target.a[l.row], target.b[l.row], vhc, same) {
                continue;
            }
            let c = l.cmd * self.s_a;
            if c.abs() <= polytope::ZERO_ROW * self.scaled_norm(&l.z).max(1.0) {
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
        let (rows, rhs, lo, hi) = (&region.rows, &region.rhs, &self.lo, &self.hi);
        let row_max = |r: &Vec<f64>| -> f64 {
            if r.iter().all(|x| *x == 0.0) {
                return 0.0;
            }
            match lp::maximize_dense(r, rows, rhs) {
                Solution::Optimal { dual, .. } => lp::upper_bound(r, rows, rhs, &dual, lo, hi),
                Solution::Infeasible if lp::certify_empty(rows, rhs, lo, hi) => f64::NEG_INFINITY,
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
        (conds, prefiltered)
    }
}

/// A row `c v_T <= b` (lead speed only) that holds at the next state
/// whatever the command, exactly, so it needs no LP: it is no tighter than
/// the ODD's lead bounds, which the speed-limited lead never leaves (unit
/// coefficients only, so the comparison is exact), or, when the state
/// lies in the row's own piece (`same`), the lead's speed can only move away
/// from it (`c a_T <= 0` for every admissible `a_T`, so `c v_T+ <= c v_T <= b`).
fn lead_keeps(row: &[f64], b: f64, vhc: &Vhc, same: bool) -> bool {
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
    (same && moves_away) || speed_limited
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safeset::{Semantics, Stats};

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
