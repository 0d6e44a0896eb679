//! Vehicle hardware configurations (VHCs) and their operational design domain.
//!
//! Files are TOML. Human units are allowed when the unit is part of the key
//! (`v_max_kmh`); everything in the [`Vhc`] value is SI. Each VHC file names
//! the common ODD file it extends (`odd = "odd.toml"`, relative to the VHC
//! file) and may override sensor range and lead bounds per object class.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Object class of the front object: one safe set per (VHC, class).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum ObjectClass {
    Car,
    Pedestrian,
}

impl ObjectClass {
    pub const ALL: [ObjectClass; 2] = [ObjectClass::Car, ObjectClass::Pedestrian];
    pub fn as_str(self) -> &'static str {
        match self {
            ObjectClass::Car => "car",
            ObjectClass::Pedestrian => "pedestrian",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "car" => Some(ObjectClass::Car),
            "pedestrian" => Some(ObjectClass::Pedestrian),
            _ => None,
        }
    }
}

impl fmt::Display for ObjectClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How the lead vehicle's acceleration is bounded (DESIGN.md section 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LeadModel {
    /// `a_T` in its box and restricted so that `v_T+` stays in its bounds.
    #[default]
    SpeedLimited,
    /// `a_T` anywhere in its box.
    Box,
}

impl LeadModel {
    pub fn as_str(self) -> &'static str {
        match self {
            LeadModel::SpeedLimited => "speed-limited",
            LeadModel::Box => "box",
        }
    }
}

/// Which model of the closed-loop step the safe set and the checks use
/// (DESIGN.md sections 1.1 and 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// Vehicles stop and stay stopped; the sensor range may be an exit.
    #[default]
    Physical,
    /// The paper's linear model; every boundary of the ODD is a hazard.
    Paper,
}

impl Profile {
    pub const ALL: [Profile; 2] = [Profile::Physical, Profile::Paper];
    pub fn as_str(self) -> &'static str {
        match self {
            Profile::Physical => "physical",
            Profile::Paper => "paper",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Profile::ALL.into_iter().find(|p| p.as_str() == s)
    }
}

impl fmt::Display for Profile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What reaching a boundary of the ODD means (DESIGN.md section 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// Reaching it is unsafe.
    Hazard,
    /// Reaching it ends the task and is not unsafe by itself.
    Exit,
}

impl Boundary {
    pub const ALL: [Boundary; 2] = [Boundary::Hazard, Boundary::Exit];
    pub fn as_str(self) -> &'static str {
        match self {
            Boundary::Hazard => "hazard",
            Boundary::Exit => "exit",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Boundary::ALL.into_iter().find(|b| b.as_str() == s)
    }
}

/// Everything the model and the ODD of one (VHC, class) need, in SI units.
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
pub struct Vhc {
    pub name: String,
    pub class: ObjectClass,
    pub lead_model: LeadModel,
    /// Cycle time `t_s` [s].
    pub t_s: f64,
    /// Actuation delay in cycles.
    pub k: usize,
    pub c1: f64,
    pub c2: f64,
    pub a_min: f64,
    pub a_max: f64,
    pub w_min: f64,
    pub w_max: f64,
    pub a_t_min: f64,
    pub a_t_max: f64,
    pub v_min: f64,
    pub v_max: f64,
    pub v_t_min: f64,
    pub v_t_max: f64,
    pub h_min: f64,
    pub h_max: f64,
    pub t_hmin: f64,
    /// Shape of the safe set: relative time gap of the row
    /// `h - h_min >= t_rel (v - v_T)` added before the iteration (see [`crate::safeset::compute`]).
    #[serde(default)]
    pub t_rel: Option<f64>,
    /// Model of the step: standstill or the paper's linear one.
    #[serde(default = "paper")]
    pub profile: Profile,
    /// The sensor range `h <= h_max`: an exit or a hazard.
    #[serde(default = "hazard")]
    pub sensor_range: Boundary,
}

fn paper() -> Profile {
    Profile::Paper
}

fn hazard() -> Boundary {
    Boundary::Hazard
}

