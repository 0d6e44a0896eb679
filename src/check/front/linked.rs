//! The slow half of the front end, off the job's critical path: goto-cc's
//! compiles of the preprocessed units (started by [`super::Front::prepare`]),
//! the link and the facts ([`crate::cbmc::calls::facts`]), and for the goto
//! evaluator its listings of the program, on a thread of its own while the
//! job builds its native replay and falsifies. Whatever reads the program CBMC
//! checks ([`super::Front::files`], [`super::Front::goto_binary`]) waits for
//! it first, and a refusal found there ends the job INCONCLUSIVE exactly as
//! if it had been found before the native build: nothing reaches CBMC
//! before the facts are in.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::Instant;

/// The linked goto program of a unit whose facts the front end accepts.
#[derive(Debug, Clone)]
pub struct Linked {
    /// The goto binary of the adapter and the sources.
    pub gb: PathBuf,
    /// Seconds its thread took (compiles, link, facts).
    pub seconds: f64,
    /// What each step of the thread took.
    pub stages: Stages,
    /// The goto evaluator's listings of `gb`, read beside the facts when the
    /// job asked for them ([`super::Front::prepare_for`]); taken by their one
    /// reader (tens of MB for a generated supervisor).
    pub listings: Arc<Mutex<Option<Listings>>>,
}

/// `goto-instrument --json-ui` listings of a linked program.
#[derive(Debug)]
pub struct Listings {
    pub functions: Vec<u8>,
    pub symbol_table: Vec<u8>,
}

/// Seconds of each step of the link thread; `None`: cached (on disk, or
/// done by another job of the run).
#[derive(Debug, Clone, Default)]
pub struct Stages {
    /// Each unit's goto-cc compile, by the name of its preprocessed file.
    pub compiles: Vec<(String, Option<f64>)>,
    pub link: Option<f64>,
    /// Reading the facts (undefined functions, symbol table).
    pub facts: Option<f64>,
    /// The evaluator's listing of the goto functions, beside the facts.
    pub listings: Option<f64>,
}

impl std::fmt::Display for Stages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = |x: Option<f64>| x.map_or("cached".to_string(), |x| format!("{x:.3} s"));
        let compiles: Vec<String> = self
            .compiles
            .iter()
            .map(|(n, x)| format!("{n} {}", s(*x)))
            .collect();
        write!(
            f,
            "goto-cc compile {}; link {}; facts {}",
            compiles.join(", "),
            s(self.link),
            s(self.facts)
        )?;
        if let Some(l) = self.listings {
            write!(f, "; evaluator's listing {l:.3} s beside the facts")?;
        }
        Ok(())
    }
}

type Outcome = Result<Linked, String>;

/// A [`Linked`] being computed; clones share the one computation.
#[derive(Debug, Clone)]
pub struct Pending(Arc<Inner>);

#[derive(Debug)]
struct Inner {
    handle: Mutex<Option<JoinHandle<Outcome>>>,
    /// The outcome, and the seconds the first reader waited for it.
    done: OnceLock<(Outcome, f64)>,
}

impl Pending {
    /// Run `work` on a new thread (plain threads: a caller blocked in
    /// [`Pending::wait`] on a rayon worker must not hold up the work).
    pub fn spawn(work: impl FnOnce() -> Outcome + Send + 'static) -> Pending {
        let handle = std::thread::spawn(move || {
            let t = Instant::now();
            work().map(|l| Linked {
                seconds: t.elapsed().as_secs_f64(),
                ..l
            })
        });
        Pending(Arc::new(Inner {
            handle: Mutex::new(Some(handle)),
            done: OnceLock::new(),
        }))
    }

    /// The outcome, blocking until it is there. A crashed thread is a
    /// reason for INCONCLUSIVE, never an accepted program.
    pub fn wait(&self) -> Result<&Linked, String> {
        let (outcome, _) = self.0.done.get_or_init(|| {
            let t = Instant::now();
            let handle = self.0.handle.lock().ok().and_then(|mut h| h.take());
            let outcome = match handle.map(JoinHandle::join) {
                Some(Ok(outcome)) => outcome,
                Some(Err(_)) | None => Err(
                    "the front end's goto-cc link crashed, so the program CBMC would check is not known; \
                     run again, and report it if it repeats"
                        .into(),
                ),
            };
            (outcome, t.elapsed().as_secs_f64())
        });
        outcome.as_ref().map_err(Clone::clone)
    }

    /// Seconds the first [`Pending::wait`] blocked, once it returned.
    pub fn waited(&self) -> Option<f64> {
        self.0.done.get().map(|(_, w)| *w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_crashed_link_is_a_refusal_and_clones_share_one_outcome() {
        let p = Pending::spawn(|| panic!("goto-cc vanished"));
        let q = p.clone();
        assert!(p.wait().unwrap_err().contains("crashed"));
        assert!(q.wait().is_err());
        let ok = Pending::spawn(|| {
            Ok(Linked {
                gb: "u.gb".into(),
                seconds: 0.0,
                stages: Stages::default(),
                listings: Default::default(),
            })
        });
        assert_eq!(ok.wait().unwrap().gb, PathBuf::from("u.gb"));
        assert!(ok.waited().is_some());
    }
}
