//! Weight formats: portcheck JSON, POLAR text, ONNX; clear errors otherwise.

use portcheck::network::{onnx, Activation, Format, Layer, Network, NetworkError, NetworkMeta};
use std::path::Path;

fn tiny() -> Network {
    Network::new(
        vec!["v".into(), "v_T".into(), "h".into()],
        None,
        vec![
            Layer {
                weights: vec![vec![1.0, -1.0, 0.5], vec![-0.25, 2.0, 0.0]],
                bias: vec![0.5, -1.0],
                activation: Activation::Relu,
            },
            Layer {
                weights: vec![vec![3.0, -2.0]],
                bias: vec![0.125],
                activation: Activation::Identity,
            },
        ],
    )
}

#[test]
fn json_round_trip_and_evaluation_by_hand() {
    let net = tiny();
    let back = Network::from_json(Path::new("t.json"), &net.to_json()).unwrap();
    assert_eq!(back, net);
    // x = (2, 1, 4): h1 = relu(2 - 1 + 2 + 0.5) = 3.5, h2 = relu(-0.5 + 2 - 1) = 0.5
    assert_eq!(net.eval(&[2.0, 1.0, 4.0]), 3.0 * 3.5 - 2.0 * 0.5 + 0.125);
    assert_eq!(net.shape(), "3-2-1");
}

#[test]
fn json_errors_name_the_field() {
    let mut net = tiny();
    net.layers[1].weights[0].push(1.0);
    let e = Network::from_json(Path::new("w.json"), &net.to_json())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("w.json") && e.contains("layers[1].weights[0]") && e.contains("3 entries"),
        "{e}"
    );
    let mut net = tiny();
    net.inputs[2] = "gap".into();
    let e = Network::from_json(Path::new("w.json"), &net.to_json())
        .unwrap_err()
        .to_string();
    assert!(e.contains("inputs[2]") && e.contains("input_map"), "{e}");
    let e = Network::from_json(
        Path::new("w.json"),
        "{\"schema\": \"portcheck.network/1\",\n \"inputs\": 3}",
    )
    .unwrap_err();
    assert!(matches!(e, NetworkError::Parse { line: 2, .. }), "{e}");
}

#[test]
fn polar_reads_the_arch_comp_network() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/arch-comp-acc");
    let meta = NetworkMeta::from_manifest(&dir.join("Cargo.toml")).unwrap();
    assert_eq!(meta.format, Format::Polar);
    let net = meta.load(&dir).unwrap();
    assert_eq!(net.shape(), "5-20-20-20-20-20-1");
    assert_eq!(net.hidden_neurons(), 100);
    // First and last values of the file (README layout: weights then bias per neuron).
    assert_eq!(net.layers[0].weights[0][0], 0.639449417591095);
    assert_eq!(net.layers[0].bias[0], 0.24996212124824524);
    assert_eq!(net.layers[5].bias[0], -0.742987871170044);
    // input map: v_rel = v_T - v
    let p = portcheck::controller::Params {
        v_d: 30.0,
        t_hd: 1.4,
        class: portcheck::config::vhc::ObjectClass::Car,
        extra: Default::default(),
    };
    assert_eq!(
        net.input_map().apply(&[20.0, 25.0, 50.0], &p),
        vec![30.0, 1.4, 20.0, 50.0, 5.0]
    );
}

#[test]
fn polar_errors_give_the_line() {
    let text = "3\n1\n1\n2\nReLU\nTanh\n";
    let e = Network::from_polar(
        Path::new("n.polar"),
        text,
        vec!["v".into(), "v_T".into(), "h".into()],
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("n.polar:6") && e.contains("Tanh"), "{e}");
    let text = "3\n1\n1\n2\nReLU\nAffine\n1\n2\n";
    let e = Network::from_polar(
        Path::new("n.polar"),
        text,
        vec!["v".into(), "v_T".into(), "h".into()],
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("ends early"), "{e}");
}

