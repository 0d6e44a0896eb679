//! The discrete-time closed-loop model of one VHC (DESIGN.md section 1).
//!
//! State `z = [v, v_T, h, a_1, ..., a_k]`; `a_j` is the command issued `j`
//! cycles ago and `a_k` the one applied now (Krasovskii augmentation). The
//! continuous double-integrator dynamics are discretised exactly with a
//! zero-order hold; their augmented matrix is nilpotent, so the matrix
//! exponential is a finite series and the discretisation has no truncation.

use crate::config::vhc::{Boundary, LeadModel, Profile, Vhc};
use nalgebra::{DMatrix, DVector, Matrix6, Vector3};

/// Affine function of the lead speed: `c0 + c1 * v_T`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    pub c0: f64,
    pub c1: f64,
}

impl Affine {
    pub fn constant(c0: f64) -> Self {
        Affine { c0, c1: 0.0 }
    }
    pub fn at(&self, v_t: f64) -> f64 {
        self.c0 + self.c1 * v_t
    }
}

/// A band of lead speeds on which the admissible lead acceleration is an
/// interval with affine end points: `a_T in [lo(v_T), hi(v_T)]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub v_t_lo: f64,
    pub v_t_hi: f64,
    pub lo: Affine,
    pub hi: Affine,
}

/// What the next state owes a row `row . z <= rhs` of a safe set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowRole {
    /// `z+` must satisfy it (shrunk by the margin where one is asked for).
    Target,
    /// A bound on `v_T` alone: the speed-limited lead keeps `v_T+` within
    /// the ODD's, whatever the ego does; required but never shrunk.
    LeadSpeed,
    /// `v >= v_min <= 0` in the physical profile: the ego stops and stays
    /// stopped, so `v+ >= 0` always holds.
    Standstill,
    /// `h <= h_max` declared an exit: leaving the sensor range is not unsafe.
    SensorExit,
}

/// The closed-loop model `z+ = A z + B sat(a) + B_f a_T + E w`.
#[derive(Debug, Clone)]
pub struct Model {
    pub vhc: Vhc,
    /// State dimension `3 + k`.
    pub n: usize,
    pub a: DMatrix<f64>,
    /// Column of the new (saturated) command.
    pub b: DVector<f64>,
    /// Column of the lead acceleration.
    pub bf: DVector<f64>,
    /// Column of the ego disturbance.
    pub e: DVector<f64>,
}

/// Index of the state coordinates.
pub const V: usize = 0;
pub const VT: usize = 1;
pub const H: usize = 2;

impl Model {
    pub fn new(vhc: &Vhc) -> Model {
        let ts = vhc.t_s;
        // Continuous: v' = c1 u + c2 w, v_T' = a_T, h' = v_T - v; inputs (u, a_T, w).
        let mut m = Matrix6::<f64>::zeros();
        m[(H, V)] = -1.0;
        m[(H, VT)] = 1.0;
        m[(V, 3)] = vhc.c1;
        m[(VT, 4)] = 1.0;
        m[(V, 5)] = vhc.c2;
        let mt = m * ts;
        let mt2 = mt * mt;
        debug_assert!(
            (mt2 * mt).iter().all(|x| *x == 0.0),
            "dynamics must be nilpotent"
        );
        let phi = Matrix6::identity() + mt + mt2 * 0.5;
        let ad = phi.fixed_view::<3, 3>(0, 0).into_owned();
        let bu: Vector3<f64> = phi.fixed_view::<3, 1>(0, 3).into_owned();
        let ba: Vector3<f64> = phi.fixed_view::<3, 1>(0, 4).into_owned();
        let bw: Vector3<f64> = phi.fixed_view::<3, 1>(0, 5).into_owned();

        let k = vhc.k;
        let n = 3 + k;
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        let mut bf = DVector::zeros(n);
        let mut e = DVector::zeros(n);
        a.view_mut((0, 0), (3, 3)).copy_from(&ad);
        for i in 0..3 {
            bf[i] = ba[i];
            e[i] = bw[i];
            if k == 0 {
                b[i] = bu[i];
            } else {
                // The applied command is the oldest buffered one.
                a[(i, 3 + k - 1)] = bu[i];
            }
        }
        if k > 0 {
            b[3] = 1.0;
            for j in 1..k {
                a[(3 + j, 3 + j - 1)] = 1.0;
            }
        }
        Model {
            vhc: vhc.clone(),
            n,
            a,
            b,
            bf,
            e,
        }
    }

