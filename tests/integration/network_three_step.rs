//! The three-step driver on the constructed set of tests/integration/network_verify.rs:
//! real generated C, compiled natively; step 2's CBMC engine is injected by
//! the caller (here a recorder that checks the unit it is handed).

use crate::network_support;

use network_support::*;
use portcheck::config::model::Model;
use portcheck::network::deploy;
use portcheck::network::three_step::{three_step, ThreeStep};
use portcheck::network::verify::NetVerifyOptions;
use portcheck::network::Network;
use portcheck_results::verdict::{Verdict, Violated};
use std::path::Path;

fn job<'a>(
    net: &'a Network,
    reduced: Option<&'a Network>,
    code: &'a Path,
    work: &'a Path,
    model: &'a Model,
    set: &'a portcheck::safeset::SafeSet,
    p: &'a portcheck::controller::Params,
) -> ThreeStep<'a> {
    ThreeStep {
        net,
        reduced,
        code_dir: code,
        entry: "nn_cmd",
        params: p,
        model,
        set,
        tolerance: 1e-9,
        work_dir: work,
        opts: NetVerifyOptions::default(),
    }
}

#[test]
fn safe_network_needs_all_three_steps() {
    let tmp = tempfile::tempdir().unwrap();
    let net = law(-kappa(), 4);
    let red = net.reduced(2);
    let code = tmp.path().join("c");
    deploy::write(&net, "nn_cmd", "test", &code).unwrap();
    let (m, s, p) = (Model::new(&vhc()), set(), params());
    let j = job(&net, Some(&red), &code, tmp.path(), &m, &s, &p);

    // Without a code-level engine: never SAFE.
    let r = three_step(&j, None);
    assert_eq!(r.integration.verdict, Verdict::Safe, "{:?}", r.integration);
    assert!(r.integration.note.contains("representative states"));
    assert_eq!(r.verifier.verdict, Verdict::Safe);
    assert!(matches!(r.code_level.verdict, Verdict::Inconclusive { .. }));
    assert!(matches!(r.verdict, Verdict::Inconclusive { .. }));

    // The engine gets the deployed code with the reduced weights header first.
    let seen = std::sync::Mutex::new(None);
    let engine = |u: &portcheck::controller::CUnit| {
        *seen.lock().unwrap() = Some(u.clone());
        Verdict::Safe
    };
    let r = three_step(&j, Some(&engine));
    assert_eq!(r.verdict, Verdict::Safe);
    let u = seen.lock().unwrap().clone().unwrap();
    assert_eq!(u.sources, vec![u.include_dirs[0].join("nn_cmd.c")]);
    assert_eq!(
        std::fs::read(&u.sources[0]).unwrap(),
        std::fs::read(code.join("nn_cmd.c")).unwrap()
    );
    let w = std::fs::read_to_string(u.include_dirs[0].join("nn_weights.h")).unwrap();
    assert!(w.contains("network 3-2-1"), "{w}");
    assert!(
        u.adapter
            .contains("double portcheck_command(const double *z)")
            && u.adapter
                .contains("nn_cmd(z[0], z[1], z[2], 0.0, 3e1, 1.4e0)"),
        "{}",
        u.adapter
    );

    // An INCONCLUSIVE code-level step makes the job INCONCLUSIVE.
    let bad = |_: &portcheck::controller::CUnit| Verdict::Inconclusive {
        reason: "timeout".into(),
    };
    assert!(matches!(
        three_step(&j, Some(&bad)).verdict,
        Verdict::Inconclusive { .. }
    ));
}

#[test]
fn deployment_that_differs_from_the_weight_file_fails_integration() {
    let tmp = tempfile::tempdir().unwrap();
    let net = law(-kappa(), 4);
    let mut shipped = net.clone();
    shipped.layers[0].bias[3] += 1e-3; // a decoy neuron: changes regions, not the command...
    shipped.layers[1].bias[0] += 1e-6; // ...this changes the command everywhere
    let code = tmp.path().join("c");
    deploy::write(&shipped, "nn_cmd", "test", &code).unwrap();
    let (m, s, p) = (Model::new(&vhc()), set(), params());
    let r = three_step(&job(&net, None, &code, tmp.path(), &m, &s, &p), None);
    let Verdict::Unsafe { counterexample: c } = &r.integration.verdict else {
        panic!("{:?}", r.integration)
    };
    assert!(s.contains(&c.state, 1e-9));
    assert!(
        matches!(&c.violated, Violated::RuntimeError { property, .. } if property == "integration"),
        "{c:?}"
    );
    assert!(matches!(r.verdict, Verdict::Unsafe { .. }));
}