impl Vhc {
    /// Every model and ODD value, by name, in SI units: the `params` of a safe-set file.
    pub fn params(&self) -> BTreeMap<&'static str, f64> {
        let mut p = BTreeMap::from([
            ("t_s", self.t_s),
            ("k", self.k as f64),
            ("c1", self.c1),
            ("c2", self.c2),
            ("a_min", self.a_min),
            ("a_max", self.a_max),
            ("w_min", self.w_min),
            ("w_max", self.w_max),
            ("a_T_min", self.a_t_min),
            ("a_T_max", self.a_t_max),
            ("v_min", self.v_min),
            ("v_max", self.v_max),
            ("v_T_min", self.v_t_min),
            ("v_T_max", self.v_t_max),
            ("h_min", self.h_min),
            ("h_max", self.h_max),
            ("t_hmin", self.t_hmin),
        ]);
        if let Some(t) = self.t_rel {
            p.insert("safe_set_t_rel", t);
        }
        p
    }

    /// Names of the state coordinates, in the order of DESIGN.md section 1.
    pub fn state_names(&self) -> Vec<String> {
        let mut names = vec!["v".to_string(), "v_T".to_string(), "h".to_string()];
        names.extend((1..=self.k).map(|j| format!("a_{j}")));
        names
    }

    /// Hash of every input the safe set depends on (model, ODD, class, lead model).
    pub fn source_hash(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        h.update(b"portcheck.vhc/1\0");
        h.update(self.name.as_bytes());
        h.update([0]);
        h.update(self.class.as_str().as_bytes());
        h.update([0]);
        h.update(self.lead_model.as_str().as_bytes());
        for (key, value) in self.params() {
            h.update(key.as_bytes());
            h.update(value.to_bits().to_le_bytes());
        }
        // The paper profile hashes as the linear model always did, so its
        // sets stay valid; every other choice is part of the inputs.
        if self.profile != Profile::Paper {
            h.update(b"profile\0");
            h.update(self.profile.as_str().as_bytes());
            h.update(b"\0h_max\0");
            h.update(self.sensor_range.as_str().as_bytes());
        }
        let digest = h.finalize();
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        format!("sha256:{hex}")
    }
}

/// A VHC file as loaded: the VHC for each class it defines.
#[derive(Debug, Clone)]
pub struct VhcFile {
    pub path: PathBuf,
    pub name: String,
    pub classes: BTreeMap<ObjectClass, Vhc>,
}

impl VhcFile {
    pub fn class(&self, class: ObjectClass) -> Option<&Vhc> {
        self.classes.get(&class)
    }
}

/// A configuration error, located in its file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Invalid {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

const KMH: f64 = 1.0 / 3.6;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOdd {
    v_min_kmh: Spanned<f64>,
    v_max_kmh: Spanned<f64>,
    #[serde(rename = "v_T_min_kmh")]
    v_t_min_kmh: Spanned<f64>,
    #[serde(rename = "v_T_max_kmh")]
    v_t_max_kmh: Spanned<f64>,
    h_min_m: Spanned<f64>,
    t_hmin_s: Spanned<f64>,
    #[serde(rename = "a_T_min_mps2")]
    a_t_min_mps2: Spanned<f64>,
    #[serde(rename = "a_T_max_mps2")]
    a_t_max_mps2: Spanned<f64>,
    #[serde(default)]
    lead_model: Option<LeadModel>,
    #[serde(default)]
    safe_set_t_rel_s: Option<Spanned<f64>>,
    /// `physical` (default) or `paper`.
    #[serde(default)]
    profile: Option<Spanned<String>>,
    #[serde(default)]
    boundaries: Option<RawBoundaries>,
}

/// `[boundaries]`: which boundary of the ODD is an exit. Only the sensor
/// range can be one (an allow-list: the others are hazards).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBoundaries {
    h_max: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVhc {
    name: Spanned<String>,
    odd: Spanned<String>,
    c1: Spanned<f64>,
    c2: Spanned<f64>,
    t_cycle_s: Spanned<f64>,
    delay_steps: Spanned<i64>,
    a_min_mps2: Spanned<f64>,
    a_max_mps2: Spanned<f64>,
    w_min_mps2: Spanned<f64>,
    w_max_mps2: Spanned<f64>,
    h_max_m: Spanned<f64>,
    #[serde(default)]
    lead_model: Option<LeadModel>,
    #[serde(default)]
    class: BTreeMap<String, Spanned<RawClass>>,
    /// Overrides the ODD's safe-set shape row for this VHC.
    #[serde(default)]
    safe_set_t_rel_s: Option<Spanned<f64>>,
}

