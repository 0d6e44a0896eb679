//! The C controller's goto program as an [`Evaluator`] of the branch and
//! bound: enclosures from [`super::eval`] over `Interval` / `Affine`, the
//! `f64` command from the same evaluator (one state at a time), and the
//! native build of the shipped sources for the screens of many states and
//! for replays (a violation is reported only when the code that ships
//! computes it).

use super::eval;
use super::program::Program;
use crate::check::cells::Geometry;
use crate::check::region::Region;
use crate::check::replay::{Replay, Stop};
use crate::rust::driver::{Enclosure, Piece, Point};
use crate::rust::evaluator::{Branching, Evaluator, Provable};
use portcheck_float::driver::{enclose_feasible, Enclosing, Eval};
use portcheck_float::interval::Mode;
use portcheck_float::{affine, Affine, Interval};
use std::sync::atomic::{AtomicU32, Ordering};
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
    /// The most iterations a loop ran in any evaluation on a box.
    pub iterations: AtomicU32,
}

fn mode(enumerate: bool) -> Mode {
    if enumerate {
        Mode::Enumerate
    } else {
        Mode::Split
    }
}

/// The decision paths of an affine run, each kept apart (joined, their
/// forms would lose what each path's constraints say).
struct Paths(Vec<eval::Path<Affine>>);
impl Enclosing for Paths {
    fn join(mut self, mut o: Paths) -> Paths {
        self.0.append(&mut o.0);
        self
    }
}

/// A value of every path, joined (interval runs keep no constraints).
struct Joined<T>(T);
impl<T: Enclosing> Enclosing for Joined<T> {
    fn join(self, o: Joined<T>) -> Joined<T> {
        Joined(self.0.join(o.0))
    }
}

impl GotoEvaluator<'_> {
    fn hung(&self) -> String {
        format!(
            "the native controller did not return within {}",
            portcheck_results::render::duration(self.timeout)
        )
    }

    fn boxed<E: Enclosing>(
        &self,
        run: impl Fn() -> eval::R<Option<E>>,
        enumerate: bool,
        done: impl FnOnce(E, usize) -> Enclosure,
    ) -> Result<Enclosure, String> {
        Ok(match enclose_feasible(run, mode(enumerate)) {
            Eval::Enclosure(t, paths) => done(t, paths),
            Eval::Ambiguous(k) => Enclosure::Ambiguous(k),
            // Box ∩ S is empty (every path contradicts itself on it):
            // the branch and bound's own emptiness test decides.
            Eval::Empty => Enclosure::Ambiguous(0),
            Eval::Unsupported(op) => Enclosure::Unsupported(op.into()),
            Eval::Panic(m) => Enclosure::Panic(m),
            Eval::Failed(e) => return Err(e.to_string()),
        })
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
    fn paths_apart(&self) -> bool {
        true
    }
    fn command(&self, z: &[f64]) -> Result<Point, String> {
        eval::command(&self.prog, z)
            .map(Point::Command)
            .map_err(|e| e.to_string())
    }
    /// The native build, one process for all the states: it is the code
    /// that ships, and faster than interpreting the goto program by far
    /// (on the explicit MPC, 22 of the branch and bound's 85 s). States
    /// after a stop of the process are interpreted.
    fn commands(&self, zs: &[Vec<f64>]) -> Vec<Result<Point, String>> {
        let mut out: Vec<Result<Point, String>> = match self.replay.run(zs, self.timeout) {
            Err(_) => vec![],
            Ok(b) => {
                let mut out: Vec<_> = b
                    .commands
                    .into_iter()
                    .map(|c| Ok(Point::Command(c)))
                    .collect();
                match b.stop {
                    Stop::Done => {}
                    Stop::Crashed { message, .. } => out.push(Ok(Point::Panic(message))),
                    Stop::Hung { .. } => out.push(Err(self.hung())),
                }
                out
            }
        };
        out.truncate(zs.len());
        out.extend(zs[out.len()..].iter().map(|z| self.command(z)));
        out
    }
    fn replay(&self, z: &[f64]) -> Result<Point, String> {
        let b = self
            .replay
            .run(&[z.to_vec()], self.timeout)
            .map_err(|e| e.to_string())?;
        match (b.commands.first(), b.stop) {
            (Some(c), _) => Ok(Point::Command(*c)),
            (None, Stop::Crashed { message, .. }) => Ok(Point::Panic(message)),
            (None, Stop::Hung { .. }) => Err(self.hung()),
            (None, Stop::Done) => Err("the native replay printed no command".into()),
        }
    }
    fn enclosure(&self, lo: &[f64], hi: &[f64], enumerate: bool) -> Result<Enclosure, String> {
        let z: Vec<Interval> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| Interval::new(*l, *h))
            .collect();
        let run = || {
            Ok(eval::command_on(&self.prog, &z, None)?.map(|p| {
                self.iterations.fetch_max(p.iterations, Ordering::Relaxed);
                Joined(p.command)
            }))
        };
        self.boxed(run, enumerate, |Joined(t), paths| Enclosure::Within {
            lo: t.lo(),
            hi: t.hi(),
            paths,
        })
    }
    fn affine(&self, lo: &[f64], hi: &[f64], paths: Branching) -> Result<Enclosure, String> {
        // (runs that meet are merged: every path at any size)
        let enumerate = paths != Branching::One;
        if lo.len() > affine::MAX_SYMBOLS {
            return Ok(Enclosure::Unsupported(format!(
                "more than {} state coordinates in affine arithmetic",
                affine::MAX_SYMBOLS
            )));
        }
        let z = affine::inputs(lo, hi);
        let n = lo.len();
        // l.z + d over box ∩ S ∩ path by the rigorous LP bounds (full states only).
        let bounds = Region::new(&self.geo, lo, hi);
        let region = |l: &[f64], d_lo: f64, d_hi: f64, path: &[eval::Constraint]| {
            bounds.bounds(l, d_lo, d_hi, path)
        };
        let to_pieces = |paths: Vec<eval::Path<Affine>>| {
            let mut pieces = Vec::with_capacity(paths.len());
            for p in paths {
                self.iterations.fetch_max(p.iterations, Ordering::Relaxed);
                let Some((l, d_lo, d_hi)) = p.command.linear() else {
                    return Enclosure::Linear {
                        l: vec![0.0; n],
                        d_lo: f64::NAN,
                        d_hi: f64::NAN,
                        paths: pieces.len() + 1,
                    };
                };
                pieces.push(Piece {
                    l,
                    d_lo,
                    d_hi,
                    constraints: p.constraints,
                    lower: p.lower,
                    upper: p.upper,
                    clauses: p.clauses,
                });
            }
            Enclosure::Pieces(pieces)
        };
        if enumerate {
            // Every path, runs that meet merged (eval::paths).
            return Ok(match eval::paths(&self.prog, &z, &region) {
                Eval::Enclosure(paths, _) => to_pieces(paths),
                Eval::Ambiguous(k) => Enclosure::Ambiguous(k),
                Eval::Empty => Enclosure::Ambiguous(0),
                Eval::Unsupported(op) => Enclosure::Unsupported(op.into()),
                Eval::Panic(m) => Enclosure::Panic(m),
                Eval::Failed(e) => return Err(e.to_string()),
            });
        }
        let run = || Ok(eval::command_on(&self.prog, &z, Some(&region))?.map(|p| Paths(vec![p])));
        self.boxed(run, enumerate, |Paths(paths), _| to_pieces(paths))
    }
}