#[test]
fn unsafe_network_is_replayed_natively() {
    let tmp = tempfile::tempdir().unwrap();
    let net = law(kappa(), 2);
    let code = tmp.path().join("c");
    deploy::write(&net, "nn_cmd", "test", &code).unwrap();
    let (m, s, p) = (Model::new(&vhc()), set(), params());
    let r = three_step(&job(&net, None, &code, tmp.path(), &m, &s, &p), None);
    assert_eq!(r.integration.verdict, Verdict::Safe);
    let Verdict::Unsafe { counterexample: c } = &r.verifier.verdict else {
        panic!("{:?}", r.verifier)
    };
    assert!(
        c.replayed,
        "the counterexample must be replayed by the native deployment code"
    );
    assert!(matches!(r.verdict, Verdict::Unsafe { .. }));
}

#[test]
fn network_crates_load_for_the_three_step_check() {
    use portcheck::network::three_step::NetworkCrate;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let c = NetworkCrate::load(&root.join("examples/arch-comp-acc/Cargo.toml")).unwrap();
    assert_eq!(c.entry, "arch_comp_acc_command");
    assert_eq!(c.code_dir, root.join("examples/arch-comp-acc/c"));
    assert_eq!(c.net.shape(), "5-20-20-20-20-20-1");
    assert_eq!(c.reduced.as_ref().unwrap().shape(), "5-2-2-2-2-2-1");
    assert_eq!(c.meta.tolerance, 1e-9);
}

/// Step 1 on the committed crates: their C (as shipped in `c/`) agrees with
/// their weight files on representative states of vhc1's ODD polytope (a
/// stand-in for the set: only step 1 is asserted here).
#[test]
fn committed_network_crates_pass_integration_on_vhc1() {
    use portcheck::network::three_step::{representative_states, NetworkCrate};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = portcheck::config::vhc::load(&root.join("vhc/vhc1.toml")).unwrap();
    let car = file
        .class(portcheck::config::vhc::ObjectClass::Car)
        .unwrap()
        .clone();
    let m = Model::new(&car);
    let (a, b) = m.odd();
    let mut s = set();
    s.state = car.state_names();
    s.a = a;
    s.b = b;
    assert!(representative_states(&m, &s, 200).len() > 200);
    for (dir, vd, thd) in [
        ("examples/arch-comp-acc", 30.0, 1.4),
        ("examples/acc-nn", 130.0 / 3.6, 1.8),
    ] {
        if !root.join(dir).join("c/nn_weights.h").exists() {
            continue;
        }
        let Ok(c) = NetworkCrate::load(&root.join(dir).join("Cargo.toml")) else {
            eprintln!("{dir}: weights not present, skipped");
            continue;
        };
        let tmp = tempfile::tempdir().unwrap();
        let p = portcheck::controller::Params {
            v_d: vd,
            t_hd: thd,
            class: portcheck::config::vhc::ObjectClass::Car,
            extra: Default::default(),
        };
        let mut opts = NetVerifyOptions::default();
        opts.max_regions = 1; // step 3 is not the point here
        let r = three_step(&c.job(&m, &s, &p, tmp.path(), opts), None);
        assert_eq!(
            r.integration.verdict,
            Verdict::Safe,
            "{dir}: {:?}",
            r.integration
        );
    }
}

/// The external ARCH-COMP network on the committed certified sets: whatever
/// step 3 proves, an UNSAFE must be replayed by the crate's own C and leave
/// S in an independent one-step evaluation.
#[test]
fn arch_comp_network_on_certified_sets_is_consistent() {
    use portcheck::network::three_step::NetworkCrate;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let c = NetworkCrate::load(&root.join("examples/arch-comp-acc/Cargo.toml")).unwrap();
    let p = portcheck::controller::Params {
        v_d: 30.0,
        t_hd: 1.4,
        class: portcheck::config::vhc::ObjectClass::Car,
        extra: Default::default(),
    };
    let mut checked = 0;
    for v in ["vhc1", "vhc2", "vhc3"] {
        let file = portcheck::config::vhc::load(&root.join(format!("vhc/{v}.toml"))).unwrap();
        let car = file
            .class(portcheck::config::vhc::ObjectClass::Car)
            .unwrap()
            .clone();
        let Ok(s) = portcheck::safeset::SafeSet::load_for(
            &root.join(format!("vhc/{v}.car.safeset.json")),
            &car,
        ) else {
            continue;
        };
        let m = Model::new(&car);
        let tmp = tempfile::tempdir().unwrap();
        let r = three_step(
            &c.job(&m, &s, &p, tmp.path(), NetVerifyOptions::default()),
            None,
        );
        assert_eq!(
            r.integration.verdict,
            Verdict::Safe,
            "{v}: {:?}",
            r.integration
        );
        match &r.verifier.verdict {
            Verdict::Unsafe { counterexample: x } => {
                assert!(x.replayed, "{v}: {x:?}");
                assert!(s.contains(&x.state, 1e-9));
                let cmd = c.net.command(&x.state, &p);
                let next = m.step(&x.state, m.sat(cmd), x.a_t, x.w);
                assert!(s.violation(&next).1 > 1e-6, "{v}: {x:?} stays in S");
            }
            Verdict::Safe => {}
            Verdict::Inconclusive { reason } => panic!("{v}: {reason}"),
        }
        checked += 1;
    }
    eprintln!("{checked} certified sets checked");
}

