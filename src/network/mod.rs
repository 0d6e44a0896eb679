//! Feed-forward ReLU networks used as controllers: the weight formats
//! (portcheck JSON, POLAR text, ONNX), evaluation in f64, the affine input
//! map from the physical state and parameters to the network inputs, the
//! `[package.metadata.portcheck.network]` table, and the C deployment code.
//!
//! The format is documented in `docs/network-format.md`.

pub mod rounding;
pub mod three_step;
pub mod verify;

use crate::controller::Params;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const SCHEMA: &str = "portcheck.network/1";

/// Names a network input may be expressed in (SI units). `a_1` is the
/// command issued one cycle ago (DESIGN.md section 1), for VHCs with a delay.
pub const SOURCES: [&str; 6] = ["v", "v_T", "h", "v_d", "t_hd", "a_1"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Relu,
    Identity,
}

/// One dense layer: `y = act(W x + b)`, `W` is `out x in`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    pub weights: Vec<Vec<f64>>,
    pub bias: Vec<f64>,
    pub activation: Activation,
}

impl Layer {
    pub fn outputs(&self) -> usize {
        self.bias.len()
    }
    pub fn inputs(&self) -> usize {
        self.weights.first().map_or(0, |r| r.len())
    }
}

/// Each network input as `const + sum coef * source`, sources from [`SOURCES`].
/// In JSON one object per input, e.g. `{"v_T": 1.0, "v": -1.0}`; the key
/// `"const"` holds the constant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct InputMap(pub Vec<BTreeMap<String, f64>>);

impl InputMap {
    /// Input `i` is the source named `names[i]`.
    pub fn identity(names: &[String]) -> InputMap {
        InputMap(
            names
                .iter()
                .map(|n| BTreeMap::from([(n.clone(), 1.0)]))
                .collect(),
        )
    }

    /// Coefficients of input `i`: `[v, v_T, h, v_d, t_hd, const, a_1]`.
    pub fn coefficients(&self, i: usize) -> [f64; 7] {
        let mut k = [0.0; 7];
        for (name, coef) in &self.0[i] {
            let slot = match name.as_str() {
                "v" => 0,
                "v_T" => 1,
                "h" => 2,
                "v_d" => 3,
                "t_hd" => 4,
                "const" => 5,
                "a_1" => 6,
                other => unreachable!("input map source {other:?} passed validation"),
            };
            k[slot] += coef;
        }
        k
    }

    /// `x = P [v, v_T, h, a_1] + q` for one parameter combination; `q` is
    /// evaluated in the fixed order of the generated C.
    pub fn resolve(&self, params: &Params) -> (Vec<[f64; 4]>, Vec<f64>) {
        (0..self.0.len())
            .map(|i| {
                let k = self.coefficients(i);
                (
                    [k[0], k[1], k[2], k[6]],
                    k[5] + k[3] * params.v_d + k[4] * params.t_hd,
                )
            })
            .unzip()
    }

    /// Some input depends on the previous command `a_1`.
    pub fn reads_a1(&self) -> bool {
        (0..self.0.len()).any(|i| self.coefficients(i)[6] != 0.0)
    }

    /// The network input for physical state `[v, v_T, h, a_1, ..]` (`a_1`
    /// read only when an input uses it); same order of operations as the
    /// generated C.
    pub fn apply(&self, state: &[f64], params: &Params) -> Vec<f64> {
        let (p, q) = self.resolve(params);
        let a_1 = state.get(3).copied().unwrap_or(0.0);
        p.iter()
            .zip(&q)
            .map(|(row, c)| {
                c + row[0] * state[0] + row[1] * state[1] + row[2] * state[2] + row[3] * a_1
            })
            .collect()
    }
}

/// A network controller: input map, layers, one output (the command, m/s^2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Network {
    pub schema: String,
    pub inputs: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_map: Option<InputMap>,
    pub layers: Vec<Layer>,
    /// Where the network came from (free text), e.g. an attribution.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("{path}: unsupported ONNX operator {op:?} (node {node:?}); portcheck reads Gemm, MatMul, Add, Relu and Identity only: export the network as dense layers with ReLU/identity activations")]
    UnsupportedOp {
        path: PathBuf,
        op: String,
        node: String,
    },
}

