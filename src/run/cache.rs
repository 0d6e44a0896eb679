//! Content-addressed verdict cache under `<target>/portcheck/cache`.
//!
//! A job's key is the SHA-256 of everything its verdict depends on: the
//! controller's sources, every file under its include directories, every
//! file the preprocessor reads for the sources and the adapter (`$CC -M`:
//! the header and whatever it and the sources include, wherever it lives),
//! defines and the generated adapter (which fixes the entry point and the
//! parameter combination); the parsed VHC and the safe-set file's
//! bytes; the portcheck version and the text of the engine's own sources
//! and harness templates ([`ENGINE_DIGEST`]); the CBMC version string and the C
//! compiler's version line; and the check options (timeout, unwind, solver,
//! falsification samples, tolerance). Paths are not in the key, contents are.
//!
//! Only final verdicts are stored: SAFE, and UNSAFE with a natively replayed
//! counterexample. INCONCLUSIVE is never stored: a timeout or an out-of-memory
//! may pass on a retry or on a bigger machine. Network jobs
//! (`[package.metadata.portcheck.network]`) add to the key the network table
//! (format, tolerance, input names and map), the bytes of the weight file
//! and of the reduced weight file, and every file of the deployment code's
//! directory; the verifier's sources and the network templates are in
//! [`ENGINE_DIGEST`], the `--timeout` and `--unwind` in the run key. Rust entry points
//! (`[package.metadata.portcheck.rust]`) are not cached: their verdict
//! depends on the crate's whole dependency graph.
//!
//! An entry is trusted only if it parses, carries this module's schema, this
//! portcheck version and its own key, a digest that matches its content, and
//! a final verdict; anything else is
//! a miss (the job is checked again and the entry overwritten), never a verdict.

use crate::run::plan::{Outcome, Planned, Subject};
use portcheck_results::verdict::Verdict;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

pub const SCHEMA: &str = "portcheck.cache/1";
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The engine's fingerprint: SHA-256 over every file of the library's
/// sources, the templates and the workspace crates (the build script): a
/// build with any changed engine file never reuses verdicts of the old one,
/// even at the same version.
pub const ENGINE_DIGEST: &str = env!("PORTCHECK_ENGINE_DIGEST");

/// What every job of one run shares in its key.
#[derive(Debug, Clone, Serialize)]
pub struct RunKey {
    /// `cbmc --version` as parsed (major.minor.patch).
    pub cbmc_version: String,
    /// First line of `$CC --version` (the native replay and CBMC's preprocessor).
    pub cc_version: String,
    /// `--timeout` (overrides the table's `timeout-s`).
    pub timeout_s: Option<f64>,
    pub unwind: u32,
    pub solver: Option<String>,
    pub falsify_samples: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Entry {
    schema: String,
    portcheck_version: String,
    key: String,
    job: String,
    outcome: Outcome,
    /// SHA-256 of the key and the outcome's JSON: a damaged entry is a miss.
    digest: String,
}

fn digest(key: &str, outcome: &Outcome) -> Option<String> {
    let mut h = Sha256::new();
    field(&mut h, "key", key.as_bytes());
    field(
        &mut h,
        "outcome",
        serde_json::to_string(outcome).ok()?.as_bytes(),
    );
    Some(hex(h.finalize()))
}

/// The cache directory of one target directory.
#[derive(Debug, Clone)]
pub struct Cache {
    pub dir: PathBuf,
}

fn hex(d: impl AsRef<[u8]>) -> String {
    d.as_ref().iter().map(|b| format!("{b:02x}")).collect()
}

/// Length-prefixed fields: no two different field lists hash alike.
fn field(h: &mut Sha256, tag: &str, bytes: &[u8]) {
    h.update((tag.len() as u64).to_le_bytes());
    h.update(tag.as_bytes());
    h.update((bytes.len() as u64).to_le_bytes());
    h.update(bytes);
}

/// Every regular file below `dir` (sorted; `target` and hidden directories skipped).
fn files_below(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = e.file_name();
        let ty = e.file_type()?;
        if ty.is_dir() {
            let n = name.to_string_lossy();
            if n == "target" || n.starts_with('.') {
                continue;
            }
            files_below(&e.path(), out)?;
        } else {
            out.push(e.path());
        }
    }
    Ok(())
}