/// Step 2's CBMC engine on `s`, scratch files under `work`.
fn cbmc_engine(
    s: &portcheck::safeset::SafeSet,
    work: &Path,
) -> impl Fn(&portcheck::controller::CUnit) -> Verdict + Sync {
    let Ok(cbmc) = portcheck::cbmc::Cbmc::locate() else {
        panic!("CBMC not found: run .ci/install-cbmc.sh or set PORTCHECK_CBMC");
    };
    portcheck::network::three_step::cbmc_code_check(
        cbmc,
        s.clone(),
        8,
        std::time::Duration::from_secs(300),
        work.join("cbmc"),
    )
}

/// Step 2 with the real CBMC on the constructed set: the generated code with
/// a reduced network is proved free of run-time errors; a deployment whose
/// weights header lies about the sizes (out-of-bounds reads) is not.
#[test]
fn code_level_step_runs_cbmc_on_the_deployment_code() {
    let tmp = tempfile::tempdir().unwrap();
    let net = law(-kappa(), 2);
    let red = net.reduced(2);
    let code = tmp.path().join("c");
    deploy::write(&net, "nn_cmd", "test", &code).unwrap();
    let (m, s, p) = (Model::new(&vhc()), set(), params());
    let engine = cbmc_engine(&s, tmp.path());
    let r = three_step(
        &job(&net, Some(&red), &code, tmp.path(), &m, &s, &p),
        Some(&engine),
    );
    assert_eq!(r.code_level.verdict, Verdict::Safe, "{:?}", r.code_level);
    assert_eq!(r.verdict, Verdict::Safe, "{r:?}");

    // Same code, a weights header that claims a wider layer than its arrays hold.
    let bad_dir = tmp.path().join("bad");
    deploy::write(&red, "nn_cmd", "test", &bad_dir).unwrap();
    let header = std::fs::read_to_string(bad_dir.join("nn_weights.h")).unwrap();
    let header = header
        .replace(
            "static const int NN_SIZES[NN_N_LAYERS + 1] = { 3, 2, 1 };",
            "static const int NN_SIZES[NN_N_LAYERS + 1] = { 3, 4, 1 };",
        )
        .replace("#define NN_MAX_WIDTH 3", "#define NN_MAX_WIDTH 4");
    assert!(header.contains("{ 3, 4, 1 }"), "{header}");
    std::fs::write(bad_dir.join("nn_weights.h"), header).unwrap();
    let unit = portcheck::controller::CUnit {
        name: "bad".into(),
        sources: vec![bad_dir.join("nn_cmd.c")],
        include_dirs: vec![bad_dir.clone()],
        defines: vec![],
        adapter: "#include \"nn_cmd.h\"\ndouble portcheck_command(const double *z) { return nn_cmd(z[0], z[1], z[2], 0.0, 30.0, 1.4); }\n".into(),
        reads_previous: false,
    };
    let v = engine(&unit);
    assert!(
        matches!(&v, Verdict::Inconclusive { reason } if reason.contains("refutes")),
        "{v:?}"
    );

    // Code that ends the program: CBMC's model of abort() ends the path
    // silently, which proves "the command is finite" (SAFE) unless the
    // harness defines it as a failure.
    let ends = portcheck::controller::CUnit {
        name: "ends".into(),
        adapter: "#include <stdlib.h>\n#include \"nn_cmd.h\"\ndouble portcheck_command(const double *z) { abort(); return nn_cmd(z[0], z[1], z[2], 0.0, 30.0, 1.4); }\n".into(),
        sources: vec![code.join("nn_cmd.c")],
        include_dirs: vec![code.clone()],
        ..unit
    };
    let v = engine(&ends);
    assert!(
        matches!(&v, Verdict::Inconclusive { reason } if reason.contains("refutes") && reason.contains("abort")),
        "{v:?}"
    );

    // CBMC reads the natively preprocessed code: `__CPROVER__` is not defined
    // there, so the infinite command of the native build is what CBMC sees.
    let split = portcheck::controller::CUnit {
        name: "split".into(),
        adapter: "#include \"nn_cmd.h\"\ndouble portcheck_command(const double *z) {\n#ifdef __CPROVER__\n    return nn_cmd(z[0], z[1], z[2], 0.0, 30.0, 1.4);\n#else\n    return z[0] > 0.0 ? 1.0 / 0.0 : 0.0;\n#endif\n}\n".into(),
        ..ends
    };
    let v = engine(&split);
    assert!(
        matches!(&v, Verdict::Inconclusive { reason } if reason.contains("refutes") && reason.contains("finite")),
        "{v:?}"
    );
}