/// Weight file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    #[default]
    Portcheck,
    Onnx,
    Polar,
}

impl Network {
    pub fn new(inputs: Vec<String>, input_map: Option<InputMap>, layers: Vec<Layer>) -> Network {
        Network {
            schema: SCHEMA.into(),
            inputs,
            input_map,
            layers,
            source: None,
        }
    }

    /// The map actually used: the explicit one or the identity on `inputs`.
    pub fn input_map(&self) -> InputMap {
        self.input_map
            .clone()
            .unwrap_or_else(|| InputMap::identity(&self.inputs))
    }

    pub fn hidden_neurons(&self) -> usize {
        self.layers
            .iter()
            .take(self.layers.len().saturating_sub(1))
            .map(|l| l.outputs())
            .sum()
    }

    /// The same structure (inputs, number of layers, activations, input map)
    /// with every hidden layer cut to its first `width` neurons: the small
    /// network of the code-level check (same deployment code, little data).
    pub fn reduced(&self, width: usize) -> Network {
        let mut layers = Vec::with_capacity(self.layers.len());
        let mut keep_in = self.inputs.len();
        for (l, layer) in self.layers.iter().enumerate() {
            let keep_out = if l + 1 == self.layers.len() {
                layer.outputs()
            } else {
                width.min(layer.outputs())
            };
            layers.push(Layer {
                weights: layer.weights[..keep_out]
                    .iter()
                    .map(|r| r[..keep_in].to_vec())
                    .collect(),
                bias: layer.bias[..keep_out].to_vec(),
                activation: layer.activation,
            });
            keep_in = keep_out;
        }
        let mut net = Network::new(self.inputs.clone(), self.input_map.clone(), layers);
        net.source = Some(format!(
            "first {width} neurons per hidden layer of {}",
            self.source.as_deref().unwrap_or("the deployed network")
        ));
        net
    }

    /// Shape as `3-30-1`.
    pub fn shape(&self) -> String {
        let mut s = vec![self.inputs.len().to_string()];
        s.extend(self.layers.iter().map(|l| l.outputs().to_string()));
        s.join("-")
    }

