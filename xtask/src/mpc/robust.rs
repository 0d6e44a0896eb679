//! The robust one-step constraint of the robust explicit MPC
//! (examples/acc-mpc-robust): the first command keeps the next state in a
//! certified safe set `S` for every admissible lead acceleration and
//! disturbance.
//!
//! The constraint is [`Admissible`] of `S` shrunk by the certificate's
//! margin: per band of lead speeds, every lifted row `coef.z + cmd*a_0 <=
//! rhs` with `cmd != 0` (rows with `cmd = 0` constrain the state alone; on
//! `S` they hold by the certificate). The certificate states that on every
//! band, at every state of `S`, some command in `[a_min, a_max]` satisfies
//! all of them, so the mpQP is feasible on `S` and its first command keeps
//! `z+` in `S` (with the margin to spare for rounding and the point-location
//! tolerance). Outside `S` the QP may be infeasible: no region, fallback.

use super::*;
use portcheck::config::model::{Band, VT};
use portcheck::geometry::admissible::Admissible;
use portcheck::safeset::SafeSet;

/// The default safe set the controller is designed on, relative to the workspace.
pub const DEFAULT_SET: &str = "vhc/vhc1.car.safeset.json";

/// The certified set and its lifted rows.
#[derive(Debug, Clone)]
pub struct Robust {
    /// The set file as given (workspace-relative when under the workspace).
    pub set_file: String,
    pub set: SafeSet,
    pub adm: Admissible,
}

impl Robust {
    /// The set at `path` (its VHC file `vhc/<name>.toml` beside it) and the VHC.
    pub fn load(root: &Path, path: &Path) -> Result<(Robust, Vhc)> {
        let set = portcheck::safeset::SafeSet::load(path)
            .with_context(|| format!("loading the safe set {}", path.display()))?;
        let vhc_path = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(format!("{}.toml", set.vhc));
        let file = vhc::load(&vhc_path)
            .with_context(|| format!("loading the set's VHC {}", vhc_path.display()))?;
        let vhc = file
            .class(set.class)
            .with_context(|| format!("{}: no [class.{}]", vhc_path.display(), set.class))?
            .clone();
        set.matches(path, &vhc).with_context(|| {
            format!(
                "{} does not belong to {}",
                path.display(),
                vhc_path.display()
            )
        })?;
        let model = Model::new(&vhc);
        let rhs = model.shrunk_rhs(&set.a, &set.b, set.certificate.margin);
        let adm = Admissible::new(&model, &set.a, &rhs);
        let set_file = path
            .strip_prefix(root)
            .unwrap_or(path)
            .display()
            .to_string();
        Ok((Robust { set_file, set, adm }, vhc))
    }

    pub fn bands(&self) -> usize {
        self.adm.bands.len()
    }

    pub fn band(&self, b: usize) -> &Band {
        &self.adm.bands[b].band
    }

    /// The band of a state (the first one at a border).
    pub fn band_of(&self, theta: &[f64]) -> usize {
        self.adm.bands_at(theta[VT]).next().unwrap_or(0)
    }

    /// The constraint rows on `a_0` of band `b` as QP rows `(G_i, w_i, S_i)`
    /// (physical parameters), normalised by `|cmd|`: `±a_0 <= w + S th`.
    /// Rows that hold for every command on `domain` (scaled) are left out.
    pub fn qp_rows(
        &self,
        b: usize,
        nx: usize,
        sc: &[f64],
        domain: &(Vec<Vec<f64>>, Vec<f64>),
    ) -> Vec<(DVector<f64>, f64, DVector<f64>)> {
        let mut out: Vec<(DVector<f64>, f64, DVector<f64>)> = Vec::new();
        for row in &self.adm.bands[b].rows {
            if row.cmd == 0.0 {
                continue;
            }
            let a_ext = if row.cmd > 0.0 {
                self.adm.a_max
            } else {
                self.adm.a_min
            };
            let scaled: Vec<f64> = row.z.iter().zip(sc).map(|(c, s)| c * s).collect();
            let never_binds = max_over(&scaled, &domain.0, &domain.1)
                .is_some_and(|m| m <= row.rhs - row.cmd * a_ext);
            if never_binds {
                continue;
            }
            let k = row.cmd.abs();
            let mut g = DVector::zeros(nx);
            g[0] = row.cmd.signum();
            let s = DVector::from_iterator(row.z.len(), row.z.iter().map(|c| -c / k));
            let w = row.rhs / k;
            if out
                .iter()
                .any(|(g2, w2, s2)| *g2 == g && *w2 == w && *s2 == s)
            {
                continue;
            }
            out.push((g, w, s));
        }
        out
    }
}
