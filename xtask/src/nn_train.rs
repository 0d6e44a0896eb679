//! Training of the case study's neural-network ACC (paper section V: one
//! hidden layer of 30 ReLU neurons, output the command), repaired with the
//! exact verifier's counterexamples until it is proved safe on vhc1's
//! certified set (docs/network-repair.md).
//!
//! * **Inputs `(v, v_T, h, a_1)`.** vhc1 has a one-cycle delay, so its safe
//!   set `S` lives in `(v, v_T, h, a_1)`. A network of `(v, v_T, h)` alone
//!   must give, at each `x = (v, v_T, h)`, one command admissible for
//!   *every* `a_1` of `S`'s slice at `x`. Each lifted row is affine in `a_1`
//!   and the slice is an interval, so that holds exactly when the command is
//!   admissible at both ends of the slice ([`SafeTarget::a1_free_interval`]).
//!   At the corner `h = h_min` with ego and lead crawling the two intervals
//!   are disjoint (test `no_a1_free_command_at_the_corner`): no network of
//!   `(v, v_T, h)` is safe on vhc1's set, so the network also reads `a_1`
//!   (the input map's source `a_1`, docs/network-format.md).
//! * **Teacher.** The robust explicit MPC (`examples/acc-mpc-robust`, the
//!   committed C, safe on `S` by construction) at the same state, moved
//!   [`MARGIN`] inside the admissible interval at an end the actuators do
//!   not saturate (braking margin where the set bounds acceleration).
//! * **Loss (shaping).** Squared error to the label, [`OVER_WEIGHT`] times
//!   heavier toward more acceleration, plus [`HINGE_WEIGHT`] times the
//!   squared distance outside the admissible interval (shrunk by
//!   [`HINGE_KEEP`] at ends the actuators do not saturate).
//! * **Repair.** Train; falsify on fixed states of `S` (uniform and its
//!   corner); when nothing is found, run the exact verifier (step 3 of the
//!   three-step check, `portcheck::network::verify`) on vhc1; add the
//!   violating states and their neighbours to the data; continue training
//!   from the previous round; repeat until SAFE or [`ROUNDS`] rounds. The
//!   added states are committed (`nn/repair.json`), so `--check` replays the
//!   trainings from them (no falsification) and re-runs the verifier once.
//!
//! Plain Rust: splitmix64 seed, He initialisation, Adam, fixed-order
//! mini-batches, one thread: the files are reproducible byte for byte.

use crate::mpc::regions::Rng;
use crate::mpc::robust::DEFAULT_SET;
use crate::mpc::{workspace_root, Design, T_HD, V_D};
use anyhow::{bail, Context, Result};
use portcheck::config::model::Model;
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::Params;
use portcheck::geometry::admissible::Admissible;
use portcheck::network::verify::{verify, NetVerifyOptions};
use portcheck::network::Network;
use portcheck::safeset::SafeSet;
use portcheck_results::verdict::Verdict;
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

/// Hidden neurons (paper: 30).
pub const HIDDEN: usize = 30;
/// Inputs `(v, v_T, h, a_1)`.
const NI: usize = 4;
const SEED: u64 = 0xACC0_2024;
/// Extra weight of errors toward more acceleration than the teacher.
const OVER_WEIGHT: f64 = 4.0;
/// Weight of the squared distance outside the admissible interval.
const HINGE_WEIGHT: f64 = 100.0;
/// Distance of a label from an unsaturated end of the admissible interval [m/s^2].
const MARGIN: f64 = 0.3;
/// Distance the hinge keeps from such an end (at most a quarter of the width).
const HINGE_KEEP: f64 = 0.05;
/// Budget of repair rounds (trainings).
pub const ROUNDS: usize = 80;
/// Fixed states of `S` each round's falsification evaluates.
const FALSIFY_STATES: usize = 200_000;
/// Most falsified states added per round (largest violations first).
const MAX_FALSIFIED: usize = 128;
/// Half-widths of the neighbourhood grid around an added state (v, v_T, h).
const NEIGHBOURHOOD: [f64; NI] = [0.05, 0.05, 0.1, 0.05];
/// Samples of the corner of crawling vehicles at `h_min` added to the uniform ones.
const CORNER_SAMPLES: usize = 4000;
/// Times each added state's neighbourhood enters the data.
const REPAIR_WEIGHT: usize = 4;
/// Step 3 gives up after this long in a repair round.
const VERIFY_TIMEOUT_S: u64 = 300;

/// Size of one training run.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    pub samples: usize,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
}

impl Config {
    pub const DEFAULT: Config = Config {
        samples: 32_000,
        epochs: 300,
        batch: 128,
        lr: 3e-3,
    };
    /// A repair round: continue from the previous round's network.
    pub const REPAIR: Config = Config {
        samples: 0,
        epochs: 60,
        batch: 128,
        lr: 1e-3,
    };
}

/// A network `y = W2 relu(W1 x + b1) + b2` on raw SI inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Net {
    pub w1: Vec<[f64; NI]>,
    pub b1: Vec<f64>,
    pub w2: Vec<f64>,
    pub b2: f64,
}