    /// Check shapes, activations and the input map; `path` is for messages.
    pub fn validate(&self, path: &Path) -> Result<(), NetworkError> {
        let bad = |message: String| NetworkError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        if self.schema != SCHEMA {
            return Err(bad(format!(
                "schema is {:?}, expected {SCHEMA:?}",
                self.schema
            )));
        }
        if self.layers.is_empty() {
            return Err(bad(
                "\"layers\" is empty: a network needs at least its output layer".into(),
            ));
        }
        let mut width = self.inputs.len();
        for (l, layer) in self.layers.iter().enumerate() {
            if layer.weights.len() != layer.bias.len() || layer.bias.is_empty() {
                return Err(bad(format!(
                    "layers[{l}]: {} weight rows but {} biases; weights are out x in and need one bias per row",
                    layer.weights.len(),
                    layer.bias.len()
                )));
            }
            for (r, row) in layer.weights.iter().enumerate() {
                if row.len() != width {
                    return Err(bad(format!(
                        "layers[{l}].weights[{r}] has {} entries but the layer has {width} inputs",
                        row.len()
                    )));
                }
                if let Some(c) = row.iter().position(|x| !x.is_finite()) {
                    return Err(bad(format!("layers[{l}].weights[{r}][{c}] is not finite")));
                }
            }
            if let Some(c) = layer.bias.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("layers[{l}].bias[{c}] is not finite")));
            }
            width = layer.outputs();
        }
        let last = self.layers.last().unwrap();
        if last.outputs() != 1 {
            return Err(bad(format!("the output layer has {} outputs; a controller network has exactly one (the command)", last.outputs())));
        }
        if last.activation != Activation::Identity {
            return Err(bad("the output layer must have activation \"identity\" (saturation is the actuator's job)".into()));
        }
        match &self.input_map {
            None => {
                for (i, name) in self.inputs.iter().enumerate() {
                    if !SOURCES.contains(&name.as_str()) {
                        return Err(bad(format!(
                            "inputs[{i}] = {name:?} is not one of {SOURCES:?}; add an \"input_map\" that expresses it in those"
                        )));
                    }
                }
            }
            Some(map) => {
                if map.0.len() != self.inputs.len() {
                    return Err(bad(format!(
                        "input_map has {} entries, inputs has {}",
                        map.0.len(),
                        self.inputs.len()
                    )));
                }
                for (i, term) in map.0.iter().enumerate() {
                    for (name, c) in term {
                        if name != "const" && !SOURCES.contains(&name.as_str()) {
                            return Err(bad(format!(
                                "input_map[{i}] uses {name:?}; allowed: {SOURCES:?} and \"const\""
                            )));
                        }
                        if !c.is_finite() {
                            return Err(bad(format!("input_map[{i}].{name} is not finite")));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Forward pass in f64 (row-major accumulation `b + sum w*x`, the order
    /// of the generated C).
    pub fn eval(&self, x: &[f64]) -> f64 {
        let mut cur = x.to_vec();
        for layer in &self.layers {
            cur = layer
                .weights
                .iter()
                .zip(&layer.bias)
                .map(|(row, b)| {
                    let mut s = *b;
                    for (w, xi) in row.iter().zip(&cur) {
                        s += w * xi;
                    }
                    match layer.activation {
                        Activation::Relu => {
                            if s > 0.0 {
                                s
                            } else {
                                0.0
                            }
                        }
                        Activation::Identity => s,
                    }
                })
                .collect();
        }
        cur[0]
    }

    /// The (unsaturated) command at physical state `[v, v_T, h, ..]`.
    pub fn command(&self, state: &[f64], params: &Params) -> f64 {
        self.eval(&self.input_map().apply(state, params))
    }

    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("network serialises");
        s.push('\n');
        s
    }

    pub fn from_json(path: &Path, text: &str) -> Result<Network, NetworkError> {
        let net: Network = serde_json::from_str(text).map_err(|e| NetworkError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            message: format!("not a {SCHEMA} weight file: {e}"),
        })?;
        net.validate(path)?;
        Ok(net)
    }

    /// POLAR text (one value per line; layout in the ARCH-COMP README).
    /// POLAR files carry no input names: `inputs` names them and
    /// `input_map` (optional) maps them to the physical state.
    pub fn from_polar(
        path: &Path,
        text: &str,
        inputs: Vec<String>,
        input_map: Option<InputMap>,
    ) -> Result<Network, NetworkError> {
        let lines: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty())
            .collect();
        let mut it = lines.into_iter();
        let perr = |line: usize, message: String| NetworkError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut last_line = 0;
        let mut next = |what: &str| -> Result<(usize, &str), NetworkError> {
            match it.next() {
                Some((n, l)) => {
                    last_line = n;
                    Ok((n, l))
                }
                None => Err(perr(last_line, format!("file ends early: expected {what}"))),
            }
        };
        fn int(line: (usize, &str), what: &str, path: &Path) -> Result<usize, NetworkError> {
            line.1.parse::<usize>().map_err(|_| NetworkError::Parse {
                path: path.to_path_buf(),
                line: line.0,
                message: format!(
                    "expected {what} (a non-negative integer), found {:?}",
                    line.1
                ),
            })
        }
        fn num(line: (usize, &str), what: &str, path: &Path) -> Result<f64, NetworkError> {
            line.1
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| NetworkError::Parse {
                    path: path.to_path_buf(),
                    line: line.0,
                    message: format!("expected {what} (a finite number), found {:?}", line.1),
                })
        }
        let n_in = int(next("the number of inputs")?, "the number of inputs", path)?;
        let n_out = int(
            next("the number of outputs")?,
            "the number of outputs",
            path,
        )?;
        let n_hidden = int(
            next("the number of hidden layers")?,
            "the number of hidden layers",
            path,
        )?;
        let mut sizes = Vec::new();
        for l in 0..n_hidden {
            sizes.push(int(
                next("a hidden layer size")?,
                &format!("the size of hidden layer {l}"),
                path,
            )?);
        }
        sizes.push(n_out);
        let mut acts = Vec::new();
        for l in 0..=n_hidden {
            let (n, a) = next("an activation")?;
            acts.push(match a {
                "ReLU" | "relu" => Activation::Relu,
                "Affine" | "affine" | "Linear" | "linear" => Activation::Identity,
                other => {
                    return Err(perr(
                        n,
                        format!("activation {other:?} of layer {l} is not supported; portcheck reads ReLU and Affine layers only"),
                    ))
                }
            });
        }
        let mut layers = Vec::new();
        let mut width = n_in;
        for (l, (&size, &act)) in sizes.iter().zip(&acts).enumerate() {
            let mut weights = Vec::with_capacity(size);
            let mut bias = Vec::with_capacity(size);
            for j in 0..size {
                let mut row = Vec::with_capacity(width);
                for i in 0..width {
                    row.push(num(
                        next("a weight")?,
                        &format!("weight {i} of neuron {j} in layer {l}"),
                        path,
                    )?);
                }
                weights.push(row);
                bias.push(num(
                    next("a bias")?,
                    &format!("the bias of neuron {j} in layer {l}"),
                    path,
                )?);
            }
            layers.push(Layer {
                weights,
                bias,
                activation: act,
            });
            width = size;
        }
        let off = next("the output offset");
        let scale = next("the output scaling factor");
        if let (Ok(off), Ok(scale)) = (off, scale) {
            let (o, s) = (
                num(off, "the output offset", path)?,
                num(scale, "the output scaling factor", path)?,
            );
            if o != 0.0 || s != 1.0 {
                return Err(perr(
                    scale.0,
                    format!("output offset {o} and scale {s}: only 0.0 and 1.0 (no output scaling) are supported; fold them into the last layer"),
                ));
            }
        }
        if let Ok((n, l)) = next("") {
            return Err(perr(
                n,
                format!("unexpected extra line {l:?} after the network"),
            ));
        }
        if inputs.len() != n_in {
            return Err(NetworkError::Invalid {
                path: path.to_path_buf(),
                message: format!(
                    "the POLAR file has {n_in} inputs but {} input names were given",
                    inputs.len()
                ),
            });
        }
        let net = Network::new(inputs, input_map, layers);
        net.validate(path)?;
        Ok(net)
    }

    /// Load a weight file in the given format. For POLAR and ONNX the input
    /// names and map come from `meta` (`inputs`, `input_map`).
    pub fn load(
        path: &Path,
        format: Format,
        inputs: Option<Vec<String>>,
        input_map: Option<InputMap>,
    ) -> Result<Network, NetworkError> {
        let io = |source| NetworkError::Io {
            path: path.to_path_buf(),
            source,
        };
        match format {
            Format::Portcheck => {
                Network::from_json(path, &std::fs::read_to_string(path).map_err(io)?)
            }
            Format::Polar => {
                let text = std::fs::read_to_string(path).map_err(io)?;
                let inputs = inputs.ok_or_else(|| NetworkError::Invalid {
                    path: path.to_path_buf(),
                    message: "a POLAR file has no input names: give `inputs = [..]` (and `input-map`) in [package.metadata.portcheck.network]".into(),
                })?;
                Network::from_polar(path, &text, inputs, input_map)
            }
            Format::Onnx => {
                let bytes = std::fs::read(path).map_err(io)?;
                crate::network::onnx::read(path, &bytes, inputs, input_map)
            }
        }
    }
}

pub mod onnx;

/// `[package.metadata.portcheck.network]` of a network controller crate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct NetworkMeta {
    /// Weight file, relative to the crate root.
    pub weights: PathBuf,
    #[serde(default)]
    pub format: Format,
    /// The small network of the same structure for the code-level check.
    #[serde(default)]
    pub reduced: Option<PathBuf>,
    /// Deployment code vs weight file: largest allowed |difference| of the command [m/s^2].
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Input names (POLAR/ONNX files), overriding those of the file.
    #[serde(default)]
    pub inputs: Option<Vec<String>>,
    #[serde(default)]
    pub input_map: Option<InputMap>,
}

