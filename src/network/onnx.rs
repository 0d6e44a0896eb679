//! ONNX reader for dense ReLU networks (the format of public verification
//! benchmarks). The protobuf messages are declared with `prost` derive, only
//! with the fields needed here (unknown fields are skipped by protobuf).
//! Supported: Gemm (alpha, beta, transA = 0, transB), MatMul, Add (bias),
//! Relu, Identity; float or double initializers (raw or typed data).

use super::{Activation, InputMap, Layer, Network, NetworkError};
use std::collections::HashMap;
use std::path::Path;

#[derive(Clone, PartialEq, prost::Message)]
pub struct ModelProto {
    #[prost(int64, tag = "1")]
    pub ir_version: i64,
    #[prost(string, tag = "2")]
    pub producer_name: String,
    #[prost(message, optional, tag = "7")]
    pub graph: Option<GraphProto>,
    #[prost(message, repeated, tag = "8")]
    pub opset_import: Vec<OperatorSetIdProto>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct OperatorSetIdProto {
    #[prost(string, tag = "1")]
    pub domain: String,
    #[prost(int64, tag = "2")]
    pub version: i64,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct GraphProto {
    #[prost(message, repeated, tag = "1")]
    pub node: Vec<NodeProto>,
    #[prost(string, tag = "2")]
    pub name: String,
    #[prost(message, repeated, tag = "5")]
    pub initializer: Vec<TensorProto>,
    #[prost(message, repeated, tag = "11")]
    pub input: Vec<ValueInfoProto>,
    #[prost(message, repeated, tag = "12")]
    pub output: Vec<ValueInfoProto>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct NodeProto {
    #[prost(string, repeated, tag = "1")]
    pub input: Vec<String>,
    #[prost(string, repeated, tag = "2")]
    pub output: Vec<String>,
    #[prost(string, tag = "3")]
    pub name: String,
    #[prost(string, tag = "4")]
    pub op_type: String,
    #[prost(message, repeated, tag = "5")]
    pub attribute: Vec<AttributeProto>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct AttributeProto {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(float, tag = "2")]
    pub f: f32,
    #[prost(int64, tag = "3")]
    pub i: i64,
    #[prost(int32, tag = "20")]
    pub r#type: i32,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct TensorProto {
    #[prost(int64, repeated, tag = "1")]
    pub dims: Vec<i64>,
    #[prost(int32, tag = "2")]
    pub data_type: i32,
    #[prost(float, repeated, tag = "4")]
    pub float_data: Vec<f32>,
    #[prost(string, tag = "8")]
    pub name: String,
    #[prost(bytes = "vec", tag = "9")]
    pub raw_data: Vec<u8>,
    #[prost(double, repeated, tag = "10")]
    pub double_data: Vec<f64>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct ValueInfoProto {
    #[prost(string, tag = "1")]
    pub name: String,
}

pub const FLOAT: i32 = 1;
pub const DOUBLE: i32 = 11;

impl TensorProto {
    /// Values as f64 and the dims.
    fn values(&self, path: &Path) -> Result<Vec<f64>, NetworkError> {
        let bad = |m: String| NetworkError::Invalid {
            path: path.to_path_buf(),
            message: format!("initializer {:?}: {m}", self.name),
        };
        let n: i64 = self.dims.iter().product();
        let vals: Vec<f64> = match self.data_type {
            FLOAT if !self.raw_data.is_empty() => self
                .raw_data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
                .collect(),
            FLOAT => self.float_data.iter().map(|x| *x as f64).collect(),
            DOUBLE if !self.raw_data.is_empty() => self
                .raw_data
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect(),
            DOUBLE => self.double_data.clone(),
            t => {
                return Err(bad(format!(
                    "data type {t} is not supported (only FLOAT = 1 and DOUBLE = 11)"
                )))
            }
        };
        if vals.len() as i64 != n {
            return Err(bad(format!(
                "has {} values but dims {:?}",
                vals.len(),
                self.dims
            )));
        }
        Ok(vals)
    }

    pub fn from_f64(name: &str, dims: &[i64], vals: &[f64]) -> TensorProto {
        TensorProto {
            dims: dims.to_vec(),
            data_type: DOUBLE,
            name: name.into(),
            raw_data: vals.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ..Default::default()
        }
    }
}

/// Build an ONNX model of `net` (Gemm with transB = 1, Relu): used for test
/// fixtures and for exporting portcheck networks to other verifiers.
pub fn write(net: &Network) -> Vec<u8> {
    use prost::Message;
    let mut g = GraphProto {
        name: "portcheck".into(),
        ..Default::default()
    };
    g.input.push(ValueInfoProto { name: "x".into() });
    let mut cur = "x".to_string();
    for (l, layer) in net.layers.iter().enumerate() {
        let (w, b, y) = (format!("W{l}"), format!("B{l}"), format!("y{l}"));
        let flat: Vec<f64> = layer.weights.iter().flatten().copied().collect();
        g.initializer.push(TensorProto::from_f64(
            &w,
            &[layer.outputs() as i64, layer.inputs() as i64],
            &flat,
        ));
        g.initializer.push(TensorProto::from_f64(
            &b,
            &[layer.outputs() as i64],
            &layer.bias,
        ));
        g.node.push(NodeProto {
            input: vec![cur.clone(), w, b],
            output: vec![y.clone()],
            name: format!("gemm{l}"),
            op_type: "Gemm".into(),
            attribute: vec![AttributeProto {
                name: "transB".into(),
                i: 1,
                r#type: 2,
                ..Default::default()
            }],
        });
        cur = y;
        if layer.activation == Activation::Relu {
            let r = format!("r{l}");
            g.node.push(NodeProto {
                input: vec![cur],
                output: vec![r.clone()],
                name: format!("relu{l}"),
                op_type: "Relu".into(),
                ..Default::default()
            });
            cur = r;
        }
    }
    g.output.push(ValueInfoProto { name: cur });
    let m = ModelProto {
        ir_version: 8,
        producer_name: "portcheck".into(),
        graph: Some(g),
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
    };
    m.encode_to_vec()
}

/// Read a chain of dense layers from ONNX bytes.
pub fn read(
    path: &Path,
    bytes: &[u8],
    inputs: Option<Vec<String>>,
    input_map: Option<InputMap>,
) -> Result<Network, NetworkError> {
    use prost::Message;
    let invalid = |m: String| NetworkError::Invalid {
        path: path.to_path_buf(),
        message: m,
    };
    let model = ModelProto::decode(bytes).map_err(|e| NetworkError::Parse {
        path: path.to_path_buf(),
        line: 0,
        message: format!("not an ONNX model: {e}"),
    })?;
    let g = model
        .graph
        .ok_or_else(|| invalid("the ONNX model has no graph".into()))?;
    let mut init: HashMap<&str, &TensorProto> =
        g.initializer.iter().map(|t| (t.name.as_str(), t)).collect();
    let data: Vec<&ValueInfoProto> = g
        .input
        .iter()
        .filter(|i| !init.contains_key(i.name.as_str()))
        .collect();
    if data.len() != 1 {
        return Err(invalid(format!(
            "expected one data input, found {}",
            data.len()
        )));
    }
    let mut cur = data[0].name.clone();
    let mut layers: Vec<Layer> = Vec::new();
    // Whether the last layer already has its bias (MatMul then Add).
    let mut open_matmul = false;
    let node_err =
        |n: &NodeProto, m: String| invalid(format!("node {:?} ({}): {m}", n.name, n.op_type));
    for n in &g.node {
        let other: Vec<&String> = n
            .input
            .iter()
            .filter(|i| **i != cur && !i.is_empty())
            .collect();
        if !n.input.contains(&cur) {
            return Err(node_err(
                n,
                format!(
                    "does not take the current value {cur:?}: only a chain of layers is supported"
                ),
            ));
        }
        let tensor = |name: &str| -> Result<(Vec<i64>, Vec<f64>), NetworkError> {
            let t = init.get(name).ok_or_else(|| {
                node_err(
                    n,
                    format!("input {name:?} is not an initializer (constant)"),
                )
            })?;
            Ok((t.dims.clone(), t.values(path)?))
        };
        match n.op_type.as_str() {
            "Gemm" => {
                let attr = |k: &str| n.attribute.iter().find(|a| a.name == k);
                let alpha = attr("alpha").map_or(1.0, |a| a.f as f64);
                let beta = attr("beta").map_or(1.0, |a| a.f as f64);
                let trans_a = attr("transA").map_or(0, |a| a.i);
                let trans_b = attr("transB").map_or(0, |a| a.i);
                if n.input.first() != Some(&cur) || trans_a != 0 {
                    return Err(node_err(
                        n,
                        "the data must be input A without transA".into(),
                    ));
                }
                let (dims, w) = tensor(&n.input[1])?;
                if dims.len() != 2 {
                    return Err(node_err(n, format!("B has dims {dims:?}, expected 2-D")));
                }
                let (r, c) = (dims[0] as usize, dims[1] as usize);
                let (n_out, n_in) = if trans_b != 0 { (r, c) } else { (c, r) };
                let weights: Vec<Vec<f64>> = (0..n_out)
                    .map(|j| {
                        (0..n_in)
                            .map(|i| {
                                alpha
                                    * if trans_b != 0 {
                                        w[j * c + i]
                                    } else {
                                        w[i * c + j]
                                    }
                            })
                            .collect()
                    })
                    .collect();
                let bias = match n.input.get(2).filter(|s| !s.is_empty()) {
                    Some(name) => {
                        let (_, b) = tensor(name)?;
                        if b.len() == 1 {
                            vec![beta * b[0]; n_out]
                        } else if b.len() == n_out {
                            b.iter().map(|x| beta * x).collect()
                        } else {
                            return Err(node_err(
                                n,
                                format!("C has {} values, expected {n_out}", b.len()),
                            ));
                        }
                    }
                    None => vec![0.0; n_out],
                };
                layers.push(Layer {
                    weights,
                    bias,
                    activation: Activation::Identity,
                });
                open_matmul = false;
            }
            "MatMul" => {
                if n.input.first() != Some(&cur) {
                    return Err(node_err(n, "the data must be the first operand".into()));
                }
                let (dims, w) = tensor(&n.input[1])?;
                if dims.len() != 2 {
                    return Err(node_err(
                        n,
                        format!("the weight has dims {dims:?}, expected 2-D (in x out)"),
                    ));
                }
                let (n_in, n_out) = (dims[0] as usize, dims[1] as usize);
                let weights = (0..n_out)
                    .map(|j| (0..n_in).map(|i| w[i * n_out + j]).collect())
                    .collect();
                layers.push(Layer {
                    weights,
                    bias: vec![0.0; n_out],
                    activation: Activation::Identity,
                });
                open_matmul = true;
            }
            "Add" => {
                let last = layers.last_mut().filter(|_| open_matmul).ok_or_else(|| {
                    node_err(n, "Add is supported only as the bias of a MatMul".into())
                })?;
                let [name] = other.as_slice() else {
                    return Err(node_err(n, "expected one constant operand".into()));
                };
                let (_, b) = tensor(name)?;
                if b.len() != last.outputs() {
                    return Err(node_err(
                        n,
                        format!("bias has {} values, the layer {}", b.len(), last.outputs()),
                    ));
                }
                for (x, y) in last.bias.iter_mut().zip(b) {
                    *x += y;
                }
                open_matmul = false;
            }
            "Relu" => {
                let last = layers
                    .last_mut()
                    .ok_or_else(|| node_err(n, "Relu before any layer".into()))?;
                if last.activation == Activation::Relu {
                    return Err(node_err(n, "two Relu in a row".into()));
                }
                last.activation = Activation::Relu;
                open_matmul = false;
            }
            "Identity" => {}
            op => {
                return Err(NetworkError::UnsupportedOp {
                    path: path.to_path_buf(),
                    op: op.into(),
                    node: n.name.clone(),
                })
            }
        }
        let [out] = n.output.as_slice() else {
            return Err(node_err(n, "expected exactly one output".into()));
        };
        cur = out.clone();
    }
    init.clear();
    if !g.output.iter().any(|o| o.name == cur) {
        return Err(invalid(format!(
            "the chain ends in {cur:?}, which is not the graph output"
        )));
    }
    let n_in = layers.first().map_or(0, |l| l.inputs());
    let inputs = inputs.unwrap_or_else(|| {
        if n_in == 3 {
            vec!["v".into(), "v_T".into(), "h".into()]
        } else {
            (0..n_in).map(|i| format!("x{i}")).collect()
        }
    });
    let net = Network::new(inputs, input_map, layers);
    net.validate(path)?;
    Ok(net)
}
