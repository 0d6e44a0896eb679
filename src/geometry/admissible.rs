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
//!
//! # The physical profile (DESIGN.md section 1.1)
//! Which rows are required at all is [`Model::role`]: `v >= 0` holds by
//! itself (the ego stops) and `h <= h_max` declared an exit is no target.
//! A target row `r . z+ <= b` is required of the true successor: when the
//! linear speed `v_lin` is negative the ego stops within the cycle,
//! `v+ = v_lin + s` with `s = max(0, -v_lin)`, and it travels further than
//! the linear model by `e` in `[0, t_s s / 2]`, so `h+ = h_lin - e`. The worst
//! case over `e` is `r . z_lin + g s` with `g = r_v + max(0, -r_h) t_s / 2`.
//! For `g > 0` that is exactly the pair `r . z_lin <= b` and
//! `(r - g e_v) . z_lin <= b`, both linear, lifted as above; for `g <= 0` the
//! first alone is sufficient. On the band where the speed-limited lead can
//! stop (`lo` affine in `v_T`), the model credits a lead that slows to
//! `v_Tmin` within the cycle `t_s (v_T + v_Tmin) / 2` of travel; one braking
//! at `a_Tmin` gets there earlier and travels `u^2 / (2 |a_Tmin|)` less,
//! with `u = v_T - v_Tmin`, but never less than `t_s v_Tmin`. So rows with
//! `r_h < 0` are tightened by `-r_h t_s u / 2`, which credits the lead only
//! its floor speed on that band. The bound is affine in `v_T` and exact at
//! `v_T = v_Tmin`: a stopped lead costs nothing, so a set holding a stopped
//! ego behind it is not shrunk cycle after cycle.

use crate::config::model::{Affine, Band, Model, RowRole, H, V, VT};
use crate::config::vhc::Profile;
use crate::geometry::label;
use portcheck_results::label::RowMeaning;

/// `z.coef + cmd * a <= rhs`, derived from row `row` of the target set.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftedRow {
    pub row: usize,
    pub z: Vec<f64>,
    pub cmd: f64,
    pub rhs: f64,
    /// Every product and sum of the lifting was exact in `f64` (rows on a
    /// coordinate the model copies, such as the buffered commands): the
    /// row is the exact one and needs no rounding margin.
    pub exact: bool,
}

impl LiftedRow {
    /// `z.coef + cmd*a - rhs` (<= 0 when satisfied).
    pub fn excess(&self, z: &[f64], a: f64) -> f64 {
        self.z.iter().zip(z).map(|(c, x)| c * x).sum::<f64>() + self.cmd * a - self.rhs
    }
}

/// Whether `Σ a b` over `terms`, left to right from 0, is exact in `f64`:
/// every product (its fused remainder is 0) and every partial sum (its
/// two-sum error is 0).
fn exact_dot(terms: impl Iterator<Item = (f64, f64)>) -> bool {
    let mut s = 0.0f64;
    for (a, b) in terms {
        let p = a * b;
        if !p.is_finite() || a.mul_add(b, -p) != 0.0 {
            return false;
        }
        let t = s + p;
        let v = t - s;
        if (s - (t - v)) + (p - v) != 0.0 {
            return false;
        }
        s = t;
    }
    true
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
    /// What the row protects.
    pub meaning: RowMeaning,
}

impl Violation {
    /// The violation as a verdict reports it.
    pub fn violated(&self) -> portcheck_results::verdict::Violated {
        portcheck_results::verdict::Violated::containment(self.row, self.excess, self.meaning)
    }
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
    /// What each row of the target protects, for counterexamples.
    meanings: Vec<RowMeaning>,
}

#[derive(Debug, Clone, Copy)]
struct WorstCase {
    lead_hi: bool,
    w: f64,
}

/// Which lead acceleration and disturbance a lifted row is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Disturbance {
    /// The worst for each row: "`z+` in the target for every `(a_T, w)`".
    Worst,
    /// One corner of the band's `(a_T, w)` box, the same for every row:
    /// "`z+` in the target for this `(a_T, w)`" (a union's counterexamples).
    Corner { lead_hi: bool, w_max: bool },
}