fn default_tolerance() -> f64 {
    1e-6
}

#[derive(Debug, thiserror::Error)]
pub enum MetaError {
    #[error("{manifest}: no [package.metadata.portcheck.network] table: a network controller names its weight file there, e.g. `weights = \"nn/weights.json\"`")]
    Missing { manifest: PathBuf },
    #[error("{manifest}: [package.metadata.portcheck.network]: {message}")]
    Invalid { manifest: PathBuf, message: String },
    #[error(transparent)]
    Network(#[from] NetworkError),
}

impl NetworkMeta {
    /// From the `package.metadata` value that `cargo_metadata` returns.
    pub fn from_package_metadata(
        manifest: &Path,
        metadata: &serde_json::Value,
    ) -> Result<NetworkMeta, MetaError> {
        let table = metadata
            .get("portcheck")
            .and_then(|p| p.get("network"))
            .ok_or_else(|| MetaError::Missing {
                manifest: manifest.to_path_buf(),
            })?;
        let meta: NetworkMeta =
            serde_json::from_value(table.clone()).map_err(|e| MetaError::Invalid {
                manifest: manifest.to_path_buf(),
                message: e.to_string(),
            })?;
        meta.check(manifest)?;
        Ok(meta)
    }

    /// Read directly from a `Cargo.toml`.
    pub fn from_manifest(manifest: &Path) -> Result<NetworkMeta, MetaError> {
        let text = std::fs::read_to_string(manifest).map_err(|source| NetworkError::Io {
            path: manifest.to_path_buf(),
            source,
        })?;
        let doc: toml::Value = toml::from_str(&text).map_err(|e| MetaError::Invalid {
            manifest: manifest.to_path_buf(),
            message: format!("not valid TOML: {e}"),
        })?;
        let meta = doc
            .get("package")
            .and_then(|p| p.get("metadata"))
            .cloned()
            .unwrap_or(toml::Value::Table(Default::default()));
        let json = serde_json::to_value(meta).expect("TOML converts to JSON");
        NetworkMeta::from_package_metadata(manifest, &json)
    }

