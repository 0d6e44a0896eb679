//! The three-step check of a network controller: (1) integration of the
//! deployment code against the weight file, (2) the code-level CBMC check on
//! a reduced network, (3) the region verifier ([`crate::network::verify`]).

use crate::config::model::{Model, VT};
use crate::controller::Params;
use crate::geometry::admissible::Admissible;
use crate::geometry::lp::{self, Solution};
use crate::network::verify::*;
use crate::network::Network;
use crate::safeset::SafeSet;
use portcheck_results::verdict::{Counterexample, Verdict, Violated};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What one step of the three-step check found.
#[derive(Debug, Clone)]
pub struct StepOutcome {
    pub verdict: Verdict,
    pub seconds: f64,
    pub note: String,
}

/// The three steps and the combined verdict (SAFE only if all three are).
#[derive(Debug, Clone)]
pub struct ThreeStepReport {
    pub integration: StepOutcome,
    pub code_level: StepOutcome,
    pub verifier: NetVerifyResult,
    pub verdict: Verdict,
}

/// Inputs of the three-step check of one (network crate, VHC, parameters) job.
pub struct ThreeStep<'a> {
    /// The deployed network (from the weight file).
    pub net: &'a Network,
    /// The small network of the same structure for the code-level check.
    pub reduced: Option<&'a Network>,
    /// Directory with the deployment code `<entry>.c`, `<entry>.h` and `nn_weights.h`.
    pub code_dir: &'a std::path::Path,
    pub entry: &'a str,
    pub params: &'a Params,
    pub model: &'a Model,
    pub set: &'a SafeSet,
    /// Largest |deployment code - weight file| allowed in step 1 [m/s^2].
    pub tolerance: f64,
    /// Scratch directory (under `target/`).
    pub work_dir: &'a std::path::Path,
    pub opts: NetVerifyOptions,
}

/// The code-level engine of step 2 (the CBMC checker): verdict for a unit.
pub type CodeCheck<'a> = &'a (dyn Fn(&crate::controller::CUnit) -> Verdict + Sync);

/// Run (1) integration, (2) code-level check of the deployment code with the
/// reduced network through `code_check` (the CBMC engine), (3) the dedicated
/// verifier on the original network, with native replay. Without
/// `code_check` or a reduced network, step 2 is INCONCLUSIVE and so is the job.
pub fn three_step(job: &ThreeStep, code_check: Option<CodeCheck>) -> ThreeStepReport {
    use crate::network::deploy::Native;
    let t0 = Instant::now();
    let err = |reason: String| StepOutcome {
        verdict: Verdict::Inconclusive { reason },
        seconds: t0.elapsed().as_secs_f64(),
        note: String::new(),
    };
    // Step 1: the deployment code as shipped, natively, vs the weight file.
    let native = Native::build(
        job.code_dir,
        job.entry,
        job.code_dir,
        &job.work_dir.join("native"),
    );
    let integration = match &native {
        Err(e) => err(format!("step 1 (integration): {e}")),
        Ok(native) => integration(job, native, t0),
    };
    // Step 2, first half: the code is the generated code; its rounding.
    let code = code_conformance(job, code_check);
    // Step 3: the dedicated verifier, replaying counterexamples natively.
    let mut opts = job.opts.clone();
    // Without a rounding bound step 2 is not SAFE, so neither is the job;
    // step 3 still looks for a (natively replayed) counterexample.
    opts.command_error = match &code {
        Ok(c) => c.eps,
        Err((_, eps)) => eps.unwrap_or(0.0),
    };
    if let Ok(native) = &native {
        let native = native.clone();
        let p = job.params.clone();
        opts.replay = Some(Arc::new(move |z: &[f64]| {
            native
                .eval(&[Native::arguments(z, &p)])
                .map(|v| v[0])
                .map_err(|e| e.to_string())
        }));
    }
    let replayed = opts.replay.is_some();
    let verifier = verify(
        job.net,
        &job.net.input_map(),
        job.params,
        job.model,
        job.set,
        &opts,
    );
    // Step 2, second half: CBMC on the code with the reduced weights. A
    // counterexample of step 3 that the shipped code replays decides the job
    // alone (UNSAFE whatever step 2 finds), so CBMC is not run for it.
    let code_level = match code {
        Err((outcome, _)) => outcome,
        Ok(_) if replayed && matches!(verifier.verdict, Verdict::Unsafe { .. }) => StepOutcome {
            verdict: Verdict::Inconclusive {
                reason: "step 2 (code-level) not run: step 3 found a counterexample that the deployment code replays".into(),
            },
            seconds: 0.0,
            note: "not run: the counterexample of step 3, replayed natively, decides the job".into(),
        },
        Ok(c) => c.run(job),
    };
    // Combined: any UNSAFE (first in step order), else any INCONCLUSIVE, else SAFE.
    let steps = [&integration.verdict, &code_level.verdict, &verifier.verdict];
    let verdict = steps
        .iter()
        .find(|v| matches!(v, Verdict::Unsafe { .. }))
        .or_else(|| {
            steps
                .iter()
                .find(|v| matches!(v, Verdict::Inconclusive { .. }))
        })
        .map(|v| (*v).clone())
        .unwrap_or(Verdict::Safe);
    ThreeStepReport {
        integration,
        code_level,
        verifier,
        verdict,
    }
}

