//! Re-acquisition at the sensor's edge (DESIGN.md section 2): how fast the
//! ego may be when a lead appears at `h_max` and still find itself in `S`,
//! and with it the [`Semantics`] a computed set carries.

use crate::config::model::{H, V, VT};
use crate::config::vhc::{Profile, Vhc};
use crate::safeset::{Piece, Reacquisition, Semantics};

/// The semantics of a set with rows `a z <= b` computed for `vhc`: the
/// paper profile's, or the physical one with its exits and re-acquisition.
pub fn semantics(a: &[Vec<f64>], b: &[f64], vhc: &Vhc) -> Semantics {
    match vhc.profile {
        Profile::Paper => Semantics::Paper,
        Profile::Physical => Semantics::Physical {
            sensor_range: vhc.sensor_range,
            reacquisition: reacquisition(a, b, vhc),
        },
    }
}

/// [`semantics`] of the union of `pieces`: a lead appearing at the sensor's
/// edge is caught up to the largest speed `V` such that the pieces catching
/// it up to `V`, each over the lead speeds its own rows on `v_T` allow,
/// together hold every lead speed of the ODD (each segment of states at one
/// lead speed then lies whole in one piece; lead-speed slabs overlap, so
/// their closed ranges chain).
pub fn semantics_of_union(pieces: &[Piece], vhc: &Vhc) -> Semantics {
    match vhc.profile {
        Profile::Paper if pieces.len() == 1 => semantics(&pieces[0].a, &pieces[0].b, vhc),
        Profile::Paper => Semantics::Paper,
        Profile::Physical => Semantics::Physical {
            sensor_range: vhc.sensor_range,
            reacquisition: union_reacquisition(pieces, vhc),
        },
    }
}

fn union_reacquisition(pieces: &[Piece], vhc: &Vhc) -> Reacquisition {
    // (lowest lead speed, highest, speed caught up to) of each piece that catches one.
    let mut caught: Vec<(f64, f64, f64)> = pieces
        .iter()
        .filter_map(|p| {
            let (lo, hi) = lead_range(&p.a, &p.b, vhc);
            match reacquisition_over(&p.a, &p.b, vhc, lo, hi) {
                Reacquisition::UpTo(v) if lo <= hi => Some((lo, hi, v)),
                _ => None,
            }
        })
        .collect();
    caught.sort_by(|x, y| y.2.total_cmp(&x.2));
    (0..caught.len())
        .find(|&i| covers(&caught[..=i], vhc.v_t_min, vhc.v_t_max))
        .map_or(Reacquisition::Never, |i| Reacquisition::UpTo(caught[i].2))
}

/// The lead speeds `[lo, hi]` that rows on `v_T` alone allow, within the ODD's.
fn lead_range(a: &[Vec<f64>], b: &[f64], vhc: &Vhc) -> (f64, f64) {
    let (mut lo, mut hi) = (vhc.v_t_min, vhc.v_t_max);
    for (row, rhs) in a.iter().zip(b) {
        if row.iter().enumerate().all(|(i, x)| i == VT || *x == 0.0) && row[VT] != 0.0 {
            let bound = rhs / row[VT];
            if row[VT] > 0.0 {
                hi = hi.min(bound);
            } else {
                lo = lo.max(bound);
            }
        }
    }
    (lo, hi)
}

/// Whether the closed intervals `(lo, hi, _)` together hold `[from, to]`.
fn covers(intervals: &[(f64, f64, f64)], from: f64, to: f64) -> bool {
    let mut sorted: Vec<(f64, f64)> = intervals.iter().map(|&(l, h, _)| (l, h)).collect();
    sorted.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut reach = from;
    for (l, h) in sorted {
        if l > reach {
            return false;
        }
        reach = reach.max(h);
    }
    reach >= to
}

/// How far a lead appearing at the sensor's edge finds the ego in `S`
/// (DESIGN.md section 2): the largest `V` such that every state
/// `(v, v_T, h_max, a_1..a_k)` with `v` in `[0, V]`, `v_T` in its range and
/// every buffered command `S` allows satisfies every row. Per row,
/// the other coordinates at their worst corner leave `c`; a row needs
/// `c >= 0` at `v = 0`, and bounds `V <= c / r_v` where `r_v > 0`. Rounded
/// down to 1 mm/s and capped at `v_max`. A buffered command ranges over
/// what `S`'s rows on that command alone allow: the actuator limits, moved
/// inward by the certificate margin where the delay chain requires it.
pub fn reacquisition(a: &[Vec<f64>], b: &[f64], vhc: &Vhc) -> Reacquisition {
    reacquisition_over(a, b, vhc, vhc.v_t_min, vhc.v_t_max)
}

/// [`reacquisition`] for the lead speeds `[v_t_lo, v_t_hi]` only.
fn reacquisition_over(
    a: &[Vec<f64>],
    b: &[f64],
    vhc: &Vhc,
    v_t_lo: f64,
    v_t_hi: f64,
) -> Reacquisition {
    let (mut lo, mut hi): (Vec<f64>, Vec<f64>) = (
        [v_t_lo]
            .into_iter()
            .chain(std::iter::repeat_n(vhc.a_min, vhc.k))
            .collect(),
        [v_t_hi]
            .into_iter()
            .chain(std::iter::repeat_n(vhc.a_max, vhc.k))
            .collect(),
    );
    let alone = |row: &[f64]| {
        (3..row.len())
            .find(|&j| row[j] != 0.0 && row.iter().enumerate().all(|(i, x)| i == j || *x == 0.0))
    };
    for (row, rhs) in a.iter().zip(b) {
        if let Some(j) = alone(row) {
            let bound = rhs / row[j];
            if row[j] > 0.0 {
                hi[j - 2] = hi[j - 2].min(bound);
            } else {
                lo[j - 2] = lo[j - 2].max(bound);
            }
        }
    }
    let mut v_top = vhc.v_max;
    for (row, rhs) in a.iter().zip(b) {
        if alone(row).is_some() {
            continue;
        }
        // coordinates v_T, a_1..a_k against their box; h at h_max
        let others: f64 = [row[VT]]
            .iter()
            .chain(&row[3..])
            .zip(lo.iter().zip(&hi))
            .map(|(r, (l, h))| (r * l).max(r * h))
            .sum();
        let c = rhs - row[H] * vhc.h_max - others;
        if c < 0.0 {
            return Reacquisition::Never;
        }
        let r_v = row[V];
        if r_v > 0.0 {
            v_top = v_top.min(c / r_v);
        }
    }
    Reacquisition::UpTo((v_top * 1000.0).floor() / 1000.0)
}
