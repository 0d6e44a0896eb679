//! Benchmark of the dedicated network verifier (step 3): time per VHC.
//! `cargo bench --bench netverify` prints a table. Networks: the ARCH-COMP
//! ACC controller (5 x 20 ReLU) and, when present, the case-study network
//! (examples/acc-nn/nn/weights.json); sets: the committed safe sets
//! `vhc/<vhc>.car.safeset.json`; where a set is missing a stand-in polytope
//! of similar geometry (see `stand_in`, marked `stand-in*`). Enumeration is exhaustive (it does not stop at
//! the first counterexample) so the time is that of a full proof attempt.

use portcheck::config::model::Model;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::controller::Params;
use portcheck::network::verify::{verify, NetVerifyOptions};
use portcheck::network::{Format, Network, NetworkMeta};
use portcheck::safeset::{self, SafeSet};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if std::env::args().any(|a| a == "--cbmc") {
        return cbmc_table(root);
    }
    if std::env::args().any(|a| a == "--step2") {
        return step2_table(root);
    }
    let only: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let mut nets: Vec<(String, Network, Params)> = Vec::new();
    let arch = NetworkMeta::from_manifest(&root.join("examples/arch-comp-acc/Cargo.toml"))
        .expect("arch-comp-acc metadata");
    assert_eq!(arch.format, Format::Polar);
    nets.push((
        "arch-comp-acc 5x20".into(),
        arch.load(&root.join("examples/arch-comp-acc"))
            .expect("ARCH-COMP network"),
        Params {
            v_d: 30.0,
            t_hd: 1.4,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        },
    ));
    let nn = root.join("examples/acc-nn");
    if let Ok(meta) = NetworkMeta::from_manifest(&nn.join("Cargo.toml")) {
        if let Ok(net) = meta.load(&nn) {
            nets.push((
                format!("acc-nn {}", net.shape()),
                net,
                Params {
                    v_d: 130.0 / 3.6,
                    t_hd: 1.8,
                    class: ObjectClass::Car,
                    extra: BTreeMap::new(),
                },
            ));
        }
    }
    let mut notes = Vec::new();
    println!(
        "| network | VHC | set | rows | regions | pieces | LPs (clarabel) | seconds, all regions | seconds to verdict | verdict |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, net, params) in &nets {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        for v in ["vhc1", "vhc2", "vhc3"] {
            let file = vhc::load(&root.join(format!("vhc/{v}.toml"))).expect("VHC file");
            let car = file.class(ObjectClass::Car).expect("car class").clone();
            let model = Model::new(&car);
            let path = root
                .join("vhc")
                .join(safeset::file_name(v, ObjectClass::Car));
            let (set, label) = match SafeSet::load_for(&path, &car) {
                Ok(s) => (s, "rcis"),
                Err(_) => (stand_in(&car, &model), "stand-in*"),
            };
            let opts = NetVerifyOptions {
                exhaustive: true,
                timeout: Duration::from_secs(900),
                ..Default::default()
            };
            let r = verify(net, &net.input_map(), params, &model, &set, &opts);
            let first = verify(
                net,
                &net.input_map(),
                params,
                &model,
                &set,
                &NetVerifyOptions {
                    exhaustive: false,
                    ..opts.clone()
                },
            );
            println!(
                "| {name} | {v} | {label} | {} | {} | {} | {} ({}) | {:.2} | {:.2} | {} |",
                set.a.len(),
                r.stats.regions,
                r.stats.pieces,
                r.stats.lps,
                r.stats.fallback_lps,
                r.stats.seconds,
                first.stats.seconds,
                r.verdict.label()
            );
            match &first.verdict {
                portcheck_results::verdict::Verdict::Unsafe { counterexample: c } => notes.push(format!(
                    "{name} {v} ({label}): z = {:?}, a_T = {:.3}, w = {:.3}, command {:.4} m/s^2, {:?}",
                    c.state, c.a_t, c.w, c.command, c.violated
                )),
                portcheck_results::verdict::Verdict::Inconclusive { reason } => notes.push(format!("{name} {v} ({label}): {reason}")),
                portcheck_results::verdict::Verdict::Safe => {}
            }
        }
    }
    println!();
    for n in notes {
        println!("- {n}");
    }
}