    /// Actuator saturation into `[a_min, a_max]` (NaN stays NaN: it is a violation).
    pub fn sat(&self, a: f64) -> f64 {
        if a.is_nan() {
            a
        } else {
            a.clamp(self.vhc.a_min, self.vhc.a_max)
        }
    }

    /// One closed-loop step with an already saturated command.
    pub fn step(&self, z: &[f64], a_sat: f64, a_t: f64, w: f64) -> Vec<f64> {
        let z = DVector::from_column_slice(z);
        let next = &self.a * z + &self.b * a_sat + &self.bf * a_t + &self.e * w;
        next.iter().copied().collect()
    }

    /// One step of the vehicles as they drive (DESIGN.md section 1.1):
    /// [`Model::step`] while the ego keeps moving; when its speed would cross
    /// zero within the cycle it stops there (`v+ = 0`) and the gap loses
    /// exactly its braking distance. The lead stays within its speed range
    /// when `a_t` is from [`Model::lead_interval`] of the speed-limited model.
    pub fn step_standstill(&self, z: &[f64], a_sat: f64, a_t: f64, w: f64) -> Vec<f64> {
        let mut next = self.step(z, a_sat, a_t, w);
        if next[V] < 0.0 {
            let v = &self.vhc;
            let u = if v.k == 0 { a_sat } else { z[3 + v.k - 1] };
            let decel = -(v.c1 * u + v.c2 * w);
            let braking = if decel > 0.0 {
                z[V].max(0.0).powi(2) / (2.0 * decel)
            } else {
                0.0
            };
            next[V] = 0.0;
            next[H] = z[H] + v.t_s * z[VT] + v.t_s * v.t_s / 2.0 * a_t - braking;
        }
        next
    }

    /// The bands of lead speed with their admissible lead acceleration.
    ///
    /// Speed-limited: the lead cannot brake below `v_Tmin` nor accelerate above
    /// `v_Tmax` within one cycle, so near each bound the interval shrinks
    /// (validated in [`crate::config::vhc`]: the three bands do not overlap).
    pub fn bands(&self) -> Vec<Band> {
        let v = &self.vhc;
        let (lo, hi) = (Affine::constant(v.a_t_min), Affine::constant(v.a_t_max));
        match v.lead_model {
            LeadModel::Box => vec![Band {
                v_t_lo: v.v_t_min,
                v_t_hi: v.v_t_max,
                lo,
                hi,
            }],
            LeadModel::SpeedLimited => {
                let ts = v.t_s;
                let b1 = v.v_t_min - ts * v.a_t_min;
                let b2 = v.v_t_max - ts * v.a_t_max;
                let mut bands = Vec::new();
                if b1 > v.v_t_min {
                    bands.push(Band {
                        v_t_lo: v.v_t_min,
                        v_t_hi: b1,
                        lo: Affine {
                            c0: v.v_t_min / ts,
                            c1: -1.0 / ts,
                        },
                        hi,
                    });
                }
                bands.push(Band {
                    v_t_lo: b1,
                    v_t_hi: b2,
                    lo,
                    hi,
                });
                if b2 < v.v_t_max {
                    bands.push(Band {
                        v_t_lo: b2,
                        v_t_hi: v.v_t_max,
                        lo,
                        hi: Affine {
                            c0: v.v_t_max / ts,
                            c1: -1.0 / ts,
                        },
                    });
                }
                bands
            }
        }
    }

