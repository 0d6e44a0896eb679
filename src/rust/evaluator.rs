//! What the branch and bound ([`crate::rust::bnb`]) needs of a controller:
//! its `f64` command at a state, the same command replayed on the code that
//! ships, and interval / affine enclosures of it on a box. Two evaluators
//! implement it: the generated driver of a Rust entry point
//! ([`DriverEvaluator`]) and the goto-program evaluator of a C controller
//! ([`crate::goto`]).

use crate::check::cells::Geometry;
use crate::check::region::Region;
use crate::controller::Params;
use crate::rust::driver::{Budget, Client, Driver, Enclosure, Point};
use std::sync::Mutex;
use std::time::Duration;

/// Whether the enclosures of an evaluator may prove anything.
#[derive(Debug, Clone, PartialEq)]
pub enum Provable {
    Yes,
    /// The entry point has only an `f64` instantiation: falsification only.
    NotGeneric,
    /// A construct outside the evaluator's allow-list (named in the reason).
    Refused(String),
}

/// How an affine run treats the comparisons a box leaves open.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branching {
    /// One run: an open comparison answers `Ambiguous` (the box is split).
    One,
    /// Every path, within the budget of a box that can still be split
    /// (beyond it, splitting is cheaper).
    All,
    /// Every path, within the budget of a box the branch and bound splits
    /// no further for ambiguity (the minimum size, or split often for it).
    Exhaustive,
}

pub trait Evaluator: Sync {
    /// The entry point, for messages.
    fn function(&self) -> &str;
    /// Previous commands `a_1..a_j` it reads (`z[3..3 + j]`).
    fn previous(&self) -> usize;
    fn provable(&self) -> Provable;
    /// The `f64` command at `z = [v, v_T, h, a_1, ..]` (at least the coordinates it reads).
    fn command(&self, z: &[f64]) -> Result<Point, String>;
    /// The `f64` commands at many states, in order (for the screens of the
    /// branch and bound, which look for violations and check the
    /// enclosures against the command).
    fn commands(&self, zs: &[Vec<f64>]) -> Vec<Result<Point, String>> {
        zs.iter().map(|z| self.command(z)).collect()
    }
    /// The command of the code that ships at `z`, on a fresh process: a
    /// violation is reported only if this gives the same answer.
    fn replay(&self, z: &[f64]) -> Result<Point, String>;
    /// Interval enclosure on the box; `enumerate`: run both sides of
    /// ambiguous comparisons instead of answering `Ambiguous`.
    fn enclosure(&self, lo: &[f64], hi: &[f64], enumerate: bool) -> Result<Enclosure, String>;
    /// Affine enclosure on the box (`Enclosure::Linear`, or
    /// `Enclosure::Pieces` one per decision path).
    fn affine(&self, lo: &[f64], hi: &[f64], paths: Branching) -> Result<Enclosure, String>;
    /// Its affine runs keep the decision paths apart, each judged on its
    /// own states: running both sides of an open comparison then loses
    /// nothing that splitting the box would gain, so the branch and bound
    /// enumerates at once.
    fn paths_apart(&self) -> bool {
        false
    }
}

/// A Rust entry point through a pool of driver processes.
pub struct DriverEvaluator<'a> {
    pub driver: &'a Driver,
    pub params: &'a Params,
    pub timeout: Duration,
    /// The safe set's geometry: the driver's affine runs decide comparisons
    /// on box ∩ `S` ([`Region`]).
    pub geo: Geometry<'a>,
    clients: Mutex<Vec<Client>>,
}

impl<'a> DriverEvaluator<'a> {
    pub fn new(
        driver: &'a Driver,
        params: &'a Params,
        timeout: Duration,
        geo: Geometry<'a>,
    ) -> DriverEvaluator<'a> {
        DriverEvaluator {
            driver,
            params,
            timeout,
            geo,
            clients: Mutex::new(Vec::new()),
        }
    }

    fn client<R>(&self, f: impl FnOnce(&mut Client) -> Result<R, String>) -> Result<R, String> {
        let c = self.clients.lock().unwrap().pop();
        let mut c = match c {
            Some(c) => c,
            None => Client::spawn(self.driver, self.params, self.timeout)?,
        };
        let r = f(&mut c);
        // A client whose request failed may be dead or hung: drop it.
        if r.is_ok() {
            self.clients.lock().unwrap().push(c);
        }
        r
    }
}

impl Evaluator for DriverEvaluator<'_> {
    fn function(&self) -> &str {
        &self.driver.function
    }
    fn previous(&self) -> usize {
        self.driver.previous
    }
    fn provable(&self) -> Provable {
        if !self.driver.generic {
            return Provable::NotGeneric;
        }
        match &self.driver.refused {
            Some(r) => Provable::Refused(r.clone()),
            None => Provable::Yes,
        }
    }
    fn command(&self, z: &[f64]) -> Result<Point, String> {
        self.client(|c| c.command(z))
    }
    fn replay(&self, z: &[f64]) -> Result<Point, String> {
        Client::spawn(self.driver, self.params, self.timeout).and_then(|mut c| c.command(z))
    }
    /// One interval run: where a comparison is open the affine run, which
    /// keeps the paths apart, judges the box; enumerating here would run
    /// up to 2^12 paths for a union that loses what each path knows.
    fn enclosure(&self, lo: &[f64], hi: &[f64], _enumerate: bool) -> Result<Enclosure, String> {
        self.client(|c| c.enclosure(lo, hi))
    }
    fn affine(&self, lo: &[f64], hi: &[f64], paths: Branching) -> Result<Enclosure, String> {
        let budget = match paths {
            Branching::One => return self.client(|c| c.affine(lo, hi)),
            Branching::All => Budget::SPLITTABLE,
            Branching::Exhaustive => Budget::LAST,
        };
        // The driver's coordinates as full states of the set (the rest 0).
        let n = self.geo.model.n;
        let full = |l: &[f64]| {
            let mut v = l.to_vec();
            v.resize(n, 0.0);
            v
        };
        let region = Region::new(&self.geo, lo, hi);
        let bounds = |l: &[f64], d_lo: f64, d_hi: f64, path: &[(Vec<f64>, f64)]| {
            let path: Vec<(Vec<f64>, f64)> = path.iter().map(|(c, e)| (full(c), *e)).collect();
            region.bounds(&full(l), d_lo, d_hi, &path)
        };
        self.client(|c| c.affine_apart(lo, hi, budget, &bounds))
    }
    /// The driver answers one form per path with the path's constraints
    /// (`portcheck_float::driver::enclose_apart`), deciding on box ∩ `S`.
    fn paths_apart(&self) -> bool {
        true
    }
}