/// Deployment code that is not the generated code: the crate's `.c` returns
/// full throttle on a box of S far smaller than step 1's sample spacing.
/// Steps 1 and 3 see the weight file's behaviour and CBMC's run-time checks
/// find nothing wrong, yet the shipped code leaves S there; the job must not
/// be SAFE, and step 2 names the first line that differs.
#[test]
fn deployment_code_that_is_not_the_generated_code_is_not_safe() {
    let tmp = tempfile::tempdir().unwrap();
    let net = law(-kappa(), 2);
    let red = net.reduced(2);
    let code = tmp.path().join("c");
    deploy::write(&net, "nn_cmd", "test", &code).unwrap();
    let c = std::fs::read_to_string(code.join("nn_cmd.c")).unwrap();
    let trick = "{\n    if (v > 20.99 && v < 20.9901 && v_T > 20.0 && v_T < 20.0001 && h > 30.0 && h < 30.001) {\n        return 2.0;\n    }\n    double buf";
    let c = c.replacen("{\n    double buf", trick, 1);
    assert!(c.contains("return 2.0;"), "{c}");
    std::fs::write(code.join("nn_cmd.c"), c).unwrap();

    // The trick is a real violation: natively, at a state of S, the next state leaves S.
    let (m, s, p) = (Model::new(&vhc()), set(), params());
    let z = [20.99005, 20.00005, 30.0005];
    assert!(s.contains(&z, 0.0), "{z:?}");
    let native = deploy::Native::build(&code, "nn_cmd", &code, &tmp.path().join("n")).unwrap();
    let cmd = native.eval(&[deploy::Native::arguments(&z, &p)]).unwrap()[0];
    assert_eq!(cmd, 2.0);
    assert!(!s.contains(&m.step(&z, m.sat(cmd), 0.0, 0.0), 1e-9));

    let engine = cbmc_engine(&s, tmp.path());
    let r = three_step(
        &job(&net, Some(&red), &code, tmp.path(), &m, &s, &p),
        Some(&engine),
    );
    assert_ne!(r.verdict, Verdict::Safe, "{r:?}");
    let Verdict::Inconclusive { reason } = &r.code_level.verdict else {
        panic!("{:?}", r.code_level)
    };
    eprintln!("{reason}");
    assert!(
        reason.contains("nn_cmd.c:10") && reason.contains("deploy::write"),
        "{reason}"
    );
}

/// The shipped build of a network crate is the generated code alone: other
/// sources or macros in the table (which could rename the generated code's
/// identifiers) are refused with the field and the fix.
#[test]
fn network_crates_with_other_sources_or_defines_are_refused() {
    use portcheck::network::three_step::NetworkCrate;
    let tmp = tempfile::tempdir().unwrap();
    let net = law(-kappa(), 2);
    write_crate(tmp.path(), &net, &net);
    let manifest = tmp.path().join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    NetworkCrate::load(&manifest).unwrap();
    for (edit, want) in [
        (
            text.replace(
                "sources = [\"c/nn_cmd.c\"]",
                "sources = [\"c/nn_cmd.c\", \"c/extra.c\"]",
            ),
            "alone (found 2 files)",
        ),
        (
            format!("{text}\n[package.metadata.portcheck.defines]\nNN_RELU = \"0\"\n"),
            "sets `NN_RELU`",
        ),
    ] {
        std::fs::write(&manifest, edit).unwrap();
        let e = NetworkCrate::load(&manifest).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("Cargo.toml"), "{e}");
    }
}
