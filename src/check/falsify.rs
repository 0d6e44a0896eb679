//! Fast falsification: before any proof, run the natively compiled
//! controller on many states of the safe set and look for a violation.
//!
//! States, per band of lead speeds (`S` intersected with the band):
//! vertices (LP maxima along the axes and along random directions), points on
//! facets (end points of hit-and-run chords) and interior points (hit-and-run
//! from the centre of the vertices). Every state is checked to lie in `S`
//! exactly (in double) before it is used, so a violation found here is a
//! violation at a state of `S`. Nothing found proves nothing: the proof is
//! [`crate::check`].

use crate::check::cells::CellVerdict;
use crate::check::replay::{judge, Judgement, Replay, ReplayError, Stop};
use crate::config::model::{Model, VT};
use crate::geometry::lp;
use crate::geometry::target::Target;
use portcheck_results::render;
use portcheck_results::verdict::Verdict;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// A small deterministic generator (SplitMix64): reproducible samples.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e3779b97f4a7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Roughly normal (sum of uniforms), for random directions.
    pub fn normal(&mut self) -> f64 {
        (0..6).map(|_| self.unit()).sum::<f64>() - 3.0
    }
}

/// `{z : rows z <= rhs}`.
#[derive(Debug, Clone)]
pub struct Polytope {
    pub rows: Vec<Vec<f64>>,
    pub rhs: Vec<f64>,
}

impl Polytope {
    pub fn contains(&self, z: &[f64]) -> bool {
        self.rows
            .iter()
            .zip(&self.rhs)
            .all(|(r, b)| r.iter().zip(z).map(|(x, y)| x * y).sum::<f64>() <= *b)
    }

    /// The chord `{x + t d}` inside the polytope: `[t_lo, t_hi]`.
    fn chord(&self, x: &[f64], d: &[f64]) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for (r, b) in self.rows.iter().zip(&self.rhs) {
            let rd: f64 = r.iter().zip(d).map(|(p, q)| p * q).sum();
            let slack = b - r.iter().zip(x).map(|(p, q)| p * q).sum::<f64>();
            if rd > 1e-300 {
                hi = hi.min(slack / rd);
            } else if rd < -1e-300 {
                lo = lo.max(slack / rd);
            }
        }
        (lo, hi)
    }
}

/// `S` intersected with the ODD box and with each band of lead speeds.
pub fn band_polytopes(model: &Model, a: &[Vec<f64>], b: &[f64]) -> Vec<Polytope> {
    let (odd_rows, odd_rhs) = model.odd();
    model
        .bands()
        .iter()
        .map(|band| {
            let mut rows = a.to_vec();
            let mut rhs = b.to_vec();
            rows.extend(odd_rows.iter().cloned());
            rhs.extend(odd_rhs.iter().copied());
            let mut up = vec![0.0; model.n];
            up[VT] = 1.0;
            let mut down = vec![0.0; model.n];
            down[VT] = -1.0;
            rows.push(up);
            rhs.push(band.v_t_hi);
            rows.push(down);
            rhs.push(-band.v_t_lo);
            Polytope { rows, rhs }
        })
        .collect()
}

/// Pull `x` towards `centre` until it is inside (in double); `None` if that fails.
fn inside(p: &Polytope, x: Vec<f64>, centre: &[f64]) -> Option<Vec<f64>> {
    let mut t = 1e-12;
    let mut y = x;
    for _ in 0..12 {
        if p.contains(&y) {
            return Some(y);
        }
        y = y.iter().zip(centre).map(|(a, c)| a + (c - a) * t).collect();
        t *= 10.0;
    }
    None
}

