//! Rust entry points: the generated driver crate and the client that talks to it.
//!
//! A Rust controller cannot be linked into the checker (it is a crate the
//! user builds), so portcheck generates a small Cargo project under
//! `<target>/portcheck/rust/<controller>/` that depends on the controller
//! crate by path and on the same `portcheck-float` the controller uses, and
//! whose `main` is `portcheck_float::driver::serve` around the entry point
//! (templates/rust_driver.rs.j2). The driver is built in release mode with
//! overflow checks and debug assertions on (run-time errors of the
//! controller become panics, which are violations) and runs as a child
//! process: the branch and bound ([`crate::rust::bnb`]) sends it states and boxes
//! on stdin and reads commands and enclosures on stdout (protocol in
//! `portcheck_float::driver`). A crash or hang of the controller kills
//! only the child.

use crate::config::vhc::{is_identifier, ObjectClass};
use crate::controller::ident::is_keyword;
use crate::controller::metadata::{Controller, RustEntry};
use crate::controller::Params;
use crate::process::Group;
use minijinja::{context, Environment};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::Duration;

/// Package name of the support crate.
pub const SUPPORT_CRATE: &str = "portcheck-float";

#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{0}")]
    Setup(String),
    #[error(
        "{manifest}: the generated driver for the Rust entry point `{function}` does not compile ({dir}):\n{stderr}\n\
         The entry point must be `pub fn f<T: portcheck_float::Float>(v: T, v_t: T, h: T, p: &portcheck_float::Params<T>) -> T` \
         (with `previous = j`: `(v: T, v_t: T, h: T, prev: &[T], p: &Params<T>)`; with `generic = false`, the same with f64); \
         see `cargo portcheck docs metadata`"
    )]
    Compile {
        manifest: String,
        function: String,
        dir: String,
        stderr: String,
    },
}

/// A built driver for one controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Driver {
    pub exe: PathBuf,
    /// The generated crate (for the Kani harness).
    pub dir: PathBuf,
    pub function: String,
    pub generic: bool,
    /// Previous commands `a_1..a_j` the entry point reads (`z[3..3 + j]`).
    pub previous: usize,
    /// Why the branch and bound may not prove this entry point: the
    /// construct outside the allow-list of [`crate::rust::allow`] (generic
    /// entry points only).
    pub refused: Option<String>,
}

fn env() -> Environment<'static> {
    let mut env = Environment::new();
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env.add_template(
        "rust_driver.rs.j2",
        include_str!("../../templates/rust_driver.rs.j2"),
    )
    .expect("driver template parses");
    env
}

/// The driver's `main.rs` for an entry point (validated path, see [`crate::controller::metadata`]).
pub fn driver_source(package: &str, entry: &RustEntry) -> String {
    assert!(
        entry
            .function
            .split("::")
            .all(|s| is_identifier(s) && !is_keyword(s)),
        "entry point path validated by metadata"
    );
    env()
        .get_template("rust_driver.rs.j2")
        .and_then(|t| {
            t.render(context! {
                function => &entry.function,
                generic => entry.generic,
                previous => entry.previous,
                package => package,
            })
        })
        .unwrap_or_else(|e| panic!("driver template: {e:#}"))
}

/// How the driver depends on the support crate: the same package the
/// controller resolves (a path, or an exact registry version).
fn support_dependency(c: &Controller) -> Result<toml::Value, DriverError> {
    let mut cmd = cargo_metadata::MetadataCommand::new();
    if let Some(cargo) = std::env::var_os("CARGO") {
        cmd.cargo_path(cargo);
    }
    cmd.manifest_path(&c.manifest);
    let meta = cmd.exec().map_err(|e| {
        DriverError::Setup(format!(
            "{}: `cargo metadata` failed: {e}",
            c.manifest.display()
        ))
    })?;
    let pkg = meta
        .packages
        .iter()
        .find(|p| p.name.as_str() == SUPPORT_CRATE)
        .ok_or_else(|| {
            DriverError::Setup(format!(
                "{}: the Rust entry point `{}` needs the `{SUPPORT_CRATE}` crate (for Params<T> and the Float bound), \
                 but the package does not depend on it; add `{SUPPORT_CRATE}` to [dependencies]",
                c.at(c.entry_line),
                c.entry
            ))
        })?;
    let mut t = toml::map::Map::new();
    match &pkg.source {
        None => {
            let dir = pkg
                .manifest_path
                .parent()
                .map(|d| d.as_std_path().to_path_buf())
                .unwrap_or_default();
            t.insert(
                "path".into(),
                toml::Value::String(dir.display().to_string()),
            );
        }
        Some(_) => {
            t.insert(
                "version".into(),
                toml::Value::String(format!("={}", pkg.version)),
            );
        }
    }
    Ok(toml::Value::Table(t))
}

