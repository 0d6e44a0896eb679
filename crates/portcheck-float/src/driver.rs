//! The evaluation server that `cargo portcheck` generates around a Rust
//! entry point (`target/portcheck/rust/<controller>/src/main.rs` calls
//! [`serve`]). It reads requests on stdin, one per line, and answers each on
//! stdout, so the checker (a separate process) never links the controller
//! and a crash of the controller cannot take the checker down.
//!
//! Numbers are the 16 hex digits of the `f64` bits (exact both ways). A
//! state has `n` coordinates (`v, v_T, h` and the previous commands
//! `a_1..a_j` the entry point declares, [`serve`]'s `states`).
//!
//! | request | answer |
//! |---|---|
//! | `P v_d t_hd class` (class 0 car, 1 pedestrian) | `P` |
//! | `F z_1 .. z_n` | `F cmd` or `E message` (a panic) |
//! | `I S|E lo_1 hi_1 .. lo_n hi_n` | `I lo hi paths` (interval enclosure), `A count` (ambiguous), `U op` (no sound version), `E message`, `N` (entry not generic) |
//! | `X S|E lo_1 hi_1 .. lo_n hi_n` | `L d_lo d_hi paths l_1 .. l_n` (affine enclosure: `cmd` in `l.z + [d_lo, d_hi]` on the box; NaN `d`: none), or `A`/`U`/`E`/`N` as for `I` |
//! | `Y paths questions lo_1 hi_1 .. lo_n hi_n` | `Y count` then per decision path ([`enclose_apart`]) ` \| d_lo d_hi l_1 .. l_n k` and its `k` constraints `c_1 .. c_n e` (`c.z <= e` on its states), then `k` lower bounds `l_1 .. l_n d` (the command is at least `l.z + d` there) and `k` upper bounds ([`affine::Path`]); in between, region questions `R ..` to the checker ([`ask_checker`]); `L` with NaN `d` when a path has no finite form; `A count` beyond `paths` paths or `questions` questions; or `U`/`E`/`N` as for `I` |
//!
//! `S` evaluates once and answers `A` at the first ambiguous comparison;
//! `E` runs every path of decisions (see [`crate::interval`]) and answers
//! the union, or `A` when a path needs more than
//! [`crate::interval::MAX_DECISIONS`] of them.

use crate::affine::{self, Affine};
use crate::interval::{self, Ambiguous, Interval, Mode, Raised, Unsupported};
use crate::{Class, Params};
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The shape of an entry point as the driver calls it: `(z, params) -> command`
/// with `z = [v, v_T, h, a_1 .. a_j]`.
pub type Entry<T> = fn(&[T], &Params<T>) -> T;

/// An enclosure type: the value of one decision path joined with another's.
pub trait Enclosing: Sized {
    fn join(self, o: Self) -> Self;
}
impl Enclosing for Interval {
    fn join(self, a: Interval) -> Interval {
        if self.may_be_nan() || a.may_be_nan() {
            Interval::anything()
        } else {
            Interval::new(self.lo().min(a.lo()), self.hi().max(a.hi()))
        }
    }
}
impl Enclosing for Affine {
    fn join(self, a: Affine) -> Affine {
        Affine::join(self, a)
    }
}

pub fn hex(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

pub fn unhex(s: &str) -> Option<f64> {
    u64::from_str_radix(s, 16).ok().map(f64::from_bits)
}

fn message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
        .replace('\n', " ")
}