impl Net {
    pub fn eval(&self, x: &[f64; NI]) -> f64 {
        let mut y = self.b2;
        for j in 0..self.b1.len() {
            let z = self.b1[j] + (0..NI).map(|i| self.w1[j][i] * x[i]).sum::<f64>();
            if z > 0.0 {
                y += self.w2[j] * z;
            }
        }
        y
    }

    /// The file of the networks contract (`portcheck.network/1`).
    pub fn to_json(&self) -> String {
        let v = json!({
            "schema": "portcheck.network/1",
            "inputs": ["v", "v_T", "h", "a_1"],
            "layers": [
                {
                    "weights": self.w1.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
                    "bias": self.b1,
                    "activation": "relu",
                },
                {
                    "weights": [self.w2],
                    "bias": [self.b2],
                    "activation": "identity",
                },
            ],
        });
        serde_json::to_string_pretty(&v).expect("plain numbers serialise") + "\n"
    }
}

/// A labelled state: the label `y` and the interval `[lo, hi]` the loss
/// keeps the output in (infinite at an end the actuators saturate).
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub x: [f64; NI],
    pub y: f64,
    pub lo: f64,
    pub hi: f64,
}

/// vhc1's certified set and its lifted rows (unshrunk, as step 3 checks them).
pub struct SafeTarget {
    pub model: Model,
    pub set: SafeSet,
    pub adm: Admissible,
}

impl SafeTarget {
    pub fn load(root: &Path) -> Result<SafeTarget> {
        let path = root.join(DEFAULT_SET);
        let design = Design::case_study(root)?;
        let set = SafeSet::load_for(&path, &design.vhc)
            .with_context(|| format!("loading the safe set {}", path.display()))?;
        let model = Model::new(&design.vhc);
        let adm = Admissible::new(&model, &set.a, &set.b);
        Ok(SafeTarget { model, set, adm })
    }

    /// The interval of `a_1` with `(x, a_1)` in `S` (`None`: `x` is not in
    /// `S`'s projection).
    #[cfg(test)]
    pub fn slice(&self, x: &[f64; 3]) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for (row, b) in self.set.a.iter().zip(&self.set.b) {
            let rest = (0..3).map(|i| row[i] * x[i]).sum::<f64>() - b;
            let c = row[3];
            if c > 0.0 {
                hi = hi.min(-rest / c);
            } else if c < 0.0 {
                lo = lo.max(-rest / c);
            } else if rest > 0.0 {
                return None;
            }
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// `J(x)`: the saturated commands admissible at `x` for every `a_1` of
    /// the slice. Each lifted row is affine in `a_1`, so the ends of the
    /// slice are the worst cases.
    #[cfg(test)]
    pub fn a1_free_interval(&self, x: &[f64; 3]) -> Option<(f64, f64)> {
        let (s_lo, s_hi) = self.slice(x)?;
        let at = |a1: f64| self.adm.interval(&[x[0], x[1], x[2], a1]);
        let ((l1, h1), (l2, h2)) = (at(s_lo)?, at(s_hi)?);
        let (lo, hi) = (l1.max(l2), h1.min(h2));
        (lo <= hi).then_some((lo, hi))
    }

    fn a_min(&self) -> f64 {
        self.adm.a_min
    }

    fn a_max(&self) -> f64 {
        self.adm.a_max
    }

    /// How far `sat(a)` lies outside `J(x)` [m/s^2] (0 inside).
    /// The saturated commands that keep `z+` in `S` (`None`: `z` not in `S`).
    pub fn interval(&self, z: &[f64; NI]) -> Option<(f64, f64)> {
        if !self.set.contains(z, 0.0) {
            return None;
        }
        self.adm.interval(z)
    }

    fn miss(&self, x: &[f64; NI], a: f64) -> f64 {
        match self.interval(x) {
            None => f64::INFINITY,
            Some((lo, hi)) => {
                let a = a.clamp(self.a_min(), self.a_max());
                (lo - a).max(a - hi).max(0.0)
            }
        }
    }

    /// The sample of `x`: the teacher's command, moved [`MARGIN`]
    /// inside an end of `J(x)` the actuators do not saturate (`J(x)` has at
    /// most one such end at sampled states of vhc1's set).
    /// Braking below `a_min` or accelerating above `a_max` is left to the
    /// saturation, so such a label is the saturated end and costs nothing beyond it.
    pub fn sample(&self, x: [f64; NI]) -> Option<Sample> {
        let (l, u) = self.interval(&x)?;
        let (a_min, a_max) = (self.a_min(), self.a_max());
        let keep = HINGE_KEEP.min(0.25 * (u - l));
        let mut y = teacher(&x);
        // Past a saturated end the label keeps its margin (a command beyond
        // a_max or a_min is applied as that end, which J(x) then holds).
        let lo = if l > a_min { l } else { f64::NEG_INFINITY };
        let hi = if u < a_max { u } else { f64::INFINITY };
        let m = MARGIN.min(0.5 * (hi - lo));
        y = y.max(lo + m).min(hi - m);
        Some(Sample {
            x,
            y,
            lo: lo + keep,
            hi: hi - keep,
        })
    }

    /// `n` states of `S` drawn uniformly from the ODD box.
    pub fn states(&self, n: usize, seed: u64) -> Vec<[f64; NI]> {
        let v = &self.model.vhc;
        let lo = [v.v_min, v.v_t_min, v.h_min, v.a_min];
        let hi = [v.v_max, v.v_t_max, v.h_max, v.a_max];
        self.states_in(lo, hi, n, seed)
    }

    /// `n` states of `S` in its corner of crawling vehicles at `h_min`, where
    /// the admissible commands are narrowest and uniform samples are rare.
    pub fn corner_states(&self, n: usize, seed: u64) -> Vec<[f64; NI]> {
        let v = &self.model.vhc;
        let lo = [v.v_min, v.v_t_min, v.h_min, v.a_min];
        let hi = [v.v_min + 3.0, v.v_t_min + 3.0, v.h_min + 5.0, v.a_max];
        self.states_in(lo, hi, n, seed)
    }

    /// Uniform states of `S` in a box; every second one is moved onto a face
    /// the verifier checks exactly and uniform samples never hit: a border
    /// of the lead-speed bands (both bands' rows hold there), `a_1` at a
    /// bound of the actuators, or `h = h_min`.
    fn states_in(&self, lo: [f64; NI], hi: [f64; NI], n: usize, seed: u64) -> Vec<[f64; NI]> {
        let borders: Vec<f64> = self
            .adm
            .bands
            .iter()
            .map(|b| b.band.v_t_lo)
            .filter(|&b| b > lo[1] && b < hi[1])
            .collect();
        let v = &self.model.vhc;
        let mut rng = Rng::new(seed);
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let mut x: [f64; NI] = std::array::from_fn(|i| rng.range(lo[i], hi[i]));
            match out.len() % 8 {
                1 | 3 if !borders.is_empty() => {
                    x[1] = borders[rng.next_u64() as usize % borders.len()]
                }
                5 => {
                    x[3] = if rng.uniform() < 0.5 {
                        v.a_min
                    } else {
                        v.a_max
                    }
                }
                7 => x[2] = v.h_min,
                _ => {}
            }
            if self.interval(&x).is_some() {
                out.push(x);
            }
        }
        out
    }

