//! The consequence of an UNSAFE (DESIGN.md section 4.1): from the
//! counterexample, admissible lead and disturbance sequences are searched for
//! a hazard within a horizon, each run in closed loop ([`closed_loop`]) on
//! the controller as it ships ([`native`]), after the verdict.
//!
//! The sequences, in order: the lead braking at `a_Tmin` to `v_Tmin` with
//! the disturbance pushing the ego toward it, the counterexample's inputs
//! held, the lead accelerating with the same push, then a deterministic
//! optimiser over piecewise-constant sequences (random starts from a fixed
//! seed, then coordinate steps over each segment's extremes) that minimises
//! the smallest hazard margin ([`closed_loop::margin`]). The earliest hazard
//! of the fixed sequences wins; the optimiser runs only when they find none
//! and stops at its first hazard.
//!
//! A hazard is a fact about the model and the code (a replayed trajectory);
//! `set-exit` only says that this search found none. A counterexample that
//! is a run-time error or a non-finite command has no defined command to
//! continue from: its consequence is `unknown`.

pub mod closed_loop;
pub mod native;

use crate::config::model::Model;
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use closed_loop::{Hazard, Segment};
use native::{Code, Native};
pub use portcheck_results::consequence::{Consequence, Kind, Witness};
use portcheck_results::verdict::{Counterexample, Violated};
use std::path::Path;
use std::time::{Duration, Instant};

/// How far and how hard to search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Driving time searched from the counterexample [s].
    pub horizon_s: f64,
    /// Sequences the optimiser may run.
    pub optimiser_runs: usize,
    pub seed: u64,
    /// Per controller call.
    pub step_timeout: Duration,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            horizon_s: 60.0,
            optimiser_runs: 40,
            seed: 0x5eed,
            step_timeout: Duration::from_secs(10),
        }
    }
}

/// Search the consequence of `cx` for `code` on (`model`, `set`); files under `dir`.
pub fn search(
    model: &Model,
    set: (&SafeSet, &Reach),
    code: Code,
    cx: &Counterexample,
    dir: &Path,
    opts: &Options,
) -> Consequence {
    let t0 = Instant::now();
    let unknown = |reason: String| Consequence {
        kind: Kind::Unknown { reason },
        horizon_s: opts.horizon_s,
        searched: 0,
        seconds: t0.elapsed().as_secs_f64(),
        witness: None,
    };
    match &cx.violated {
        Violated::Containment { .. } => {}
        Violated::NonFiniteCommand => {
            return unknown(
                "the command at the counterexample is not finite: what the vehicle does then is not modelled".into(),
            )
        }
        Violated::RuntimeError { property, .. } => {
            return unknown(format!(
                "the counterexample is a run-time error ({property}): the command there is undefined"
            ))
        }
    }
    if cx.state.len() != model.n {
        return unknown(format!(
            "the counterexample has {} state components, the model {}",
            cx.state.len(),
            model.n
        ));
    }
    let mut ctl = match Native::start(code, model.n, dir, opts.step_timeout) {
        Ok(c) => c,
        Err(e) => return unknown(format!("the controller does not run natively: {e}")),
    };
    let cycles = (opts.horizon_s / model.vhc.t_s).ceil() as usize;
    let mut s = Search {
        model,
        set,
        cx,
        cycles,
        ctl: &mut ctl,
        seen: Vec::new(),
        closest: None,
    };
    let found = s.fixed().or_else(|| s.optimise(opts));
    let searched = s.seen.len();
    let (kind, witness) = match found {
        Some(w) => {
            let hazard = match w.trajectory.end {
                closed_loop::End::Hazard { hazard } => hazard,
                _ => unreachable!("a hazard run ends in its hazard"),
            };
            (
                Kind::Hazard {
                    hazard,
                    t: w.trajectory.duration(),
                    state: w.trajectory.z.last().cloned().unwrap_or_default(),
                },
                Some(w),
            )
        }
        None => match s.closest.take() {
            Some((m, w)) => (
                Kind::SetExit {
                    closest_hazard: m.hazard,
                    closest_margin_m: m.margin,
                    closest_t: m.t,
                },
                Some(w),
            ),
            None => (
                Kind::Unknown {
                    reason: "no sequence could be run".into(),
                },
                None,
            ),
        },
    };
    Consequence {
        kind,
        horizon_s: opts.horizon_s,
        searched,
        seconds: t0.elapsed().as_secs_f64(),
        witness,
    }
}

/// The smallest hazard margin of a run and where.
#[derive(Debug, Clone, Copy)]
struct Closest {
    margin: f64,
    hazard: Hazard,
    t: f64,
}

struct Search<'a> {
    model: &'a Model,
    set: (&'a SafeSet, &'a Reach),
    cx: &'a Counterexample,
    cycles: usize,
    ctl: &'a mut Native,
    /// The (clipped) input sequences already run.
    seen: Vec<Vec<Segment>>,
    closest: Option<(Closest, Witness)>,
}

