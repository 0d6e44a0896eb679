//! Control-flow facts of one function body, for merging the runs of
//! [`super::eval`] that reach the same instruction in the same state: its
//! loops (back edges: runs are advanced in program order, iteration by
//! iteration, so that runs which part meet again before either goes on)
//! and the local variables live before each instruction.
//!
//! Liveness is the usual backward analysis: a variable is live before an
//! instruction when some path from it reads the variable before writing
//! it whole. Two runs at one instruction whose live variables hold the same
//! values compute the same from there on, whatever their dead variables
//! hold. A variable whose address is taken is live everywhere (a pointer
//! may read it); a pointer into another frame points at a variable whose
//! address that frame's body takes.

use super::program::{Expr, Instr, Loc};
use rustc_hash::FxHashSet;

/// What [`super::eval`] needs to know of a body to merge runs in it.
#[derive(Debug, Clone, Default)]
pub struct Flow {
    /// `(head, latch)`: the loops, one per instruction that a jump goes
    /// back to (the latch is the last jump back to it).
    pub loops: Vec<(usize, usize)>,
    /// The variables live before each instruction.
    pub live: Vec<FxHashSet<String>>,
    /// Variables live everywhere (their address is taken).
    pub pinned: FxHashSet<String>,
}

impl Flow {
    pub fn of(body: &[(Instr, Loc)]) -> Flow {
        let body: Vec<&Instr> = body.iter().map(|(i, _)| i).collect();
        let n = body.len();
        let mut loops: Vec<(usize, usize)> = vec![];
        for (b, i) in body.iter().enumerate() {
            if let Instr::Goto(_, t) = *i {
                if *t <= b {
                    match loops.iter_mut().find(|(h, _)| h == t) {
                        Some(l) => l.1 = l.1.max(b),
                        None => loops.push((*t, b)),
                    }
                }
            }
        }
        loops.sort();
        let mut pinned = FxHashSet::default();
        for i in &body {
            exprs(i, &mut |e| addressed(e, &mut pinned));
        }
        let succ = |pc: usize| -> Vec<usize> {
            match body[pc] {
                Instr::End => vec![],
                Instr::Goto(Expr::Bool(true), t) => vec![*t],
                Instr::Goto(_, t) => vec![pc + 1, *t],
                _ => vec![pc + 1],
            }
            .into_iter()
            .filter(|&s| s < n)
            .collect()
        };
        let (uses, defs): (Vec<_>, Vec<_>) = body.iter().map(|i| uses_defs(i)).unzip();
        let mut live: Vec<FxHashSet<String>> = vec![FxHashSet::default(); n];
        let mut changed = true;
        while changed {
            changed = false;
            for pc in (0..n).rev() {
                let mut s: FxHashSet<String> = FxHashSet::default();
                for q in succ(pc) {
                    s.extend(live[q].iter().cloned());
                }
                if let Some(d) = &defs[pc] {
                    s.remove(d);
                }
                s.extend(uses[pc].iter().cloned());
                if s.len() != live[pc].len() {
                    live[pc] = s;
                    changed = true;
                }
            }
        }
        Flow {
            loops,
            live,
            pinned,
        }
    }

    /// Whether `var` may be read from instruction `pc` on before it is
    /// written.
    pub fn is_live(&self, pc: usize, var: &str) -> bool {
        self.pinned.contains(var) || self.live.get(pc).is_some_and(|s| s.contains(var))
    }
}

/// The expressions of an instruction.
fn exprs(i: &Instr, f: &mut impl FnMut(&Expr)) {
    match i {
        Instr::Assign(a, b) => {
            f(a);
            f(b)
        }
        Instr::Goto(g, _) => f(g),
        Instr::Return(Some(e)) => f(e),
        Instr::Call { lhs, args, .. } => lhs.iter().chain(args).for_each(f),
        _ => {}
    }
}

/// Variables read by an instruction, and the one it writes whole (a
/// declaration and the end of a lifetime write it too: the value before
/// them is never read). A write to an element reads the rest of the object.
fn uses_defs(i: &Instr) -> (FxHashSet<String>, Option<String>) {
    let mut uses = FxHashSet::default();
    let def = match i {
        Instr::Decl(v, _) | Instr::Dead(v) => Some(v.clone()),
        Instr::Assign(lhs, rhs) => {
            symbols(rhs, &mut uses);
            target(lhs, &mut uses)
        }
        Instr::Call { lhs, args, .. } => {
            args.iter().for_each(|a| symbols(a, &mut uses));
            lhs.as_ref().and_then(|l| target(l, &mut uses))
        }
        Instr::Goto(g, _) => {
            symbols(g, &mut uses);
            None
        }
        Instr::Return(Some(e)) => {
            symbols(e, &mut uses);
            None
        }
        _ => None,
    };
    (uses, def)
}