impl Disturbance {
    /// The four corners of the `(a_T, w)` box.
    pub const CORNERS: [Disturbance; 4] = [
        Disturbance::Corner {
            lead_hi: false,
            w_max: false,
        },
        Disturbance::Corner {
            lead_hi: false,
            w_max: true,
        },
        Disturbance::Corner {
            lead_hi: true,
            w_max: false,
        },
        Disturbance::Corner {
            lead_hi: true,
            w_max: true,
        },
    ];
}

impl Admissible {
    pub fn new(model: &Model, g: &[Vec<f64>], rhs: &[f64]) -> Admissible {
        Admissible::for_disturbance(model, g, rhs, Disturbance::Worst)
    }

    /// The lifted rows of the target for `disturbance`.
    pub fn for_disturbance(
        model: &Model,
        g: &[Vec<f64>],
        rhs: &[f64],
        disturbance: Disturbance,
    ) -> Admissible {
        let n = model.n;
        let v = &model.vhc;
        let mut bands = Vec::new();
        let mut worst = Vec::new();
        for band in model.bands() {
            let mut rows = Vec::with_capacity(g.len());
            let mut wc = Vec::with_capacity(g.len());
            for (i, (gi, ri)) in g.iter().zip(rhs).enumerate() {
                let stop = lead_stop(model, &band, gi);
                for target in successor_rows(model, gi, *ri) {
                    let (mut row, w) = Self::lift(model, &band, i, &target, *ri, disturbance);
                    row.z[VT] += stop.c1;
                    row.rhs -= stop.c0;
                    rows.push(row);
                    wc.push(w);
                }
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
            meanings: label::meanings(model, g),
        }
    }

    /// Row `i` of the target, `gi . z+ <= ri`, for the worst `(a_T, w)` on `band`.
    fn lift(
        model: &Model,
        band: &Band,
        i: usize,
        gi: &[f64],
        ri: f64,
        disturbance: Disturbance,
    ) -> (LiftedRow, WorstCase) {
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
        let (lead_hi, w_max) = match disturbance {
            Disturbance::Worst => (beta >= 0.0, eps >= 0.0),
            Disturbance::Corner { lead_hi, w_max } => (lead_hi, w_max),
        };
        let end = if lead_hi { band.hi } else { band.lo };
        let w = if w_max { v.w_max } else { v.w_min };
        let exact = (0..n).all(|j| exact_dot((0..n).map(|r| (gi[r], model.a[(r, j)]))))
            && [&model.b, &model.bf, &model.e]
                .iter()
                .all(|col| exact_dot((0..n).map(|r| (gi[r], col[r]))))
            && exact_dot([(1.0, coef[VT]), (beta, end.c1)].into_iter())
            && exact_dot([(1.0, ri), (-beta, end.c0), (-eps, w)].into_iter());
        coef[VT] += beta * end.c1;
        let rhs = ri - beta * end.c0 - eps * w;
        (
            LiftedRow {
                row: i,
                z: coef,
                cmd,
                rhs,
                exact,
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
            if let Some(v) = self.violation_in(b, z, a, tol) {
                if worst.as_ref().is_none_or(|w| v.excess > w.excess) {
                    worst = Some(v);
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
                meaning: RowMeaning::OTHER,
            });
        }
        worst
    }
}

impl Admissible {
    /// [`Self::violation`] on band `b` alone (`z[VT]` in it).
    pub fn violation_in(&self, b: usize, z: &[f64], a: f64, tol: f64) -> Option<Violation> {
        let mut worst: Option<Violation> = None;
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
                    meaning: self.meanings[row.row],
                });
            }
        }
        worst
    }
}

/// The rows on the linear successor `z_lin` that together require
/// `row . z+ <= rhs` of the true successor (module docs): none, the row
/// itself, or the row and its standstill companion.
pub fn successor_rows(model: &Model, row: &[f64], rhs: f64) -> Vec<Vec<f64>> {
    match model.role(row, rhs) {
        RowRole::Standstill | RowRole::SensorExit => Vec::new(),
        RowRole::Target | RowRole::LeadSpeed => match model.vhc.profile {
            Profile::Paper => vec![row.to_vec()],
            Profile::Physical => {
                let g = row[V] + (-row[H]).max(0.0) * model.vhc.t_s / 2.0;
                if g > 0.0 {
                    let mut stopped = row.to_vec();
                    stopped[V] -= g;
                    vec![row.to_vec(), stopped]
                } else {
                    vec![row.to_vec()]
                }
            }
        },
    }
}