/// Step 2 with its first half passed: the rounding bound, and what the
/// CBMC half needs.
struct Conformed<'r> {
    eps: f64,
    reduced: &'r Network,
    check: CodeCheck<'r>,
    /// Seconds of the first half (step 3 runs between the halves).
    prepared: f64,
}

/// Step 2, in order: the deployment files are byte for byte what
/// [`deploy::files`] generates for the weight file (so the code is the
/// template's, with its known order of double operations, and the weights
/// are the file's); the rounding of that code on a box around `S` is bounded
/// ([`crate::network::rounding`], also: the command is finite there); CBMC
/// finds no run-time error in the code with the reduced weights header.
/// The first two here: [`Conformed`] (the rounding bound for step 3, and
/// [`Conformed::run`] for CBMC), or the step's outcome when the first two fail or it cannot run (with the
/// rounding bound when that much holds).
fn code_conformance<'r>(
    job: &'r ThreeStep,
    code_check: Option<CodeCheck<'r>>,
) -> Result<Conformed<'r>, (StepOutcome, Option<f64>)> {
    use crate::network::deploy;
    let t0 = Instant::now();
    let err = |reason: String| StepOutcome {
        verdict: Verdict::Inconclusive { reason },
        seconds: t0.elapsed().as_secs_f64(),
        note: String::new(),
    };
    if let Err(e) = deploy::conformance(job.net, job.entry, "<weight file>", job.code_dir) {
        return Err((err(format!("step 2 (code-level): {e}")), None));
    }
    let eps = match state_box(job.set)
        .and_then(|(lo, hi)| crate::network::rounding::command_error(job.net, job.params, &lo, &hi))
    {
        Ok(eps) => eps,
        Err(e) => {
            return Err((
                err(format!(
                    "step 2 (code-level): no rounding bound for the deployment code: {e}"
                )),
                None,
            ))
        }
    };
    let (red, check) = match (job.reduced, code_check) {
        (None, _) => return Err((err("step 2 (code-level) needs a reduced network: set `reduced = \"nn/reduced.json\"` in [package.metadata.portcheck.network]".into()), Some(eps))),
        (_, None) => return Err((err("step 2 (code-level) was not run: no CBMC engine was given".into()), Some(eps))),
        (Some(red), Some(check)) => (red, check),
    };
    Ok(Conformed {
        eps,
        reduced: red,
        check,
        prepared: t0.elapsed().as_secs_f64(),
    })
}

