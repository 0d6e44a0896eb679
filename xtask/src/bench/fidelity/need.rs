//! The physical need: the smallest gap from which the ego, braking fully
//! after its actuation delay, never breaks the collision margin
//! (`h < h_min`) or the headway (`h < t_hmin v`) at any instant.
//!
//! Continuous motion, solved in closed form piece by piece (every piece has
//! constant accelerations, so the gap and the speed are polynomials of
//! time): the ego applies its buffered commands `a_k, ..., a_1` for one
//! cycle each, then `a_min` until it stops; its acceleration is
//! `c1 u + c2 w_max` (the disturbance that carries it furthest and keeps it
//! fastest at every instant). Both vehicles stop and stay stopped: a
//! vehicle at rest does not reverse. The lead follows one of the
//! [`Lead`] behaviours. Not the linear discrete model of the safe-set
//! engine: this is what the sets are measured against.

/// The model and ODD values a safe-set file records (`params`, SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct Physics {
    pub t_s: f64,
    pub k: usize,
    pub c1: f64,
    pub c2: f64,
    pub a_min: f64,
    pub a_max: f64,
    pub w_max: f64,
    pub a_t_min: f64,
    pub a_t_max: f64,
    pub h_min: f64,
    pub h_max: f64,
    pub t_hmin: f64,
    pub v_min: f64,
    pub v_max: f64,
    pub v_t_min: f64,
    pub v_t_max: f64,
}

/// What the lead does from the measured state on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lead {
    /// Brakes at `a_Tmin` down to its floor `v_Tmin` and stays there
    /// (stopped when the floor is 0): the worst lead at every instant.
    Brake,
    /// Keeps its speed.
    Keep,
    /// Accelerates at `a_Tmax` up to `v_Tmax`.
    Accelerate,
}

impl Lead {
    pub const ALL: [Lead; 3] = [Lead::Brake, Lead::Keep, Lead::Accelerate];
}

/// When the hazards are checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Instants {
    /// At every instant of the continuous motion (the physical need).
    Every,
    /// Only at the sampling instants `j t_s`, as the discrete model of the
    /// safe-set engine checks them: shows how much of a gap between `S` and
    /// the reference is the motion between samples.
    Sampled,
}

/// The worst instant of one braking manoeuvre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Braking {
    /// Smallest initial gap that keeps `h >= h_min` and `h >= t_hmin v`
    /// at every instant.
    pub need: f64,
    /// Highest ego speed on the way (the buffered commands may raise it).
    pub v_peak: f64,
}

/// `alpha + beta t + gamma t^2`, its largest value on `[0, t_end]`.
fn max_quadratic(alpha: f64, beta: f64, gamma: f64, t_end: f64) -> f64 {
    let at = |t: f64| alpha + beta * t + gamma * t * t;
    let mut m = at(0.0).max(at(t_end));
    if gamma < 0.0 {
        let t = -beta / (2.0 * gamma);
        if t > 0.0 && t < t_end {
            m = m.max(at(t));
        }
    }
    m
}

impl Physics {
    /// Ego acceleration under command `u` at speed `v` (at rest it stays at
    /// rest unless the command pushes it forward).
    fn ego_accel(&self, u: f64, v: f64) -> f64 {
        let a = self.c1 * u + self.c2 * self.w_max;
        if v <= 0.0 && a < 0.0 {
            0.0
        } else {
            a
        }
    }

    fn lead_accel(&self, lead: Lead, v_t: f64) -> f64 {
        match lead {
            Lead::Brake if v_t > self.v_t_min => self.a_t_min.min(0.0),
            Lead::Accelerate if v_t < self.v_t_max => self.a_t_max.max(0.0),
            _ => 0.0,
        }
    }