/// The outcome of an evaluation over a box ([`enclose`]).
pub enum Eval<T, E = std::convert::Infallible> {
    /// The union of the paths' values, and how many paths ran.
    Enclosure(T, usize),
    Ambiguous(usize),
    Unsupported(&'static str),
    Panic(String),
    /// The evaluated code itself gave up (a path returned `Err`).
    Failed(E),
    /// No path has a point ([`enclose_feasible`]).
    Empty,
}

/// The evaluation ended with one of portcheck's own unwinds.
fn is_ours<T>(r: &std::thread::Result<T>) -> bool {
    matches!(r, Err(e) if e.downcast_ref::<Ambiguous>().is_some() || e.downcast_ref::<Unsupported>().is_some())
}

fn eval<T: Enclosing>(f: Entry<T>, z: &[T], p: &Params<T>, mode: Mode) -> Eval<T> {
    enclose(|| Ok(f(z, p)), mode)
}

/// Run `f` once ([`Mode::Split`]) or on every path of decisions of its
/// ambiguous comparisons ([`Mode::Enumerate`]) and join the values: each
/// point of the box follows one of those paths, so the join encloses them
/// all. A path that returns `Err` ends the evaluation with it.
pub fn enclose<T: Enclosing, E>(f: impl Fn() -> Result<T, E>, mode: Mode) -> Eval<T, E> {
    enclose_feasible(|| f().map(Some), mode)
}

/// [`enclose`] for code that can tell that no point it is asked about
/// follows the path it took (`Ok(None)`: its decisions contradict each
/// other there); such a path adds nothing to the join. When no path has a
/// point the answer is [`Eval::Empty`].
pub fn enclose_feasible<T: Enclosing, E>(
    f: impl Fn() -> Result<Option<T>, E>,
    mode: Mode,
) -> Eval<T, E> {
    let mut hull: Option<T> = None;
    let ran = each_path(f, mode, interval::MAX_DECISIONS, |a| {
        hull = Some(match hull.take() {
            None => a,
            Some(h) => h.join(a),
        });
        true
    });
    match (ran, hull) {
        (Eval::Enclosure((), paths), Some(h)) => Eval::Enclosure(h, paths),
        (Eval::Enclosure((), _), None) => Eval::Empty,
        (other, _) => other.without_value(),
    }
}

/// Affine values one per decision path, each with the constraints its
/// decisions put on the state ([`affine::keep_paths`]; `region` decides
/// the comparisons it can and drops the paths it shows empty): every state
/// of the box (that `region` is asked about) follows one path and satisfies
/// its constraints, and its value lies in that path's form. More than
/// `most` paths, more than [`MAX_APART_DECISIONS`] on one, or `spent()`
/// after a path: [`Eval::Ambiguous`] (the box is split instead).
pub fn enclose_apart(
    f: impl Fn() -> Affine,
    region: Option<affine::Region>,
    most: usize,
    spent: &dyn Fn() -> bool,
) -> Eval<Vec<(Affine, affine::Path)>> {
    let mut pieces = Vec::new();
    affine::keep_paths(region);
    let ran = each_path(
        || {
            affine::begin_path();
            let a = f();
            Ok::<_, std::convert::Infallible>(affine::end_path(&a).map(|c| (a, c)))
        },
        Mode::Enumerate,
        MAX_APART_DECISIONS,
        |piece| {
            pieces.push(piece);
            pieces.len() <= most && !spent()
        },
    );
    affine::stop_keeping();
    match ran {
        Eval::Enclosure((), _) if pieces.len() > most || spent() => Eval::Ambiguous(pieces.len()),
        Eval::Enclosure((), _) if pieces.is_empty() => Eval::Empty,
        Eval::Enclosure((), paths) => Eval::Enclosure(pieces, paths),
        other => other.without_value(),
    }
}

impl<E> Eval<(), E> {
    /// An outcome without a value as the outcome of an evaluation of `T`.
    fn without_value<T>(self) -> Eval<T, E> {
        match self {
            Eval::Enclosure((), _) | Eval::Empty => Eval::Empty,
            Eval::Ambiguous(n) => Eval::Ambiguous(n),
            Eval::Unsupported(op) => Eval::Unsupported(op),
            Eval::Panic(m) => Eval::Panic(m),
            Eval::Failed(e) => Eval::Failed(e),
        }
    }
}

/// Run `f` once ([`Mode::Split`]) or on every path of decisions
/// ([`Mode::Enumerate`]), handing each value to `visit` until it answers
/// `false`. `Enclosure((), paths)`: the paths with a value, all run.
fn each_path<T, E>(
    f: impl Fn() -> Result<Option<T>, E>,
    mode: Mode,
    limit: usize,
    mut visit: impl FnMut(T) -> bool,
) -> Eval<(), E> {
    let mut script = Some(Vec::new());
    let mut paths = 0;
    while let Some(s) = script {
        interval::begin_limited(mode, s, limit);
        let r = catch_unwind(AssertUnwindSafe(&f));
        let (taken, ambiguous) = interval::end();
        // An unwind of ours that the controller caught (or replaced by its
        // own panic): the value, if any, is not an enclosure.
        match (interval::raised(), &r) {
            (Some(Raised::Ambiguous), _) if !is_ours(&r) => return Eval::Ambiguous(ambiguous),
            (Some(Raised::Unsupported(op)), _) if !is_ours(&r) => return Eval::Unsupported(op),
            _ => {}
        }
        match r {
            Ok(Ok(Some(a))) => {
                paths += 1;
                if !visit(a) {
                    return Eval::Enclosure((), paths);
                }
            }
            Ok(Ok(None)) => {}
            Ok(Err(e)) => return Eval::Failed(e),
            Err(e) if e.downcast_ref::<Ambiguous>().is_some() => return Eval::Ambiguous(ambiguous),
            Err(e) => {
                return match e.downcast_ref::<Unsupported>() {
                    Some(u) => Eval::Unsupported(u.0),
                    None => Eval::Panic(message(&*e)),
                }
            }
        }
        script = match mode {
            Mode::Split => None,
            Mode::Enumerate => interval::next_script(taken),
        };
    }
    Eval::Enclosure((), paths)
}

fn answer<T>(e: Eval<T>, ok: impl FnOnce(T, usize) -> String) -> String {
    match e {
        Eval::Enclosure(a, paths) => ok(a, paths),
        Eval::Ambiguous(n) => format!("A {n}"),
        Eval::Unsupported(op) => format!("U {op}"),
        Eval::Panic(m) => format!("E {m}"),
        Eval::Failed(e) => match e {},
        // (`enclose` gives every path a value; splitting is the safe answer.)
        Eval::Empty => "A 0".into(),
    }
}

/// Most decision paths of one `Y` answer, whatever the request asks.
pub const MAX_PIECES: usize = 4096;
/// Most decisions on one of them (the requests' budgets bound the work).
pub const MAX_APART_DECISIONS: usize = 64;

/// The `Y` answer for the paths of [`enclose_apart`].
fn pieces_answer(pieces: &[(Affine, affine::Path)], paths: usize) -> String {
    let mut out = format!("Y {}", pieces.len());
    for (a, path) in pieces {
        let Some((l, d_lo, d_hi)) = a.linear() else {
            return format!("L {} {} {paths}", hex(f64::NAN), hex(f64::NAN));
        };
        out.push_str(&format!(" | {} {}", hex(d_lo), hex(d_hi)));
        for x in &l {
            out.push_str(&format!(" {}", hex(*x)));
        }
        for list in [&path.constraints, &path.lower, &path.upper] {
            out.push_str(&format!(" {}", list.len()));
            for (c, e) in list {
                for x in c.iter().chain(std::iter::once(e)) {
                    out.push_str(&format!(" {}", hex(*x)));
                }
            }
        }
    }
    out
}

/// Serve requests until stdin closes; a state has `states` coordinates.
pub fn serve(
    states: usize,
    f64_entry: Entry<f64>,
    interval_entry: Option<Entry<Interval>>,
    affine_entry: Option<Entry<Affine>>,
) {
    // Panics are answers here, not noise on stderr.
    std::panic::set_hook(Box::new(|_| {}));
    let stdin = std::io::stdin();
    let mut p64 = Params {
        v_d: 0.0,
        t_hd: 0.0,
        class: Class::Car,
    };
    // Line by line without holding stdin: a `Y` evaluation reads the
    // checker's answers to its region questions in between.
    loop {
        let mut line = String::new();
        if !matches!(stdin.read_line(&mut line), Ok(n) if n > 0) {
            break;
        }
        let line = line.trim_end();
        let w: Vec<&str> = line.split_whitespace().collect();
        let nums: Vec<f64> = w.iter().skip(1).filter_map(|s| unhex(s)).collect();
        let answer = match (w.first().copied(), nums.len()) {
            (Some("P"), 2) | (Some("P"), 3) => {
                let class = if w.get(3) == Some(&"1") {
                    Class::Pedestrian
                } else {
                    Class::Car
                };
                p64 = Params {
                    v_d: nums[0],
                    t_hd: nums[1],
                    class,
                };
                "P".to_string()
            }
            (Some("F"), n) if n == states && w.len() == states + 1 => {
                match catch_unwind(|| f64_entry(&nums, &p64)) {
                    Ok(a) => format!("F {}", hex(a)),
                    Err(e) => format!("E {}", message(&*e)),
                }
            }
            (Some("Y"), _) if w.len() == 3 + 2 * states => {
                let budget: Option<(usize, usize)> = w[1].parse().ok().zip(w[2].parse().ok());
                let b: Vec<f64> = w[3..].iter().filter_map(|s| unhex(s)).collect();
                let ok = b.len() == 2 * states && (0..states).all(|i| b[2 * i] <= b[2 * i + 1]);
                match (affine_entry, budget) {
                    _ if !ok || states > affine::MAX_SYMBOLS => format!("E bad request: {line}"),
                    (Some(f), Some((most, questions))) => {
                        let lo: Vec<f64> = (0..states).map(|i| b[2 * i]).collect();
                        let hi: Vec<f64> = (0..states).map(|i| b[2 * i + 1]).collect();
                        let p = p64.cast();
                        ASKED.with(|a| a.borrow_mut().clear());
                        answer(
                            enclose_apart(
                                || {
                                    let z = affine::inputs(&lo, &hi);
                                    f(&z, &p)
                                },
                                Some(Box::new(ask_checker)),
                                most.min(MAX_PIECES),
                                &|| ASKED.with(|a| a.borrow().len() > questions),
                            ),
                            |pieces, paths| pieces_answer(&pieces, paths),
                        )
                    }
                    (None, _) => "N".into(),
                    (_, None) => format!("E bad request: {line}"),
                }
            }
            (Some(kind @ ("I" | "X")), _) if w.len() == 2 + 2 * states => {
                let mode = if w[1] == "E" {
                    Mode::Enumerate
                } else {
                    Mode::Split
                };
                let b: Vec<f64> = w[2..].iter().filter_map(|s| unhex(s)).collect();
                let ok = b.len() == 2 * states && (0..states).all(|i| b[2 * i] <= b[2 * i + 1]);
                let lo: Vec<f64> = (0..states)
                    .map(|i| b.get(2 * i).copied().unwrap_or(0.0))
                    .collect();
                let hi: Vec<f64> = (0..states)
                    .map(|i| b.get(2 * i + 1).copied().unwrap_or(0.0))
                    .collect();
                match (kind, interval_entry, affine_entry) {
                    _ if !ok => format!("E bad request: {line}"),
                    ("I", Some(f), _) => {
                        let z: Vec<Interval> =
                            (0..states).map(|i| Interval::new(lo[i], hi[i])).collect();
                        answer(eval(f, &z, &p64.cast(), mode), |a, paths| {
                            format!("I {} {} {paths}", hex(a.lo()), hex(a.hi()))
                        })
                    }
                    ("X", _, Some(f)) if states <= affine::MAX_SYMBOLS => {
                        let z = affine::inputs(&lo, &hi);
                        answer(eval(f, &z, &p64.cast(), mode), |a, paths| {
                            match a.linear() {
                                Some((l, d_lo, d_hi)) => {
                                    let l: Vec<String> = l.iter().map(|x| hex(*x)).collect();
                                    format!("L {} {} {paths} {}", hex(d_lo), hex(d_hi), l.join(" "))
                                }
                                None => format!("L {} {} {paths}", hex(f64::NAN), hex(f64::NAN)),
                            }
                        })
                    }
                    _ => "N".into(),
                }
            }
            _ => format!("E bad request: {line}"),
        };
        if send(&answer).is_err() {
            break;
        }
    }
}

fn send(line: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}").and_then(|_| out.flush())
}