/// How much row `row` is tightened on `band` for a stopping lead (module
/// docs), affine in the lead's speed: `-r_h t_s (v_T - v_Tmin) / 2` on the
/// band where the lead can stop in the physical profile, 0 elsewhere.
pub fn lead_stop(model: &Model, band: &Band, row: &[f64]) -> Affine {
    let v = &model.vhc;
    if v.profile == Profile::Physical && band.lo.c1 != 0.0 && row[H] < 0.0 {
        let slope = -row[H] * v.t_s / 2.0;
        Affine {
            c0: -slope * v.v_t_min,
            c1: slope,
        }
    } else {
        Affine::constant(0.0)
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

    fn physical(k: usize) -> Vhc {
        Vhc {
            profile: crate::config::vhc::Profile::Physical,
            sensor_range: crate::config::vhc::Boundary::Exit,
            v_min: 0.0,
            v_t_min: 0.0,
            ..vhc(k)
        }
    }

    /// The physical rows bound the standstill step from above (sound):
    /// brute force over (a_T, w) with the ego stopping within the cycle.
    #[test]
    fn physical_rows_cover_the_standstill_step() {
        for k in [0usize, 1, 2] {
            let m = Model::new(&physical(k));
            let (g, r) = m.odd();
            let adm = Admissible::new(&m, &g, &r);
            let mut seed = 99u64;
            let mut rnd = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            for _ in 0..400 {
                let mut z = vec![2.0 * rnd(), 36.0 * rnd(), 5.0 + 3.0 * rnd()];
                z.extend((0..k).map(|_| -4.0 + 6.0 * rnd()));
                let a = -4.0 + 6.0 * rnd();
                let (lo, hi) = m.lead_interval(z[VT]);
                for (i, (row, rr)) in g.iter().zip(&r).enumerate() {
                    if m.role(row, *rr) != RowRole::Target {
                        continue;
                    }
                    let mut brute = f64::NEG_INFINITY;
                    for j in 0..=20 {
                        for wv in [m.vhc.w_min, 0.0, m.vhc.w_max] {
                            let at = lo + (hi - lo) * j as f64 / 20.0;
                            let next = m.step_standstill(&z, a, at, wv);
                            let s: f64 =
                                row.iter().zip(&next).map(|(x, y)| x * y).sum::<f64>() - rr;
                            brute = brute.max(s);
                        }
                    }
                    let folded = adm
                        .bands_at(z[VT])
                        .flat_map(|b| adm.bands[b].rows.iter())
                        .filter(|l| l.row == i)
                        .map(|l| l.excess(&z, a))
                        .fold(f64::NEG_INFINITY, f64::max);
                    assert!(
                        folded >= brute - 1e-9,
                        "k={k} row {i} z={z:?} a={a}: {folded} < {brute}"
                    );
                }
            }
        }
    }

    /// A stopped ego braking fully behind a crawling lead: the paper's linear
    /// model reverses it out of `v >= 0`; standstill keeps it in place.
    #[test]
    fn a_stopped_ego_braking_is_admissible() {
        let phys = Model::new(&physical(1));
        let paper = Model::new(&Vhc {
            v_min: 0.0,
            ..vhc(1)
        });
        let z = [0.0, 1.0, 6.0, -4.0];
        for (m, admissible) in [(&phys, true), (&paper, false)] {
            let (g, r) = m.odd();
            let adm = Admissible::new(m, &g, &r);
            let v = adm.violation(m, &z, -4.0, 0.0);
            assert_eq!(v.is_none(), admissible, "{:?}", m.vhc.profile);
        }
        let (g, r) = paper.odd();
        let v = Admissible::new(&paper, &g, &r)
            .violation(&paper, &z, -4.0, 0.0)
            .unwrap();
        assert_eq!(g[v.row], [-1.0, 0.0, 0.0, 0.0], "the paper violates v >= 0");
    }

    /// A fast lead just inside the sensor range: every command lets the gap
    /// pass `h_max`, which only the exit allows.
    #[test]
    fn a_state_saved_only_by_the_exit() {
        let z = [10.0, 36.0, 219.9, 0.0];
        let exit = Model::new(&physical(1));
        let hazard = Model::new(&Vhc {
            sensor_range: crate::config::vhc::Boundary::Hazard,
            ..physical(1)
        });
        let (g, r) = exit.odd();
        assert!(Admissible::new(&exit, &g, &r).interval(&z).is_some());
        assert!(Admissible::new(&hazard, &g, &r).interval(&z).is_none());
    }

    /// The lead-stop tightening bounds the gap between the model's credit
    /// `t_s (v_T + v_Tmin) / 2` and a real lead braking at `a_Tmin` to
    /// `v_Tmin`, `t_s u / 2 - u^2 / (2 |a_Tmin|)` with `u = v_T - v_Tmin`,
    /// over the whole band, and is 0 at `v_T = v_Tmin`.
    #[test]
    fn lead_stop_bound_covers_the_shortfall() {
        for v_t_min in [0.0, 1.0 / 3.6] {
            let m = Model::new(&Vhc {
                v_t_min,
                ..physical(1)
            });
            let bands = m.bands();
            let low = &bands[0];
            assert!(low.lo.c1 != 0.0 && low.v_t_lo == v_t_min);
            let (ts, a) = (m.vhc.t_s, m.vhc.a_t_min.abs());
            let bound = lead_stop(&m, low, &[0.0, 0.0, -1.0, 0.0]);
            assert!(bound.at(v_t_min).abs() < 1e-15, "{bound:?}");
            let shortfall = |u: f64| ts * u / 2.0 - u * u / (2.0 * a);
            for i in 0..=1000 {
                let vt = low.v_t_lo + (low.v_t_hi - low.v_t_lo) * i as f64 / 1000.0;
                assert!(bound.at(vt) >= shortfall(vt - v_t_min) - 1e-15, "{vt}");
            }
            // The lead's floor speed: 2 cm short at the band's top (t_s = 0.2 s, a_Tmin = -1).
            assert!((bound.at(low.v_t_hi) - 0.02).abs() < 1e-12, "{bound:?}");
            // Only on the band where the lead can stop, only for rows with r_h < 0.
            assert_eq!(
                lead_stop(&m, &bands[1], &[0.0, 0.0, -1.0, 0.0]),
                Affine::constant(0.0)
            );
            assert_eq!(
                lead_stop(&m, low, &[0.0, 0.0, 1.0, 0.0]),
                Affine::constant(0.0)
            );
        }
    }

    /// `g = r_v + max(0, -r_h) t_s / 2`: a companion row for `g > 0` only.
    #[test]
    fn standstill_companion_rows() {
        let m = Model::new(&physical(1));
        // headway -h + 0.9 v <= 0: g = 1.0, companion -h - 0.1 v <= 0
        let rows = successor_rows(&m, &[0.9, 0.0, -1.0, 0.0], 0.0);
        assert_eq!(rows.len(), 2);
        assert!((rows[1][V] + 0.1).abs() < 1e-15 && rows[1][H] == -1.0);
        // g <= 0: -v + 0.1 h <= 3 needs only the linear row
        assert_eq!(successor_rows(&m, &[-1.0, 0.0, 0.1, 0.0], 3.0).len(), 1);
        // v >= 0 and h <= h_max are no targets; h <= 100 is
        assert!(successor_rows(&m, &[-1.0, 0.0, 0.0, 0.0], 0.0).is_empty());
        assert!(successor_rows(&m, &[0.0, 0.0, 1.0, 0.0], 220.0).is_empty());
        assert_eq!(successor_rows(&m, &[0.0, 0.0, 1.0, 0.0], 100.0).len(), 1);
        // the paper profile lifts every row as it is
        let paper = Model::new(&vhc(1));
        assert_eq!(successor_rows(&paper, &[0.9, 0.0, -1.0, 0.0], 0.0).len(), 1);
    }
}