/// About `count` states of `S` (spread over the bands), deterministic in `seed`.
pub fn samples(model: &Model, a: &[Vec<f64>], b: &[f64], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let n = model.n;
    let mut rng = Rng::new(seed);
    let polys = band_polytopes(model, a, b);
    let per_band = count / polys.len().max(1) + 1;
    let mut out = Vec::with_capacity(count + 16);
    for p in &polys {
        // Vertices: axes both ways, then random directions.
        let n_dirs = (2 * n + per_band / 20).min(2 * n + 64);
        let mut verts = Vec::new();
        for k in 0..n_dirs {
            let c: Vec<f64> = if k < 2 * n {
                (0..n)
                    .map(|j| {
                        if j == k / 2 {
                            if k % 2 == 0 {
                                1.0
                            } else {
                                -1.0
                            }
                        } else {
                            0.0
                        }
                    })
                    .collect()
            } else {
                let s = model.scale();
                (0..n).map(|j| rng.normal() / s[j]).collect()
            };
            if let lp::Solution::Optimal { x, .. } = lp::maximize(&c, &p.rows, &p.rhs) {
                verts.push(x);
            }
        }
        if verts.is_empty() {
            continue; // S misses this band (or the LP failed): nothing to sample
        }
        let centre: Vec<f64> = (0..n)
            .map(|j| verts.iter().map(|v| v[j]).sum::<f64>() / verts.len() as f64)
            .collect();
        if !p.contains(&centre) {
            continue;
        }
        for v in verts {
            if let Some(v) = inside(p, v, &centre) {
                out.push(v);
            }
        }
        out.push(centre.clone());
        // Hit-and-run: chord end points lie on facets, chord points inside.
        let mut x = centre.clone();
        let scale = model.scale();
        let mut made = 0;
        while made < per_band {
            let d: Vec<f64> = (0..n).map(|j| rng.normal() * scale[j]).collect();
            let (lo, hi) = p.chord(&x, &d);
            if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
                made += 1;
                continue;
            }
            let at = |t: f64| {
                x.iter()
                    .zip(&d)
                    .map(|(a, b)| a + t * b)
                    .collect::<Vec<f64>>()
            };
            if made % 4 == 0 {
                if let Some(e) = inside(p, at(if rng.unit() < 0.5 { lo } else { hi }), &centre) {
                    out.push(e);
                }
            }
            let y = at(lo + (hi - lo) * rng.unit());
            if let Some(y) = inside(p, y, &centre) {
                out.push(y.clone());
                x = y;
            }
            made += 1;
        }
    }
    out
}

/// What the native search found at a state of `S`.
#[derive(Debug, Clone, PartialEq)]
pub enum Finding {
    /// The command violates `S` (or is not finite): `judgement` is `Violated`.
    Violation {
        state: Vec<f64>,
        command: f64,
        judgement: Judgement,
    },
    /// The program crashed at this state (a run-time error, natively).
    Crash { state: Vec<f64>, message: String },
    /// The controller did not return at this state in time.
    Hang { state: Vec<f64> },
}

impl Finding {
    /// One line for a person: what was found, and where.
    pub fn describe(&self) -> String {
        match self {
            Finding::Violation {
                state,
                command,
                judgement,
            } => format!(
                "a violation at {} (command {command:e}{})",
                render::state(state),
                match judgement {
                    Judgement::Violated { violated, .. } =>
                        format!(", {}", render::violated(violated)),
                    _ => String::new(),
                }
            ),
            Finding::Crash { state, message } => {
                format!("a crash at {}: {message}", render::state(state))
            }
            Finding::Hang { state } => {
                format!("no return in time at {}", render::state(state))
            }
        }
    }
}

/// Run the controller on `states`; the worst violation (or the first crash).
pub fn search(
    model: &Model,
    target: &Target,
    replay: &Replay,
    states: &[Vec<f64>],
    tol: f64,
    timeout: Duration,
) -> Result<Option<Finding>, ReplayError> {
    let batch = replay.run(states, timeout)?;
    let mut worst: Option<(f64, Finding)> = None;
    for (z, &cmd) in states.iter().zip(&batch.commands) {
        if let j @ Judgement::Violated { .. } = judge(model, target, z, cmd, tol) {
            let size = match &j {
                Judgement::Violated {
                    violated: portcheck_results::verdict::Violated::Containment { excess, .. },
                    ..
                } => *excess,
                _ => f64::INFINITY,
            };
            if worst.as_ref().is_none_or(|(s, _)| size > *s) {
                worst = Some((
                    size,
                    Finding::Violation {
                        state: z.clone(),
                        command: cmd,
                        judgement: j,
                    },
                ));
            }
        }
    }
    if let Some((_, f)) = worst {
        return Ok(Some(f));
    }
    Ok(match batch.stop {
        Stop::Done => None,
        Stop::Crashed { at, message } => Some(Finding::Crash {
            state: states[at].clone(),
            message,
        }),
        Stop::Hung { at } => Some(Finding::Hang {
            state: states[at].clone(),
        }),
    })
}

