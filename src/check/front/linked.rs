//! The slow half of the front end, off the job's critical path: goto-cc
//! compiles the preprocessed units, links them and reads the facts
//! ([`crate::cbmc::calls::facts`]) on a thread of its own, while the job
//! builds its native replay and falsifies. Whatever reads the program CBMC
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
            })
        });
        assert_eq!(ok.wait().unwrap().gb, PathBuf::from("u.gb"));
        assert!(ok.waited().is_some());
    }
}