/// The variable an assignment writes whole (`None`: an element, a
/// dereference), with what the lvalue reads.
fn target(lhs: &Expr, uses: &mut FxHashSet<String>) -> Option<String> {
    match lhs {
        Expr::Sym(s) => Some(s.clone()),
        other => {
            symbols(other, uses);
            None
        }
    }
}

fn symbols(e: &Expr, out: &mut FxHashSet<String>) {
    let mut set = std::collections::BTreeSet::new();
    super::program::symbols_of(e, &mut set);
    out.extend(set);
}

/// Variables whose address `e` takes.
fn addressed(e: &Expr, out: &mut FxHashSet<String>) {
    match e {
        Expr::AddressOf(a) => {
            let mut set = std::collections::BTreeSet::new();
            super::program::symbols_of(a, &mut set);
            out.extend(set);
        }
        Expr::Float(_) | Expr::Int(..) | Expr::Bool(_) | Expr::Sym(_) => {}
        Expr::Arith(_, a, b, _) | Expr::Cmp(_, a, b) | Expr::Index(a, b) => {
            addressed(a, out);
            addressed(b, out);
        }
        Expr::Neg(a, _) | Expr::Not(a) | Expr::Cast(a, _) | Expr::Member(a, _) | Expr::Deref(a) => {
            addressed(a, out)
        }
        Expr::If(a, b, c) => {
            addressed(a, out);
            addressed(b, out);
            addressed(c, out);
        }
        Expr::And(v) | Expr::Or(v) | Expr::Aggregate(v) => v.iter().for_each(|x| addressed(x, out)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::goto::program::{Arith, Ty};

    fn sym(s: &str) -> Expr {
        Expr::Sym(s.into())
    }
    fn int(i: i128) -> Expr {
        Expr::Int(
            i,
            Ty::Int {
                signed: true,
                width: 32,
            },
        )
    }

    /// `for (c = 0; c < 3; c++) s = s + c; return s;`: `c` is dead where
    /// it is written first, `s` live through the loop; one loop.
    #[test]
    fn a_loop_counter_is_dead_before_it_is_set() {
        let t = Ty::Int {
            signed: true,
            width: 32,
        };
        let body = vec![
            Instr::Assign(sym("c"), int(0)), // 0
            Instr::Goto(
                Expr::Not(Box::new(Expr::Cmp(
                    crate::goto::program::Cmp::Lt,
                    Box::new(sym("c")),
                    Box::new(int(3)),
                ))),
                4,
            ), // 1
            Instr::Assign(
                sym("s"),
                Expr::Arith(
                    Arith::Add,
                    Box::new(sym("s")),
                    Box::new(sym("c")),
                    t.clone(),
                ),
            ), // 2
            Instr::Goto(Expr::Bool(true), 1), // 3
            Instr::Return(Some(sym("s"))),   // 4
            Instr::End,                      // 5
        ];
        let body: Vec<(Instr, Loc)> = body.into_iter().map(|i| (i, Loc::default())).collect();
        let f = Flow::of(&body);
        assert_eq!(f.loops, vec![(1, 3)]);
        assert!(!f.is_live(0, "c"));
        assert!(f.is_live(0, "s"));
        assert!(f.is_live(1, "c"));
        assert!(!f.is_live(4, "c"));
        assert!(f.is_live(4, "s"));
        assert!(!f.is_live(5, "s"));
    }

    /// A variable whose address is taken is live everywhere.
    #[test]
    fn an_addressed_variable_is_always_live() {
        let body = vec![
            Instr::Assign(sym("p"), Expr::AddressOf(Box::new(sym("x")))),
            Instr::Assign(sym("x"), int(1)),
            Instr::End,
        ];
        let body: Vec<(Instr, Loc)> = body.into_iter().map(|i| (i, Loc::default())).collect();
        let f = Flow::of(&body);
        assert!(f.is_live(1, "x"));
        assert!(f.is_live(2, "x"));
    }
}
