//! The C deployment code: generated from the weight file, committed in the
//! controller crates, compiled natively, and equal to the Rust evaluation.
//! `PORTCHECK_BLESS=1 cargo test --test integration network_deploy::` regenerates the
//! committed C after a weight file changed.

use portcheck::network::deploy::{self, Native};
use portcheck::network::{Activation, Layer, Network, NetworkMeta};

/// Write `nn/reduced.json` of a crate when blessing (the first 2 neurons per hidden layer).
fn bless_reduced(dir: &Path, meta: &NetworkMeta, net: &Network) {
    if let (Some(r), true) = (&meta.reduced, std::env::var_os("PORTCHECK_BLESS").is_some()) {
        std::fs::write(dir.join(r), net.reduced(2).to_json()).unwrap();
    }
}
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Committed C of a network crate is what the generator makes of its weights.
fn check_crate(dir: &str, entry: &str) {
    let crate_dir = root().join(dir);
    let meta = NetworkMeta::from_manifest(&crate_dir.join("Cargo.toml")).unwrap();
    let net = meta.load(&crate_dir).unwrap();
    bless_reduced(&crate_dir, &meta, &net);
    let src = meta.weights.display().to_string();
    let cdir = crate_dir.join("c");
    let bless = std::env::var_os("PORTCHECK_BLESS").is_some();
    for (name, text) in deploy::files(&net, entry, &src).unwrap() {
        let path = cdir.join(&name);
        if bless {
            std::fs::create_dir_all(&cdir).unwrap();
            std::fs::write(&path, &text).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            have == text,
            "{} is stale: regenerate with PORTCHECK_BLESS=1 cargo test --test integration network_deploy::",
            path.display()
        );
    }
    if let Some(reduced) = meta.load_reduced(&crate_dir) {
        let red = reduced.unwrap();
        assert_eq!(
            red.inputs.len(),
            net.inputs.len(),
            "the reduced network has other inputs"
        );
        assert_eq!(
            red.layers.len(),
            net.layers.len(),
            "the reduced network must have the same number of layers"
        );
    }
}

#[test]
fn arch_comp_deployment_code_is_current() {
    check_crate("examples/arch-comp-acc", "arch_comp_acc_command");
}

#[test]
fn acc_nn_deployment_code_is_current() {
    if !root().join("examples/acc-nn/nn/weights.json").exists() {
        eprintln!("examples/acc-nn/nn/weights.json not trained yet: skipped");
        return;
    }
    check_crate("examples/acc-nn", "acc_nn_command");
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// Native C and the Rust evaluation agree bit for bit on random states,
/// for a network with an input map and the ARCH-COMP network.
#[test]
fn native_code_matches_rust_evaluation() {
    let tmp = tempfile::tempdir().unwrap();
    let mut seed = 7u64;
    let mut layers = Vec::new();
    let mut width = 5;
    for (out, act) in [
        (7, Activation::Relu),
        (4, Activation::Relu),
        (1, Activation::Identity),
    ] {
        let weights = (0..out)
            .map(|_| (0..width).map(|_| 2.0 * lcg(&mut seed) - 1.0).collect())
            .collect();
        let bias = (0..out).map(|_| lcg(&mut seed) - 0.5).collect();
        layers.push(Layer {
            weights,
            bias,
            activation: act,
        });
        width = out;
    }
    let map: portcheck::network::InputMap = serde_json::from_str(r#"[{"v_d": 1.0}, {"t_hd": 1.0}, {"v": 1.0}, {"h": 0.1, "const": -2.0}, {"v_T": 1.0, "v": -1.0}]"#).unwrap();
    let small = Network::new(
        vec!["a".into(), "b".into(), "c".into(), "d".into(), "e".into()],
        Some(map),
        layers,
    );
    small.validate(Path::new("test")).unwrap();
    let arch_dir = root().join("examples/arch-comp-acc");
    let arch = NetworkMeta::from_manifest(&arch_dir.join("Cargo.toml"))
        .unwrap()
        .load(&arch_dir)
        .unwrap();
    for (i, net) in [small, arch].iter().enumerate() {
        let dir = tmp.path().join(format!("n{i}"));
        deploy::write(net, "nn_cmd", "test", &dir).unwrap();
        let native = Native::build(&dir, "nn_cmd", &dir, &dir.join("bin")).unwrap();
        let inputs: Vec<[f64; 6]> = (0..500)
            .map(|_| {
                [
                    1.0 + 35.0 * lcg(&mut seed),
                    1.0 + 35.0 * lcg(&mut seed),
                    5.0 + 200.0 * lcg(&mut seed),
                    -3.0 + 5.0 * lcg(&mut seed),
                    30.0,
                    1.4,
                ]
            })
            .collect();
        let got = native.eval(&inputs).unwrap();
        for (x, c) in inputs.iter().zip(&got) {
            let p = portcheck::controller::Params {
                v_d: x[4],
                t_hd: x[5],
                class: portcheck::config::vhc::ObjectClass::Car,
                extra: Default::default(),
            };
            let want = net.command(&x[..4], &p);
            assert_eq!(
                c.to_bits(),
                want.to_bits(),
                "net {i} at {x:?}: C {c} vs Rust {want}"
            );
        }
    }
}