/// The first line of `$CC --version`, or a marker that it did not run.
pub fn cc_version() -> String {
    let cc = crate::controller::adapter::c_compiler();
    match std::process::Command::new(&cc).arg("--version").output() {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .lines()
            .next()
            .unwrap_or("")
            .to_string(),
        _ => format!("{} did not run", cc.to_string_lossy()),
    }
}

/// The key of one job, or `None` when the job is not cacheable (Rust entry
/// points, or an input file that cannot be read: the engine will say why).
pub fn key(job: &Planned, run: &RunKey) -> Option<String> {
    // Rust entry points depend on the crate's whole dependency graph.
    let (u, manifest) = match &job.subject {
        Subject::Rust(_) => return None,
        Subject::C { unit, .. } => (unit, None),
        Subject::Network { manifest, unit } => (unit, Some(manifest)),
    };
    let mut h = Sha256::new();
    field(&mut h, "schema", SCHEMA.as_bytes());
    field(&mut h, "portcheck", VERSION.as_bytes());
    field(&mut h, "engine", ENGINE_DIGEST.as_bytes());
    field(&mut h, "run", serde_json::to_string(run).ok()?.as_bytes());
    field(&mut h, "unit", u.name.as_bytes());
    for s in &u.sources {
        field(&mut h, "source", &std::fs::read(s).ok()?);
    }
    // Headers wherever they live (beside a source, `../`, system): `-I` below
    // covers only the include directories.
    for f in included(u)? {
        field(&mut h, "included-bytes", &std::fs::read(&f).ok()?);
    }
    for d in &u.include_dirs {
        let mut files = Vec::new();
        files_below(d, &mut files).ok()?;
        for f in files {
            let rel = f.strip_prefix(d).unwrap_or(&f);
            field(&mut h, "include", rel.to_string_lossy().as_bytes());
            field(&mut h, "include-bytes", &std::fs::read(&f).ok()?);
        }
    }
    for (n, v) in &u.defines {
        field(&mut h, "define", n.as_bytes());
        field(
            &mut h,
            "define-value",
            v.as_deref().unwrap_or("\0").as_bytes(),
        );
    }
    field(&mut h, "adapter", u.adapter.as_bytes());
    field(&mut h, "reads-previous", &[u.reads_previous as u8]);
    field(&mut h, "entry", job.entry.as_bytes());
    // The parsed VHC (Debug prints f64 in round-trip form) covers its ODD file too.
    field(&mut h, "vhc", format!("{:?}", job.vhc).as_bytes());
    field(&mut h, "safe-set", &std::fs::read(&job.set_path).ok()?);
    field(
        &mut h,
        "params",
        serde_json::to_string(&job.params).ok()?.as_bytes(),
    );
    field(
        &mut h,
        "tolerance",
        format!("{:?}", job.tolerance).as_bytes(),
    );
    field(
        &mut h,
        "timeout-s",
        format!("{:?}", job.timeout_s).as_bytes(),
    );
    if let Some(manifest) = manifest {
        network(&mut h, manifest)?;
    }
    Some(format!("sha256:{}", hex(h.finalize())))
}

/// Every file the preprocessor reads for the unit's sources and its adapter
/// (the controller's header included), transitively, each once in first-read
/// order; `None` when the compiler cannot list them (the job is not cached).
/// The build-time gate watches them too.
pub fn included(u: &crate::controller::CUnit) -> Option<Vec<PathBuf>> {
    let mut all: Vec<PathBuf> = Vec::new();
    let inputs = u.sources.iter().map(|s| Some(s.as_path())).chain([None]);
    for input in inputs {
        for f in crate::controller::adapter::dependencies(u, input)? {
            if !all.contains(&f) {
                all.push(f);
            }
        }
    }
    Some(all)
}