/// The driver's Cargo.toml (serialised with `toml`: paths are escaped).
fn driver_manifest(c: &Controller, support: toml::Value) -> Result<String, DriverError> {
    use toml::Value;
    let mut deps = toml::map::Map::new();
    let mut user = toml::map::Map::new();
    user.insert("path".into(), Value::String(c.dir.display().to_string()));
    deps.insert(c.package.clone(), Value::Table(user));
    deps.insert(SUPPORT_CRATE.into(), support);
    let mut package = toml::map::Map::new();
    package.insert(
        "name".into(),
        Value::String(format!("portcheck-driver-{}", c.name.replace('_', "-"))),
    );
    package.insert("version".into(), Value::String("0.0.0".into()));
    package.insert("edition".into(), Value::String("2021".into()));
    package.insert("publish".into(), Value::Boolean(false));
    let mut release = toml::map::Map::new();
    // Run-time errors of the controller must panic, not wrap.
    release.insert("overflow-checks".into(), Value::Boolean(true));
    release.insert("debug-assertions".into(), Value::Boolean(true));
    release.insert("panic".into(), Value::String("unwind".into()));
    let mut profile = toml::map::Map::new();
    profile.insert("release".into(), Value::Table(release));
    let mut root = toml::map::Map::new();
    root.insert("package".into(), Value::Table(package));
    root.insert("dependencies".into(), Value::Table(deps));
    root.insert("profile".into(), Value::Table(profile));
    // Its own workspace: it lives under the controller's target directory.
    root.insert("workspace".into(), Value::Table(toml::map::Map::new()));
    toml::to_string(&Value::Table(root))
        .map_err(|e| DriverError::Setup(format!("driver manifest: {e}")))
}

/// Directory of the generated driver of a controller.
pub fn driver_dir(c: &Controller) -> PathBuf {
    c.target_dir.join("portcheck").join("rust").join(&c.name)
}

/// Generate and build the driver of a controller with a Rust entry point.
pub fn build(c: &Controller) -> Result<Driver, DriverError> {
    let entry = c.rust.as_ref().ok_or_else(|| {
        DriverError::Setup(format!("{}: not a Rust entry point", c.manifest.display()))
    })?;
    let dir = driver_dir(c);
    let write = |p: &Path, text: &str| -> Result<(), DriverError> {
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d)
                .map_err(|e| DriverError::Setup(format!("{}: {e}", d.display())))?;
        }
        // Unchanged files keep their time stamps: cargo rebuilds nothing.
        if std::fs::read_to_string(p).ok().as_deref() == Some(text) {
            return Ok(());
        }
        std::fs::write(p, text).map_err(|e| DriverError::Setup(format!("{}: {e}", p.display())))
    };
    let manifest = driver_manifest(c, support_dependency(c)?)?;
    write(&dir.join("Cargo.toml"), &manifest)?;
    write(&dir.join("src/main.rs"), &driver_source(&c.package, entry))?;
    // The controller workspace's lock file pins the same versions (and needs no index).
    let lock = dir.join("Cargo.lock");
    if !lock.exists() {
        if let Some(ws_lock) = c
            .dir
            .ancestors()
            .map(|d| d.join("Cargo.lock"))
            .find(|p| p.is_file())
        {
            let _ = std::fs::copy(ws_lock, &lock);
        }
    }
    let target = c.target_dir.join("portcheck").join("rust").join("target");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(&cargo)
        .arg("build")
        .arg("--release")
        .arg("--quiet")
        .arg("--manifest-path")
        .arg(dir.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .env_remove("RUSTFLAGS")
        .stdin(Stdio::null())
        .output()
        .map_err(|e| {
            DriverError::Setup(format!(
                "cannot run {}: {e}",
                PathBuf::from(&cargo).display()
            ))
        })?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = stderr.lines().take(40).collect();
        return Err(DriverError::Compile {
            manifest: c.at(entry.line),
            function: entry.function.clone(),
            dir: dir.display().to_string(),
            stderr: tail.join("\n"),
        });
    }
    let exe = target.join("release").join(format!(
        "portcheck-driver-{}{}",
        c.name.replace('_', "-"),
        std::env::consts::EXE_SUFFIX
    ));
    if !exe.is_file() {
        return Err(DriverError::Setup(format!(
            "the driver was built but {} is missing",
            exe.display()
        )));
    }
    let refused = crate::rust::allow::check_entry(c, entry);
    Ok(Driver {
        exe,
        dir,
        function: entry.function.clone(),
        generic: entry.generic,
        previous: entry.previous,
        refused,
    })
}