/// Falsification as the first stage of [`super::check`].
impl<'a> super::CellProof<'a> {
    pub(super) fn falsify(&self) -> Option<Verdict> {
        if self.opts.falsify_samples == 0 {
            return None;
        }
        let t = Instant::now();
        let set = &self.job.set;
        let states = crate::check::falsify::samples(
            self.model(),
            &set.a,
            &set.b,
            self.opts.falsify_samples,
            0x5eed,
        );
        self.stats
            .falsify_states
            .store(states.len(), Ordering::Relaxed);
        (self.progress)(&format!("falsify: {} states of S", states.len()));
        // The whole batch may take a while for a slow controller: one timeout per 1000 states.
        let budget = self.opts.timeout * (1 + states.len() as u32 / 1000);
        let found = crate::check::falsify::search(
            self.model(),
            &self.geo.target,
            &self.replay,
            &states,
            self.opts.tol,
            budget,
        );
        // Nothing wrong with the plain build: the same states under the
        // sanitizers and FP traps find run-time errors natively in seconds.
        let found = match found {
            Ok(None) => match self.checked_replay() {
                Ok(checked) => crate::check::falsify::search(
                    self.model(),
                    &self.geo.target,
                    checked,
                    &states,
                    self.opts.tol,
                    budget * 4,
                ),
                Err(e) => {
                    self.note(format!("falsify: no sanitizing replay ({e})"));
                    Ok(None)
                }
            },
            other => other,
        };
        *self.stats.falsify_seconds.lock().unwrap() = t.elapsed().as_secs_f64();
        let finding = match found {
            Ok(f) => f?,
            Err(e) => {
                return Some(Verdict::Inconclusive {
                    reason: format!("native replay failed: {e}"),
                })
            }
        };
        self.note(format!("falsify: found {}", finding.describe()));
        Some(match finding {
            crate::check::falsify::Finding::Violation {
                state,
                command,
                judgement,
            } => match self.confirm_violation(&state, command, judgement) {
                CellVerdict::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
                CellVerdict::Undecided(r) => Verdict::Inconclusive { reason: r },
                CellVerdict::Proved | CellVerdict::Stopped => {
                    unreachable!("a confirmation never proves")
                }
            },
            crate::check::falsify::Finding::Crash { state, message } => {
                match self.confirm_runtime(&state, Some(&message)) {
                    CellVerdict::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
                    CellVerdict::Undecided(r) => Verdict::Inconclusive { reason: r },
                    CellVerdict::Proved | CellVerdict::Stopped => unreachable!(),
                }
            }
            crate::check::falsify::Finding::Hang { state } => {
                match self.confirm_runtime(&state, None) {
                    CellVerdict::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
                    CellVerdict::Undecided(r) => Verdict::Inconclusive { reason: r },
                    CellVerdict::Proved | CellVerdict::Stopped => unreachable!(),
                }
            }
        })
    }

    // ---- supervised controllers -------------------------------------------------
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::vhc::Vhc;

    #[test]
    fn samples_lie_in_the_set_and_cover_bands() {
        let vhc = Vhc {
            v_min: 0.3,
            v_max: 36.0,
            v_t_min: 0.3,
            v_t_max: 36.0,
            ..crate::config::vhc::test_vhc(1)
        };
        let m = Model::new(&vhc);
        let (a, b) = m.odd();
        let s = samples(&m, &a, &b, 600, 1);
        assert!(s.len() > 500, "{}", s.len());
        let all = Polytope { rows: a, rhs: b };
        assert!(s.iter().all(|z| all.contains(z)));
        for band in m.bands() {
            assert!(s
                .iter()
                .any(|z| z[VT] >= band.v_t_lo && z[VT] <= band.v_t_hi));
        }
        // some states on the boundary h = h_min
        assert!(s.iter().any(|z| (z[2] - 5.0).abs() < 1e-6));
    }
}
