//! The C controller's goto program as an [`Evaluator`] of the branch and
//! bound: enclosures from [`super::eval`] over `Interval` / `Affine`, the
//! `f64` command from the same evaluator (screens), and the native build of
//! the shipped sources for replays (a violation is reported only when the
//! code that ships computes it).

use super::eval::{self, Domain};
use super::program::Program;
use crate::check::cells::Geometry;
use crate::check::harness;
use crate::check::replay::{Replay, Stop};
use crate::rust::driver::{Enclosure, Point};
use crate::rust::evaluator::{Evaluator, Provable};
use portcheck_float::driver::{enclose, Enclosing, Eval};
use portcheck_float::interval::Mode;
use portcheck_float::{affine, Interval};
use std::time::Duration;

pub struct GotoEvaluator<'g> {
    pub prog: Program,
    /// The safe set's geometry: affine runs decide comparisons on box ∩ `S`
    /// ([`eval::Region`]).
    pub geo: Geometry<'g>,
    /// The controller, for messages.
    pub name: String,
    pub previous: usize,
    pub replay: Replay,
    pub timeout: Duration,
}

fn mode(enumerate: bool) -> Mode {
    if enumerate {
        Mode::Enumerate
    } else {
        Mode::Split
    }
}

impl GotoEvaluator<'_> {
    fn boxed<T: Domain + Enclosing>(
        &self,
        z: &[T],
        region: Option<eval::Region>,
        enumerate: bool,
        done: impl FnOnce(T, usize) -> Enclosure,
    ) -> Result<Enclosure, String> {
        Ok(
            match enclose(|| eval::command_on(&self.prog, z, region), mode(enumerate)) {
                Eval::Enclosure(t, paths) => done(t, paths),
                Eval::Ambiguous(k) => Enclosure::Ambiguous(k),
                Eval::Unsupported(op) => Enclosure::Unsupported(op.into()),
                Eval::Panic(m) => Enclosure::Panic(m),
                Eval::Failed(e) => return Err(e.to_string()),
            },
        )
    }
}

impl Evaluator for GotoEvaluator<'_> {
    fn function(&self) -> &str {
        &self.name
    }
    fn previous(&self) -> usize {
        self.previous
    }
    fn provable(&self) -> Provable {
        Provable::Yes
    }
    fn command(&self, z: &[f64]) -> Result<Point, String> {
        eval::command(&self.prog, z)
            .map(Point::Command)
            .map_err(|e| e.to_string())
    }
    fn replay(&self, z: &[f64]) -> Result<Point, String> {
        let b = self
            .replay
            .run(&[z.to_vec()], self.timeout)
            .map_err(|e| e.to_string())?;
        match (b.commands.first(), b.stop) {
            (Some(c), _) => Ok(Point::Command(*c)),
            (None, Stop::Crashed { message, .. }) => Ok(Point::Panic(message)),
            (None, Stop::Hung { .. }) => Err(format!(
                "the native controller did not return within {}",
                portcheck_results::render::duration(self.timeout)
            )),
            (None, Stop::Done) => Err("the native replay printed no command".into()),
        }
    }
    fn enclosure(&self, lo: &[f64], hi: &[f64], enumerate: bool) -> Result<Enclosure, String> {
        let z: Vec<Interval> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| Interval::new(*l, *h))
            .collect();
        self.boxed(&z, None, enumerate, |t, paths| Enclosure::Within {
            lo: t.lo(),
            hi: t.hi(),
            paths,
        })
    }
    fn affine(&self, lo: &[f64], hi: &[f64], enumerate: bool) -> Result<Enclosure, String> {
        if lo.len() > affine::MAX_SYMBOLS {
            return Ok(Enclosure::Unsupported(format!(
                "more than {} state coordinates in affine arithmetic",
                affine::MAX_SYMBOLS
            )));
        }
        let z = affine::inputs(lo, hi);
        let n = lo.len();
        // l.z + d over box ∩ S by the rigorous LP bounds (full states only).
        let region = |l: &[f64], d_lo: f64, d_hi: f64| {
            if l.len() != self.geo.model.n || n != l.len() {
                return None;
            }
            let neg: Vec<f64> = l.iter().map(|x| -x).collect();
            let hi_r = harness::next_up(d_hi + self.geo.max_over_cell(l, lo, hi));
            let lo_r = harness::next_down(d_lo - self.geo.max_over_cell(&neg, lo, hi));
            (lo_r.is_finite() && hi_r.is_finite()).then_some((lo_r, hi_r))
        };
        self.boxed(&z, Some(&region), enumerate, |t, paths| match t.linear() {
            Some((l, d_lo, d_hi)) => Enclosure::Linear {
                l,
                d_lo,
                d_hi,
                paths,
            },
            None => Enclosure::Linear {
                l: vec![0.0; n],
                d_lo: f64::NAN,
                d_hi: f64::NAN,
                paths,
            },
        })
    }
}
