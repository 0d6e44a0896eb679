//! Which commands keep the next state in a polytope, whatever the lead and
//! the disturbance do.
//!
//! For a target `S = {z : G z <= g}` and a band of lead speeds (see
//! [`Model::bands`]) the condition "`z+` in `S` for every admissible `a_T`
//! and `w`" is, row by row, linear in `(z, a)`: the worst lead acceleration
//! is an end point of its interval, which is affine in `v_T` on the band,
//! and the worst disturbance is a constant. So each row of `S` gives one
//! *lifted row* `coef.z + cmd*a <= rhs`. Rows with `cmd > 0` bound the
//! command from above, rows with `cmd < 0` from below, rows with `cmd = 0`
//! constrain the state alone. This is exact on the band, and it is the one
//! piece of code that both the safe-set computation ([`crate::safeset::compute`]) and the
//! checkers use.

use crate::config::model::{Band, Model, VT};

/// `z.coef + cmd * a <= rhs`, derived from row `row` of the target set.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftedRow {
    pub row: usize,
    pub z: Vec<f64>,
    pub cmd: f64,
    pub rhs: f64,
}

impl LiftedRow {
    /// `z.coef + cmd*a - rhs` (<= 0 when satisfied).
    pub fn excess(&self, z: &[f64], a: f64) -> f64 {
        self.z.iter().zip(z).map(|(c, x)| c * x).sum::<f64>() + self.cmd * a - self.rhs
    }
}

/// The lifted rows of one band of lead speeds.
#[derive(Debug, Clone)]
pub struct BandRows {
    pub band: Band,
    pub rows: Vec<LiftedRow>,
}

/// A violated row: which row of the target set, in which band, by how much
/// (in the row's own units as stored in the set).
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub row: usize,
    pub band: usize,
    pub excess: f64,
    /// The worst-case lead acceleration and disturbance for this row.
    pub a_t: f64,
    pub w: f64,
}

/// The robust one-step conditions of a target set, per band.
#[derive(Debug, Clone)]
pub struct Admissible {
    pub n: usize,
    pub a_min: f64,
    pub a_max: f64,
    pub bands: Vec<BandRows>,
    /// Worst `(a_T, w)` per (band, row), for counterexamples.
    worst: Vec<Vec<WorstCase>>,
}

#[derive(Debug, Clone, Copy)]
struct WorstCase {
    lead_hi: bool,
    w: f64,
}

impl Admissible {
    pub fn new(model: &Model, g: &[Vec<f64>], rhs: &[f64]) -> Admissible {
        let n = model.n;
        let v = &model.vhc;
        let mut bands = Vec::new();
        let mut worst = Vec::new();
        for band in model.bands() {
            let mut rows = Vec::with_capacity(g.len());
            let mut wc = Vec::with_capacity(g.len());
            for (i, (gi, ri)) in g.iter().zip(rhs).enumerate() {
                let (row, w) = Self::lift(model, &band, i, gi, *ri);
                rows.push(row);
                wc.push(w);
            }
            bands.push(BandRows { band, rows });
            worst.push(wc);
        }
        Admissible {
            n,
            a_min: v.a_min,
            a_max: v.a_max,
            bands,
            worst,
        }
    }

    /// Row `i` of the target, `gi . z+ <= ri`, for the worst `(a_T, w)` on `band`.
    fn lift(model: &Model, band: &Band, i: usize, gi: &[f64], ri: f64) -> (LiftedRow, WorstCase) {
        let n = model.n;
        let v = &model.vhc;
        // gi . (A z + B a + Bf aT + E w)
        let mut coef = vec![0.0; n];
        for (j, c) in coef.iter_mut().enumerate() {
            *c = (0..n).map(|r| gi[r] * model.a[(r, j)]).sum();
        }
        let cmd: f64 = (0..n).map(|r| gi[r] * model.b[r]).sum();
        let beta: f64 = (0..n).map(|r| gi[r] * model.bf[r]).sum();
        let eps: f64 = (0..n).map(|r| gi[r] * model.e[r]).sum();
        let lead_hi = beta >= 0.0;
        let end = if lead_hi { band.hi } else { band.lo };
        coef[VT] += beta * end.c1;
        let w = if eps >= 0.0 { v.w_max } else { v.w_min };
        let rhs = ri - beta * end.c0 - eps * w;
        (
            LiftedRow {
                row: i,
                z: coef,
                cmd,
                rhs,
            },
            WorstCase { lead_hi, w },
        )
    }