/// Per-class overrides: sensor range and lead bounds.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawClass {
    h_max_m: Option<Spanned<f64>>,
    #[serde(rename = "v_T_min_kmh")]
    v_t_min_kmh: Option<Spanned<f64>>,
    #[serde(rename = "v_T_max_kmh")]
    v_t_max_kmh: Option<Spanned<f64>>,
    #[serde(rename = "a_T_min_mps2")]
    a_t_min_mps2: Option<Spanned<f64>>,
    #[serde(rename = "a_T_max_mps2")]
    a_t_max_mps2: Option<Spanned<f64>>,
}

/// Source text of one file, to turn byte spans into line numbers.
struct Source<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Source<'_> {
    fn line(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())]
            .matches('\n')
            .count()
            + 1
    }
    fn err<T>(
        &self,
        span: std::ops::Range<usize>,
        message: impl Into<String>,
    ) -> Result<T, ConfigError> {
        Err(ConfigError::Invalid {
            path: self.path.to_path_buf(),
            line: self.line(span.start),
            message: message.into(),
        })
    }
    fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, ConfigError> {
        toml::from_str(self.text).map_err(|e| ConfigError::Invalid {
            path: self.path.to_path_buf(),
            line: e.span().map(|s| self.line(s.start)).unwrap_or(1),
            message: e.message().trim().to_string(),
        })
    }
}

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A value with the place it came from, so that cross-field checks can point at it.
#[derive(Clone, Copy)]
struct Located<'s> {
    value: f64,
    src: &'s Source<'s>,
    span: (usize, usize),
    key: &'static str,
}

impl<'s> Located<'s> {
    fn new(src: &'s Source<'s>, key: &'static str, v: &Spanned<f64>, scale: f64) -> Self {
        Located {
            value: *v.get_ref() * scale,
            src,
            span: (v.span().start, v.span().end),
            key,
        }
    }
    fn fail<T>(&self, message: impl Into<String>) -> Result<T, ConfigError> {
        self.src.err(
            self.span.0..self.span.1,
            format!("field `{}`: {}", self.key, message.into()),
        )
    }
    fn finite(self) -> Result<Self, ConfigError> {
        if self.value.is_finite() {
            Ok(self)
        } else {
            self.fail("must be a finite number")
        }
    }
}

/// Load a VHC file and the ODD file it names; one [`Vhc`] per class.
///
/// A file without `[class.*]` tables defines the `car` class only.
pub fn load(path: &Path) -> Result<VhcFile, ConfigError> {
    let text = read(path)?;
    let src = Source { path, text: &text };
    let raw: RawVhc = src.parse()?;

    let odd_path = path
        .parent()
        .unwrap_or(Path::new("."))
        .join(raw.odd.get_ref());
    let odd_text = match std::fs::read_to_string(&odd_path) {
        Ok(t) => t,
        Err(e) => {
            return src.err(
                raw.odd.span(),
                format!(
                "field `odd`: cannot read ODD file {}: {e}; the path is relative to this VHC file",
                odd_path.display()
            ),
            )
        }
    };
    let odd_src = Source {
        path: &odd_path,
        text: &odd_text,
    };
    let odd: RawOdd = odd_src.parse()?;

    let name = raw.name.get_ref().clone();
    if !is_identifier(&name) {
        return src.err(
            raw.name.span(),
            format!("field `name`: {name:?} is not an identifier (letters, digits, `_`, not starting with a digit)"),
        );
    }
    let mut classes = BTreeMap::new();
    let mut class_tables: Vec<(ObjectClass, Option<&Spanned<RawClass>>)> = Vec::new();
    if raw.class.is_empty() {
        class_tables.push((ObjectClass::Car, None));
    }
    for (key, table) in &raw.class {
        let Some(class) = ObjectClass::parse(key) else {
            return src.err(
                table.span(),
                format!("unknown object class `{key}`; expected `car` or `pedestrian`"),
            );
        };
        class_tables.push((class, Some(table)));
    }
    for (class, table) in class_tables {
        let over = table.map(|t| t.get_ref());
        let h_max = match over.and_then(|o| o.h_max_m.as_ref()) {
            Some(v) => Located::new(&src, "h_max_m", v, 1.0),
            None => Located::new(&src, "h_max_m", &raw.h_max_m, 1.0),
        };
        let v_t_min = match over.and_then(|o| o.v_t_min_kmh.as_ref()) {
            Some(v) => Located::new(&src, "v_T_min_kmh", v, KMH),
            None => Located::new(&odd_src, "v_T_min_kmh", &odd.v_t_min_kmh, KMH),
        };
        let v_t_max = match over.and_then(|o| o.v_t_max_kmh.as_ref()) {
            Some(v) => Located::new(&src, "v_T_max_kmh", v, KMH),
            None => Located::new(&odd_src, "v_T_max_kmh", &odd.v_t_max_kmh, KMH),
        };
        let a_t_min = match over.and_then(|o| o.a_t_min_mps2.as_ref()) {
            Some(v) => Located::new(&src, "a_T_min_mps2", v, 1.0),
            None => Located::new(&odd_src, "a_T_min_mps2", &odd.a_t_min_mps2, 1.0),
        };
        let a_t_max = match over.and_then(|o| o.a_t_max_mps2.as_ref()) {
            Some(v) => Located::new(&src, "a_T_max_mps2", v, 1.0),
            None => Located::new(&odd_src, "a_T_max_mps2", &odd.a_t_max_mps2, 1.0),
        };
        let vhc = build(
            &src, &odd_src, &raw, &odd, &name, class, h_max, v_t_min, v_t_max, a_t_min, a_t_max,
        )?;
        classes.insert(class, vhc);
    }
    Ok(VhcFile {
        path: path.to_path_buf(),
        name,
        classes,
    })
}

