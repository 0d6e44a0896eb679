//! C deployment code of a network controller, from `templates/network*.j2`.
//!
//! Two parts, as networks are usually deployed: generic code
//! (`<entry>.c`/`<entry>.h`, independent of the weights) and the network as
//! data (`nn_weights.h`). The code-level check swaps only the data header
//! for the reduced network, so it checks exactly the deployed code.

use super::{Activation, Network};
use std::path::{Path, PathBuf};

pub const WEIGHTS_HEADER: &str = "nn_weights.h";

const CODE: &str = include_str!("../../templates/network.c.j2");
const HEADER: &str = include_str!("../../templates/network.h.j2");
const WEIGHTS: &str = include_str!("../../templates/network_weights.h.j2");

/// A C double literal that parses back to exactly `x` (shortest round trip).
pub fn c_double(x: f64) -> String {
    // `{:e}` always carries an exponent (`1e0`, `-2.5e-1`): a valid C double literal.
    format!("{x:e}")
}

fn render(template: &str, ctx: minijinja::Value) -> String {
    let mut env = minijinja::Environment::new();
    env.add_template("t", template)
        .expect("built-in template parses");
    let mut s = env
        .get_template("t")
        .unwrap()
        .render(ctx)
        .expect("built-in template renders");
    s.push('\n');
    s
}

/// `nn_weights.h` for `net`; `source` names the weight file in the comment.
pub fn weights_header(net: &Network, source: &str) -> String {
    let map = net.input_map();
    let input_map: Vec<Vec<String>> = (0..net.inputs.len())
        .map(|i| map.coefficients(i).iter().map(|x| c_double(*x)).collect())
        .collect();
    let mut sizes = vec![net.inputs.len()];
    sizes.extend(net.layers.iter().map(|l| l.outputs()));
    let relu: Vec<u8> = net
        .layers
        .iter()
        .map(|l| (l.activation == Activation::Relu) as u8)
        .collect();
    let mut weights = Vec::new();
    let mut bias = Vec::new();
    for layer in &net.layers {
        for row in &layer.weights {
            weights.push(
                row.iter()
                    .map(|x| c_double(*x))
                    .collect::<Vec<_>>()
                    .join(", "),
            );
        }
        bias.push(
            layer
                .bias
                .iter()
                .map(|x| c_double(*x))
                .collect::<Vec<_>>()
                .join(", "),
        );
    }
    let n_weights: usize = net.layers.iter().map(|l| l.inputs() * l.outputs()).sum();
    let n_bias: usize = net.layers.iter().map(|l| l.outputs()).sum();
    render(
        WEIGHTS,
        minijinja::context! {
            source => source, shape => net.shape(), n_inputs => net.inputs.len(), n_layers => net.layers.len(),
            max_width => sizes.iter().copied().max().unwrap_or(1), input_map => input_map, sizes => sizes,
            relu => relu, weights => weights, bias => bias, n_weights => n_weights, n_bias => n_bias,
        },
    )
}

/// The generic code `<entry>.c` (includes `<entry>.h` and `nn_weights.h`).
pub fn code(entry: &str) -> String {
    render(
        CODE,
        minijinja::context! { entry => entry, header => format!("{entry}.h"), weights_header => WEIGHTS_HEADER },
    )
}

pub fn header(entry: &str) -> String {
    let guard = format!("PORTCHECK_{}_H", entry.to_ascii_uppercase());
    render(
        HEADER,
        minijinja::context! { entry => entry, guard => guard },
    )
}

#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    #[error("entry point name {0:?} is not a C identifier")]
    BadName(String),
    #[error("{path}: cannot write: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Files of the deployment: `(relative path, contents)`.
pub fn files(
    net: &Network,
    entry: &str,
    source: &str,
) -> Result<Vec<(String, String)>, DeployError> {
    if !crate::config::vhc::is_identifier(entry) {
        return Err(DeployError::BadName(entry.into()));
    }
    Ok(vec![
        (format!("{entry}.c"), code(entry)),
        (format!("{entry}.h"), header(entry)),
        (WEIGHTS_HEADER.to_string(), weights_header(net, source)),
    ])
}