    /// `n` uniform samples of `S` and [`CORNER_SAMPLES`] of its corner.
    pub fn samples(&self, n: usize, seed: u64) -> Vec<Sample> {
        let mut states = self.states(n, seed);
        states.extend(self.corner_states(CORNER_SAMPLES, seed ^ 0x5EED));
        states.into_iter().filter_map(|x| self.sample(x)).collect()
    }

    /// `x` and its neighbours along each axis that lie in `S`.
    fn neighbourhood(&self, x: &[f64; NI]) -> Vec<Sample> {
        let mut out = Vec::new();
        out.extend(self.sample(*x));
        for i in 0..NI {
            for sign in [-1.0, 1.0] {
                let mut y = *x;
                y[i] += sign * NEIGHBOURHOOD[i];
                out.extend(self.sample(y));
            }
        }
        out
    }

    /// States among `states` where the network's saturated command leaves
    /// `J(x)`, largest miss first, at most `max`.
    fn falsify(&self, net: &Net, states: &[[f64; NI]], max: usize) -> (Vec<[f64; NI]>, usize, f64) {
        let mut bad: Vec<(f64, [f64; NI])> = states
            .iter()
            .map(|x| (self.miss(x, net.eval(x)), *x))
            .filter(|(m, _)| *m > 1e-9)
            .collect();
        bad.sort_by(|a, b| b.0.total_cmp(&a.0));
        let (count, worst) = (bad.len(), bad.first().map_or(0.0, |b| b.0));
        (
            bad.into_iter().take(max).map(|(_, x)| x).collect(),
            count,
            worst,
        )
    }

    /// Step 3 of the three-step check on vhc1 (the library's verifier).
    pub fn verify(&self, net: &Net) -> Result<portcheck::network::verify::NetVerifyResult> {
        let file = Path::new(WEIGHTS);
        let net = Network::from_json(file, &net.to_json())?;
        let params = Params {
            v_d: V_D,
            t_hd: T_HD,
            class: ObjectClass::Car,
            extra: Default::default(),
        };
        let opts = NetVerifyOptions {
            timeout: std::time::Duration::from_secs(VERIFY_TIMEOUT_S),
            ..Default::default()
        };
        Ok(verify(
            &net,
            &net.input_map(),
            &params,
            &self.model,
            &self.set,
            &opts,
        ))
    }
}

/// The robust MPC's command at `(v, v_T, h, a_1)` (the committed C).
pub fn teacher(z: &[f64; NI]) -> f64 {
    acc_mpc_robust::acc_mpc_robust_step(z[0], z[1], z[2], z[3])
}

/// Shaped loss and its derivative in the output.
fn loss(y: f64, s: &Sample, a_min: f64, a_max: f64) -> (f64, f64) {
    let e = y - s.y;
    // Beyond a label at or past a saturated end the actuators apply the same command.
    let saturated = (s.y <= a_min + 1e-9 && e < 0.0) || (s.y >= a_max - 1e-9 && e > 0.0);
    let (mut l, mut d) = if saturated {
        (0.0, 0.0)
    } else {
        let w = if e > 0.0 { OVER_WEIGHT } else { 1.0 };
        (w * e * e, 2.0 * w * e)
    };
    let out = if y > s.hi {
        y - s.hi
    } else if y < s.lo {
        y - s.lo
    } else {
        0.0
    };
    l += HINGE_WEIGHT * out * out;
    d += 2.0 * HINGE_WEIGHT * out;
    (l, d)
}