#[allow(clippy::too_many_arguments)]
fn build<'s>(
    src: &'s Source<'s>,
    odd_src: &'s Source<'s>,
    raw: &RawVhc,
    odd: &RawOdd,
    name: &str,
    class: ObjectClass,
    h_max: Located<'s>,
    v_t_min: Located<'s>,
    v_t_max: Located<'s>,
    a_t_min: Located<'s>,
    a_t_max: Located<'s>,
) -> Result<Vhc, ConfigError> {
    let l =
        |s: &'s Source<'s>, key, v: &Spanned<f64>, scale| Located::new(s, key, v, scale).finite();
    let t_s = l(src, "t_cycle_s", &raw.t_cycle_s, 1.0)?;
    let c1 = l(src, "c1", &raw.c1, 1.0)?;
    let c2 = l(src, "c2", &raw.c2, 1.0)?;
    let a_min = l(src, "a_min_mps2", &raw.a_min_mps2, 1.0)?;
    let a_max = l(src, "a_max_mps2", &raw.a_max_mps2, 1.0)?;
    let w_min = l(src, "w_min_mps2", &raw.w_min_mps2, 1.0)?;
    let w_max = l(src, "w_max_mps2", &raw.w_max_mps2, 1.0)?;
    let v_min = l(odd_src, "v_min_kmh", &odd.v_min_kmh, KMH)?;
    let v_max = l(odd_src, "v_max_kmh", &odd.v_max_kmh, KMH)?;
    let h_min = l(odd_src, "h_min_m", &odd.h_min_m, 1.0)?;
    let t_hmin = l(odd_src, "t_hmin_s", &odd.t_hmin_s, 1.0)?;
    let (h_max, v_t_min, v_t_max, a_t_min, a_t_max) = (
        h_max.finite()?,
        v_t_min.finite()?,
        v_t_max.finite()?,
        a_t_min.finite()?,
        a_t_max.finite()?,
    );

    if t_s.value <= 0.0 {
        return t_s.fail(format!("cycle time must be > 0 s, got {}", t_s.value));
    }
    let k = *raw.delay_steps.get_ref();
    if k < 0 {
        return src.err(
            raw.delay_steps.span(),
            format!("field `delay_steps`: the delay must be >= 0 cycles, got {k}"),
        );
    }
    if k > 8 {
        return src.err(
            raw.delay_steps.span(),
            format!(
                "field `delay_steps`: {k} cycles is beyond what portcheck supports (at most 8)"
            ),
        );
    }
    for c in [c1, c2] {
        if !(c.value > 0.0 && c.value <= 1.0) {
            return c.fail(format!("coefficient must be in (0, 1], got {}", c.value));
        }
    }
    let ordered = |lo: Located<'s>, hi: Located<'s>, strict: bool| -> Result<(), ConfigError> {
        if lo.value > hi.value || (strict && lo.value == hi.value) {
            hi.fail(format!(
                "must be {} `{}` = {}, got {}",
                if strict { "greater than" } else { "at least" },
                lo.key,
                lo.value / scale_of(lo.key),
                hi.value / scale_of(hi.key)
            ))
        } else {
            Ok(())
        }
    };
    ordered(a_min, a_max, true)?;
    if a_min.value > 0.0 || a_max.value < 0.0 {
        return a_min.fail("the command range [a_min, a_max] must contain 0");
    }
    ordered(w_min, w_max, false)?;
    ordered(a_t_min, a_t_max, false)?;
    ordered(v_min, v_max, true)?;
    ordered(v_t_min, v_t_max, true)?;
    ordered(h_min, h_max, true)?;
    if v_min.value < 0.0 {
        return v_min.fail("speeds must be >= 0");
    }
    if v_t_min.value < 0.0 {
        return v_t_min.fail("speeds must be >= 0");
    }
    if t_hmin.value < 0.0 {
        return t_hmin.fail("the minimum time gap must be >= 0 s");
    }
    if h_min.value < 0.0 {
        return h_min.fail("the minimum headway must be >= 0 m");
    }
    if a_t_min.value > 0.0 || a_t_max.value < 0.0 {
        return a_t_min.fail("the lead acceleration range must contain 0");
    }
    // The speed-limited lead model has three bands of v_T (cannot brake fully,
    // free, cannot accelerate fully); they must not overlap.
    let band = t_s.value * (a_t_min.value.abs() + a_t_max.value);
    if v_t_max.value - v_t_min.value <= band {
        return v_t_max.fail(format!(
            "the lead speed range [{:.3}, {:.3}] m/s is too narrow for cycle time {} s: \
             v_T_max - v_T_min must exceed t_s*(|a_T_min| + a_T_max) = {band:.3} m/s; widen it or shorten the cycle",
            v_t_min.value, v_t_max.value, t_s.value
        ));
    }
    let lead_model = raw.lead_model.or(odd.lead_model).unwrap_or_default();
    let t_rel_src = match (&raw.safe_set_t_rel_s, &odd.safe_set_t_rel_s) {
        (Some(t), _) => Some((src, t)),
        (None, Some(t)) => Some((odd_src, t)),
        (None, None) => None,
    };
    let t_rel = match t_rel_src {
        Some((s, t)) => {
            let t = Located::new(s, "safe_set_t_rel_s", t, 1.0).finite()?;
            if t.value < 0.0 {
                return t.fail("the relative time gap of the safe-set shape row must be >= 0 s");
            }
            Some(t.value)
        }
        None => None,
    };
    let (profile, sensor_range) = profile_of(odd_src, odd)?;
    if profile == Profile::Physical && v_min.value != 0.0 {
        return v_min.fail(format!(
            "the physical profile stops the ego at 0, so the ODD's lowest ego speed must be 0, got {} km/h; \
             set `v_min_kmh = 0.0` (or `profile = \"paper\"` for the paper's linear model)",
            v_min.value / KMH
        ));
    }
    Ok(Vhc {
        name: name.to_string(),
        class,
        lead_model,
        t_s: t_s.value,
        k: k as usize,
        c1: c1.value,
        c2: c2.value,
        a_min: a_min.value,
        a_max: a_max.value,
        w_min: w_min.value,
        w_max: w_max.value,
        a_t_min: a_t_min.value,
        a_t_max: a_t_max.value,
        v_min: v_min.value,
        v_max: v_max.value,
        v_t_min: v_t_min.value,
        v_t_max: v_t_max.value,
        h_min: h_min.value,
        h_max: h_max.value,
        t_hmin: t_hmin.value,
        t_rel,
        profile,
        sensor_range,
    })
}