    /// Admissible lead acceleration at lead speed `v_t`.
    pub fn lead_interval(&self, v_t: f64) -> (f64, f64) {
        let v = &self.vhc;
        match v.lead_model {
            LeadModel::Box => (v.a_t_min, v.a_t_max),
            LeadModel::SpeedLimited => (
                v.a_t_min.max((v.v_t_min - v_t) / v.t_s),
                v.a_t_max.min((v.v_t_max - v_t) / v.t_s),
            ),
        }
    }

    /// The ODD as `rows z <= rhs` (DESIGN.md section 2).
    pub fn odd(&self) -> (Vec<Vec<f64>>, Vec<f64>) {
        let v = &self.vhc;
        let n = self.n;
        let mut rows = Vec::new();
        let mut rhs = Vec::new();
        let mut push = |coef: &[(usize, f64)], r: f64| {
            let mut row = vec![0.0; n];
            for &(i, c) in coef {
                row[i] = c;
            }
            rows.push(row);
            rhs.push(r);
        };
        push(&[(H, -1.0)], -v.h_min);
        push(&[(H, -1.0), (V, v.t_hmin)], 0.0);
        push(&[(H, 1.0)], v.h_max);
        push(&[(V, -1.0)], -v.v_min);
        push(&[(V, 1.0)], v.v_max);
        push(&[(VT, -1.0)], -v.v_t_min);
        push(&[(VT, 1.0)], v.v_t_max);
        for j in 0..v.k {
            push(&[(3 + j, -1.0)], -v.a_min);
            push(&[(3 + j, 1.0)], v.a_max);
        }
        (rows, rhs)
    }

    /// Per-coordinate scale that makes m, m/s and m/s^2 comparable before any
    /// tolerance is applied: each coordinate divided by its ODD magnitude.
    pub fn scale(&self) -> Vec<f64> {
        let v = &self.vhc;
        let mut s = vec![
            v.v_max.abs().max(1e-9),
            v.v_t_max.abs().max(1e-9),
            v.h_max.abs().max(1e-9),
        ];
        s.extend(std::iter::repeat_n(v.a_min.abs().max(v.a_max.abs()), v.k));
        s
    }

    /// Right-hand sides of the polytope `rows . z <= rhs` shrunk by `margin`:
    /// each row moved inward by `margin` times its length in the coordinates
    /// of [`Model::scale`]. Rows on `v_T` alone (the lead's speed bounds) are
    /// kept: the speed-limited lead reaches them whatever the ego vehicle
    /// does, so no command can keep a margin to them (and the lead model
    /// itself keeps `v_T+` within them). The target of the safe-set
    /// certificate and of the runtime supervisor.
    /// Rows that are no target of `z+` ([`Model::role`]) are kept as they are.
    pub fn shrunk_rhs(&self, rows: &[Vec<f64>], rhs: &[f64], margin: f64) -> Vec<f64> {
        let s = self.scale();
        rows.iter()
            .zip(rhs)
            .map(|(r, b)| match self.role(r, *b) {
                RowRole::Target => b - margin * scaled_norm(r, &s),
                RowRole::LeadSpeed | RowRole::Standstill | RowRole::SensorExit => *b,
            })
            .collect()
    }

    /// The role of row `row . z <= rhs` of a safe set for the next state.
    /// Exact comparisons: a row is an exit or always kept only when it is
    /// no tighter than the ODD bound it stands for (a row `h <= b` with
    /// `b < h_max` stays a target).
    pub fn role(&self, row: &[f64], rhs: f64) -> RowRole {
        let only = |i: usize| row.iter().enumerate().all(|(j, x)| j == i || *x == 0.0);
        if only(VT) {
            return RowRole::LeadSpeed;
        }
        if self.vhc.profile == Profile::Physical {
            if only(V) && row[V] < 0.0 && rhs >= 0.0 {
                return RowRole::Standstill;
            }
            if self.vhc.sensor_range == Boundary::Exit
                && only(H)
                && row[H] > 0.0
                && rhs >= self.vhc.h_max * row[H]
            {
                return RowRole::SensorExit;
            }
        }
        RowRole::Target
    }
}