/// Until the certified sets exist: the ODD cut by 98 tangent planes of a
/// braking-distance surface `h >= t_hmin v + (v^2 - v_T^2) / (2 |a_min|)`,
/// so that the geometry (dozens of rows, every row near some states) is
/// like a safe set's. NOT a safe set: verdicts on it mean nothing, the time
/// of the enumeration does.
fn stand_in(v: &portcheck::config::vhc::Vhc, model: &Model) -> SafeSet {
    let (mut a, mut b) = model.odd();
    let n = model.n;
    let brake = v.a_min.abs();
    // Pending commands count as speed they will add: v_eff = v + c1 t_s sum a_j.
    for i in 0..14 {
        let v0 = 2.5 * (i + 1) as f64;
        for vt0 in [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0] {
            let g0 = (v0 * v0 - vt0 * vt0) / (2.0 * brake);
            let (gv, gvt) = (v0 / brake, -vt0 / brake);
            let mut row = vec![0.0; n];
            row[0] = v.t_hmin + gv;
            row[1] = gvt;
            row[2] = -1.0;
            for j in 3..n {
                row[j] = (v.t_hmin + gv) * v.c1 * v.t_s;
            }
            a.push(row);
            b.push(-(g0 - gv * v0 - gvt * vt0));
        }
    }
    SafeSet {
        schema: safeset::SCHEMA.into(),
        vhc: v.name.clone(),
        class: v.class,
        lead_model: v.lead_model,
        state: v.state_names(),
        certificate: safeset::Certificate {
            checked: false,
            margin: 0.0,
            worst_slack: 0.0,
            method: "stand-in for benchmarks, not a safe set".into(),
            set_hash: safeset::set_hash(&a, &b),
        },
        a,
        b,
        params: BTreeMap::new(),
        source_hash: v.source_hash(),
        stats: safeset::Stats {
            iterations: 0,
            seconds: 0.0,
            inequalities: 0,
        },
        semantics: safeset::Semantics::Paper,
    }
}

/// `--cbmc`: bit-precise CBMC on the deployment code alone (no closed loop):
/// "the command is not NaN and bounded" for all (v, v_T, h) in the ODD box of
/// vhc1, with all run-time checks, for the reduced and the full networks.
/// This is the cost that step 3 avoids for the original network.
fn cbmc_table(root: &Path) {
    use portcheck::network::deploy;
    let cbmc = std::env::var("PORTCHECK_CBMC").unwrap_or_else(|_| {
        let home = std::env::var("HOME").unwrap_or_default();
        format!("{home}/.local/share/portcheck/cbmc/bin/cbmc")
    });
    let limit = Duration::from_secs(
        std::env::var("NN_CBMC_TIMEOUT")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(300),
    );
    let file = vhc::load(&root.join("vhc/vhc1.toml")).expect("VHC file");
    let car = file.class(ObjectClass::Car).unwrap().clone();
    let work = root.join("target/portcheck/bench-nn-cbmc");
    println!("| network | shape | CBMC seconds | result |");
    println!("|---|---|---|---|");
    for dir in ["examples/acc-nn", "examples/arch-comp-acc"] {
        let Ok(meta) = NetworkMeta::from_manifest(&root.join(dir).join("Cargo.toml")) else {
            continue;
        };
        let Ok(full) = meta.load(&root.join(dir)) else {
            continue;
        };
        let reduced = meta.load_reduced(&root.join(dir)).and_then(|r| r.ok());
        let (vd, thd) = if dir.ends_with("arch-comp-acc") {
            (30.0, 1.4)
        } else {
            (130.0 / 3.6, 1.8)
        };
        for (which, net) in [("reduced", reduced), ("full", Some(full))] {
            let Some(net) = net else { continue };
            let d = work.join(dir.replace('/', "_")).join(which);
            deploy::write(&net, "nn_cmd", "bench", &d).expect("deployment code");
            let harness = format!(
                "#include <math.h>\n#include \"nn_cmd.h\"\ndouble nondet_double(void);\nint main(void)\n{{\n    double v = nondet_double(), vt = nondet_double(), h = nondet_double();\n    __CPROVER_assume(v >= {} && v <= {} && vt >= {} && vt <= {} && h >= {} && h <= {});\n    double a = nn_cmd(v, vt, h, {}, {});\n    __CPROVER_assert(!isnan(a), \"command is a number\");\n    __CPROVER_assert(a > -1e6 && a < 1e6, \"command is bounded\");\n    return 0;\n}}\n",
                deploy::c_double(car.v_min), deploy::c_double(car.v_max), deploy::c_double(car.v_t_min), deploy::c_double(car.v_t_max),
                deploy::c_double(car.h_min), deploy::c_double(car.h_max), deploy::c_double(vd), deploy::c_double(thd)
            );
            std::fs::write(d.join("harness.c"), harness).unwrap();
            let unwind = net
                .layers
                .iter()
                .map(|l| l.outputs().max(l.inputs()))
                .max()
                .unwrap_or(1)
                + 2;
            let start = std::time::Instant::now();
            let mut child = std::process::Command::new(&cbmc)
                .arg(d.join("harness.c"))
                .arg(d.join("nn_cmd.c"))
                .arg("-I")
                .arg(&d)
                .args([
                    "--bounds-check",
                    "--pointer-check",
                    "--div-by-zero-check",
                    "--signed-overflow-check",
                    "--float-overflow-check",
                    "--nan-check",
                ])
                .args(["--unwind", &unwind.to_string(), "--unwinding-assertions"])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .expect("cbmc runs (set PORTCHECK_CBMC)");
            let result = loop {
                if let Some(status) = child.try_wait().unwrap() {
                    break match status.code() {
                        Some(0) => "all properties proved".to_string(),
                        Some(10) => "a property fails".to_string(),
                        c => format!("error (exit {c:?})"),
                    };
                }
                if start.elapsed() > limit {
                    let _ = child.kill();
                    let _ = child.wait();
                    break format!("timeout after {} s", limit.as_secs());
                }
                std::thread::sleep(Duration::from_millis(100));
            };
            println!(
                "| {dir} ({which}) | {} | {:.1} | {result} |",
                net.shape(),
                start.elapsed().as_secs_f64()
            );
        }
    }
}