impl Conformed<'_> {
    /// The CBMC half: the deployment code beside the reduced weights header.
    fn run(self, job: &ThreeStep) -> StepOutcome {
        let t1 = Instant::now();
        let seconds = || self.prepared + t1.elapsed().as_secs_f64();
        let dir = job.work_dir.join("reduced");
        // The crate's own code, byte for byte, next to the reduced weights
        // header (a quoted include finds the header beside the .c first).
        let copied =
            crate::network::deploy::write(self.reduced, job.entry, "reduced network", &dir)
                .map_err(|e| e.to_string())
                .and_then(|_| {
                    for f in [format!("{}.c", job.entry), format!("{}.h", job.entry)] {
                        std::fs::copy(job.code_dir.join(&f), dir.join(&f))
                            .map_err(|e| format!("{}: {e}", job.code_dir.join(&f).display()))?;
                    }
                    Ok(())
                });
        if let Err(reason) = copied {
            return StepOutcome {
                verdict: Verdict::Inconclusive {
                    reason: format!("step 2: {reason}"),
                },
                seconds: seconds(),
                note: String::new(),
            };
        }
        let verdict = (self.check)(&code_level_unit(job, &dir));
        let note = format!(
            "generated code of the weight file, rounding bound {:e} m/s^2 on the box of S; reduced network {}",
            self.eps,
            self.reduced.shape()
        );
        StepOutcome {
            verdict,
            seconds: seconds(),
            note,
        }
    }
}

/// A box around `S`: per coordinate the rigorous LP bound
/// ([`lp::upper_bound`]), widened by `1e-6` relative.
pub fn state_box(set: &SafeSet) -> Result<(Vec<f64>, Vec<f64>), String> {
    let n = set.dim();
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        for sign in [1.0, -1.0] {
            let mut c = vec![0.0; n];
            c[j] = sign;
            let big = (vec![-1e7; n], vec![1e7; n]);
            let bound = match lp::maximize(&c, &set.a, &set.b) {
                Solution::Optimal { dual, .. } => {
                    lp::upper_bound(&c, &set.a, &set.b, &dual, &big.0, &big.1)
                }
                _ => f64::INFINITY,
            };
            if !(bound < 1e6) {
                return Err(format!("no bound on coordinate {j} of the safe set"));
            }
            let b = bound + 1e-6 * (1.0 + bound.abs());
            if sign > 0.0 {
                hi[j] = b;
            } else {
                lo[j] = -b;
            }
        }
    }
    Ok((lo, hi))
}

/// The adapter of DESIGN's engines for the generic deployment code.
fn code_level_unit(job: &ThreeStep, weights_dir: &std::path::Path) -> crate::controller::CUnit {
    use crate::network::deploy::c_double;
    let adapter = format!(
        "/* portcheck adapter for the network deployment code */\n#include \"{e}.h\"\ndouble {f}(const double *z)\n{{\n    return {e}(z[0], z[1], z[2], {a1}, {vd}, {th});\n}}\n",
        e = job.entry,
        // The state has a_1 only with a delay; without one the argument is 0.
        a1 = if job.model.n > 3 { "z[3]" } else { "0.0" },
        f = crate::controller::ADAPTER_FN,
        vd = c_double(job.params.v_d),
        th = c_double(job.params.t_hd)
    );
    crate::controller::CUnit {
        name: job.entry.to_string(),
        sources: vec![weights_dir.join(format!("{}.c", job.entry))],
        // The copy of the crate's code beside the reduced weights header; the
        // crate's directory after it for any other header the code includes.
        include_dirs: vec![weights_dir.to_path_buf(), job.code_dir.to_path_buf()],
        defines: Vec::new(),
        adapter,
        reads_previous: false,
    }
}