/// Write the deployment files into `dir`; returns their paths.
pub fn write(
    net: &Network,
    entry: &str,
    source: &str,
    dir: &Path,
) -> Result<Vec<PathBuf>, DeployError> {
    let mut out = Vec::new();
    std::fs::create_dir_all(dir).map_err(|source| DeployError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for (name, text) in files(net, entry, source)? {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| DeployError::Io {
            path: path.clone(),
            source,
        })?;
        out.push(path);
    }
    Ok(out)
}

/// How the deployment files on disk depart from the generated ones.
#[derive(Debug, thiserror::Error)]
pub enum ConformanceError {
    #[error(transparent)]
    Deploy(#[from] DeployError),
    #[error("{path}: cannot read: {source}")]
    Unreadable {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path}:{line}: the deployment code is not the code portcheck generates for the weight file \
         (generated: `{expected}`, found: `{found}`); only the generated code has a known relation to the \
         network, so regenerate it: `portcheck::network::deploy::write(&net, \"{entry}\", \"{weights}\", dir)` \
         (in the portcheck repository: PORTCHECK_BLESS=1 cargo test --test integration network_deploy::)"
    )]
    Differs {
        path: PathBuf,
        line: usize,
        expected: String,
        found: String,
        entry: String,
        weights: String,
    },
}

/// The weight file's name as the generated `nn_weights.h` in `dir` states it
/// in its first line; `None` when that line is not the generator's or the
/// name could end the comment (text after `*/` would be code).
fn stated_source(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(WEIGHTS_HEADER)).ok()?;
    let first = text.lines().next()?;
    let name = first
        .strip_prefix("/* Generated by portcheck (templates/network_weights.h.j2) from ")?
        .strip_suffix(':')?;
    (!name.contains("*/")).then(|| name.to_string())
}

/// Check that `<entry>.c`, `<entry>.h` and `nn_weights.h` in `dir` are byte
/// for byte what [`files`] generates for `net` (the weight file's name in
/// the header comment as the header states it, else `source`): then the code
/// is the template's, whose arithmetic is known, with exactly `net`'s weights.
pub fn conformance(
    net: &Network,
    entry: &str,
    source: &str,
    dir: &Path,
) -> Result<(), ConformanceError> {
    let source = stated_source(dir).unwrap_or_else(|| source.to_string());
    let generated = files(net, entry, &source)?;
    for (name, want) in generated {
        let path = dir.join(&name);
        let have = std::fs::read(&path).map_err(|source| ConformanceError::Unreadable {
            path: path.clone(),
            source,
        })?;
        if have == want.as_bytes() {
            continue;
        }
        let have = String::from_utf8_lossy(&have);
        let (mut w, mut h) = (want.split('\n'), have.split('\n'));
        let mut line = 1;
        let (expected, found) = loop {
            match (w.next(), h.next()) {
                (Some(a), Some(b)) if a == b => line += 1,
                (a, b) => break (a.unwrap_or("(end of file)"), b.unwrap_or("(end of file)")),
            }
        };
        return Err(ConformanceError::Differs {
            path,
            line,
            expected: expected.trim().to_string(),
            found: found.trim().to_string(),
            entry: entry.to_string(),
            weights: source,
        });
    }
    Ok(())
}