/// What a network job's verdict depends on beyond the C unit: the network
/// table (format, tolerance, input names and map), the bytes of the weight
/// file (steps 1 and 3) and of the reduced weight file (step 2), the entry
/// name and every file of the deployment code's directory (step 1 compiles
/// it with that directory on the include path; step 2 copies `<entry>.c/.h`).
fn network(h: &mut Sha256, manifest: &Path) -> Option<()> {
    let c = crate::network::three_step::NetworkCrate::load(manifest).ok()?;
    let m = &c.meta;
    field(h, "network-entry", c.entry.as_bytes());
    field(h, "network-format", format!("{:?}", m.format).as_bytes());
    field(
        h,
        "network-tolerance",
        format!("{:?}", m.tolerance).as_bytes(),
    );
    field(h, "network-inputs", format!("{:?}", m.inputs).as_bytes());
    field(
        h,
        "network-input-map",
        serde_json::to_string(&m.input_map).ok()?.as_bytes(),
    );
    field(
        h,
        "network-weights",
        &std::fs::read(c.root.join(&m.weights)).ok()?,
    );
    match &m.reduced {
        Some(r) => {
            // The reduced file's format follows its extension.
            field(h, "network-reduced-name", r.to_string_lossy().as_bytes());
            field(h, "network-reduced", &std::fs::read(c.root.join(r)).ok()?);
        }
        None => field(h, "network-reduced", b"\0none"),
    }
    let mut files = Vec::new();
    files_below(&c.code_dir, &mut files).ok()?;
    for f in files {
        let rel = f.strip_prefix(&c.code_dir).unwrap_or(&f);
        field(h, "network-code", rel.to_string_lossy().as_bytes());
        field(h, "network-code-bytes", &std::fs::read(&f).ok()?);
    }
    Some(())
}

/// A verdict worth keeping: proved SAFE, or UNSAFE with a replayed counterexample.
fn is_final(v: &Verdict) -> bool {
    match v {
        Verdict::Safe => true,
        Verdict::Unsafe { counterexample } => counterexample.replayed,
        Verdict::Inconclusive { .. } => false,
    }
}

impl Cache {
    /// The cache of a target directory (`<target>/portcheck/cache`).
    pub fn new(target_dir: &Path) -> Cache {
        Cache {
            dir: target_dir.join("portcheck").join("cache"),
        }
    }

    fn path(&self, key: &str) -> PathBuf {
        let h = key.trim_start_matches("sha256:");
        self.dir
            .join(&h[..2.min(h.len())])
            .join(format!("{h}.json"))
    }

    /// The stored outcome of `key`, if there is a valid one.
    pub fn get(&self, key: &str) -> Option<Outcome> {
        let text = std::fs::read_to_string(self.path(key)).ok()?;
        let e: Entry = serde_json::from_str(&text).ok()?;
        (e.schema == SCHEMA
            && e.portcheck_version == VERSION
            && e.key == key
            && digest(key, &e.outcome).is_some_and(|d| d == e.digest)
            && is_final(&e.outcome.verdict))
        .then_some(e.outcome)
    }