#[test]
fn onnx_round_trip_and_unsupported_operator() {
    let net = tiny();
    let bytes = onnx::write(&net);
    let back = onnx::read(Path::new("t.onnx"), &bytes, None, None).unwrap();
    assert_eq!(back.layers, net.layers);
    // The committed fixture (written by onnx::write, 3-2-1 above) reads back the same.
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.onnx");
    if std::env::var_os("PORTCHECK_BLESS").is_some() {
        std::fs::write(&fixture, &bytes).unwrap();
    }
    let f = Network::load(&fixture, Format::Onnx, None, None).unwrap();
    assert_eq!(f.layers, net.layers);

    // A Sigmoid node is named in the error.
    use prost::Message;
    let mut m = onnx::ModelProto::decode(bytes.as_slice()).unwrap();
    let g = m.graph.as_mut().unwrap();
    g.node[1].op_type = "Sigmoid".into();
    let e = onnx::read(Path::new("s.onnx"), &m.encode_to_vec(), None, None).unwrap_err();
    assert!(
        matches!(&e, NetworkError::UnsupportedOp { op, .. } if op == "Sigmoid"),
        "{e}"
    );
    assert!(
        e.to_string().contains("Sigmoid") && e.to_string().contains("relu0"),
        "{e}"
    );
}

#[test]
fn onnx_matmul_add_form() {
    use prost::Message;
    // y = relu(x W0 + b0) W1 + b1, W stored in x out
    let t = |n: &str, d: &[i64], v: &[f64]| onnx::TensorProto::from_f64(n, d, v);
    let node = |op: &str, i: &[&str], o: &str| onnx::NodeProto {
        input: i.iter().map(|s| s.to_string()).collect(),
        output: vec![o.into()],
        name: o.into(),
        op_type: op.into(),
        ..Default::default()
    };
    let g = onnx::GraphProto {
        node: vec![
            node("MatMul", &["x", "W0"], "a"),
            node("Add", &["a", "b0"], "b"),
            node("Relu", &["b"], "c"),
            node("MatMul", &["c", "W1"], "d"),
            node("Add", &["b1", "d"], "y"),
        ],
        name: "g".into(),
        initializer: vec![
            t("W0", &[3, 2], &[1.0, -0.25, -1.0, 2.0, 0.5, 0.0]),
            t("b0", &[2], &[0.5, -1.0]),
            t("W1", &[2, 1], &[3.0, -2.0]),
            t("b1", &[1], &[0.125]),
        ],
        input: vec![onnx::ValueInfoProto { name: "x".into() }],
        output: vec![onnx::ValueInfoProto { name: "y".into() }],
    };
    let m = onnx::ModelProto {
        ir_version: 8,
        producer_name: "t".into(),
        graph: Some(g),
        opset_import: vec![],
    };
    let net = onnx::read(Path::new("m.onnx"), &m.encode_to_vec(), None, None).unwrap();
    assert_eq!(net.layers, tiny().layers);
}

#[test]
fn metadata_table_reader() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = tmp.path().join("Cargo.toml");
    std::fs::write(&manifest, "[package]\nname = \"x\"\n[package.metadata.portcheck.network]\nweights = \"nn/w.json\"\ntolerance = -1\n").unwrap();
    let e = NetworkMeta::from_manifest(&manifest)
        .unwrap_err()
        .to_string();
    assert!(e.contains("tolerance") && e.contains("positive"), "{e}");
    std::fs::write(
        &manifest,
        "[package]\nname = \"x\"\n[package.metadata.portcheck.network]\nweight = \"nn/w.json\"\n",
    )
    .unwrap();
    let e = NetworkMeta::from_manifest(&manifest)
        .unwrap_err()
        .to_string();
    assert!(e.contains("weight"), "{e}");
    std::fs::write(&manifest, "[package]\nname = \"x\"\n").unwrap();
    let e = NetworkMeta::from_manifest(&manifest)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no [package.metadata.portcheck.network]"), "{e}");
}