    fn check(&self, manifest: &Path) -> Result<(), MetaError> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(MetaError::Invalid {
                manifest: manifest.to_path_buf(),
                message: format!(
                    "tolerance = {} must be a positive number (m/s^2), e.g. 1e-6",
                    self.tolerance
                ),
            });
        }
        Ok(())
    }

    /// Load the weight file named by the table; `root` is the crate root.
    pub fn load(&self, root: &Path) -> Result<Network, NetworkError> {
        self.load_file(&root.join(&self.weights), self.format)
    }

    pub fn load_reduced(&self, root: &Path) -> Option<Result<Network, NetworkError>> {
        self.reduced.as_ref().map(|r| {
            // The reduced file may be in another format than the weights: by extension.
            let format = match r.extension().and_then(|e| e.to_str()) {
                Some("json") => Format::Portcheck,
                Some("polar") => Format::Polar,
                Some("onnx") => Format::Onnx,
                _ => self.format,
            };
            self.load_file(&root.join(r), format)
        })
    }

    fn load_file(&self, path: &Path, format: Format) -> Result<Network, NetworkError> {
        let mut net = Network::load(path, format, self.inputs.clone(), self.input_map.clone())?;
        if format == Format::Portcheck {
            if let Some(names) = &self.inputs {
                net.inputs = names.clone();
            }
            if self.input_map.is_some() {
                net.input_map = self.input_map.clone();
            }
            net.validate(path)?;
        }
        Ok(net)
    }
}

/// C deployment code: generic fixed-size forward pass plus the weights as
/// `static const double` arrays, and an entry point
/// `double <name>(double v, double v_T, double h, double v_d, double t_hd)`.
pub mod deploy;