/// The ODD's `profile` and `[boundaries]`: the physical profile makes the
/// sensor range an exit unless declared a hazard; the paper profile has
/// hazards only.
fn profile_of(src: &Source<'_>, odd: &RawOdd) -> Result<(Profile, Boundary), ConfigError> {
    let allowed = |all: &[&str]| {
        all.iter()
            .map(|a| format!("\"{a}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let profile = match &odd.profile {
        None => Profile::default(),
        Some(p) => match Profile::parse(p.get_ref()) {
            Some(p) => p,
            None => {
                return src.err(
                    p.span(),
                    format!(
                        "field `profile`: {:?} is not a profile; allowed: {}",
                        p.get_ref(),
                        allowed(&Profile::ALL.map(Profile::as_str))
                    ),
                )
            }
        },
    };
    let declared = odd.boundaries.as_ref().and_then(|b| b.h_max.as_ref());
    let sensor_range = match declared {
        None => match profile {
            Profile::Physical => Boundary::Exit,
            Profile::Paper => Boundary::Hazard,
        },
        Some(b) => match Boundary::parse(b.get_ref()) {
            Some(Boundary::Exit) if profile == Profile::Paper => {
                return src.err(
                    b.span(),
                    "field `boundaries.h_max`: the paper profile has no exits (every boundary is a hazard); \
                     remove the key or set `profile = \"physical\"`",
                )
            }
            Some(x) => x,
            None => {
                return src.err(
                    b.span(),
                    format!(
                        "field `boundaries.h_max`: {:?} is not a boundary kind; allowed: {}",
                        b.get_ref(),
                        allowed(&Boundary::ALL.map(Boundary::as_str))
                    ),
                )
            }
        },
    };
    Ok((profile, sensor_range))
}

fn scale_of(key: &str) -> f64 {
    if key.ends_with("_kmh") {
        KMH
    } else {
        1.0
    }
}

/// A C identifier (also safe as a file-name component).
pub fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && s.len() <= 64
}

/// vhc1 of Table I in SI units with delay `k`, for unit tests.
#[cfg(test)]
pub(crate) fn test_vhc(k: usize) -> Vhc {
    Vhc {
        name: "t".into(),
        class: ObjectClass::Car,
        lead_model: LeadModel::SpeedLimited,
        t_s: 0.2,
        k,
        c1: 0.95,
        c2: 0.1,
        a_min: -4.0,
        a_max: 2.0,
        w_min: -0.05,
        w_max: 0.05,
        a_t_min: -1.0,
        a_t_max: 0.5,
        v_min: 1.0 / 3.6,
        v_max: 130.0 / 3.6,
        v_t_min: 1.0 / 3.6,
        v_t_max: 130.0 / 3.6,
        h_min: 5.0,
        h_max: 220.0,
        t_hmin: 0.9,
        t_rel: None,
        profile: Profile::Paper,
        sensor_range: Boundary::Hazard,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const ODD: &str =
        "v_min_kmh = 1.0\nv_max_kmh = 130.0\nv_T_min_kmh = 1.0\nv_T_max_kmh = 130.0\n\
h_min_m = 5.0\nt_hmin_s = 0.9\na_T_min_mps2 = -1.0\na_T_max_mps2 = 0.5\nprofile = \"paper\"\n";
    const VHC: &str = "name = \"v\"\nodd = \"odd.toml\"\nc1 = 0.95\nc2 = 0.1\nt_cycle_s = 0.2\n\
delay_steps = 1\na_min_mps2 = -4.0\na_max_mps2 = 2.0\nw_min_mps2 = -0.05\nw_max_mps2 = 0.05\nh_max_m = 220.0\n";

    fn load_with(vhc: &str) -> Result<VhcFile, ConfigError> {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "odd.toml", ODD);
        load(&write(dir.path(), "v.toml", vhc))
    }

    fn error_of(vhc: &str) -> String {
        load_with(vhc).unwrap_err().to_string()
    }

    #[test]
    fn loads_si_values() {
        let f = load_with(VHC).unwrap();
        let car = f.class(ObjectClass::Car).unwrap();
        assert!((car.v_max - 130.0 / 3.6).abs() < 1e-12);
        assert_eq!(car.k, 1);
        assert_eq!(car.lead_model, LeadModel::SpeedLimited);
        assert_eq!(car.state_names(), ["v", "v_T", "h", "a_1"]);
    }

    #[test]
    fn class_overrides_apply() {
        let f = load_with(&format!(
            "{VHC}[class.car]\n[class.pedestrian]\nh_max_m = 60.0\nv_T_max_kmh = 10.0\n"
        ))
        .unwrap();
        let p = f.class(ObjectClass::Pedestrian).unwrap();
        assert_eq!(p.h_max, 60.0);
        assert!((p.v_t_max - 10.0 / 3.6).abs() < 1e-12);
        assert_eq!(f.class(ObjectClass::Car).unwrap().h_max, 220.0);
        assert_ne!(
            p.source_hash(),
            f.class(ObjectClass::Car).unwrap().source_hash()
        );
    }

    #[test]
    fn errors_name_file_line_and_field() {
        let e = error_of(&VHC.replace("a_min_mps2 = -4.0", "a_min_mps2 = 3.0"));
        assert!(e.contains("v.toml:8:") && e.contains("a_max_mps2"), "{e}");
        let e = error_of(&VHC.replace("t_cycle_s = 0.2", "t_cycle_s = 0.0"));
        assert!(e.contains("v.toml:5:") && e.contains("t_cycle_s"), "{e}");
        let e = error_of(&VHC.replace("delay_steps = 1", "delay_steps = -1"));
        assert!(e.contains("v.toml:6:") && e.contains("delay_steps"), "{e}");
        let e = error_of(&VHC.replace("h_max_m = 220.0", "h_max_m = 4.0"));
        assert!(e.contains("h_max_m") && e.contains("h_min_m"), "{e}");
        let e = error_of(&format!("{VHC}colour = 1\n"));
        assert!(e.contains("v.toml:12:") && e.contains("colour"), "{e}");
        let e = error_of(&VHC.replace("c2 = 0.1\n", ""));
        assert!(e.contains("c2"), "{e}");
        let e = error_of(&format!("{VHC}[class.truck]\n"));
        assert!(e.contains("truck"), "{e}");
        // overlapping speed bands: 0.2 * 1.5 = 0.3 m/s > (1.5-1.0)/3.6
        let e = error_of(&format!(
            "{VHC}[class.car]\nv_T_min_kmh = 1.0\nv_T_max_kmh = 1.5\n"
        ));
        assert!(e.contains("too narrow") && e.contains("v_T_max_kmh"), "{e}");
    }

    #[test]
    fn profile_and_boundaries() {
        let dir = tempfile::tempdir().unwrap();
        let with = |odd: &str| {
            write(dir.path(), "odd.toml", odd);
            load(&write(dir.path(), "v.toml", VHC))
        };
        let paper = with(ODD).unwrap();
        let car = paper.class(ObjectClass::Car).unwrap();
        assert_eq!(
            (car.profile, car.sensor_range),
            (Profile::Paper, Boundary::Hazard)
        );
        let physical = ODD
            .replace("profile = \"paper\"\n", "")
            .replace("v_min_kmh = 1.0", "v_min_kmh = 0.0");
        let f = with(&physical).unwrap();
        let car = f.class(ObjectClass::Car).unwrap();
        assert_eq!(
            (car.profile, car.sensor_range),
            (Profile::Physical, Boundary::Exit)
        );
        assert_ne!(
            car.source_hash(),
            paper.class(ObjectClass::Car).unwrap().source_hash()
        );
        let f = with(&format!("{physical}[boundaries]\nh_max = \"hazard\"\n")).unwrap();
        assert_eq!(
            f.class(ObjectClass::Car).unwrap().sensor_range,
            Boundary::Hazard
        );
        let e = with(&format!("{physical}[boundaries]\nh_max = \"gone\"\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("odd.toml:10:")
                && e.contains("boundaries.h_max")
                && e.contains("\"gone\"")
                && e.contains("\"hazard\", \"exit\""),
            "{e}"
        );
        let e = with(&format!("{ODD}[boundaries]\nh_max = \"exit\"\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("paper profile has no exits"), "{e}");
        let e = with(&ODD.replace("profile = \"paper\"", "profile = \"papr\""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("odd.toml:9:")
                && e.contains("\"papr\"")
                && e.contains("\"physical\", \"paper\""),
            "{e}"
        );
        let e = with(&ODD.replace("profile = \"paper\"\n", ""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("odd.toml:1:") && e.contains("v_min_kmh = 0.0"),
            "{e}"
        );
        let e = with(&format!("{physical}[boundaries]\nh_min = \"exit\"\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("h_min"), "{e}");
    }
}
