//! A controller under check, as the checking engines see it.
//!
//! The front end (crate metadata + the C prototype read with bindgen) turns
//! a controller crate into a [`CUnit`]: the C sources plus a generated
//! *adapter* with one uniform signature,
//!
//! ```c
//! double portcheck_command(const double *z);   /* z = [v, v_T, h, a_1..a_k] */
//! ```
//!
//! which fills the controller's own arguments or structs (converting to
//! `float` where the prototype says so), fixes the parameter combination of
//! the job, calls the entry point and returns its command as a double. The
//! engines (CBMC harness, native replay, falsification) only ever call the
//! adapter, so they do not depend on the controller's calling convention.

pub mod adapter;
pub mod ident;
pub mod location;
pub mod metadata;
pub mod prototype;
pub mod reserved;
pub mod tokens;

use crate::config::vhc::ObjectClass;
use portcheck_results::render;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Name of the adapter function every engine calls.
pub const ADAPTER_FN: &str = "portcheck_command";

/// One parameter combination of a job (driver inputs and object class).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Params {
    /// Desired speed [m/s].
    pub v_d: f64,
    /// Desired time gap [s].
    pub t_hd: f64,
    pub class: ObjectClass,
    /// Further named parameters of the controller, SI units.
    #[serde(default)]
    pub extra: BTreeMap<String, f64>,
}

impl Params {
    /// Human label of the combination, as every report prints it:
    /// `v_d=36.1 m/s (130.0 km/h) t_hd=1.8 s`.
    pub fn label(&self) -> String {
        let mut s = format!(
            "v_d={} t_hd={} s",
            render::speed(self.v_d),
            render::compact(self.t_hd)
        );
        for (k, v) in &self.extra {
            s.push_str(&format!(" {k}={}", render::compact(*v)));
        }
        s
    }

    /// The combination in a job id: `v_d=36.1111/t_hd=1.8[/name=x...]`,
    /// SI values with at most 6 significant digits (the JSON keeps them exact).
    pub fn id(&self) -> String {
        let mut s = format!(
            "v_d={}/t_hd={}",
            render::compact(self.v_d),
            render::compact(self.t_hd)
        );
        for (k, v) in &self.extra {
            s.push_str(&format!("/{k}={}", render::compact(*v)));
        }
        s
    }
}

/// C code ready for an engine: sources, flags and the adapter.
#[derive(Debug, Clone, PartialEq)]
pub struct CUnit {
    /// Short name for file names and reports (a C identifier).
    pub name: String,
    pub sources: Vec<PathBuf>,
    pub include_dirs: Vec<PathBuf>,
    /// `-D` defines: name and optional value.
    pub defines: Vec<(String, Option<String>)>,
    /// C source of the adapter (includes the controller's header itself).
    pub adapter: String,
    /// Whether the controller reads its previous commands `a_1..a_k`
    /// (otherwise the adapter ignores `z[3..]`).
    pub reads_previous: bool,
}

impl CUnit {
    /// The unit's `-I` and `-D` flags, as every native compiler call of it
    /// (preflight, replay, object scan, dependency listing) passes them.
    pub fn cc_flags(&self) -> Vec<String> {
        let includes = self
            .include_dirs
            .iter()
            .map(|d| format!("-I{}", d.display()));
        let defines = self.defines.iter().map(|(n, v)| match v {
            Some(x) => format!("-D{n}={x}"),
            None => format!("-D{n}"),
        });
        includes.chain(defines).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_and_ids_have_no_long_floats() {
        let p = Params {
            v_d: 130.0 / 3.6,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: [("k_e".to_string(), 0.1 + 0.2)].into(),
        };
        assert_eq!(p.label(), "v_d=36.1 m/s (130.0 km/h) t_hd=1.8 s k_e=0.3");
        assert_eq!(p.id(), "v_d=36.1111/t_hd=1.8/k_e=0.3");
    }
}