/// Representative states of each band of S: extreme points in the axis and
/// facet-normal directions (vertices, points on every facet), the centre,
/// and convex combinations of extreme points (inside S).
pub fn representative_states(model: &Model, set: &SafeSet, samples: usize) -> Vec<Vec<f64>> {
    let n = set.dim();
    let mut dirs: Vec<Vec<f64>> = Vec::new();
    for j in 0..n {
        for s in [1.0, -1.0] {
            let mut d = vec![0.0; n];
            d[j] = s;
            dirs.push(d);
        }
    }
    dirs.extend(set.a.iter().cloned());
    let mut out = Vec::new();
    let adm = Admissible::new(model, &set.a, &set.b);
    for br in &adm.bands {
        let mut p = Poly::new(set.a.clone(), set.b.clone());
        let mut e = vec![0.0; n];
        e[VT] = 1.0;
        p = p.with(&e, br.band.v_t_hi, 0.0);
        e[VT] = -1.0;
        p = p.with(&e, -br.band.v_t_lo, 0.0);
        let mut ext = Vec::new();
        for d in &dirs {
            if let Solution::Optimal { x, .. } = lp::maximize(d, &p.rows, &p.rhs) {
                ext.push(x);
            }
        }
        if let Some(c) = chebyshev(&p) {
            ext.push(c);
        }
        if ext.is_empty() {
            continue;
        }
        let mut seed = 0x9e3779b97f4a7c15u64 ^ (out.len() as u64);
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let per_band = samples / adm.bands.len().max(1);
        let mut mixes = Vec::new();
        for _ in 0..per_band {
            let w: Vec<f64> = ext.iter().map(|_| -rnd().ln()).collect();
            let tot: f64 = w.iter().sum();
            let z: Vec<f64> = (0..n)
                .map(|j| ext.iter().zip(&w).map(|(x, wi)| x[j] * wi / tot).sum())
                .collect();
            mixes.push(z);
        }
        out.extend(ext);
        out.extend(mixes);
    }
    out
}

fn integration(
    job: &ThreeStep,
    native: &crate::network::deploy::Native,
    t0: Instant,
) -> StepOutcome {
    let states = representative_states(job.model, job.set, 2000);
    let inputs: Vec<[f64; 6]> = states
        .iter()
        .map(|z| crate::network::deploy::Native::arguments(z, job.params))
        .collect();
    let got = match native.eval(&inputs) {
        Ok(g) => g,
        Err(e) => {
            return StepOutcome {
                verdict: Verdict::Inconclusive {
                    reason: format!("step 1 (integration): {e}"),
                },
                seconds: t0.elapsed().as_secs_f64(),
                note: String::new(),
            }
        }
    };
    let mut worst = 0.0f64;
    for (z, c) in states.iter().zip(&got) {
        let want = job.net.command(z, job.params);
        let diff = (c - want).abs();
        if !c.is_finite() || !(diff <= job.tolerance) {
            let violated = if c.is_finite() {
                Violated::RuntimeError {
                    property: "integration".into(),
                    description: format!("the deployment code returns {c:e} but the weight file gives {want:e} (|difference| {diff:e} > tolerance {:e})", job.tolerance),
                }
            } else {
                Violated::NonFiniteCommand
            };
            let cex = Counterexample {
                state: z.clone(),
                a_t: 0.0,
                w: 0.0,
                command: *c,
                violated,
                replayed: true,
            };
            return StepOutcome {
                verdict: Verdict::Unsafe {
                    counterexample: Box::new(cex),
                },
                seconds: t0.elapsed().as_secs_f64(),
                note: String::new(),
            };
        }
        worst = worst.max(diff);
    }
    StepOutcome {
        verdict: Verdict::Safe,
        seconds: t0.elapsed().as_secs_f64(),
        note: format!(
            "{} representative states, largest |difference| {worst:e} m/s^2",
            states.len()
        ),
    }
}

/// A network controller crate, as the three-step check needs it.
#[derive(Debug, Clone)]
pub struct NetworkCrate {
    pub root: std::path::PathBuf,
    pub entry: String,
    /// Directory of `<entry>.c` (and the deployed `nn_weights.h`).
    pub code_dir: std::path::PathBuf,
    pub meta: crate::network::NetworkMeta,
    pub net: Network,
    pub reduced: Option<Network>,
}