/// The deployment code compiled natively (with the `cc` crate's compiler
/// detection) into a small program that evaluates it on a batch of states:
/// the integration step and the replay of counterexamples.
#[derive(Debug, Clone)]
pub struct Native {
    pub exe: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum NativeError {
    #[error("cannot find a C compiler: {0}; install gcc or clang (Debian: apt-get install gcc)")]
    NoCompiler(String),
    #[error("compiling the deployment code failed ({cmd}):\n{stderr}")]
    Compile { cmd: String, stderr: String },
    #[error("running {exe}: {message}")]
    Run { exe: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

const DRIVER: &str = r#"/* portcheck native evaluation driver: reads lines of 6 doubles as
 * 16-hex-digit bit patterns (v v_T h a_1 v_d t_hd), prints the command's bits. */
#include <stdio.h>
#include <string.h>
#include <stdint.h>
#include "ENTRY.h"
static double from_bits(unsigned long long b) { double x; memcpy(&x, &b, sizeof x); return x; }
int main(void) {
    unsigned long long b[6];
    while (scanf("%llx %llx %llx %llx %llx %llx", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5]) == 6) {
        double a = ENTRY(from_bits(b[0]), from_bits(b[1]), from_bits(b[2]), from_bits(b[3]), from_bits(b[4]), from_bits(b[5]));
        unsigned long long r; memcpy(&r, &a, sizeof r);
        printf("%016llx\n", r);
    }
    return 0;
}
"#;

impl Native {
    /// Compile `<dir>/<entry>.c` with the weights header found in
    /// `weights_dir` (so a reduced network can be swapped in) into `out_dir`.
    pub fn build(
        dir: &Path,
        entry: &str,
        weights_dir: &Path,
        out_dir: &Path,
    ) -> Result<Native, NativeError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| NativeError::Io { path, source }
        };
        std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
        let driver = out_dir.join("portcheck_nn_driver.c");
        std::fs::write(&driver, DRIVER.replace("ENTRY", entry)).map_err(io(&driver))?;
        let exe = out_dir.join(format!("{entry}_native"));
        let target = std::env::var("TARGET").unwrap_or_else(|_| host_triple());
        let compiler = cc::Build::new()
            .cargo_metadata(false)
            .cargo_warnings(false)
            .target(&target)
            .host(&target)
            .opt_level(0)
            .try_get_compiler()
            .map_err(|e| NativeError::NoCompiler(e.to_string()))?;
        let mut cmd = compiler.to_command();
        // -ffp-contract=off: no fused multiply-add, the same rounding as the Rust evaluation.
        cmd.arg("-std=c99")
            .arg("-ffp-contract=off")
            .arg("-I")
            .arg(dir)
            .arg("-I")
            .arg(weights_dir);
        cmd.arg(dir.join(format!("{entry}.c")))
            .arg(&driver)
            .arg("-o")
            .arg(&exe);
        let shown = crate::process::display_command(&cmd);
        let out = cmd
            .output()
            .map_err(|e| NativeError::NoCompiler(e.to_string()))?;
        if !out.status.success() {
            return Err(NativeError::Compile {
                cmd: shown,
                stderr: String::from_utf8_lossy(&out.stderr).into(),
            });
        }
        Ok(Native { exe })
    }

    /// The entry point's arguments `[v, v_T, h, a_1, v_d, t_hd]` for state
    /// `z = [v, v_T, h, a_1, ..]` (`a_1 = 0` without a delay).
    pub fn arguments(z: &[f64], params: &crate::controller::Params) -> [f64; 6] {
        let a_1 = z.get(3).copied().unwrap_or(0.0);
        [z[0], z[1], z[2], a_1, params.v_d, params.t_hd]
    }

    /// Commands for the entry point's arguments ([`Native::arguments`]), bit-exact.
    pub fn eval(&self, inputs: &[[f64; 6]]) -> Result<Vec<f64>, NativeError> {
        use std::io::Write;
        let run = |message: String| NativeError::Run {
            exe: self.exe.clone(),
            message,
        };
        let mut child = std::process::Command::new(&self.exe)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| run(e.to_string()))?;
        let mut text = String::with_capacity(inputs.len() * 90);
        for x in inputs {
            let line: Vec<String> = x.iter().map(|v| format!("{:016x}", v.to_bits())).collect();
            text.push_str(&line.join(" "));
            text.push('\n');
        }
        let mut stdin = child.stdin.take().unwrap();
        let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
        let out = child.wait_with_output().map_err(|e| run(e.to_string()))?;
        writer
            .join()
            .expect("writer thread")
            .map_err(|e| run(e.to_string()))?;
        if !out.status.success() {
            return Err(run(format!("exited with {}", out.status)));
        }
        let vals: Result<Vec<f64>, _> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| u64::from_str_radix(l.trim(), 16).map(f64::from_bits))
            .collect();
        let vals = vals.map_err(|e| run(format!("unreadable output: {e}")))?;
        if vals.len() != inputs.len() {
            return Err(run(format!(
                "returned {} commands for {} states (crashed?)",
                vals.len(),
                inputs.len()
            )));
        }
        Ok(vals)
    }
}

fn host_triple() -> String {
    let arch = std::env::consts::ARCH;
    match std::env::consts::OS {
        "linux" => format!("{arch}-unknown-linux-gnu"),
        "macos" => format!("{arch}-apple-darwin"),
        os => format!("{arch}-unknown-{os}"),
    }
}
