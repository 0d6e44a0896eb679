//! A safe-set file read for measurement, either schema: `portcheck.safeset/1`
//! (one polytope, `A` and `b`) or `portcheck.safeset/2` (the union of its
//! `pieces`), DESIGN.md sections 3.1 and 3.2. Read here rather than through
//! the library so that the bench measures every file of either schema; no
//! hash or certificate is checked (nothing is decided on these numbers).

use super::need::Physics;
use anyhow::{bail, Context, Result};
use portcheck::geometry::lp::{self, Dense, Solution};
use serde_json::Value;
use std::path::Path;

/// One polytope `{ z : A z <= b }`.
pub struct Piece {
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
}

pub struct Set {
    pub vhc: String,
    pub class: String,
    pub schema: String,
    /// `physical` or `paper` (schema 2); schema 1 files are the paper's model.
    pub profile: String,
    pub pieces: Vec<Piece>,
    pub physics: Physics,
    /// Largest ego speed at which a lead appearing at `h_max` finds the ego
    /// in `S` (DESIGN.md section 2), when the file records it.
    pub v_reacq: Option<f64>,
}

/// The buffered commands of a probe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Buffer {
    /// Any admissible buffer: the minimum is over the buffer too.
    Free,
    /// Every buffered command at this value.
    All(f64),
}