impl NetworkCrate {
    /// Read `entry`, `sources` and the `network` sub-table of
    /// `[package.metadata.portcheck]` from `manifest`, load both networks.
    pub fn load(manifest: &std::path::Path) -> Result<NetworkCrate, crate::network::MetaError> {
        use crate::network::{MetaError, NetworkMeta};
        let meta = NetworkMeta::from_manifest(manifest)?;
        let bad = |message: String| MetaError::Invalid {
            manifest: manifest.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(manifest).map_err(|e| bad(e.to_string()))?;
        let doc: toml::Value = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let pc = doc
            .get("package")
            .and_then(|p| p.get("metadata"))
            .and_then(|m| m.get("portcheck"));
        let entry = pc
            .and_then(|p| p.get("entry"))
            .and_then(|e| e.as_str())
            .ok_or_else(|| bad("[package.metadata.portcheck] needs `entry = \"<C function>\"` (the generated deployment entry point)".into()))?
            .to_string();
        if !crate::config::vhc::is_identifier(&entry) {
            return Err(bad(format!("entry = {entry:?} is not a C identifier")));
        }
        let root = manifest
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .to_path_buf();
        let want = format!("{entry}.c");
        let source = pc
            .and_then(|p| p.get("sources"))
            .and_then(|s| s.as_array())
            .and_then(|a| {
                a.iter()
                    .filter_map(|s| s.as_str())
                    .find(|s| s.ends_with(&want))
            })
            .ok_or_else(|| {
                bad(format!(
                    "`sources` must list the generated deployment code {want:?}"
                ))
            })?;
        // The shipped build compiles the table's sources with its defines:
        // only the generated code alone, with no macro that could rename its
        // identifiers, is the code step 2 relates to the network.
        let build = portcheck_build::c_library::CBuild::from_manifest(manifest)
            .map_err(|e| bad(e.to_string()))?;
        if build.sources.len() != 1 {
            return Err(bad(format!(
                "`sources` of a network controller must be the generated deployment code {want:?} alone (found {} files): \
                 other C in the same library is not checked against the network; build it in another crate",
                build.sources.len()
            )));
        }
        if let Some((name, _)) = build.defines.first() {
            return Err(bad(format!(
                "[package.metadata.portcheck.defines] sets `{name}` for the network deployment code: a macro can change \
                 what the generated code computes; remove the `defines` table of this crate"
            )));
        }
        let code_dir = root
            .join(source)
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_else(|| root.clone());
        let net = meta.load(&root)?;
        let reduced = meta.load_reduced(&root).transpose()?;
        Ok(NetworkCrate {
            root,
            entry,
            code_dir,
            meta,
            net,
            reduced,
        })
    }

    /// The three-step job of this crate for one (VHC model, safe set, parameters).
    pub fn job<'a>(
        &'a self,
        model: &'a Model,
        set: &'a SafeSet,
        params: &'a Params,
        work_dir: &'a std::path::Path,
        opts: NetVerifyOptions,
    ) -> ThreeStep<'a> {
        ThreeStep {
            net: &self.net,
            reduced: self.reduced.as_ref(),
            code_dir: &self.code_dir,
            entry: &self.entry,
            params,
            model,
            set,
            tolerance: self.meta.tolerance,
            work_dir,
            opts,
        }
    }
}