/// Mean shaped loss, and mean squared error of the saturated command
/// (what the design VHC's actuators apply) against the label.
pub fn evaluate(net: &Net, data: &[Sample], a_min: f64, a_max: f64) -> (f64, f64) {
    let (mut l, mut m) = (0.0, 0.0);
    for s in data {
        let y = net.eval(&s.x);
        l += loss(y, s, a_min, a_max).0;
        let e = y.clamp(a_min, a_max) - s.y;
        m += e * e;
    }
    (l / data.len() as f64, m / data.len() as f64)
}

fn gauss(rng: &mut Rng) -> f64 {
    let u1 = rng.uniform().max(1e-300);
    let u2 = rng.uniform();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Normalised parameters of a training run (what a warm start continues from).
pub type Params0 = Vec<f64>;

/// Train on normalised inputs/outputs from the seed, return the network folded to raw SI.
#[cfg(test)]
pub fn train(design: &Design, data: &[Sample], cfg: Config, log: &mut dyn FnMut(&str)) -> Net {
    train_from(design, data, cfg, None, log).0
}

/// Train from `init` (warm start) or from the seed's He initialisation.
pub fn train_from(
    design: &Design,
    data: &[Sample],
    cfg: Config,
    init: Option<&Params0>,
    log: &mut dyn FnMut(&str),
) -> (Net, Params0) {
    let (lo, hi) = design.domain_box();
    let mu: Vec<f64> = (0..NI).map(|i| 0.5 * (lo[i] + hi[i])).collect();
    let sd: Vec<f64> = (0..NI).map(|i| 0.5 * (hi[i] - lo[i])).collect();
    let ys = design.vhc.a_min.abs().max(design.vhc.a_max.abs());
    let (a_min, a_max) = (design.vhc.a_min, design.vhc.a_max);
    let xs: Vec<[f64; NI]> = data
        .iter()
        .map(|s| std::array::from_fn(|i| (s.x[i] - mu[i]) / sd[i]))
        .collect();

    let mut rng = Rng::new(SEED);
    // Parameters: w1 (H x NI), b1 (H), w2 (H), b2.
    let np = HIDDEN * NI + HIDDEN + HIDDEN + 1;
    let mut p = vec![0.0; np];
    let (o_w1, o_b1, o_w2, o_b2) = (
        0,
        HIDDEN * NI,
        HIDDEN * NI + HIDDEN,
        HIDDEN * NI + 2 * HIDDEN,
    );
    for k in 0..HIDDEN * NI {
        p[o_w1 + k] = gauss(&mut rng) * (2.0 / NI as f64).sqrt();
    }
    for k in 0..HIDDEN {
        p[o_w2 + k] = gauss(&mut rng) * (1.0 / HIDDEN as f64).sqrt();
    }
    if let Some(init) = init {
        p.clone_from(init);
    }
    let (mut m1, mut m2) = (vec![0.0; np], vec![0.0; np]);
    let (beta1, beta2, eps) = (0.9_f64, 0.999_f64, 1e-8);
    let mut order: Vec<usize> = (0..data.len()).collect();
    let mut grad = vec![0.0; np];
    let mut step = 0u64;
    let steps_total = (cfg.epochs * data.len().div_ceil(cfg.batch)) as f64;
    for epoch in 0..cfg.epochs {
        // Fisher-Yates with the fixed generator.
        for i in (1..order.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
        let mut epoch_loss = 0.0;
        for chunk in order.chunks(cfg.batch) {
            grad.iter_mut().for_each(|g| *g = 0.0);
            for &k in chunk {
                let x = &xs[k];
                let mut z = [0.0; HIDDEN];
                let mut y = p[o_b2];
                for j in 0..HIDDEN {
                    let zj =
                        p[o_b1 + j] + (0..NI).map(|i| p[o_w1 + j * NI + i] * x[i]).sum::<f64>();
                    z[j] = zj;
                    if zj > 0.0 {
                        y += p[o_w2 + j] * zj;
                    }
                }
                let (l, dl) = loss(y * ys, &data[k], a_min, a_max);
                epoch_loss += l;
                let dy = dl * ys / chunk.len() as f64;
                grad[o_b2] += dy;
                for j in 0..HIDDEN {
                    if z[j] > 0.0 {
                        grad[o_w2 + j] += dy * z[j];
                        let dz = dy * p[o_w2 + j];
                        grad[o_b1 + j] += dz;
                        for i in 0..NI {
                            grad[o_w1 + j * NI + i] += dz * x[i];
                        }
                    }
                }
            }
            step += 1;
            // Cosine decay of the step size to 1% of its start.
            let frac = step as f64 / steps_total;
            let lr = cfg.lr * (0.01 + 0.99 * 0.5 * (1.0 + (std::f64::consts::PI * frac).cos()));
            let (c1, c2) = (1.0 - beta1.powi(step as i32), 1.0 - beta2.powi(step as i32));
            for k in 0..np {
                m1[k] = beta1 * m1[k] + (1.0 - beta1) * grad[k];
                m2[k] = beta2 * m2[k] + (1.0 - beta2) * grad[k] * grad[k];
                p[k] -= lr * (m1[k] / c1) / ((m2[k] / c2).sqrt() + eps);
            }
        }
        if epoch % 50 == 0 || epoch + 1 == cfg.epochs {
            log(&format!(
                "  epoch {epoch}: shaped loss {:.5}",
                epoch_loss / data.len() as f64
            ));
        }
    }
    // Fold the normalisations: x_n = (x - mu) / sd, y = ys * y_n.
    let mut net = Net {
        w1: vec![[0.0; NI]; HIDDEN],
        b1: vec![0.0; HIDDEN],
        w2: vec![0.0; HIDDEN],
        b2: ys * p[o_b2],
    };
    for j in 0..HIDDEN {
        let mut b = p[o_b1 + j];
        for i in 0..NI {
            let w = p[o_w1 + j * NI + i];
            net.w1[j][i] = w / sd[i];
            b -= w * mu[i] / sd[i];
        }
        net.b1[j] = b;
        net.w2[j] = ys * p[o_w2 + j];
    }
    (net, p)
}

/// Paths of the outputs, relative to the workspace root.
pub const WEIGHTS: &str = "examples/acc-nn/nn/weights.json";
pub const README: &str = "examples/acc-nn/nn/README.md";
/// The repair loop's rounds and the states each added (input of `--check`).
pub const REPAIR: &str = "examples/acc-nn/nn/repair.json";

/// One round of the repair loop as committed (no timings: reproducible).
#[derive(Debug, Clone, PartialEq)]
pub struct Round {
    /// Training samples of the round's network.
    pub samples: usize,
    /// Falsified states added after the round (before their neighbourhoods).
    pub falsified: Vec<[f64; NI]>,
    /// The verifier's verdict (`None`: not run, falsification found states).
    pub verdict: Option<String>,
    /// The verifier's counterexample `(v, v_T, h, a_1)`, added with its neighbourhood.
    pub counterexample: Option<Vec<f64>>,
    pub regions: usize,
}

impl Round {
    fn added(&self) -> Vec<[f64; NI]> {
        let mut v = self.falsified.clone();
        v.extend(
            self.counterexample
                .as_ref()
                .map(|z| [z[0], z[1], z[2], z[3]]),
        );
        v
    }
}

fn repair_json(rounds: &[Round]) -> String {
    let v = json!({
        "schema": "portcheck.nn-repair/1",
        "set": DEFAULT_SET,
        "rounds": rounds.iter().map(|r| json!({
            "samples": r.samples,
            "falsified": r.falsified,
            "verdict": r.verdict,
            "counterexample": r.counterexample,
            "regions": r.regions,
        })).collect::<Vec<_>>(),
    });
    serde_json::to_string_pretty(&v).expect("plain numbers serialise") + "\n"
}

fn parse_repair(path: &Path, text: &str) -> Result<Vec<Round>> {
    let v: serde_json::Value = serde_json::from_str(text)
        .with_context(|| format!("{}: not JSON; rerun `cargo xtask nn-train`", path.display()))?;
    let bad = || {
        anyhow::anyhow!(
            "{}: not a portcheck.nn-repair/1 file; rerun `cargo xtask nn-train`",
            path.display()
        )
    };
    let triple = |p: &serde_json::Value| -> Option<[f64; NI]> {
        let a = p.as_array()?;
        (a.len() == NI).then_some(())?;
        Some(std::array::from_fn(|i| a[i].as_f64().unwrap_or(f64::NAN)))
    };
    v["rounds"]
        .as_array()
        .ok_or_else(bad)?
        .iter()
        .map(|r| {
            Ok(Round {
                samples: r["samples"].as_u64().ok_or_else(bad)? as usize,
                falsified: r["falsified"]
                    .as_array()
                    .ok_or_else(bad)?
                    .iter()
                    .map(|p| triple(p).ok_or_else(bad))
                    .collect::<Result<_>>()?,
                verdict: r["verdict"].as_str().map(str::to_string),
                counterexample: r["counterexample"]
                    .as_array()
                    .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect()),
                regions: r["regions"].as_u64().unwrap_or(0) as usize,
            })
        })
        .collect()
}

/// The training data of round `r` (0-based): the base samples and every
/// state added by the rounds before it, each with its neighbourhood.
fn data_for(target: &SafeTarget, base: &[Sample], rounds: &[Round]) -> Vec<Sample> {
    let mut data = base.to_vec();
    for r in rounds {
        for x in r.added() {
            let near = target.neighbourhood(&x);
            // Weighted: a few points against the base samples.
            for _ in 0..REPAIR_WEIGHT {
                data.extend_from_slice(&near);
            }
        }
    }
    data
}

/// Round `i`'s training: the first from the seed, the others continue
/// from the previous round's parameters on the grown data.
fn train_round(
    design: &Design,
    data: &[Sample],
    i: usize,
    prev: Option<&Params0>,
) -> (Net, Params0) {
    let cfg = if i == 0 {
        Config::DEFAULT
    } else {
        Config::REPAIR
    };
    train_from(design, data, cfg, prev, &mut |_| {})
}

fn fmt_state(z: &[f64]) -> String {
    let s: Vec<String> = z.iter().map(|x| format!("{x:.3}")).collect();
    format!("({})", s.join(", "))
}

fn readme(cfg: Config, rounds: &[Round], train: (f64, f64), test: (f64, f64)) -> String {
    let mut s = String::new();
    let w = &mut s;
    writeln!(w, "# Weights of the neural-network ACC\n").unwrap();
    writeln!(
        w,
        "`weights.json` (schema `portcheck.network/1`) and `repair.json` are written by"
    )
    .unwrap();
    writeln!(
        w,
        "`cargo xtask nn-train` (xtask/src/nn_train.rs); do not edit them by hand. The network"
    )
    .unwrap();
    writeln!(
        w,
        "maps raw SI inputs `(v [m/s], v_T [m/s], h [m], a_1 [m/s^2])` to the command [m/s^2]: input"
    )
    .unwrap();
    writeln!(
        w,
        "normalisation and the output scale are folded into the first and last layer.\n"
    )
    .unwrap();
    writeln!(w, "- Architecture: 4 inputs, one hidden layer of {HIDDEN} ReLU neurons, linear output (paper section V).").unwrap();
    writeln!(w, "- Teacher: the robust explicit MPC `examples/acc-mpc-robust` (the committed C) at the same").unwrap();
    writeln!(
        w,
        "  state, moved {MARGIN} m/s^2 inside the commands that `{DEFAULT_SET}` admits there"
    )
    .unwrap();
    writeln!(w, "  (the lifted rows' interval) at an end the actuators do not saturate. The network reads `a_1`:").unwrap();
    writeln!(w, "  at the set's corner `h = h_min` no command of `(v, v_T, h)` alone is admissible for every `a_1`").unwrap();
    writeln!(w, "  (docs/network-repair.md).").unwrap();
    writeln!(w, "- Data: {} states of the set drawn uniformly from the ODD box of vhc1 and {CORNER_SAMPLES} from its corner", cfg.samples).unwrap();
    writeln!(w, "  `v, v_T <= 3 m/s above their minimum, h <= h_min + 5 m` (where the admissible commands are narrowest), seed-fixed,").unwrap();
    writeln!(
        w,
        "  plus the states the repair loop added (below), each with its neighbours"
    )
    .unwrap();
    writeln!(
        w,
        "  (steps {:?} along v, v_T, h, a_1) inside the set, {REPAIR_WEIGHT} times.",
        NEIGHBOURHOOD
    )
    .unwrap();
    writeln!(w, "- Loss (shaping): squared error, {OVER_WEIGHT}x heavier toward more acceleration, plus {HINGE_WEIGHT}x").unwrap();
    writeln!(w, "  the squared distance outside `J(x)` shrunk by {HINGE_KEEP} m/s^2 (at most a quarter of its width)").unwrap();
    writeln!(
        w,
        "  at an end the actuators do not saturate; labels are {MARGIN} m/s^2 inside such an end."
    )
    .unwrap();
    writeln!(w, "- Optimiser: Adam, step {} with cosine decay to 1%, batch {}, {} epochs, He initialisation,", cfg.lr, cfg.batch, cfg.epochs).unwrap();
    writeln!(w, "  splitmix64 seed {SEED:#x}; each repair round continues from the previous round's network for").unwrap();
    writeln!(
        w,
        "  {} epochs at step {} (same decay); single-threaded and fixed-order,",
        Config::REPAIR.epochs,
        Config::REPAIR.lr
    )
    .unwrap();
    writeln!(
        w,
        "  so the files are reproducible byte for byte on the same platform.\n"
    )
    .unwrap();
    writeln!(w, "## Repair rounds\n").unwrap();
    writeln!(w, "Each round trains, falsifies the network on {FALSIFY_STATES} fixed states of the set and {} of its corner (adds up to", FALSIFY_STATES / 4).unwrap();
    writeln!(w, "{MAX_FALSIFIED} where the command leaves `J(x)`) and, when none is found, runs the exact verifier").unwrap();
    writeln!(w, "(step 3 of the three-step check) on vhc1 and adds its counterexample. Budget: {ROUNDS} rounds.\n").unwrap();
    writeln!(w, "| round | training samples | falsified states added | verifier on vhc1 | regions | counterexample (v, v_T, h, a_1) |").unwrap();
    writeln!(w, "|---|---|---|---|---|---|").unwrap();
    for (i, r) in rounds.iter().enumerate() {
        writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} |",
            i + 1,
            r.samples,
            r.falsified.len(),
            r.verdict.as_deref().unwrap_or("not run"),
            if r.verdict.is_some() {
                r.regions.to_string()
            } else {
                "-".into()
            },
            r.counterexample
                .as_deref()
                .map(fmt_state)
                .unwrap_or_else(|| "-".into()),
        )
        .unwrap();
    }
    writeln!(
        w,
        "\nFinal figures of the written (folded) network against its labels, in (m/s^2)^2:\n"
    )
    .unwrap();
    writeln!(
        w,
        "| set | shaped loss | MSE of the saturated command vs label | RMSE [m/s^2] |"
    )
    .unwrap();
    writeln!(w, "|---|---|---|---|").unwrap();
    for (name, (l, m)) in [("training", train), ("held-out", test)] {
        writeln!(w, "| {name} | {l:.5} | {m:.5} | {:.4} |", m.sqrt()).unwrap();
    }
    s
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Retrain the final round from the committed `repair.json`, re-run the
    /// verifier, and fail if a committed file is stale.
    #[arg(long)]
    pub check: bool,
}