/// The region of a `Y` evaluation, asked of the checker over the pipe:
/// `R l_1 .. l_n d_lo d_hi k` and `k` constraints `c_1 .. c_n e` out,
/// `R lo hi` (bounds of `l.z + [d_lo, d_hi]` over box ∩ S ∩ path;
/// `lo > hi`: empty) or `R -` (not known) back.
fn ask_checker(l: &[f64], d_lo: f64, d_hi: f64, path: &[affine::Constraint]) -> Option<(f64, f64)> {
    let mut q = String::from("R");
    let answer = |q: &str| {
        send(q).ok()?;
        let mut line = String::new();
        std::io::stdin().read_line(&mut line).ok()?;
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["R", lo, hi] => Some((unhex(lo)?, unhex(hi)?)),
            _ => None,
        }
    };
    for x in l.iter().chain([d_lo, d_hi].iter()) {
        q.push_str(&format!(" {}", hex(*x)));
    }
    q.push_str(&format!(" {}", path.len()));
    for (c, e) in path {
        for x in c.iter().chain(std::iter::once(e)) {
            q.push_str(&format!(" {}", hex(*x)));
        }
    }
    // Paths share the questions before their first different decision.
    ASKED.with(|a| {
        if let Some(r) = a.borrow().get(&q) {
            return *r;
        }
        let r = answer(&q);
        a.borrow_mut().insert(q, r);
        r
    })
}