fn matrix(v: &Value, what: &str, path: &Path) -> Result<Piece> {
    let rows = v["A"]
        .as_array()
        .with_context(|| format!("{}: {what}: no array `A`", path.display()))?;
    let b = v["b"]
        .as_array()
        .with_context(|| format!("{}: {what}: no array `b`", path.display()))?;
    let num = |x: &Value| {
        x.as_f64()
            .with_context(|| format!("{}: {what}: `{x}` is not a number", path.display()))
    };
    let a = rows
        .iter()
        .map(|r| {
            r.as_array()
                .with_context(|| {
                    format!("{}: {what}: a row of `A` is not an array", path.display())
                })?
                .iter()
                .map(num)
                .collect::<Result<Vec<f64>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    let b = b.iter().map(num).collect::<Result<Vec<f64>>>()?;
    if a.len() != b.len() {
        bail!(
            "{}: {what}: `A` has {} rows but `b` {} entries",
            path.display(),
            a.len(),
            b.len()
        );
    }
    Ok(Piece { a, b })
}

fn physics(params: &Value, path: &Path) -> Result<Physics> {
    let get = |k: &str| {
        params[k].as_f64().with_context(|| {
            format!(
                "{}: `params.{k}` is missing or not a number; the file must record every model and ODD value (DESIGN.md section 3.1)",
                path.display()
            )
        })
    };
    Ok(Physics {
        t_s: get("t_s")?,
        k: get("k")? as usize,
        c1: get("c1")?,
        c2: get("c2")?,
        a_min: get("a_min")?,
        a_max: get("a_max")?,
        w_max: get("w_max")?,
        a_t_min: get("a_T_min")?,
        a_t_max: get("a_T_max")?,
        h_min: get("h_min")?,
        h_max: get("h_max")?,
        t_hmin: get("t_hmin")?,
        v_min: get("v_min")?,
        v_max: get("v_max")?,
        v_t_min: get("v_T_min")?,
        v_t_max: get("v_T_max")?,
    })
}

pub fn read(path: &Path) -> Result<Set> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let j: Value = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not JSON; pass safe-set files (vhc/*.safeset.json)",
            path.display()
        )
    })?;
    let text_field = |k: &str| {
        j[k].as_str()
            .map(str::to_string)
            .with_context(|| format!("{}: no string field `{k}`", path.display()))
    };
    let schema = text_field("schema")?;
    let pieces = match schema.as_str() {
        "portcheck.safeset/1" => vec![matrix(&j, "A, b", path)?],
        "portcheck.safeset/2" => j["pieces"]
            .as_array()
            .with_context(|| format!("{}: schema 2 without an array `pieces`", path.display()))?
            .iter()
            .enumerate()
            .map(|(i, p)| matrix(p, &format!("pieces[{i}]"), path))
            .collect::<Result<_>>()?,
        other => bail!(
            "{}: schema `{other}` is not a safe-set schema this bench reads (portcheck.safeset/1 or /2)",
            path.display()
        ),
    };
    let physics = physics(&j["params"], path)?;
    let mut expected = vec!["v".to_string(), "v_T".into(), "h".into()];
    expected.extend((1..=physics.k).map(|j| format!("a_{j}")));
    let state: Vec<&str> = j["state"]
        .as_array()
        .map(|s| s.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    if state != expected {
        bail!(
            "{}: `state` is {state:?}, expected {expected:?} (DESIGN.md section 1, k = {})",
            path.display(),
            physics.k
        );
    }
    if let Some((i, _)) = pieces
        .iter()
        .enumerate()
        .find(|(_, p)| p.a.iter().any(|r| r.len() != expected.len()))
    {
        bail!(
            "{}: piece {i} has a row of the wrong length (the state has {} entries)",
            path.display(),
            expected.len()
        );
    }
    let v_reacq = j["v_reacq"]
        .as_f64()
        .or_else(|| j["params"]["v_reacq"].as_f64());
    Ok(Set {
        vhc: text_field("vhc")?,
        class: text_field("class")?,
        profile: j["profile"].as_str().unwrap_or("paper").to_string(),
        schema,
        pieces,
        physics,
        v_reacq,
    })
}

impl Piece {
    fn contains(&self, z: &[f64]) -> bool {
        self.a.iter().zip(&self.b).all(|(row, b)| {
            let lhs: f64 = row.iter().zip(z).map(|(x, y)| x * y).sum();
            lhs <= b + 1e-9 * (1.0 + b.abs())
        })
    }

    /// Smallest `h` of the piece at `(v, v_t)`; `None` when no state of it
    /// has these speeds.
    fn min_gap(&self, p: &Physics, v: f64, v_t: f64, buffer: Buffer) -> Option<f64> {
        // The rows over the free variables y = (h, a_1.., a_k).
        let rhs: Vec<f64> = self
            .a
            .iter()
            .zip(&self.b)
            .map(|(r, b)| b - r[0] * v - r[1] * v_t)
            .collect();
        match buffer {
            Buffer::All(u) => {
                // One variable: h >= (rhs - buffer part) / coefficient.
                let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
                for (r, c) in self.a.iter().zip(&rhs) {
                    let c = c - r[3..].iter().sum::<f64>() * u;
                    let tol = 1e-9 * (1.0 + c.abs());
                    match r[2] {
                        x if x > 0.0 => hi = hi.min(c / x),
                        x if x < 0.0 => lo = lo.max(c / x),
                        _ if c < -tol => return None,
                        _ => {}
                    }
                }
                (lo <= hi + 1e-9 * (1.0 + hi.abs())).then_some(lo)
            }
            Buffer::Free => {
                let rows: Vec<Vec<f64>> = self.a.iter().map(|r| r[2..].to_vec()).collect();
                let mut c = vec![0.0; 1 + p.k];
                c[0] = -1.0;
                let mut lo = vec![p.a_min; 1 + p.k];
                let mut hi = vec![p.a_max; 1 + p.k];
                (lo[0], hi[0]) = (0.0, 2.0 * p.h_max + 100.0);
                match lp::maximize_box(&c, &rows, &rhs, &lo, &hi) {
                    Dense::Optimal { value, .. } => Some(-value),
                    Dense::Infeasible { .. } => None,
                    Dense::Stalled => {
                        // The general solver, the box as rows.
                        let (mut rows, mut rhs) = (rows, rhs);
                        lp::push_box(&mut rows, &mut rhs, &lo, &hi);
                        match lp::maximize(&c, &rows, &rhs) {
                            Solution::Optimal { value, .. } => Some(-value),
                            _ => None,
                        }
                    }
                }
            }
        }
    }
}

impl Set {
    pub fn rows(&self) -> usize {
        self.pieces.iter().map(|p| p.a.len()).sum()
    }

    pub fn contains(&self, z: &[f64]) -> bool {
        self.pieces.iter().any(|p| p.contains(z))
    }

    /// Smallest gap in `S` at `(v, v_t)`: an LP per piece, the least over pieces.
    pub fn min_gap(&self, v: f64, v_t: f64, buffer: Buffer) -> Option<f64> {
        self.pieces
            .iter()
            .filter_map(|p| p.min_gap(&self.physics, v, v_t, buffer))
            .min_by(f64::total_cmp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn params(k: usize) -> Value {
        json!({ "t_s": 0.2, "k": k, "c1": 1.0, "c2": 0.1, "a_min": -4.0, "a_max": 2.0,
            "w_min": 0.0, "w_max": 0.0, "a_T_min": -1.0, "a_T_max": 0.5, "h_min": 5.0,
            "h_max": 100.0, "t_hmin": 0.9, "v_min": 0.0, "v_max": 40.0, "v_T_min": 0.0,
            "v_T_max": 36.0 })
    }

    fn write(name: &str, j: &Value) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!("fidelity-{}-{name}", std::process::id()));
        std::fs::write(&p, j.to_string()).unwrap();
        p
    }

    /// Schema 2: the union of two pieces, h >= v + 10 and h >= 2 v + 5;
    /// the smallest gap is the least over the pieces.
    #[test]
    fn schema_2_is_the_union_of_its_pieces() {
        let j = json!({ "schema": "portcheck.safeset/2", "vhc": "t", "class": "car",
            "profile": "physical", "v_reacq": 31.0, "state": ["v", "v_T", "h"], "params": params(0),
            "pieces": [
                { "A": [[1.0, 0.0, -1.0], [0.0, 0.0, 1.0]], "b": [-10.0, 100.0] },
                { "A": [[2.0, 0.0, -1.0], [0.0, 0.0, 1.0]], "b": [-5.0, 100.0] } ] });
        let s = read(&write("union.json", &j)).unwrap();
        assert_eq!((s.pieces.len(), s.rows(), s.v_reacq), (2, 4, Some(31.0)));
        assert!((s.min_gap(10.0, 0.0, Buffer::Free).unwrap() - 20.0).abs() < 1e-6);
        assert!((s.min_gap(2.0, 0.0, Buffer::Free).unwrap() - 9.0).abs() < 1e-6);
        assert_eq!(s.min_gap(95.0, 0.0, Buffer::Free), None);
        assert!(s.contains(&[2.0, 0.0, 10.0]) && !s.contains(&[2.0, 0.0, 8.0]));
    }

    /// Schema 1 with one buffered command: h >= 30 + 5 a_1, h >= 5.
    #[test]
    fn schema_1_gap_over_the_buffer_and_at_a_fixed_buffer() {
        let j = json!({ "schema": "portcheck.safeset/1", "vhc": "t", "class": "car",
            "state": ["v", "v_T", "h", "a_1"], "params": params(1),
            "A": [[0.0, 0.0, -1.0, 5.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]],
            "b": [-30.0, -5.0, 2.0, 4.0] });
        let s = read(&write("one.json", &j)).unwrap();
        assert_eq!(s.profile, "paper");
        assert!((s.min_gap(10.0, 5.0, Buffer::Free).unwrap() - 10.0).abs() < 1e-6);
        assert_eq!(s.min_gap(10.0, 5.0, Buffer::All(0.0)), Some(30.0));
        assert_eq!(s.min_gap(10.0, 5.0, Buffer::All(2.0)), Some(40.0));
        assert_eq!(s.min_gap(10.0, 5.0, Buffer::All(2.5)), None);
    }

    /// A missing model value is named, with the fix.
    #[test]
    fn missing_parameter_is_named() {
        let mut p = params(0);
        p.as_object_mut().unwrap().remove("c1");
        let j = json!({ "schema": "portcheck.safeset/1", "vhc": "t", "class": "car",
            "state": ["v", "v_T", "h"], "params": p, "A": [[0.0, 0.0, 1.0]], "b": [1.0] });
        let e = read(&write("noc1.json", &j)).err().unwrap().to_string();
        assert!(e.contains("`params.c1` is missing"), "{e}");
    }
}
