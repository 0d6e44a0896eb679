//! Every decision path of a run on a region, with runs that meet merged:
//! the evaluator forks at an open comparison, and two runs at the head of
//! a loop, in the same iteration of every loop around it, whose live
//! variables ([`crate::goto::flow`]) hold the same values compute the
//! same from there on. They go on as one run whose constraints are those
//! they share; the rest becomes a clause (one of the runs' remaining
//! conjunctions holds, [`super::Path::clauses`]). Point location over
//! regions is the case this is for: a state that fails a region's test
//! at its first, second or fifth inequality goes on to the next region
//! the same way, so the runs stay as many as the regions that meet the
//! box instead of one per combination of failed inequalities.
//!
//! Why the merged run encloses the `f64` run at each state of either run:
//! its memory is theirs up to variables that no path reads before
//! writing, so every later instruction computes for those states what it
//! computed in their runs. The constraints kept are implied by each run's,
//! and each run's state satisfies its own alternative of the clause (its
//! own clauses, which the merge drops, only narrow it further), so every
//! state of either run is a state of the merged run.
//!
//! Runs advance in program order, smallest position first (per call: the
//! iterations of the loops under way, then the instruction), so runs that
//! part inside a loop's body meet at its end before either goes on. A
//! comparison open on the region forks the run: the instruction runs
//! again on a copy for each outcome (the decision script of
//! `portcheck_float::interval`, one instruction long).

use super::*;
use portcheck_float::driver::{enclose_feasible, Enclosing, Eval};
use portcheck_float::interval::{self, Mode};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Runs under way and paths done that one evaluation may hold (more:
/// [`Eval::Ambiguous`], the box is split).
pub const MAX_RUNS: usize = 4096;

/// The forks of one instruction.
struct Forks<'a, T>(Vec<(Run<'a, T>, Option<Val<'a, T>>)>);
impl<T> Enclosing for Forks<'_, T> {
    fn join(mut self, mut o: Self) -> Self {
        self.0.append(&mut o.0);
        self
    }
}

/// Every path of [`ENTRY`] on `region` (constraints, clauses, command), or
/// why there are none to judge: a construct not modelled, a comparison the
/// script cannot follow, more than [`MAX_RUNS`] runs. [`Eval::Empty`]: no
/// path holds a state.
pub fn paths<'a, T: Domain>(
    prog: &'a Program,
    z: &'a [T],
    region: Region<'a>,
) -> Eval<Vec<Path<T>>, NotModelled> {
    let run = match Run::start(prog, z, Some(region), T::numbered()) {
        Ok(r) => r,
        Err(e) => return Eval::Failed(e),
    };
    let mut live = vec![run];
    let mut done: Vec<Path<T>> = vec![];
    interval::begin(Mode::Split, vec![]);
    while !live.is_empty() {
        if live.len() + done.len() > MAX_RUNS {
            return Eval::Ambiguous(live.len() + done.len());
        }
        let k = if live.len() == 1 {
            0
        } else {
            merge_first(&mut live)
        };
        let mut run = live.swap_remove(k);
        let forks = match catch_unwind(AssertUnwindSafe(|| run.step())) {
            Ok(Ok(out)) => vec![(run, out)],
            Ok(Err(e)) => return Eval::Failed(e),
            Err(e) if e.downcast_ref::<interval::Ambiguous>().is_some() => {
                let once = || {
                    let mut r = run.clone();
                    let out = r.step()?;
                    Ok(Some(Forks(vec![(r, out)])))
                };
                let forks = enclose_feasible(once, Mode::Enumerate);
                interval::begin(Mode::Split, vec![]);
                match forks {
                    Eval::Enclosure(Forks(f), _) => f,
                    Eval::Empty => vec![],
                    Eval::Ambiguous(n) => return Eval::Ambiguous(n),
                    Eval::Unsupported(op) => return Eval::Unsupported(op),
                    Eval::Panic(m) => return Eval::Panic(m),
                    Eval::Failed(e) => return Eval::Failed(e),
                }
            }
            Err(e) => {
                return match e.downcast_ref::<interval::Unsupported>() {
                    Some(u) => Eval::Unsupported(u.0),
                    None => Eval::Panic(
                        e.downcast_ref::<String>()
                            .cloned()
                            .unwrap_or_else(|| "panic".into()),
                    ),
                }
            }
        };
        for (r, out) in forks {
            if r.vacuous.get() {
                continue;
            }
            match out {
                None => live.push(r),
                Some(ret) => match r.finish(ret) {
                    Ok(Some(p)) => done.push(p),
                    Ok(None) => {}
                    Err(e) => return Eval::Failed(e),
                },
            }
        }
    }
    if done.is_empty() {
        return Eval::Empty;
    }
    let n = done.len();
    Eval::Enclosure(done, n)
}