/// Step 2 with CBMC: the deployment code (with the reduced network) called
/// through the adapter on every state of a certified box around `S` (a
/// superset), with all of CBMC's run-time checks, unwinding
/// assertions and "the command is finite". Containment is not asserted: the
/// reduced network is not the controller (step 3 proves containment for the
/// original). CBMC reads the files as the native compiler preprocessed them,
/// after the C checker's refusals ([`crate::check::front::Front`]). A refuted property is reported INCONCLUSIVE naming it, since
/// a run-time error found this way is not replayed natively.
pub fn cbmc_code_check(
    cbmc: crate::cbmc::Cbmc,
    set: SafeSet,
    unwind: u32,
    timeout: Duration,
    work_dir: std::path::PathBuf,
) -> impl Fn(&crate::controller::CUnit) -> Verdict + Sync {
    use crate::cbmc::{Input, RunOptions};
    use crate::network::deploy::c_double;
    move |unit: &crate::controller::CUnit| {
        let n = set.dim();
        let mut h = String::from("/* portcheck step 2: run-time checks of the deployment code on S */\n#include <math.h>\n");
        // Ending the program is a failure, and the inputs come from a name no
        // project defines (as in the checker's harnesses).
        h.push_str(&crate::check::harness::program_end());
        h.push_str(&format!("double {}(const double *z);\ndouble nondet_portcheck_double(void);\nint main(void)\n{{\n    double z[{n}];\n", crate::controller::ADAPTER_FN));
        for i in 0..n {
            h.push_str(&format!("    z[{i}] = nondet_portcheck_double();\n"));
        }
        // A box around S (rigorous LP bounds, widened): a superset keeps the
        // check sound, and box assumptions cost CBMC no float arithmetic
        // (measured: the 197 rows of vhc1's set as assumptions did not finish
        // in 10 minutes even for a 3-2-1 network).
        let (lo, hi) = match state_box(&set) {
            Ok(b) => b,
            Err(e) => {
                return Verdict::Inconclusive {
                    reason: format!("step 2: {e}"),
                }
            }
        };
        for j in 0..n {
            h.push_str(&format!(
                "    __CPROVER_assume(z[{j}] <= {});\n    __CPROVER_assume(z[{j}] >= {});\n",
                c_double(hi[j]),
                c_double(lo[j])
            ));
        }
        h.push_str(&format!("    double a = {}(z);\n    __CPROVER_assert(!__CPROVER_isnand(a) && !__CPROVER_isinfd(a), \"the command is finite\");\n    return 0;\n}}\n", crate::controller::ADAPTER_FN));
        let dir = work_dir.join(format!("step2-{}", unit.name));
        if let Err(e) = std::fs::create_dir_all(&dir) {
            return Verdict::Inconclusive {
                reason: format!("step 2: {}: {e}", dir.display()),
            };
        }
        let (harness, adapter) = (dir.join("harness.c"), dir.join("adapter.c"));
        if let Err(e) =
            std::fs::write(&harness, h).and_then(|_| std::fs::write(&adapter, &unit.adapter))
        {
            return Verdict::Inconclusive {
                reason: format!("step 2: writing the harness: {e}"),
            };
        }
        // CBMC reads the units as the native compiler preprocessed them, with
        // the checker's refusals (check::front): no -I/-D, no preprocessor of its own.
        let front = crate::check::front::GotoTools::locate(&cbmc.path).and_then(|goto| {
            crate::check::front::Front::prepare(
                unit,
                &adapter,
                &dir.join("front"),
                &dir.join("goto-objects"),
                &goto,
            )
        });
        let files = match front.and_then(|f| f.files(&harness, None)) {
            Ok(files) => files,
            Err(reason) => {
                return Verdict::Inconclusive {
                    reason: format!("step 2 (code-level): {reason}"),
                }
            }
        };
        let input = Input {
            files,
            include_dirs: vec![],
            defines: vec![],
            entry: "main".into(),
        };
        let out = cbmc.run(&input, &RunOptions::new(timeout, unwind, None));
        if out.proved() {
            return Verdict::Safe;
        }
        let failed: Vec<String> = out
            .failures()
            .iter()
            .map(|p| format!("{} ({})", p.id, p.description))
            .collect();
        let reason = if failed.is_empty() {
            format!(
                "step 2 (code-level, CBMC): no proof: {}",
                out.problem()
                    .unwrap_or_else(|| "CBMC neither proved nor refuted".into())
            )
        } else {
            format!("step 2 (code-level, CBMC) refutes {} in the deployment code (not replayed natively)", failed.join(", "))
        };
        Verdict::Inconclusive { reason }
    }
}