/// `--step2`: the three steps on the committed network crates and certified
/// sets, with the CBMC code-level step (reduced network), time per step.
fn step2_table(root: &Path) {
    use portcheck::network::three_step::{cbmc_code_check, three_step, NetworkCrate};
    let cbmc = portcheck::cbmc::Cbmc::locate().expect("CBMC (set PORTCHECK_CBMC)");
    println!("| crate | VHC | step 1 s | step 2 s (CBMC, reduced) | step 3 s | verdict |");
    println!("|---|---|---|---|---|---|");
    for (dir, vd, thd) in [
        ("examples/acc-nn", 130.0 / 3.6, 1.8),
        ("examples/arch-comp-acc", 30.0, 1.4),
    ] {
        let Ok(c) = NetworkCrate::load(&root.join(dir).join("Cargo.toml")) else {
            continue;
        };
        let params = Params {
            v_d: vd,
            t_hd: thd,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        };
        for v in ["vhc1", "vhc2", "vhc3"] {
            let file = vhc::load(&root.join(format!("vhc/{v}.toml"))).expect("VHC file");
            let car = file.class(ObjectClass::Car).unwrap().clone();
            let Ok(set) = SafeSet::load_for(
                &root
                    .join("vhc")
                    .join(safeset::file_name(v, ObjectClass::Car)),
                &car,
            ) else {
                continue;
            };
            let model = Model::new(&car);
            let work = root
                .join("target/portcheck/bench-step2")
                .join(dir.replace('/', "_"))
                .join(v);
            let engine = cbmc_code_check(
                cbmc.clone(),
                set.clone(),
                26,
                Duration::from_secs(600),
                work.join("cbmc"),
            );
            let r = three_step(
                &c.job(&model, &set, &params, &work, NetVerifyOptions::default()),
                Some(&engine),
            );
            println!(
                "| {dir} | {v} | {:.1} | {:.1} ({}) | {:.2} | {} |",
                r.integration.seconds,
                r.code_level.seconds,
                r.code_level.verdict.label(),
                r.verifier.stats.seconds,
                r.verdict.label()
            );
        }
    }
}
