//! Training of the case study's neural-network ACC (paper section V: one
//! hidden layer of 30 ReLU neurons, input the physical state `(v, v_T, h)`,
//! output the command).
//!
//! Imitation of the explicit MPC ([`crate::mpc`], computed in memory; the
//! same law as the committed C): the network does not see the buffered
//! command, so each sampled state is labelled with the MPC's *stationary*
//! command, the fixed point `a = MPC(v, v_T, h, a_1 = a)` (what the MPC
//! commands when it repeats itself, as a smooth closed loop does).
//! Shaping: commanding more acceleration than the teacher costs
//! [`OVER_WEIGHT`] times more than commanding less (the unsafe direction),
//! and braking harder than a teacher already at full braking costs nothing
//! (the actuators saturate it).
//!
//! Plain Rust: splitmix64 seed, He initialisation, Adam, fixed-order
//! mini-batches, one thread: the weights file is reproducible byte for byte.

use crate::mpc::regions::Rng;
use crate::mpc::{workspace_root, Design, Explicit};
use anyhow::{bail, Context, Result};
use serde_json::json;
use std::fmt::Write as _;

/// Hidden neurons (paper: 30).
pub const HIDDEN: usize = 30;
/// Inputs `(v, v_T, h)`.
const NI: usize = 3;
const SEED: u64 = 0xACC0_2024;
/// Extra weight of errors toward more acceleration than the teacher.
const OVER_WEIGHT: f64 = 4.0;
/// Bisection steps for the stationary MPC command (interval 6 m/s^2 / 2^40).
const BISECTIONS: usize = 40;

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
        epochs: 500,
        batch: 128,
        lr: 3e-3,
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
            "inputs": ["v", "v_T", "h"],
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

/// A labelled state.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub x: [f64; NI],
    pub y: f64,
}