/// The controller's answer at a concrete state (the real `f64` instantiation).
#[derive(Debug, Clone, PartialEq)]
pub enum Point {
    Command(f64),
    /// The controller panicked (a run-time error: overflow, index, explicit panic).
    Panic(String),
}

/// The interval or affine instantiation's answer on a box.
#[derive(Debug, Clone, PartialEq)]
pub enum Enclosure {
    /// Every `f64` command on the box lies in `[lo, hi]` (`paths` decision paths run).
    Within { lo: f64, hi: f64, paths: usize },
    /// Affine: every `f64` command at a state `z` of the box lies in
    /// `l.z + [d_lo, d_hi]` (`l` over the coordinates sent; NaN `d`: no such form).
    Linear {
        l: Vec<f64>,
        d_lo: f64,
        d_hi: f64,
        paths: usize,
    },
    /// Affine, one form per decision path: every `f64` command at a state
    /// of the box that follows a path's decisions lies in its form. Each
    /// piece is judged on the states its constraints allow.
    Pieces(Vec<Piece>),
    /// A comparison was ambiguous on the box (`count` of them seen).
    Ambiguous(usize),
    /// An operation without a sound interval version.
    Unsupported(String),
    /// The interval evaluation panicked.
    Panic(String),
    /// The entry point is not generic.
    NotGeneric,
}

/// One decision path of an affine run: the command lies in
/// `l.z + [d_lo, d_hi]` at every state of the box that satisfies each
/// `c.z <= e` of `constraints` and follows the path.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub l: Vec<f64>,
    pub d_lo: f64,
    pub d_hi: f64,
    pub constraints: Vec<(Vec<f64>, f64)>,
    /// `(l', d')`: the command is also at least `l'.z + d'` (at most, for
    /// `upper`) on the piece's states: bounds an evaluator knows besides the
    /// band, e.g. the rows a filter's maximum was taken over (empty: none).
    pub lower: Vec<(Vec<f64>, f64)>,
    pub upper: Vec<(Vec<f64>, f64)>,
    /// Disjunctions the piece's states also satisfy (each: one of its
    /// conjunctions of constraints holds), for judging the piece in parts
    /// where its constraints alone do not prove it (empty: none).
    pub clauses: Vec<Vec<Vec<(Vec<f64>, f64)>>>,
}

/// Bounds of `l.z + [d_lo, d_hi]` over the states of a box that satisfy
/// the constraints `c.z <= e` (over the coordinates sent): `None`, not
/// known; `lo > hi`, no such state.
pub type Bounds<'r> = dyn Fn(&[f64], f64, f64, &[(Vec<f64>, f64)]) -> Option<(f64, f64)> + 'r;

/// The most paths and region questions of one `Y` request: beyond them
/// the driver answers `Ambiguous` and the box is split.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    pub paths: usize,
    pub questions: usize,
}