/// `cargo xtask nn-train [--check]`.
pub fn run(args: Args) -> Result<()> {
    let root = workspace_root();
    let root = root.as_path();
    let cfg = Config::DEFAULT;
    let t0 = std::time::Instant::now();
    let design = Design::case_study(root)?;
    let target = SafeTarget::load(root)?;
    let base = target.samples(cfg.samples, SEED ^ 1);
    let held = target.samples(cfg.samples, SEED ^ 2);
    eprintln!(
        "{} samples labelled in {:.1} s",
        base.len(),
        t0.elapsed().as_secs_f64()
    );
    let (a_min, a_max) = (design.vhc.a_min, design.vhc.a_max);
    let (net, rounds, data) = if args.check {
        let path = root.join(REPAIR);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}; run `cargo xtask nn-train`", path.display()))?;
        let rounds = parse_repair(&path, &text)?;
        let last = rounds
            .last()
            .context("repair.json has no rounds; run `cargo xtask nn-train`")?;
        // Replay every round's training from the committed states.
        let mut prev: Option<(Net, Params0)> = None;
        let mut data = Vec::new();
        for (i, r) in rounds.iter().enumerate() {
            data = data_for(&target, &base, &rounds[..i]);
            if data.len() != r.samples {
                bail!("{}: round {} trained on {} samples, the committed states give {}; run `cargo xtask nn-train`", path.display(), i + 1, r.samples, data.len());
            }
            prev = Some(train_round(&design, &data, i, prev.as_ref().map(|p| &p.1)));
        }
        let net = prev.expect("at least one round").0;
        let r = target.verify(&net)?;
        let verdict = r.verdict.label();
        eprintln!(
            "step 3 on vhc1: {verdict} ({} regions, {:.1} s)",
            r.stats.regions, r.stats.seconds
        );
        if last.verdict.as_deref() != Some(verdict)
            || (verdict == "SAFE") != matches!(r.verdict, Verdict::Safe)
        {
            bail!("{}: the last round records {:?}, the verifier says {verdict}; run `cargo xtask nn-train`", path.display(), last.verdict);
        }
        (net, rounds, data)
    } else {
        repair(&design, &target, &base, t0)?
    };
    let (tr, te) = (
        evaluate(&net, &data, a_min, a_max),
        evaluate(&net, &held, a_min, a_max),
    );
    for (rel, text) in [
        (WEIGHTS, net.to_json()),
        (REPAIR, repair_json(&rounds)),
        (README, readme(cfg, &rounds, tr, te)),
    ] {
        let path = root.join(rel);
        if args.check {
            if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
                bail!(
                    "{} is stale: run `cargo xtask nn-train` and commit the result",
                    path.display()
                );
            }
            eprintln!("{} is up to date", path.display());
            continue;
        }
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    eprintln!("done in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// The repair loop: returns the last network, the rounds and its training data.
fn repair(
    design: &Design,
    target: &SafeTarget,
    base: &[Sample],
    t0: std::time::Instant,
) -> Result<(Net, Vec<Round>, Vec<Sample>)> {
    let mut probe = target.states(FALSIFY_STATES, SEED ^ 3);
    probe.extend(target.corner_states(FALSIFY_STATES / 4, SEED ^ 4));
    let mut rounds: Vec<Round> = Vec::new();
    let mut prev: Option<Params0> = None;
    loop {
        let data = data_for(target, base, &rounds);
        let t = std::time::Instant::now();
        let (net, p) = train_round(design, &data, rounds.len(), prev.as_ref());
        prev = Some(p);
        let train_s = t.elapsed().as_secs_f64();
        let (falsified, count, worst) = target.falsify(&net, &probe, MAX_FALSIFIED);
        let mut round = Round {
            samples: data.len(),
            falsified,
            verdict: None,
            counterexample: None,
            regions: 0,
        };
        let mut verify_s = 0.0;
        if round.falsified.is_empty() {
            let r = target.verify(&net)?;
            verify_s = r.stats.seconds;
            round.verdict = Some(r.verdict.label().to_string());
            round.regions = r.stats.regions;
            if let Verdict::Unsafe { counterexample } = &r.verdict {
                round.counterexample = Some(counterexample.state.clone());
            }
        }
        eprintln!(
            "round {}: {} samples, trained in {train_s:.1} s, {count} violations (worst {worst:.3} m/s^2), {} added, verifier {} ({} regions, {verify_s:.1} s){}; {:.0} s so far",
            rounds.len() + 1,
            round.samples,
            round.falsified.len(),
            round.verdict.as_deref().unwrap_or("not run"),
            round.regions,
            round.counterexample.as_deref().map(|z| format!(" at {}", fmt_state(z))).unwrap_or_default(),
            t0.elapsed().as_secs_f64()
        );
        let finished = round.verdict.as_deref().is_some_and(|v| v != "UNSAFE");
        rounds.push(round);
        if finished || rounds.len() == ROUNDS {
            return Ok((net, rounds, data));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> std::path::PathBuf {
        workspace_root()
    }

    #[test]
    fn training_is_deterministic_and_learns() {
        let d = Design::case_study(&root()).unwrap();
        let t = SafeTarget::load(&root()).unwrap();
        let data = t.samples(2000, 3);
        let cfg = Config {
            samples: 2000,
            epochs: 30,
            batch: 128,
            lr: 3e-3,
        };
        let a = train(&d, &data, cfg, &mut |_| {});
        let b = train(&d, &data, cfg, &mut |_| {});
        assert_eq!(a.to_json(), b.to_json());
        // Better than the constant mean label under the shaped loss.
        let mean = data.iter().map(|s| s.y).sum::<f64>() / data.len() as f64;
        let constant = Net {
            w1: vec![[0.0; NI]; HIDDEN],
            b1: vec![0.0; HIDDEN],
            w2: vec![0.0; HIDDEN],
            b2: mean,
        };
        let (lc, _) = evaluate(&constant, &data, d.vhc.a_min, d.vhc.a_max);
        let (la, _) = evaluate(&a, &data, d.vhc.a_min, d.vhc.a_max);
        assert!(la < 0.5 * lc, "shaped loss {la} vs constant {lc}");
    }

    /// The labels: in S, the saturated label keeps z+ in S (it lies in the
    /// admissible interval), and the teacher itself is admissible there
    /// (the robust MPC is safe on S by construction).
    #[test]
    fn labels_and_teacher_are_admissible() {
        let t = SafeTarget::load(&root()).unwrap();
        let v = &t.model.vhc;
        for z in t.states(5000, 11) {
            let (lo, hi) = t.interval(&z).unwrap();
            let s = t.sample(z).unwrap();
            let y = s.y.clamp(v.a_min, v.a_max);
            assert!(
                y >= lo && y <= hi,
                "saturated label {y} outside [{lo}, {hi}] at {z:?}"
            );
            let a = teacher(&z).clamp(v.a_min, v.a_max);
            assert!(
                a >= lo - 1e-6 && a <= hi + 1e-6,
                "teacher {a} outside [{lo}, {hi}] at {z:?}"
            );
        }
        // Closer than h_min is outside S.
        assert!(t.interval(&[10.0, 10.0, 1.0, 0.0]).is_none());
    }

    /// The state of vhc1's set where the verifier's counterexample of every
    /// repair round lies (h = h_min, ego and lead crawling): the commands
    /// admissible at the two ends of its a_1 slice do not overlap, so no
    /// network of (v, v_T, h) alone is safe on this set (docs/network-repair.md).
    #[test]
    fn no_a1_free_command_at_the_corner() {
        let t = SafeTarget::load(&root()).unwrap();
        let z = [
            0.4733903982060912,
            0.4777777777776778,
            5.000000000099258,
            -1.0348696897302945,
        ];
        assert!(t.set.contains(&z, 1e-9), "{z:?} is not in S");
        let x = [z[0], z[1], z[2]];
        let (s_lo, s_hi) = t.slice(&x).unwrap();
        let at = |a1: f64| t.adm.interval(&[x[0], x[1], x[2], a1]).unwrap();
        let ((l1, h1), (l2, h2)) = (at(s_lo), at(s_hi));
        eprintln!("slice [{s_lo}, {s_hi}]: I = [{l1}, {h1}] and [{l2}, {h2}]");
        assert!(h1 < l2 || h2 < l1, "the intervals overlap");
        assert!(t.a1_free_interval(&x).is_none());
    }

    #[test]
    fn folded_file_is_the_schema_and_round_trips() {
        let net = Net {
            w1: vec![[0.5, -0.25, 1e-3, 0.1]; HIDDEN],
            b1: vec![0.1; HIDDEN],
            w2: vec![-0.2; HIDDEN],
            b2: 0.3,
        };
        let v: serde_json::Value = serde_json::from_str(&net.to_json()).unwrap();
        assert_eq!(v["schema"], "portcheck.network/1");
        assert_eq!(v["inputs"], json!(["v", "v_T", "h", "a_1"]));
        let l = v["layers"].as_array().unwrap();
        assert_eq!(l[0]["weights"].as_array().unwrap().len(), HIDDEN);
        assert_eq!(l[0]["weights"][0].as_array().unwrap().len(), NI);
        assert_eq!(l[1]["weights"][0].as_array().unwrap().len(), HIDDEN);
        assert_eq!(l[0]["activation"], "relu");
        assert_eq!(l[1]["activation"], "identity");
        assert_eq!(l[1]["bias"][0].as_f64(), Some(0.3));
    }

    #[test]
    fn repair_file_round_trips() {
        let rounds = vec![
            Round {
                samples: 10,
                falsified: vec![[1.0, 2.0, 30.5, -0.5]],
                verdict: None,
                counterexample: None,
                regions: 0,
            },
            Round {
                samples: 37,
                falsified: vec![],
                verdict: Some("SAFE".into()),
                counterexample: Some(vec![1.0, 2.0, 3.0, -1.5]),
                regions: 12,
            },
        ];
        let p = Path::new("repair.json");
        assert_eq!(parse_repair(p, &repair_json(&rounds)).unwrap(), rounds);
        assert!(parse_repair(p, "{}").is_err());
    }
}