thread_local! {
    /// The region questions of the `Y` request under way, answered.
    static ASKED: std::cell::RefCell<std::collections::HashMap<String, Option<(f64, f64)>>> =
        std::cell::RefCell::new(std::collections::HashMap::new());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Float;

    /// A controller with a fall-back command: on any panic of its law it brakes.
    fn fallback<T: Float + std::panic::RefUnwindSafe>(z: &[T], _: &Params<T>) -> T {
        std::panic::catch_unwind(|| {
            if z[0] < T::from(10.0).unwrap() {
                z[0]
            } else {
                z[0] - T::from(100.0).unwrap()
            }
        })
        .unwrap_or_else(|_| T::from(-3.0).unwrap())
    }
    fn fallback_sqrt<T: Float + std::panic::RefUnwindSafe>(z: &[T], _: &Params<T>) -> T {
        std::panic::catch_unwind(|| z[0].exp()).unwrap_or_else(|_| T::from(-3.0).unwrap())
    }

    fn params<T: Float>() -> Params<T> {
        Params {
            v_d: T::from(30.0).unwrap(),
            t_hd: T::from(1.8).unwrap(),
            class: Class::Car,
        }
    }

    /// Known answer: on `v` in [5, 15] the `f64` command is `v` (v < 10) or
    /// `v - 100`, never -3. A caught unwind of the ambiguous comparison must
    /// not yield an enclosure such as [-3, -3].
    #[test]
    fn a_caught_unwind_is_no_enclosure() {
        let z = [Interval::new(5.0, 15.0)];
        let p = params::<Interval>();
        assert!(matches!(
            eval(fallback::<Interval>, &z, &p, Mode::Split),
            Eval::Ambiguous(_)
        ));
        // Enumerating does not unwind: both branches, no fall-back.
        match eval(fallback::<Interval>, &z, &p, Mode::Enumerate) {
            Eval::Enclosure(e, 2) => assert!(e.lo() <= -95.0 && e.hi() >= 9.0, "{e:?}"),
            _ => panic!("expected two paths"),
        }
        // Decided comparisons: the value stands.
        let z = [Interval::new(1.0, 2.0)];
        assert!(
            matches!(eval(fallback::<Interval>, &z, &p, Mode::Split), Eval::Enclosure(e, 1) if e.lo() <= 1.0 && e.hi() >= 2.0)
        );
        assert!(matches!(
            eval(fallback_sqrt::<Interval>, &z, &p, Mode::Split),
            Eval::Unsupported("exp")
        ));
        let za = affine::inputs(&[5.0], &[15.0]);
        assert!(matches!(
            eval(fallback::<Affine>, &za, &params::<Affine>(), Mode::Split),
            Eval::Ambiguous(_)
        ));
    }
    fn kink<T: Float>(z: &[T], _: &Params<T>) -> T {
        z[0].min(T::from(10.0).unwrap() - z[0])
    }

    fn running_max<T: Float>(z: &[T], _: &Params<T>) -> T {
        let k = |x: f64| T::from(x).unwrap();
        z[0].max(k(2.0)).max(k(8.0) - z[0]).max(k(0.5) * z[0])
    }

    /// A running maximum on `v` in [0, 10]: the first `max` is decided per
    /// path (`v` or 2), the later ones join (the operand is a maximum
    /// already): two paths, not one per operand that can be the largest.
    /// Each path's value is at least every operand: `v`, 2, `8 - v` and
    /// `v / 2` are among its lower bounds, and the enclosure holds the
    /// `f64` value on the path's states.
    #[test]
    fn a_running_maximum_joins_and_keeps_its_operands_as_lower_bounds() {
        let p = params::<Affine>();
        let (lo, hi) = ([0.0], [10.0]);
        let pieces = match enclose_apart(
            || {
                let z = affine::inputs(&lo, &hi);
                running_max(&z, &p)
            },
            None,
            MAX_PIECES,
            &|| false,
        ) {
            Eval::Enclosure(pieces, 2) => pieces,
            _ => panic!("expected two paths"),
        };
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9;
        for (a, path) in &pieces {
            let has = |l: f64, d: f64| {
                path.lower
                    .iter()
                    .any(|(x, e)| close(x[0], l) && close(*e, d))
            };
            assert!(
                has(1.0, 0.0) && has(0.0, 2.0) && has(-1.0, 8.0) && has(0.5, 0.0),
                "{path:?}"
            );
            assert!(path.upper.is_empty(), "{path:?}");
            let (l, d_lo, d_hi) = a.linear().unwrap();
            for i in 0..=100 {
                let v = i as f64 / 10.0;
                let ok = path.constraints.iter().all(|(c, e)| c[0] * v <= *e + 1e-12);
                let x = running_max(&[v], &params::<f64>());
                assert!(
                    !ok || (l[0] * v + d_lo <= x && x <= l[0] * v + d_hi),
                    "v={v} {x}"
                );
            }
        }
    }

    /// `0` where `max(v, 2, 8 - v) <= min(v + c, 20)`, else `1`.
    fn max_against_min<T: Float>(v: T, c: f64) -> T {
        let k = |x: f64| T::from(x).unwrap();
        let m = v.max(k(2.0)).max(k(8.0) - v);
        if m <= (v + k(c)).min(k(20.0)) {
            k(0.0)
        } else {
            k(1.0)
        }
    }

    /// The order of a running maximum decides a comparison only where it
    /// holds at every state. On `v` in [3, 10], `max(v, 2, 8 - v)` is open
    /// (one value, at least `v` and `8 - v`): it is at most `v + 2.5` (one
    /// path, 0), but not `v + 2 - 2e-9`, which it exceeds on the sliver
    /// [3, 3 + 1e-9): there both outcomes must be run.
    #[test]
    fn the_order_of_extrema_decides_only_what_holds_on_the_whole_box() {
        let values = |c: f64| {
            let (lo, hi) = ([3.0], [10.0]);
            match enclose_apart(
                || {
                    let z = affine::inputs(&lo, &hi);
                    max_against_min(z[0], c)
                },
                None,
                MAX_PIECES,
                &|| false,
            ) {
                Eval::Enclosure(pieces, _) => {
                    let mut v: Vec<f64> = pieces.iter().map(|(a, _)| a.range().0).collect();
                    v.sort_by(f64::total_cmp);
                    v
                }
                _ => panic!("expected an enclosure"),
            }
        };
        assert_eq!(values(2.5), vec![0.0]);
        assert_eq!(values(2.0 - 2e-9), vec![0.0, 1.0]);
        assert_eq!(max_against_min(3.0, 2.0 - 2e-9), 1.0);
    }

    /// Known answers, paths apart: on `v` in [5, 15] the branch gives `v`
    /// where `v < 10` and `v - 100` where `v >= 10`; on [0, 10] the `min`
    /// gives `v` where `v <= 5` and `10 - v` where `v >= 5`. Each piece is
    /// the exact form with the constraint of its side (up to rounding).
    #[test]
    fn paths_apart_give_exact_forms_with_their_constraints() {
        let p = params::<Affine>();
        let run = |f: Entry<Affine>, lo: f64, hi: f64| {
            let (lo, hi) = ([lo], [hi]);
            match enclose_apart(
                || {
                    let z = affine::inputs(&lo, &hi);
                    f(&z, &p)
                },
                None,
                MAX_PIECES,
                &|| false,
            ) {
                Eval::Enclosure(pieces, 2) => pieces
                    .into_iter()
                    .map(|(a, c)| (a.linear().unwrap(), c.constraints))
                    .collect::<Vec<_>>(),
                _ => panic!("expected two paths"),
            }
        };
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9;
        for (f, lo, hi, split, sides) in [
            (
                fallback::<Affine> as Entry<Affine>,
                5.0,
                15.0,
                10.0,
                [(1.0, 0.0), (1.0, -100.0)],
            ),
            (kink::<Affine>, 0.0, 10.0, 5.0, [(1.0, 0.0), (-1.0, 10.0)]),
        ] {
            let pieces = run(f, lo, hi);
            for ((l, d_lo, d_hi), c) in &pieces {
                assert_eq!(c.len(), 1, "{c:?}");
                // (scaled: the min's constraint is on `v - (10 - v)`)
                let (cl, e) = (&c[0].0, c[0].1 / c[0].0[0].abs());
                // The side below the split has `z <= split`, the other `-z <= -split`.
                let below = cl[0] > 0.0;
                assert!(close(e, if below { split } else { -split }), "{c:?}");
                let want = sides
                    .iter()
                    .find(|(sl, sd)| close(l[0], *sl) && close(*d_lo, *sd) && close(*d_hi, *sd));
                assert!(want.is_some(), "{l:?} {d_lo} {d_hi}");
                // `v` itself (slope 1, offset 0) on the low side only.
                assert_eq!(below, close(*d_lo, 0.0) && close(l[0], 1.0), "{pieces:?}");
            }
        }
        // Off: the min is relaxed, one path, no constraints recorded.
        let z = affine::inputs(&[0.0], &[10.0]);
        match eval(kink::<Affine>, &z, &p, Mode::Enumerate) {
            Eval::Enclosure(a, 1) => {
                let path = affine::end_path(&a).unwrap();
                assert!(
                    path.constraints.is_empty() && path.lower.is_empty() && a.linear().is_some()
                )
            }
            _ => panic!("expected one path"),
        }
    }
}