impl Budget {
    /// For a box that can still be split: a run that needs more costs more
    /// than the boxes of a split. A filter over a few hundred lifted rows
    /// asks a few hundred questions per path (its state rows and the order
    /// of its running extrema, portcheck_float::affine).
    pub const SPLITTABLE: Budget = Budget {
        paths: 64,
        questions: 1000,
    };
    /// For a box the branch and bound splits no further.
    pub const LAST: Budget = Budget {
        paths: 1024,
        questions: 20_000,
    };
}

/// A region question of the driver: `(l, d_lo, d_hi, path)`.
type Question = (Vec<f64>, f64, f64, Vec<(Vec<f64>, f64)>);

/// A running driver process.
pub struct Client {
    /// Dropping it kills the driver and whatever it started.
    group: Group,
    stdin: ChildStdin,
    rx: Receiver<String>,
    timeout: Duration,
    /// Coordinates of a state sent to the driver: `3 + previous`.
    states: usize,
}

use portcheck_float::driver::{hex, unhex};

impl Client {
    pub fn spawn(d: &Driver, p: &Params, timeout: Duration) -> Result<Client, String> {
        let mut cmd = Command::new(&d.exe);
        cmd.stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null());
        let mut group = Group::spawn(&mut cmd, None)
            .map_err(|e| format!("cannot start the driver {}: {e}", d.exe.display()))?;
        let stdin = group.child().stdin.take().expect("piped");
        let stdout = group.child().stdout.take().expect("piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut c = Client {
            group,
            stdin,
            rx,
            timeout,
            states: 3 + d.previous,
        };
        let class = match p.class {
            ObjectClass::Car => 0,
            ObjectClass::Pedestrian => 1,
        };
        let r = c.request(&format!("P {} {} {class}", hex(p.v_d), hex(p.t_hd)))?;
        if r != "P" {
            return Err(format!("the driver answered `{r}` to its parameters"));
        }
        Ok(c)
    }

    fn request(&mut self, line: &str) -> Result<String, String> {
        self.send(line)?;
        self.receive()
    }

    fn send(&mut self, line: &str) -> Result<(), String> {
        writeln!(self.stdin, "{line}")
            .and_then(|_| self.stdin.flush())
            .map_err(|e| format!("the driver process died ({e})"))
    }

    /// The next line of the driver (within the timeout: the controller runs
    /// at most that long between two lines).
    fn receive(&mut self) -> Result<String, String> {
        match self.rx.recv_timeout(self.timeout) {
            Ok(l) => Ok(l),
            Err(RecvTimeoutError::Timeout) => {
                self.group.kill();
                Err(format!(
                    "the controller did not return within {}",
                    portcheck_results::render::duration(self.timeout)
                ))
            }
            Err(RecvTimeoutError::Disconnected) => {
                let status = self.group.child().wait().ok();
                Err(format!(
                    "the driver process died ({})",
                    status.map(|s| s.to_string()).unwrap_or_default()
                ))
            }
        }
    }

    /// The `f64` command at `z = [v, v_T, h, a_1, ..]` (the coordinates the entry point reads).
    pub fn command(&mut self, z: &[f64]) -> Result<Point, String> {
        let mut line = "F".to_string();
        for x in &z[..self.states] {
            line.push(' ');
            line.push_str(&hex(*x));
        }
        let r = self.request(&line)?;
        match r.split_once(' ') {
            Some(("F", x)) => unhex(x)
                .map(Point::Command)
                .ok_or_else(|| format!("bad driver answer `{r}`")),
            Some(("E", m)) => Ok(Point::Panic(m.to_string())),
            _ => Err(format!("bad driver answer `{r}`")),
        }
    }

    /// The interval enclosure of the command on the box `[lo, hi]` (one
    /// run: `Ambiguous` at an open comparison).
    pub fn enclosure(&mut self, lo: &[f64], hi: &[f64]) -> Result<Enclosure, String> {
        self.boxed('I', lo, hi)
    }

    /// The affine enclosure of the command on the box (`Enclosure::Linear`).
    pub fn affine(&mut self, lo: &[f64], hi: &[f64]) -> Result<Enclosure, String> {
        self.boxed('X', lo, hi)
    }

    /// One affine form per decision path with the path's constraints
    /// (`Enclosure::Pieces`); the driver asks `region` about the
    /// comparisons the box leaves open (portcheck_float::driver, `Y`).
    pub fn affine_apart(
        &mut self,
        lo: &[f64],
        hi: &[f64],
        budget: Budget,
        region: &Bounds,
    ) -> Result<Enclosure, String> {
        let line = format!(
            "Y {} {}{}",
            budget.paths,
            budget.questions,
            self.box_words(lo, hi)
        );
        self.send(&line)?;
        let r = loop {
            let r = self.receive()?;
            let Some(q) = r.strip_prefix("R ") else {
                break r;
            };
            let reply = match self.question(q) {
                Some(q) => match region(&q.0, q.1, q.2, &q.3) {
                    Some((lo, hi)) => format!("R {} {}", hex(lo), hex(hi)),
                    None => "R -".to_string(),
                },
                None => return Err(format!("bad driver question `{r}`")),
            };
            self.send(&reply)?;
        };
        match r.strip_prefix("Y ") {
            Some(rest) => self
                .pieces(rest)
                .ok_or_else(|| format!("bad driver answer `{r}`")),
            None => self.answer(&r),
        }
    }

    /// A region question `l_1 .. l_n d_lo d_hi k (c_1 .. c_n e) x k`.
    fn question(&self, q: &str) -> Option<Question> {
        let n = self.states;
        let w: Vec<&str> = q.split(' ').collect();
        let num = |i: usize| w.get(i).and_then(|s| unhex(s));
        let l: Vec<f64> = (0..n).map(num).collect::<Option<_>>()?;
        let (d_lo, d_hi) = (num(n)?, num(n + 1)?);
        let k: usize = w.get(n + 2)?.parse().ok()?;
        let path = (0..k)
            .map(|c| {
                let at = n + 3 + c * (n + 1);
                let row: Vec<f64> = (0..n).map(|j| num(at + j)).collect::<Option<_>>()?;
                Some((row, num(at + n)?))
            })
            .collect::<Option<Vec<_>>>()?;
        (w.len() == n + 3 + k * (n + 1)).then_some((l, d_lo, d_hi, path))
    }

    /// The pieces of a `Y` answer (portcheck_float::driver).
    fn pieces(&self, rest: &str) -> Option<Enclosure> {
        let n = self.states;
        let mut parts = rest.split(" | ");
        let count: usize = parts.next()?.trim().parse().ok()?;
        let mut pieces = Vec::with_capacity(count);
        for part in parts {
            let w: Vec<&str> = part.split(' ').collect();
            let num = |i: usize| w.get(i).and_then(|s| unhex(s));
            let (d_lo, d_hi) = (num(0)?, num(1)?);
            let l: Vec<f64> = (0..n).map(|j| num(2 + j)).collect::<Option<_>>()?;
            // A count, then that many constraints `c_1 .. c_n e`, from `*at` on.
            let list = |at: &mut usize| -> Option<Vec<(Vec<f64>, f64)>> {
                let k: usize = w.get(*at)?.parse().ok()?;
                *at += 1;
                (0..k)
                    .map(|_| {
                        let row: Vec<f64> = (0..n).map(|j| num(*at + j)).collect::<Option<_>>()?;
                        let e = num(*at + n)?;
                        *at += n + 1;
                        Some((row, e))
                    })
                    .collect()
            };
            let mut at = 2 + n;
            let constraints = list(&mut at)?;
            let lower = list(&mut at)?;
            let upper = list(&mut at)?;
            if w.len() != at {
                return None;
            }
            pieces.push(Piece {
                l,
                d_lo,
                d_hi,
                constraints,
                lower,
                upper,
                clauses: vec![],
            });
        }
        (pieces.len() == count).then_some(Enclosure::Pieces(pieces))
    }

    /// ` lo_1 hi_1 .. lo_n hi_n` of a request, over the coordinates sent.
    fn box_words(&self, lo: &[f64], hi: &[f64]) -> String {
        (0..self.states)
            .map(|j| format!(" {} {}", hex(lo[j]), hex(hi[j])))
            .collect()
    }

    /// One `I` or `X` run (`S`: an open comparison answers `A`).
    fn boxed(&mut self, kind: char, lo: &[f64], hi: &[f64]) -> Result<Enclosure, String> {
        let r = self.request(&format!("{kind} S{}", self.box_words(lo, hi)))?;
        self.answer(&r)
    }

    /// An `I`, `L`, `A`, `U`, `E` or `N` answer.
    fn answer(&self, r: &str) -> Result<Enclosure, String> {
        let w: Vec<&str> = r.splitn(2, ' ').collect();
        let rest = w.get(1).copied().unwrap_or("");
        let bad = || format!("bad driver answer `{r}`");
        Ok(match w[0] {
            "I" => {
                let v: Vec<&str> = rest.split(' ').collect();
                match (
                    v.first().and_then(|s| unhex(s)),
                    v.get(1).and_then(|s| unhex(s)),
                    v.get(2).and_then(|s| s.parse().ok()),
                ) {
                    (Some(lo), Some(hi), Some(paths)) => Enclosure::Within { lo, hi, paths },
                    _ => return Err(bad()),
                }
            }
            "L" => {
                let v: Vec<&str> = rest.split(' ').collect();
                let (Some(d_lo), Some(d_hi), Some(paths)) = (
                    v.first().and_then(|s| unhex(s)),
                    v.get(1).and_then(|s| unhex(s)),
                    v.get(2).and_then(|s| s.parse().ok()),
                ) else {
                    return Err(bad());
                };
                let l: Option<Vec<f64>> = v[3..].iter().map(|s| unhex(s)).collect();
                let l = l.ok_or_else(bad)?;
                if d_lo.is_nan() || d_hi.is_nan() {
                    Enclosure::Linear {
                        l: vec![0.0; self.states],
                        d_lo: f64::NAN,
                        d_hi: f64::NAN,
                        paths,
                    }
                } else if l.len() != self.states {
                    return Err(bad());
                } else {
                    Enclosure::Linear {
                        l,
                        d_lo,
                        d_hi,
                        paths,
                    }
                }
            }
            "A" => Enclosure::Ambiguous(rest.parse().unwrap_or(1)),
            "U" => Enclosure::Unsupported(rest.to_string()),
            "E" => Enclosure::Panic(rest.to_string()),
            "N" => Enclosure::NotGeneric,
            _ => return Err(bad()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driver_source_instantiates_both_types_and_parses() {
        let e = RustEntry {
            function: "acc_demo::ctl::control".into(),
            generic: true,
            previous: 0,
            line: 1,
        };
        let text = driver_source("acc-demo", &e);
        syn::parse_file(&text).unwrap_or_else(|err| panic!("{err}\n{text}"));
        assert!(text.contains("acc_demo::ctl::control::<f64>(z[0], z[1], z[2], p)"));
        assert!(text
            .contains("acc_demo::ctl::control::<portcheck_float::Interval>(z[0], z[1], z[2], p)"));
        assert!(
            text.contains("acc_demo::ctl::control::<portcheck_float::Affine>(z[0], z[1], z[2], p)")
        );
        assert!(text.contains("const STATES: usize = 3;"));
        assert!(text.contains("Some(interval_entry), Some(affine_entry)"));
        // Previous commands: a slice of a_1..a_j before the parameters.
        let prev = driver_source(
            "acc-demo",
            &RustEntry {
                previous: 2,
                ..e.clone()
            },
        );
        syn::parse_file(&prev).unwrap_or_else(|err| panic!("{err}\n{prev}"));
        assert!(prev.contains("const STATES: usize = 5;"));
        assert!(prev.contains("acc_demo::ctl::control::<f64>(z[0], z[1], z[2], &z[3..STATES], p)"));
        let plain = driver_source(
            "acc-demo",
            &RustEntry {
                generic: false,
                ..e
            },
        );
        syn::parse_file(&plain).unwrap();
        assert!(plain.contains("acc_demo::ctl::control(z[0], z[1], z[2], p)"));
        assert!(plain.contains("serve(STATES, f64_entry, None, None)"));
        assert!(!plain.contains("Interval>") && !plain.contains("Affine>"));
    }
}
