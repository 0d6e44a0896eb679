//! The evaluation server that `cargo portcheck` generates around a Rust
//! entry point (`target/portcheck/rust/<controller>/src/main.rs` calls
//! [`serve`]). It reads requests on stdin, one per line, and answers each on
//! stdout, so the checker (a separate process) never links the controller
//! and a crash of the controller cannot take the checker down.
//!
//! Numbers are the 16 hex digits of the `f64` bits (exact both ways).
//!
//! | request | answer |
//! |---|---|
//! | `P v_d t_hd class` (class 0 car, 1 pedestrian) | `P` |
//! | `F v v_T h` | `F cmd` or `E message` (a panic) |
//! | `I S|E vlo vhi vtlo vthi hlo hhi` | `I lo hi paths` (enclosure), `A count` (ambiguous), `U op` (no sound interval version), `E message`, `N` (entry not generic) |
//!
//! `S` evaluates once and answers `A` at the first ambiguous comparison;
//! `E` runs every path of decisions (see [`crate::interval`]) and answers
//! the union, or `A` when a path needs more than
//! [`crate::interval::MAX_DECISIONS`] of them.

use crate::interval::{self, Ambiguous, Interval, Mode, Unsupported};
use crate::{Class, Params};
use std::io::{BufRead, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The shape of an entry point: `(v, v_T, h, params) -> command`.
pub type Entry<T> = fn(T, T, T, &Params<T>) -> T;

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

enum Eval {
    Enclosure(Interval, usize),
    Ambiguous(usize),
    Unsupported(&'static str),
    Panic(String),
}

fn eval_interval(f: Entry<Interval>, z: [Interval; 3], p: &Params<Interval>, mode: Mode) -> Eval {
    let mut script = Some(Vec::new());
    let mut hull: Option<Interval> = None;
    let mut paths = 0;
    while let Some(s) = script {
        interval::begin(mode, s);
        let r = catch_unwind(AssertUnwindSafe(|| f(z[0], z[1], z[2], p)));
        let (taken, ambiguous) = interval::end();
        match r {
            Ok(a) => {
                paths += 1;
                hull = Some(match hull {
                    None => a,
                    Some(h) if h.may_be_nan() || a.may_be_nan() => Interval::anything(),
                    Some(h) => Interval::new(h.lo().min(a.lo()), h.hi().max(a.hi())),
                });
            }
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
    Eval::Enclosure(hull.expect("one path ran"), paths)
}

/// Serve requests until stdin closes.
pub fn serve(f64_entry: Entry<f64>, interval_entry: Option<Entry<Interval>>) {
    // Panics are answers here, not noise on stderr.
    std::panic::set_hook(Box::new(|_| {}));
    let stdin = std::io::stdin();
    let mut out = std::io::stdout().lock();
    let mut p64 = Params {
        v_d: 0.0,
        t_hd: 0.0,
        class: Class::Car,
    };
    for line in stdin.lock().lines() {
        let Ok(line) = line else { break };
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
            (Some("F"), 3) => match catch_unwind(|| f64_entry(nums[0], nums[1], nums[2], &p64)) {
                Ok(a) => format!("F {}", hex(a)),
                Err(e) => format!("E {}", message(&*e)),
            },
            (Some("I"), _) if w.len() == 8 => {
                let mode = if w[1] == "E" {
                    Mode::Enumerate
                } else {
                    Mode::Split
                };
                let nums: Vec<f64> = w[2..].iter().filter_map(|s| unhex(s)).collect();
                match (interval_entry, nums.len()) {
                    (None, _) => "N".into(),
                    (Some(f), 6) => {
                        let z = [0, 1, 2].map(|i| Interval::new(nums[2 * i], nums[2 * i + 1]));
                        match eval_interval(f, z, &p64.cast(), mode) {
                            Eval::Enclosure(a, paths) => {
                                format!("I {} {} {paths}", hex(a.lo()), hex(a.hi()))
                            }
                            Eval::Ambiguous(n) => format!("A {n}"),
                            Eval::Unsupported(op) => format!("U {op}"),
                            Eval::Panic(m) => format!("E {m}"),
                        }
                    }
                    _ => format!("E bad request: {line}"),
                }
            }
            _ => format!("E bad request: {line}"),
        };
        if writeln!(out, "{answer}").and_then(|_| out.flush()).is_err() {
            break;
        }
    }
}