    /// Store a final outcome (INCONCLUSIVE is ignored). Written to a temporary
    /// file and renamed, so a concurrent reader sees the old entry or the new
    /// one. An error leaves no file behind and must not change the verdict.
    pub fn put(&self, key: &str, job_id: &str, outcome: &Outcome) -> std::io::Result<bool> {
        if !is_final(&outcome.verdict) {
            return Ok(false);
        }
        let p = self.path(key);
        let dir = p.parent().expect("entry path has a parent");
        std::fs::create_dir_all(dir)?;
        let e = Entry {
            schema: SCHEMA.into(),
            portcheck_version: VERSION.into(),
            key: key.into(),
            job: job_id.into(),
            outcome: outcome.clone(),
            digest: digest(key, outcome)
                .ok_or_else(|| std::io::Error::other("outcome does not serialise"))?,
        };
        let name = p.file_name().expect("entry file name").to_string_lossy();
        let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
        let text = serde_json::to_string_pretty(&e).map_err(std::io::Error::other)?;
        let stored = std::fs::write(&tmp, text).and_then(|()| std::fs::rename(&tmp, &p));
        if stored.is_err() {
            // A full disk or a blocked entry path leaves the temporary file:
            // remove it (best effort; the caller reports the error).
            let _ = std::fs::remove_file(&tmp);
        }
        stored.map(|()| true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use portcheck_results::verdict::{Counterexample, Violated};

    fn outcome(v: Verdict) -> Outcome {
        Outcome {
            consequence: None,
            verdict: v,
            seconds: 2.5,
            cbmc_runs: 3,
            cells: 4,
            notes: vec!["n".into()],
        }
    }

    fn cex(replayed: bool) -> Verdict {
        Verdict::Unsafe {
            counterexample: Box::new(Counterexample {
                state: vec![1.0, 2.0, 30.0],
                a_t: -1.0,
                w: 0.0,
                command: 2.0,
                violated: Violated::NonFiniteCommand,
                replayed,
            }),
        }
    }

    #[test]
    fn only_final_valid_entries_answer() {
        let d = tempfile::tempdir().unwrap();
        let c = Cache::new(d.path());
        let k = "sha256:abcdef";
        assert!(c.get(k).is_none());
        let inc = outcome(Verdict::Inconclusive {
            reason: "timeout".into(),
        });
        assert!(!c.put(k, "j", &inc).unwrap());
        assert!(!c.put(k, "j", &outcome(cex(false))).unwrap());
        assert!(c.get(k).is_none());
        assert!(c.put(k, "j", &outcome(cex(true))).unwrap());
        let got = c.get(k).unwrap();
        assert_eq!(got.verdict, cex(true));
        assert_eq!((got.cbmc_runs, got.cells), (3, 4));
        // Another key never answers with this entry, even if its file is copied there.
        let other = "sha256:ab0000";
        std::fs::copy(c.path(k), c.path(other)).unwrap();
        assert!(c.get(other).is_none());
        // Corrupted, truncated, or from another version: a miss.
        let text = std::fs::read_to_string(c.path(k)).unwrap();
        std::fs::write(c.path(k), &text[..text.len() / 2]).unwrap();
        assert!(c.get(k).is_none());
        std::fs::write(
            c.path(k),
            text.replace(VERSION, "0.0.0-other").replace(SCHEMA, SCHEMA),
        )
        .unwrap();
        assert!(c.get(k).is_none());
        // An edited verdict no longer matches the digest.
        std::fs::write(c.path(k), text.replace("\"UNSAFE\"", "\"SAFE\"")).unwrap();
        assert!(c.get(k).is_none());
        // An INCONCLUSIVE entry is not trusted even with a valid digest.
        std::fs::write(
            c.path(k),
            serde_json::to_string(&Entry {
                schema: SCHEMA.into(),
                portcheck_version: VERSION.into(),
                key: k.into(),
                job: "j".into(),
                digest: digest(k, &inc).unwrap(),
                outcome: inc,
            })
            .unwrap(),
        )
        .unwrap();
        assert!(c.get(k).is_none());
        std::fs::write(c.path(k), text).unwrap();
        assert!(c.get(k).is_some());
    }

    /// Every module is either part of the engine fingerprint or declared
    /// irrelevant to verdicts here: a new module must be classified.
    #[test]
    fn engine_fingerprint_covers_every_source_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut all = Vec::new();
        for t in ["src", "templates"] {
            files_below(&root.join(t), &mut all).unwrap();
        }
        let n: usize = env!("PORTCHECK_ENGINE_FILES").parse().unwrap();
        assert!(
            n >= all.len(),
            "{n} files fingerprinted, {} below src/ and templates/",
            all.len()
        );
        assert_eq!(ENGINE_DIGEST.len(), 64);
        assert!(ENGINE_DIGEST.bytes().all(|b| b.is_ascii_hexdigit()));
    }
}