    /// Bands whose closed lead-speed interval contains `v_t` (two at a border).
    pub fn bands_at(&self, v_t: f64) -> impl Iterator<Item = usize> + '_ {
        self.bands
            .iter()
            .enumerate()
            .filter(move |(_, b)| v_t >= b.band.v_t_lo && v_t <= b.band.v_t_hi)
            .map(|(i, _)| i)
    }

    /// The interval of (saturated) commands that keep `z+` in the target on
    /// every band containing `v_T`, intersected with `[a_min, a_max]`;
    /// `None` when it is empty or a state-only row fails (no command helps).
    pub fn interval(&self, z: &[f64]) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (self.a_min, self.a_max);
        let mut any = false;
        for b in self.bands_at(z[VT]) {
            any = true;
            for row in &self.bands[b].rows {
                let rest = row.excess(z, 0.0);
                if row.cmd > 0.0 {
                    hi = hi.min(-rest / row.cmd);
                } else if row.cmd < 0.0 {
                    lo = lo.max(-rest / row.cmd);
                } else if rest > 0.0 {
                    return None;
                }
            }
        }
        (any && lo <= hi).then_some((lo, hi))
    }

    /// The worst violated row for state `z` and saturated command `a`, if any
    /// row is violated by more than `tol`. A state outside every band (lead
    /// speed outside the ODD) is reported as a violation of row `usize::MAX`.
    pub fn violation(&self, model: &Model, z: &[f64], a: f64, tol: f64) -> Option<Violation> {
        let mut worst: Option<Violation> = None;
        let mut any = false;
        for b in self.bands_at(z[VT]) {
            any = true;
            for (k, row) in self.bands[b].rows.iter().enumerate() {
                let ex = row.excess(z, a);
                let ex = if ex.is_nan() { f64::INFINITY } else { ex };
                if ex > tol && worst.as_ref().is_none_or(|w| ex > w.excess) {
                    let wc = self.worst[b][k];
                    let band = &self.bands[b].band;
                    let a_t = if wc.lead_hi {
                        band.hi.at(z[VT])
                    } else {
                        band.lo.at(z[VT])
                    };
                    worst = Some(Violation {
                        row: row.row,
                        band: b,
                        excess: ex,
                        a_t,
                        w: wc.w,
                    });
                }
            }
        }
        let _ = model;
        if !any {
            return Some(Violation {
                row: usize::MAX,
                band: usize::MAX,
                excess: f64::INFINITY,
                a_t: 0.0,
                w: 0.0,
            });
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::vhc::Vhc;

    fn vhc(k: usize) -> Vhc {
        crate::config::vhc::test_vhc(k)
    }

    /// The folded worst case agrees with brute force over a grid of (a_T, w).
    #[test]
    fn lifted_rows_match_brute_force() {
        for k in [0usize, 1, 2] {
            let m = Model::new(&vhc(k));
            let (g, r) = m.odd();
            let adm = Admissible::new(&m, &g, &r);
            let mut seed = 12345u64;
            let mut rnd = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            for _ in 0..300 {
                let mut z = vec![0.3 + 35.0 * rnd(), 0.28 + 35.8 * rnd(), 5.0 + 200.0 * rnd()];
                z.extend((0..k).map(|_| -4.0 + 6.0 * rnd()));
                let a = -4.0 + 6.0 * rnd();
                let (lo, hi) = m.lead_interval(z[VT]);
                let mut brute = f64::NEG_INFINITY;
                for i in 0..=20 {
                    for wv in [m.vhc.w_min, m.vhc.w_max] {
                        let at = lo + (hi - lo) * i as f64 / 20.0;
                        let next = m.step(&z, a, at, wv);
                        for (row, rr) in g.iter().zip(&r) {
                            let s: f64 =
                                row.iter().zip(&next).map(|(x, y)| x * y).sum::<f64>() - rr;
                            brute = brute.max(s);
                        }
                    }
                }
                let folded = adm
                    .bands_at(z[VT])
                    .flat_map(|b| {
                        adm.bands[b]
                            .rows
                            .iter()
                            .map(|row| row.excess(&z, a))
                            .collect::<Vec<_>>()
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!(
                    (folded - brute).abs() < 1e-9,
                    "k={k} z={z:?} a={a}: {folded} vs {brute}"
                );
            }
        }
    }
}