/// The MPC's stationary command at `(v, v_T, h)` (fixed point in `a_1`).
pub fn teacher(design: &Design, ex: &Explicit, x: &[f64; NI]) -> f64 {
    // g(a) = MPC(x, a) - a is continuous in a (one mode per x, the mpQP law
    // is continuous), >= 0 at a_min and <= 0 at a_max: bisect its root.
    let g = |a: f64| {
        ex.eval(design, &[x[0], x[1], x[2], a])
            .unwrap_or(design.vhc.a_min)
            - a
    };
    let (mut lo, mut hi) = (design.vhc.a_min, design.vhc.a_max);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if g(mid) >= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Largest `|MPC(x, a) - a|` at the labels: how stationary they are.
pub fn fixed_point_residual(design: &Design, ex: &Explicit, data: &[Sample]) -> f64 {
    data.iter()
        .map(|s| {
            (ex.eval(design, &[s.x[0], s.x[1], s.x[2], s.y])
                .unwrap_or(design.vhc.a_min)
                - s.y)
                .abs()
        })
        .fold(0.0, f64::max)
}

pub fn samples(design: &Design, ex: &Explicit, n: usize, seed: u64) -> Vec<Sample> {
    let mut rng = Rng::new(seed);
    design
        .sample_states(&mut rng, n)
        .into_iter()
        .map(|th| {
            let x = [th[0], th[1], th[2]];
            Sample {
                x,
                y: teacher(design, ex, &x),
            }
        })
        .collect()
}

/// Shaped squared error and its derivative in the output.
fn loss(y: f64, label: f64, a_min: f64) -> (f64, f64) {
    let e = y - label;
    if label <= a_min + 1e-9 && e < 0.0 {
        return (0.0, 0.0);
    }
    let w = if e > 0.0 { OVER_WEIGHT } else { 1.0 };
    (w * e * e, 2.0 * w * e)
}

/// Mean shaped loss, and mean squared error of the saturated command
/// (what the design VHC's actuators apply) against the teacher.
pub fn evaluate(net: &Net, data: &[Sample], a_min: f64, a_max: f64) -> (f64, f64) {
    let (mut l, mut m) = (0.0, 0.0);
    for s in data {
        let y = net.eval(&s.x);
        l += loss(y, s.y, a_min).0;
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

/// Train on normalised inputs/outputs, return the network folded to raw SI.
pub fn train(design: &Design, data: &[Sample], cfg: Config, log: &mut dyn FnMut(&str)) -> Net {
    let (lo, hi) = design.domain_box();
    let mu: Vec<f64> = (0..NI).map(|i| 0.5 * (lo[i] + hi[i])).collect();
    let sd: Vec<f64> = (0..NI).map(|i| 0.5 * (hi[i] - lo[i])).collect();
    let ys = design.vhc.a_min.abs().max(design.vhc.a_max.abs());
    let a_min = design.vhc.a_min;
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
                let (l, dl) = loss(y * ys, data[k].y, a_min);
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
    net
}

/// Paths of the outputs, relative to the workspace root.
pub const WEIGHTS: &str = "examples/acc-nn/nn/weights.json";
pub const README: &str = "examples/acc-nn/nn/README.md";

fn readme(cfg: Config, train: (f64, f64), test: (f64, f64), ex: &Explicit, resid: f64) -> String {
    let mut s = String::new();
    writeln!(s, "# Weights of the neural-network ACC\n").unwrap();
    writeln!(
        s,
        "`weights.json` (schema `portcheck.network/1`) is written by `cargo xtask nn-train`"
    )
    .unwrap();
    writeln!(
        s,
        "(xtask/src/nn_train.rs); do not edit it by hand. The file maps raw SI inputs"
    )
    .unwrap();
    writeln!(
        s,
        "`(v [m/s], v_T [m/s], h [m])` to the command [m/s^2]: input normalisation and the"
    )
    .unwrap();
    writeln!(
        s,
        "output scale are folded into the first and last layer.\n"
    )
    .unwrap();
    writeln!(s, "- Architecture: 3 inputs, one hidden layer of {HIDDEN} ReLU neurons, linear output (paper section V).").unwrap();
    writeln!(
        s,
        "- Teacher: the explicit MPC of `examples/acc-mpc` ({} critical regions, {} after merging;\n  computed in memory by the same",
        ex.explored,
        ex.regions.len()
    )
    .unwrap();
    writeln!(s, "  generator as the committed C). The network does not see the buffered command, so each state").unwrap();
    writeln!(s, "  is labelled with the MPC's stationary command, the fixed point `a = MPC(v, v_T, h, a_1 = a)`").unwrap();
    writeln!(
        s,
        "  (bisection in `[a_min, a_max]`; largest residual `|MPC(x, a) - a|` {resid:.1e} m/s^2)."
    )
    .unwrap();
    writeln!(
        s,
        "- Data: {} states drawn uniformly from the ODD of vhc1 (`h >= t_hmin v`), seed-fixed; a second",
        cfg.samples
    )
    .unwrap();
    writeln!(
        s,
        "  independent set of the same size for the held-out figures below."
    )
    .unwrap();
    writeln!(
        s,
        "- Loss (shaping): squared error, {OVER_WEIGHT}x heavier when the network commands more"
    )
    .unwrap();
    writeln!(
        s,
        "  acceleration than the teacher; no loss for braking beyond a teacher at full braking"
    )
    .unwrap();
    writeln!(s, "  (the actuators saturate it).").unwrap();
    writeln!(
        s,
        "- Optimiser: Adam, step {} with cosine decay to 1%, batch {}, {} epochs, He initialisation,",
        cfg.lr, cfg.batch, cfg.epochs
    )
    .unwrap();
    writeln!(
        s,
        "  splitmix64 seed {SEED:#x}; single-threaded and fixed-order, so the file is reproducible"
    )
    .unwrap();
    writeln!(s, "  byte for byte on the same platform.\n").unwrap();
    writeln!(
        s,
        "Final figures of the written (folded) network, in (m/s^2)^2:\n"
    )
    .unwrap();
    writeln!(
        s,
        "| set | shaped loss | MSE of the saturated command vs teacher | RMSE [m/s^2] |"
    )
    .unwrap();
    writeln!(s, "|---|---|---|---|").unwrap();
    for (name, (l, m)) in [("training", train), ("held-out", test)] {
        writeln!(s, "| {name} | {l:.5} | {m:.5} | {:.4} |", m.sqrt()).unwrap();
    }
    s
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Retrain in memory and fail if the committed files are stale.
    #[arg(long)]
    pub check: bool,
}

/// `cargo xtask nn-train [--check]`.
pub fn run(args: Args) -> Result<()> {
    let (root, cfg, check) = (workspace_root(), Config::DEFAULT, args.check);
    let root = root.as_path();
    let t0 = std::time::Instant::now();
    let design = Design::case_study(root)?;
    let ex = design.explicit(&mut |_| {})?;
    let data = samples(&design, &ex, cfg.samples, SEED ^ 1);
    let held = samples(&design, &ex, cfg.samples, SEED ^ 2);
    let resid = fixed_point_residual(&design, &ex, &data);
    eprintln!(
        "teacher: {} regions, {} samples labelled in {:.1} s, fixed-point residual {resid:.1e} m/s^2",
        ex.regions.len(),
        data.len(),
        t0.elapsed().as_secs_f64()
    );
    let net = train(&design, &data, cfg, &mut |m| eprintln!("{m}"));
    let (a_min, a_max) = (design.vhc.a_min, design.vhc.a_max);
    let (tr, te) = (
        evaluate(&net, &data, a_min, a_max),
        evaluate(&net, &held, a_min, a_max),
    );
    eprintln!(
        "trained in {:.1} s: training loss {:.5} (MSE {:.5}), held-out loss {:.5} (MSE {:.5})",
        t0.elapsed().as_secs_f64(),
        tr.0,
        tr.1,
        te.0,
        te.1
    );
    for (rel, text) in [
        (WEIGHTS, net.to_json()),
        (README, readme(cfg, tr, te, &ex, resid)),
    ] {
        let path = root.join(rel);
        if check {
            if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
                bail!(
                    "{} is stale: run `cargo xtask nn-train` and commit the result",
                    path.display()
                );
            }
            eprintln!("{} is up to date", path.display());
            continue;
        }
        std::fs::create_dir_all(path.parent().expect("a file in a directory"))
            .with_context(|| format!("creating {}", path.display()))?;
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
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
        let ex = d.explicit(&mut |_| {}).unwrap();
        let data = samples(&d, &ex, 2000, 3);
        let cfg = Config {
            samples: 2000,
            epochs: 30,
            batch: 128,
            lr: 3e-3,
        };
        let a = train(&d, &data, cfg, &mut |_| {});
        let b = train(&d, &data, cfg, &mut |_| {});
        assert_eq!(a.to_json(), b.to_json());
        // Better than the best constant command.
        let mean = data.iter().map(|s| s.y).sum::<f64>() / data.len() as f64;
        let var = data.iter().map(|s| (s.y - mean).powi(2)).sum::<f64>() / data.len() as f64;
        let (_, mse) = evaluate(&a, &data, d.vhc.a_min, d.vhc.a_max);
        assert!(mse < 0.5 * var, "mse {mse} vs variance {var}");
    }

    #[test]
    fn folded_file_is_the_schema_and_round_trips() {
        let net = Net {
            w1: vec![[0.5, -0.25, 1e-3]; HIDDEN],
            b1: vec![0.1; HIDDEN],
            w2: vec![-0.2; HIDDEN],
            b2: 0.3,
        };
        let v: serde_json::Value = serde_json::from_str(&net.to_json()).unwrap();
        assert_eq!(v["schema"], "portcheck.network/1");
        assert_eq!(v["inputs"], json!(["v", "v_T", "h"]));
        let l = v["layers"].as_array().unwrap();
        assert_eq!(l[0]["weights"].as_array().unwrap().len(), HIDDEN);
        assert_eq!(l[0]["weights"][0].as_array().unwrap().len(), 3);
        assert_eq!(l[1]["weights"][0].as_array().unwrap().len(), HIDDEN);
        assert_eq!(l[0]["activation"], "relu");
        assert_eq!(l[1]["activation"], "identity");
        assert_eq!(l[1]["bias"][0].as_f64(), Some(0.3));
    }

    /// The committed weights are a network of the contract's shape that
    /// follows its teacher (the file is what `cargo xtask nn-train` wrote).
    #[test]
    fn committed_weights_follow_the_teacher() {
        let text = std::fs::read_to_string(root().join(WEIGHTS)).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let l = v["layers"].as_array().unwrap();
        let f = |x: &serde_json::Value| x.as_f64().unwrap();
        let net = Net {
            w1: l[0]["weights"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| std::array::from_fn(|i| f(&r[i])))
                .collect(),
            b1: l[0]["bias"].as_array().unwrap().iter().map(f).collect(),
            w2: l[1]["weights"][0]
                .as_array()
                .unwrap()
                .iter()
                .map(f)
                .collect(),
            b2: f(&l[1]["bias"][0]),
        };
        assert_eq!(
            net.to_json(),
            text,
            "weights.json is not in the writer's canonical form"
        );
        let d = Design::case_study(&root()).unwrap();
        let ex = d.explicit(&mut |_| {}).unwrap();
        let data = samples(&d, &ex, 1000, 99);
        let (_, mse) = evaluate(&net, &data, d.vhc.a_min, d.vhc.a_max);
        assert!(mse < 0.5, "mse {mse}");
    }
}
