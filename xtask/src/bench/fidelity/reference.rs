//! The volume of `S` against a reference `R` of the largest safe set,
//! estimated by Monte Carlo over the ODD.
//!
//! `R` is "the best braking policy": a state is in `R` when the ego,
//! braking fully after its delay ([`Physics::braking`]), reaches no hazard
//! (`h < h_min`, `h < t_hmin v`, `v > v_max`) against every lead of a
//! small adversarial family ([`Lead::ALL`]). Holding speed instead is
//! never better: under standstill, braking gives the lowest ego position
//! and speed at every instant, and every hazard grows with both. `R` is
//! an approximation for measurement only, not certified: continuous
//! motion, hazards at every instant (not only at sampling times), and the
//! sensor range ignored (a lead passing `h_max` is not a hazard).

use super::need::{Instants, Lead, Physics};
use super::set::Set;

/// Why the reference calls a state unsafe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Unsafe {
    /// Braking fully after the delay needs more gap than the state has.
    Gap { lead: Lead, need: f64 },
    /// The buffered commands take the ego above `v_max`.
    Speeding { v_peak: f64 },
    /// Full braking cannot stop the ego.
    NoBraking,
}

/// `None`: the reference, its hazards checked at `instants`, calls
/// `z = [v, v_T, h, a_1..a_k]` safe.
pub fn unsafe_reason(p: &Physics, z: &[f64], instants: Instants) -> Option<Unsafe> {
    let (v, v_t, h) = (z[0], z[1], z[2]);
    for lead in Lead::ALL {
        let Some(b) = p.braking(v, v_t, &z[3..], lead, instants) else {
            return Some(Unsafe::NoBraking);
        };
        if b.v_peak > p.v_max {
            return Some(Unsafe::Speeding { v_peak: b.v_peak });
        }
        if b.need > h {
            return Some(Unsafe::Gap { lead, need: b.need });
        }
    }
    None
}

/// `count` of `of` samples, with a 95 % confidence half-width.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fraction {
    pub count: usize,
    pub of: usize,
}

impl Fraction {
    pub fn value(&self) -> f64 {
        self.count as f64 / self.of.max(1) as f64
    }

    /// Normal approximation; with no hit (or all hits) the rule of three,
    /// `3 / of`, bounds the true fraction (or its complement) at 95 %.
    pub fn half_width(&self) -> f64 {
        let p = self.value();
        let n = self.of.max(1) as f64;
        if self.count == 0 || self.count == self.of {
            3.0 / n
        } else {
            1.96 * (p * (1.0 - p) / n).sqrt()
        }
    }
}

/// A sampled state in `S` that the reference calls unsafe.
pub struct Outlier {
    pub z: Vec<f64>,
    pub why: Unsafe,
}

pub struct Volume {
    /// Samples inside the ODD (`h >= t_hmin v` besides the box).
    pub in_odd: usize,
    /// `|S ∩ R| / |R|`.
    pub covered: Fraction,
    /// `|S \ R| / |S|`.
    pub outside: Fraction,
    /// The same with the reference's hazards checked only at the sampling
    /// instants ([`Instants::Sampled`]).
    pub outside_sampled: Fraction,
    /// The first few samples of `S \ R`.
    pub outliers: Vec<Outlier>,
}

/// SplitMix64: a fixed seed gives the same samples on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// `samples` uniform draws from the ODD's box; those outside the ODD
/// (`h < t_hmin v`) are dropped.
pub fn volume(set: &Set, samples: usize, seed: u64) -> Volume {
    let p = &set.physics;
    let mut rng = Rng(seed);
    let (mut in_odd, mut in_r, mut in_s, mut both, mut outside_sampled) = (0, 0, 0, 0, 0);
    let mut outliers = Vec::new();
    let mut z = vec![0.0; 3 + p.k];
    for _ in 0..samples {
        z[0] = rng.uniform(p.v_min, p.v_max);
        z[1] = rng.uniform(p.v_t_min, p.v_t_max);
        z[2] = rng.uniform(p.h_min, p.h_max);
        for a in &mut z[3..] {
            *a = rng.uniform(p.a_min, p.a_max);
        }
        if z[2] < p.t_hmin * z[0] {
            continue;
        }
        in_odd += 1;
        let why = unsafe_reason(p, &z, Instants::Every);
        let s = set.contains(&z);
        if s && why.is_some() && unsafe_reason(p, &z, Instants::Sampled).is_some() {
            outside_sampled += 1;
        }
        in_r += usize::from(why.is_none());
        in_s += usize::from(s);
        both += usize::from(s && why.is_none());
        if let (true, Some(why)) = (s, why) {
            if outliers.len() < 5 {
                outliers.push(Outlier { z: z.clone(), why });
            }
        }
    }
    Volume {
        in_odd,
        covered: Fraction {
            count: both,
            of: in_r,
        },
        outside: Fraction {
            count: in_s - both,
            of: in_s,
        },
        outside_sampled: Fraction {
            count: outside_sampled,
            of: in_s,
        },
        outliers,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The need's test physics with a one-cycle delay.
    fn physics() -> Physics {
        Physics {
            k: 1,
            ..super::super::need::tests::simple()
        }
    }

    /// Stopped lead, buffer 0: safe from 5 + 20 * 0.2 + 400 / 8 = 59 m on.
    #[test]
    fn reference_is_the_braking_need() {
        let p = physics();
        assert_eq!(
            unsafe_reason(&p, &[20.0, 0.0, 59.01, 0.0], Instants::Every),
            None
        );
        assert!(matches!(
            unsafe_reason(&p, &[20.0, 0.0, 58.99, 0.0], Instants::Every),
            Some(Unsafe::Gap {
                lead: Lead::Brake,
                ..
            })
        ));
        // 39.9 m/s with a_max buffered passes v_max within the cycle.
        assert!(matches!(
            unsafe_reason(&p, &[39.9, 36.0, 200.0, 2.0], Instants::Every),
            Some(Unsafe::Speeding { .. })
        ));
    }

    #[test]
    fn rule_of_three_without_hits() {
        let f = Fraction { count: 0, of: 300 };
        assert_eq!(f.value(), 0.0);
        assert!((f.half_width() - 0.01).abs() < 1e-12);
        let f = Fraction { count: 50, of: 100 };
        assert!((f.half_width() - 1.96 * 0.05).abs() < 1e-12);
    }
}