impl Search<'_> {
    /// Run one sequence (once); its smallest margin, and the witness when it reaches a hazard.
    fn try_run(
        &mut self,
        scenario: String,
        inputs: Vec<Segment>,
    ) -> Option<(f64, Option<Witness>)> {
        let v = &self.model.vhc;
        let inputs: Vec<Segment> = inputs
            .into_iter()
            .map(|s| Segment {
                a_t: s.a_t.clamp(v.a_t_min, v.a_t_max),
                w: s.w.clamp(v.w_min, v.w_max),
                ..s
            })
            .collect();
        if self.seen.contains(&inputs) {
            return None;
        }
        self.seen.push(inputs.clone());
        let tr = closed_loop::run(
            self.model,
            self.set,
            self.ctl,
            self.cx,
            &inputs,
            self.cycles,
        );
        let c =
            tr.z.iter()
                .zip(&tr.t)
                .map(|(z, t)| {
                    let (margin, hazard) = closed_loop::margin(v, z);
                    Closest {
                        margin,
                        hazard,
                        t: *t,
                    }
                })
                .fold(None::<Closest>, |b, c| match b {
                    Some(b) if b.margin <= c.margin => Some(b),
                    _ => Some(c),
                })?;
        let w = Witness {
            scenario,
            inputs,
            trajectory: tr,
        };
        if matches!(w.trajectory.end, closed_loop::End::Hazard { .. }) {
            return Some((c.margin, Some(w)));
        }
        if self
            .closest
            .as_ref()
            .is_none_or(|(b, _)| c.margin < b.margin)
        {
            self.closest = Some((c, w));
        }
        Some((c.margin, None))
    }

    /// The fixed sequences; the earliest hazard among them.
    fn fixed(&mut self) -> Option<Witness> {
        let v = &self.model.vhc;
        let cx = self.cx;
        let push = if v.w_max > 0.0 {
            format!(
                "the disturbance pushing the ego toward it (w = {} m/s^2)",
                v.w_max
            )
        } else {
            "no disturbance".into()
        };
        let seqs = [
            (
                format!(
                    "the lead braking at {} m/s^2 to {:.2} m/s, {push}",
                    v.a_t_min, v.v_t_min
                ),
                v.a_t_min,
                v.w_max,
            ),
            (
                format!(
                    "the counterexample's lead acceleration ({:.3} m/s^2) and disturbance ({:.3} m/s^2) held",
                    cx.a_t, cx.w
                ),
                cx.a_t,
                cx.w,
            ),
            (
                format!(
                    "the lead accelerating at {} m/s^2 up to {:.1} m/s, {push}",
                    v.a_t_max, v.v_t_max
                ),
                v.a_t_max,
                v.w_max,
            ),
        ];
        let mut best: Option<Witness> = None;
        for (scenario, a_t, w) in seqs {
            if let Some((_, Some(h))) = self.try_run(scenario, vec![Segment { from: 1, a_t, w }]) {
                if best
                    .as_ref()
                    .is_none_or(|b| h.trajectory.duration() < b.trajectory.duration())
                {
                    best = Some(h);
                }
            }
        }
        best
    }

    /// Piecewise-constant sequences of four segments minimising the margin.
    fn optimise(&mut self, opts: &Options) -> Option<Witness> {
        const SEGMENTS: usize = 4;
        let v = self.model.vhc.clone();
        let cycles = self.cycles.max(1);
        let mut rng = XorShift(opts.seed | 1);
        let a_choices = [v.a_t_min, v.a_t_max, 0.5 * (v.a_t_min + v.a_t_max)];
        let w_choices = [v.w_max, v.w_min];
        let random = |rng: &mut XorShift| -> Vec<Segment> {
            let mut from: Vec<usize> = (0..SEGMENTS - 1)
                .map(|_| 1 + (rng.next() as usize) % cycles)
                .collect();
            from.push(1);
            from.sort_unstable();
            from.into_iter()
                .map(|f| Segment {
                    from: f,
                    a_t: match rng.next() % 3 {
                        0 => v.a_t_min,
                        1 => v.a_t_max,
                        _ => v.a_t_min + (v.a_t_max - v.a_t_min) * rng.unit(),
                    },
                    w: match rng.next() % 4 {
                        0 | 1 => v.w_max,
                        2 => v.w_min,
                        _ => v.w_min + (v.w_max - v.w_min) * rng.unit(),
                    },
                })
                .collect()
        };
        let describe = |inputs: &[Segment]| -> String {
            let parts: Vec<String> = inputs
                .iter()
                .map(|s| {
                    format!(
                        "from {:.1} s a_T = {:.2}, w = {:.3}",
                        s.from as f64 * v.t_s,
                        s.a_t,
                        s.w
                    )
                })
                .collect();
            format!(
                "the lead and disturbance piecewise constant ({})",
                parts.join("; ")
            )
        };
        let mut budget = opts.optimiser_runs;
        let mut best: Option<(f64, Vec<Segment>)> = None;
        // Random starts: half of the budget (a repeated sequence costs one try, not a run).
        let mut tries = 0;
        while budget > opts.optimiser_runs / 2 && tries < 4 * opts.optimiser_runs {
            tries += 1;
            let seq = random(&mut rng);
            if let Some((m, hit)) = self.try_run(describe(&seq), seq.clone()) {
                budget -= 1;
                if hit.is_some() {
                    return hit;
                }
                if best.as_ref().is_none_or(|(b, _)| m < *b) {
                    best = Some((m, seq));
                }
            }
        }
        // Coordinate steps from the best start: each segment to each extreme.
        let (mut best_m, mut seq) = best?;
        let mut improved = true;
        while improved && budget > 0 {
            improved = false;
            for i in 0..seq.len() {
                for &a_t in &a_choices {
                    for &w in &w_choices {
                        if budget == 0 {
                            return None;
                        }
                        let mut cand = seq.clone();
                        cand[i].a_t = a_t;
                        cand[i].w = w;
                        if let Some((m, hit)) = self.try_run(describe(&cand), cand.clone()) {
                            budget -= 1;
                            if hit.is_some() {
                                return hit;
                            }
                            if m < best_m {
                                (best_m, seq) = (m, cand);
                                improved = true;
                            }
                        }
                    }
                }
            }
        }
        None
    }
}

/// A small deterministic generator (xorshift64).
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}