    /// Full braking after the delay from speeds `(v, v_t)` with the buffer
    /// `[a_1, ..., a_k]` (`a_k` is applied now), the hazards checked at
    /// `instants`. `None` when full braking cannot stop the ego
    /// (`c1 a_min + c2 w_max >= 0`).
    pub fn braking(
        &self,
        v: f64,
        v_t: f64,
        buffer: &[f64],
        lead: Lead,
        instants: Instants,
    ) -> Option<Braking> {
        assert_eq!(buffer.len(), self.k, "one buffered command per delay step");
        if self.c1 * self.a_min + self.c2 * self.w_max >= 0.0 {
            return None;
        }
        // Relative displacement d = x_T - x_ego since now; the need is
        // max_t max(h_min, t_hmin v(t)) - d(t).
        let hazard = |v: f64, d: f64| self.h_min.max(self.t_hmin * v) - d;
        let (mut v, mut v_t, mut d) = (v.max(0.0), v_t.max(0.0), 0.0);
        let mut need = hazard(v, d);
        let mut v_peak = v;
        // Cycle by cycle: the buffer (a_k first), then full braking.
        for cycle in 0.. {
            let u = if cycle < self.k {
                buffer[self.k - 1 - cycle]
            } else {
                self.a_min
            };
            if cycle >= self.k && v == 0.0 && self.ego_accel(u, v) == 0.0 {
                // Stopped for good behind a lead that moves forward or
                // stands: the gap only grows from here.
                return Some(Braking { need, v_peak });
            }
            let mut left = self.t_s;
            while left > 0.0 {
                let a_e = self.ego_accel(u, v);
                let a_l = self.lead_accel(lead, v_t);
                let ego_stop = (a_e < 0.0).then(|| v / -a_e);
                let lead_settle = match a_l {
                    x if x < 0.0 => Some(((v_t - self.v_t_min) / -x, self.v_t_min)),
                    x if x > 0.0 => Some(((self.v_t_max - v_t) / x, self.v_t_max)),
                    _ => None,
                };
                let t = left
                    .min(ego_stop.unwrap_or(f64::INFINITY))
                    .min(lead_settle.map_or(f64::INFINITY, |(t, _)| t));
                if instants == Instants::Every {
                    // d(s) = d + (v_t - v) s + (a_l - a_e) s^2 / 2 on [0, t].
                    let gamma = -(a_l - a_e) / 2.0;
                    need = need.max(max_quadratic(self.h_min - d, v - v_t, gamma, t));
                    need = need.max(max_quadratic(
                        self.t_hmin * v - d,
                        self.t_hmin * a_e + v - v_t,
                        gamma,
                        t,
                    ));
                }
                d += (v_t - v) * t + (a_l - a_e) * t * t / 2.0;
                v = if ego_stop.is_some_and(|s| s <= t) {
                    0.0
                } else {
                    v + a_e * t
                };
                v_t = match lead_settle {
                    Some((s, to)) if s <= t => to,
                    _ => v_t + a_l * t,
                };
                v_peak = v_peak.max(v);
                left -= t;
            }
            need = need.max(hazard(v, d));
        }
        unreachable!("full braking stops the ego")
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// No delay, no disturbance, lead already stopped.
    pub(crate) fn simple() -> Physics {
        Physics {
            t_s: 0.2,
            k: 0,
            c1: 1.0,
            c2: 0.1,
            a_min: -4.0,
            a_max: 2.0,
            w_max: 0.0,
            a_t_min: -1.0,
            a_t_max: 0.5,
            h_min: 5.0,
            h_max: 200.0,
            t_hmin: 0.9,
            v_min: 0.0,
            v_max: 40.0,
            v_t_min: 0.0,
            v_t_max: 36.0,
        }
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    /// Stopped lead, k = 0: the ego's stopping distance plus h_min,
    /// h_min + v^2 / (2 c1 |a_min|) = 5 + 400 / 8.
    #[test]
    fn stopped_lead_without_delay_is_the_stopping_distance() {
        let p = simple();
        let b = p
            .braking(20.0, 0.0, &[], Lead::Brake, Instants::Every)
            .unwrap();
        close(b.need, 55.0);
        close(b.v_peak, 20.0);
        // Through c1 and the worst disturbance: deceleration c1 |a_min| - c2 w_max.
        let p = Physics {
            c1: 0.95,
            w_max: 0.05,
            ..simple()
        };
        let dec = 0.95 * 4.0 - 0.1 * 0.05;
        close(
            p.braking(20.0, 0.0, &[], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            5.0 + 400.0 / (2.0 * dec),
        );
    }

    /// k = 1 with the buffered command 0: one cycle at speed v, then the
    /// stopping distance; with a_max buffered, one cycle accelerating.
    #[test]
    fn delay_adds_the_distance_of_the_buffered_cycle() {
        let p = Physics { k: 1, ..simple() };
        close(
            p.braking(20.0, 0.0, &[0.0], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            5.0 + 20.0 * 0.2 + 400.0 / 8.0,
        );
        let b = p
            .braking(20.0, 0.0, &[2.0], Lead::Brake, Instants::Every)
            .unwrap();
        let v1 = 20.0 + 2.0 * 0.2;
        close(b.need, 5.0 + 20.0 * 0.2 + 2.0 * 0.04 / 2.0 + v1 * v1 / 8.0);
        close(b.v_peak, v1);
        // Braking already buffered: braking from now on.
        close(
            p.braking(20.0, 0.0, &[-4.0], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            55.0,
        );
    }

    /// A lead braking at 1 m/s^2 from 10 m/s to a stop while the ego brakes
    /// at 4 from 20: d(t) = 10 t - t^2/2 - (20 t - 2 t^2) = -10 t + 1.5 t^2
    /// is smallest at equal speeds, t = 10/3 s (d = -50/3). The headway
    /// 0.9 v(t) - d(t) = 18 + 6.4 t - 1.5 t^2 peaks at 18 + 6.4^2 / 6 higher.
    #[test]
    fn braking_lead_worst_instant_is_at_equal_speeds() {
        let no_headway = Physics {
            t_hmin: 0.0,
            ..simple()
        };
        close(
            no_headway
                .braking(20.0, 10.0, &[], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            5.0 + 50.0 / 3.0,
        );
        let p = simple();
        let need = 18.0 + 6.4 * 6.4 / 6.0;
        close(
            p.braking(20.0, 10.0, &[], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            need,
        );
        // A faster lead moving off: the start is the worst instant (headway).
        close(
            p.braking(20.0, 25.0, &[], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            0.9 * 20.0,
        );
        // Keeping or speeding up never needs more than braking.
        for lead in [Lead::Keep, Lead::Accelerate] {
            assert!(
                p.braking(20.0, 10.0, &[], lead, Instants::Every)
                    .unwrap()
                    .need
                    < need
            );
        }
    }

    /// Checked only at the samples j 0.2 s, the gap of the case above is
    /// smallest at t = 3.4 s: d = -34 + 1.5 * 3.4^2 = -16.66.
    #[test]
    fn sampled_hazards_miss_the_instant_between_samples() {
        let p = Physics {
            t_hmin: 0.0,
            ..simple()
        };
        let b = p.braking(20.0, 10.0, &[], Lead::Brake, Instants::Sampled);
        close(b.unwrap().need, 5.0 + 16.66);
    }

    /// A lead at its floor keeps moving: the gap is smallest when the ego
    /// has slowed to the lead's 0.5 m/s (d = -(v - v_T)^2 / (2 * 4)), not
    /// when it stops.
    #[test]
    fn lead_at_its_floor_keeps_moving() {
        let p = Physics {
            v_t_min: 0.5,
            ..simple()
        };
        close(
            p.braking(20.0, 0.5, &[], Lead::Brake, Instants::Every)
                .unwrap()
                .need,
            5.0 + 19.5 * 19.5 / 8.0,
        );
    }

    /// The closed form against a fine time-stepping simulation (1e-5 s,
    /// exact within a step) on a case with every kind of piece: delay,
    /// standstill within the buffer, the lead settling mid-cycle.
    #[test]
    fn closed_form_agrees_with_fine_time_stepping() {
        let p = Physics {
            k: 2,
            c1: 0.85,
            c2: 0.2,
            w_max: 0.1,
            v_t_min: 0.3,
            ..simple()
        };
        for (v, v_t, buf) in [
            (0.3, 0.35, [2.0, -4.0]),
            (12.0, 3.0, [2.0, 0.5]),
            (30.0, 29.0, [-4.0, 2.0]),
        ] {
            let exact = p
                .braking(v, v_t, &buf, Lead::Brake, Instants::Every)
                .unwrap()
                .need;
            let dt = 1e-5;
            let (mut ve, mut vl, mut d, mut t) = (v, v_t, 0.0f64, 0.0f64);
            let mut need = f64::NEG_INFINITY;
            loop {
                let cycle = (t / p.t_s + 1e-9).floor() as usize;
                let u = if cycle < p.k {
                    buf[p.k - 1 - cycle]
                } else {
                    p.a_min
                };
                need = need.max(p.h_min.max(p.t_hmin * ve) - d);
                if cycle >= p.k && ve == 0.0 {
                    break;
                }
                let a_e = p.ego_accel(u, ve);
                let ve1 = (ve + a_e * dt).max(0.0);
                let vl1 = if vl > p.v_t_min {
                    (vl + p.a_t_min * dt).max(p.v_t_min)
                } else {
                    vl
                };
                d += (vl + vl1) / 2.0 * dt - (ve + ve1) / 2.0 * dt;
                ve = ve1;
                vl = vl1;
                t += dt;
            }
            assert!((exact - need).abs() < 1e-3, "{v} {v_t}: {exact} vs {need}");
        }
    }
}