/// The index of the run to step next: one at the smallest position, with
/// every run there in the same state merged into it.
fn merge_first<T: Domain>(live: &mut Vec<Run<'_, T>>) -> usize {
    let positions: Vec<Vec<u32>> = live.iter().map(|r| r.position()).collect();
    let k = (0..live.len())
        .min_by(|&a, &b| positions[a].cmp(&positions[b]))
        .expect("runs under way");
    if !live[k].at_loop_head() {
        return k;
    }
    let same: Vec<usize> = (0..live.len())
        .filter(|&j| j != k && positions[j] == positions[k] && live[k].same_state(&live[j]))
        .collect();
    if same.is_empty() {
        return k;
    }
    let mut primary = None;
    let mut others = vec![];
    for (j, r) in std::mem::take(live).into_iter().enumerate() {
        if j == k {
            primary = Some(r);
        } else if same.contains(&j) {
            others.push(r);
        } else {
            live.push(r);
        }
    }
    live.push(primary.expect("the first run").merged(others));
    live.len() - 1
}

/// Equal doubles by value number, everything else by value.
fn same_val<T>(a: &Val<'_, T>, b: &Val<'_, T>) -> bool {
    match (a, b) {
        (Val::F(_, m), Val::F(_, n)) => m == n,
        (Val::I(x), Val::I(y)) => x == y,
        (Val::B(x), Val::B(y)) => x == y,
        (Val::Ptr(p), Val::Ptr(q)) => p == q,
        (Val::Agg(x), Val::Agg(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_val(a, b))
        }
        (Val::Undef, Val::Undef) => true,
        _ => false,
    }
}

/// The elements of `mine` that every one of `others` has too (`has`).
fn common<X: Clone, R>(mine: &[X], others: &[R], has: impl Fn(&R, &X) -> bool) -> Vec<X> {
    mine.iter()
        .filter(|x| others.iter().all(|o| has(o, x)))
        .cloned()
        .collect()
}

impl<'a, T: Domain> Run<'a, T> {
    /// Where the run is, comparable in program order: per frame, the head
    /// and iteration of each loop under way, then the instruction.
    fn position(&self) -> Vec<u32> {
        let mut p = Vec::with_capacity(4 * self.frames.len());
        for fr in &self.frames {
            for &(h, _, i) in &fr.loops {
                p.push(h as u32);
                p.push(i);
            }
            p.push(fr.pc as u32);
        }
        p
    }

    /// Whether the innermost call is at the head of a loop under way: where
    /// runs merge. A merge keeps only the constraints the runs share, so
    /// runs merge where a loop starts its next iteration (the next table
    /// row, the next region) and not where they end, whose commands are
    /// judged on their own constraints.
    fn at_loop_head(&self) -> bool {
        self.frames
            .last()
            .is_some_and(|fr| fr.loops.iter().any(|l| l.0 == fr.pc))
    }

    /// Whether `o` computes what this run computes from here on: the same
    /// calls at the same instructions and iterations, the same live
    /// variables with the same values (doubles by value number).
    fn same_state(&self, o: &Run<'a, T>) -> bool {
        if self.frames.len() != o.frames.len() || self.numbered != o.numbered || !self.numbered {
            return false;
        }
        self.frames.iter().zip(&o.frames).all(|(a, b)| {
            a.name == b.name
                && a.pc == b.pc
                && a.loops == b.loops
                && a.ret_to == b.ret_to
                && same_val(&a.ret, &b.ret)
                && a.vars.keys().chain(b.vars.keys()).all(|v| {
                    !a.func.flow.is_live(a.pc, v)
                        || match (a.vars.get(v), b.vars.get(v)) {
                            (Some((_, x)), Some((_, y))) => same_val(x, y),
                            _ => false,
                        }
                })
        })
    }

    /// This run and `others` (in [`Self::same_state`]) as one: what they
    /// all know, and one clause of what each knows besides.
    fn merged(self, others: Vec<Run<'a, T>>) -> Run<'a, T> {
        let mine = self.path.borrow().clone();
        let kept = common(&mine, &others, |r, c| r.path.borrow().contains(c));
        let rest = |p: &[Constraint]| -> Vec<Constraint> {
            p.iter().filter(|c| !kept.contains(c)).cloned().collect()
        };
        let alternatives: Clause = std::iter::once(rest(&mine))
            .chain(others.iter().map(|r| rest(&r.path.borrow())))
            .collect();
        let mut clauses = common(&self.clauses, &others, |r, c| r.clauses.contains(c));
        // An alternative with nothing left: the disjunction holds anyway.
        if alternatives.iter().all(|a| !a.is_empty()) {
            clauses.push(alternatives);
        }
        let strict = common(&self.strict.borrow(), &others, |r, c| {
            r.strict.borrow().contains(c)
        });
        let order = common(&self.order.borrow(), &others, |r, e| {
            r.ordered.borrow().contains(e)
        });
        let outcomes: HashMap<(Cmp, Vn, Vn), bool> = self
            .outcomes
            .borrow()
            .iter()
            .filter(|(k, v)| others.iter().all(|r| r.outcomes.borrow().get(k) == Some(v)))
            .map(|(k, v)| (*k, *v))
            .collect();
        let mut run = self;
        for o in &others {
            run.steps = run.steps.max(o.steps);
            run.decls = run.decls.max(o.decls);
            if run.fault.get().is_none() {
                run.fault.set(o.fault.get());
            }
        }
        run.path = RefCell::new(kept);
        run.clauses = clauses;
        run.strict = RefCell::new(strict);
        run.ordered = RefCell::new(order.iter().copied().collect());
        run.order = RefCell::new(order);
        run.outcomes = RefCell::new(outcomes);
        run
    }
}