/// Euclidean length of a row in the coordinates scaled by `s` ([`Model::scale`]).
pub fn scaled_norm(row: &[f64], s: &[f64]) -> f64 {
    row.iter()
        .zip(s)
        .map(|(x, si)| (x * si).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vhc(k: usize) -> Vhc {
        crate::config::vhc::test_vhc(k)
    }

    #[test]
    fn zoh_matches_design_formula() {
        for k in 0..3 {
            let m = Model::new(&vhc(k));
            let (ts, c1, c2) = (0.2, 0.95, 0.1);
            let mut z = vec![20.0, 15.0, 40.0];
            z.extend((0..k).map(|j| -1.0 - j as f64));
            let (a, at, w) = (1.5, -0.7, 0.03);
            let u = if k == 0 { a } else { z[2 + k] };
            let next = m.step(&z, a, at, w);
            let v = z[0] + c1 * ts * u + c2 * ts * w;
            let vt = z[1] + ts * at;
            let h = z[2] - ts * z[0] + ts * z[1] + ts * ts / 2.0 * at
                - c1 * ts * ts / 2.0 * u
                - c2 * ts * ts / 2.0 * w;
            let mut want = vec![v, vt, h];
            if k > 0 {
                want.push(a);
                want.extend_from_slice(&z[3..3 + k - 1]);
            }
            assert_eq!(next.len(), want.len());
            for (x, y) in next.iter().zip(&want) {
                assert!((x - y).abs() < 1e-12, "k={k}: {next:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn standstill_stops_the_ego_and_charges_its_braking_distance() {
        let m = Model::new(&vhc(0));
        // v = 1 m/s braking at c1 * 4 = 3.8 m/s^2 stops within the 0.2 s cycle.
        let z = vec![0.5, 2.0, 10.0];
        let next = m.step_standstill(&z, -4.0, 0.0, 0.0);
        assert_eq!(next[V], 0.0);
        let want = 10.0 + 0.2 * 2.0 - 0.25 / (2.0 * 0.95 * 4.0);
        assert!((next[H] - want).abs() < 1e-12, "{next:?}");
        // A moving ego steps as the linear model.
        let z = vec![20.0, 15.0, 40.0];
        assert_eq!(
            m.step_standstill(&z, -4.0, 0.3, 0.01),
            m.step(&z, -4.0, 0.3, 0.01)
        );
    }

    #[test]
    fn bands_cover_lead_range_and_match_interval() {
        let m = Model::new(&vhc(1));
        let bands = m.bands();
        assert_eq!(bands.len(), 3);
        assert!((bands[0].v_t_lo - m.vhc.v_t_min).abs() < 1e-15);
        assert!((bands[2].v_t_hi - m.vhc.v_t_max).abs() < 1e-15);
        for w in bands.windows(2) {
            assert_eq!(w[0].v_t_hi, w[1].v_t_lo);
        }
        for b in &bands {
            for t in 0..=10 {
                let vt = b.v_t_lo + (b.v_t_hi - b.v_t_lo) * t as f64 / 10.0;
                let (lo, hi) = m.lead_interval(vt);
                assert!((b.lo.at(vt) - lo).abs() < 1e-9 && (b.hi.at(vt) - hi).abs() < 1e-9);
                // the lead stays within its speed bounds
                assert!(
                    vt + 0.2 * lo >= m.vhc.v_t_min - 1e-12
                        && vt + 0.2 * hi <= m.vhc.v_t_max + 1e-12
                );
            }
        }
    }
}
