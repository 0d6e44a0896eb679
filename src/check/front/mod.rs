//! The C front end of the checker: CBMC reads the translation units that the
//! native compiler builds, and only constructs whose meaning CBMC models.
//!
//! # One preprocessor
//!
//! Every file CBMC reads (the controller's sources, the adapter and each
//! harness) is preprocessed by the native C compiler with the flags of the
//! native replay build ([`crate::check::replay::compiler`] plus `-ffp-contract=off`,
//! the unit's include directories and defines), keeping GCC's line markers,
//! and handed to CBMC as a `.i` file, which CBMC parses without preprocessing
//! it again. So `#ifdef __CPROVER__`, `__GNUC__`, `__x86_64__` and every
//! other predefined macro take the values of the build that runs, and CBMC
//! gets no `-I`/`-D` (and runs no preprocessor of its own). Line markers keep
//! CBMC's file:line pointing into the original sources.
//!
//! The optimisation level of the shipped build is not known to portcheck
//! (cargo's profile picks it for `build.rs`), and it changes predefined
//! macros (`__OPTIMIZE__`, `__OPTIMIZE_SIZE__`, `__NO_INLINE__`). The
//! project's code is therefore preprocessed at the replay's `-O1` (the text
//! CBMC reads) and again at `-O0` and `-Os`; when the tokens that come from
//! the project's files (not system headers) differ, the job is INCONCLUSIVE
//! naming the first difference: the checked code must not depend on the
//! optimisation level.
//!
//! # What is refused (INCONCLUSIVE, naming the construct, file:line, the fix)
//!
//! * Compiler flags outside [`flag_allowed`] (e.g. `-ffast-math`, `-Ofast`,
//!   `-ffp-contract=fast`, `-mfpmath=387`, `-Wp,...`) in the native
//!   compiler's command (`CC`, `CFLAGS`).
//! * In the project's tokens of the preprocessed text (comments and string
//!   literals never match): a `#pragma` outside [`pragma_allowed`] (`GCC
//!   optimize`, `STDC FP_CONTRACT ON`, `clang fp`, ...); an attribute outside
//!   [`ATTRIBUTES`] (`optimize`, `constructor`, `destructor`, `target`,
//!   `cleanup`, ...); `long double` or another extended floating type, or a
//!   floating literal with an `L` suffix; `asm` labels; a `__builtin_` outside
//!   [`BUILTINS`] (`__builtin_constant_p` depends on the optimiser,
//!   `__builtin_unreachable` is an assumption CBMC would believe);
//!   identifiers beginning with `__CPROVER`, `__VERIFIER_`, `nondet_` or
//!   `portcheck_` (they belong to CBMC and the harness).
//! * Defines whose name is reserved for CBMC or the harness, or a C keyword
//!   (the harness is preprocessed with the same defines): an input error
//!   already in [`crate::metadata`], checked here again per job.
//! * Functions called without a body that are not on
//!   [`crate::cbmc::calls::ALLOWED`] ([`crate::c_calls`]).
//!
//! The harness's own nondeterministic input function gets a per-run
//! suffix that the project cannot know ([`Front::files`]).
//!
//! The last two refusals come from goto-cc's link of the unit, the slow
//! half: each unit's goto-cc compile starts as soon as its -O1 text is
//! written (beside the other levels and the scans), and the link and facts
//! run beside the job's native builds and falsification ([`linked`]);
//! nothing reaches CBMC or the goto evaluator before the scans and the facts
//! have accepted the unit. The job's note ([`Front::note`]) gives each step's
//! seconds.

mod linked;
mod scan;
#[cfg(test)]
mod tests;

pub use crate::controller::tokens::{tokens, Kind, Token};
pub use linked::{Linked, Listings, Stages};
pub use scan::{pragma_allowed, scan, Finding, ATTRIBUTES, BUILTINS};

use crate::cbmc::calls::{self, Object};
pub use crate::cbmc::goto::GotoTools;
use crate::cbmc::goto::Listing;
use crate::controller::reserved::{reserved_define, HARNESS_NONDET};
use crate::controller::CUnit;
use rayon::prelude::*;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

/// Compiler flags (of `CC`/`CFLAGS` as the native replay's compiler carries
/// them) whose meaning CBMC models. An allow-list: anything else is refused.
pub fn flag_allowed(flag: &str) -> bool {
    const EXACT: &[&str] = &[
        "-O0",
        "-O1",
        "-O2",
        "-O3",
        "-Os",
        "-Og",
        "-O",
        "-g",
        "-w",
        "-pipe",
        "-m64",
        // The baseline x86-64 ISA (SSE2 doubles, no FMA instructions); cc adds it.
        "-march=x86-64",
        "-fPIC",
        "-fpic",
        "-fPIE",
        "-fpie",
        "-fno-PIE",
        "-fno-pie",
        "-ffunction-sections",
        "-fdata-sections",
        "-fstrict-aliasing",
        "-fno-strict-aliasing",
        "-fno-omit-frame-pointer",
        "-fomit-frame-pointer",
        "-fno-common",
        "-fwrapv",
        "-fno-builtin",
        "-ffp-contract=off",
        "-fno-fast-math",
        "-fexcess-precision=standard",
        "-fstack-protector",
        "-fstack-protector-strong",
        "-fstack-protector-all",
        "-fno-stack-protector",
        "-fsigned-char",
        "-pedantic",
        "-fdiagnostics-color=always",
        "-fdiagnostics-color=never",
    ];
    if EXACT.contains(&flag) {
        return true;
    }
    let prefixed = |p: &str| flag.starts_with(p) && flag.len() > p.len();
    // -W<warning> but not -Wa, / -Wl, / -Wp, (options passed to other tools).
    (prefixed("-W") && !["-Wa,", "-Wl,", "-Wp,"].iter().any(|p| flag.starts_with(p)))
        || prefixed("-I")
        || prefixed("-D")
        || prefixed("-U")
        || prefixed("-std=")
        || prefixed("-g")
        || prefixed("-mtune=")
        || prefixed("--target=")
        || prefixed("-fdebug-prefix-map=")
        || prefixed("-ffile-prefix-map=")
}

/// A controller unit preprocessed natively and found to use only what CBMC
/// models: the files CBMC reads.
#[derive(Debug, Clone)]
pub struct Front {
    /// The preprocessor command: compiler, its flags, include dirs, defines.
    pp: Vec<OsString>,
    dir: PathBuf,
    adapter: PathBuf,
    /// (original source, its preprocessed `.i`)
    sources: Vec<(PathBuf, PathBuf)>,
    /// Per-run suffix of the harness-owned symbols.
    suffix: String,
    /// Seconds spent in [`Front::prepare`] (preprocessing and scans; the
    /// link runs on after it returns).
    pub seconds: f64,
    /// `cc -E` seconds summed over the files at -O1 (the text CBMC reads),
    /// -O0 and -Os, and the seconds of the scans and comparisons.
    pub preprocessing: [f64; 3],
    pub scans: f64,
    /// Seconds the job waited for [`Front::prepare`] after its native
    /// builds were done (set by [`crate::check::prepare`]).
    pub waited_prepare: f64,
    /// The adapter and the sources linked by goto-cc (the program CBMC
    /// checks), and its facts judged ([`linked`]).
    linked: linked::Pending,
    goto: GotoTools,
}

fn define_arg(name: &str, value: &Option<String>) -> String {
    match value {
        Some(v) => format!("-D{name}={v}"),
        None => format!("-D{name}"),
    }
}

impl Front {
    /// Check the native compiler's flags and the defines, preprocess the
    /// adapter (`adapter_c`) and the sources of `unit` under `dir`, and scan
    /// them ([`scan`], the optimisation level); then start the goto-cc link
    /// and its facts ([`crate::cbmc::calls`], goto objects shared under
    /// `objects`) on a thread of their own ([`Front::linked`]). `Err` is the
    /// reason the job is INCONCLUSIVE.
    pub fn prepare(
        unit: &CUnit,
        adapter_c: &Path,
        dir: &Path,
        objects: &Path,
        goto: &GotoTools,
    ) -> Result<Front, String> {
        Front::prepare_for(unit, adapter_c, dir, objects, goto, false)
    }

    /// [`Front::prepare`]; with `listings`, the link thread also reads the
    /// goto evaluator's listings of the program beside the facts
    /// ([`Front::listings`]).
    pub fn prepare_for(
        unit: &CUnit,
        adapter_c: &Path,
        dir: &Path,
        objects: &Path,
        goto: &GotoTools,
        listings: bool,
    ) -> Result<Front, String> {
        let started = Instant::now();
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let cc = crate::check::replay::compiler().map_err(|e| e.to_string())?;
        let bad: Vec<String> = cc
            .args()
            .iter()
            .filter_map(|a| a.to_str().map(String::from).or(Some("<not UTF-8>".into())))
            .filter(|a| !flag_allowed(a))
            .collect();
        if !bad.is_empty() {
            return Err(format!(
                "the native C compiler ({}) runs with {}, whose semantics CBMC does not model (fast-math, FMA \
                 contraction, x87 or target options change the doubles the controller computes); remove them \
                 from CC/CFLAGS (portcheck allows -I, -D, -U, -std=, -O0..3/-Os/-Og, -W<warning>, -g, \
                 -f(no-)strict-aliasing, -fPIC and section/debug/stack-protector options)",
                cc.path().display(),
                bad.iter()
                    .map(|b| format!("`{b}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        for (name, _) in &unit.defines {
            if let Some(why) = reserved_define(name) {
                return Err(format!("the define `{name}`: {why}"));
            }
        }
        let mut pp: Vec<OsString> = vec![cc.path().as_os_str().to_owned()];
        pp.extend(cc.args().iter().cloned());
        pp.push("-ffp-contract=off".into());
        for d in &unit.include_dirs {
            pp.push("-I".into());
            pp.push(d.as_os_str().to_owned());
        }
        for (name, value) in &unit.defines {
            pp.push(define_arg(name, value).into());
        }
        let suffix = {
            use std::hash::{BuildHasher, Hasher};
            let s = std::collections::hash_map::RandomState::new();
            let mut h = s.build_hasher();
            h.write_u128(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos()),
            );
            h.write_u32(std::process::id());
            format!("{:016x}", h.finish())
        };
        let adapter = dir.join("adapter.i");
        let mut sources = vec![];
        let mut all = vec![(adapter_c.to_path_buf(), adapter.clone())];
        for (i, src) in unit.sources.iter().enumerate() {
            let stem = src
                .file_stem()
                .and_then(|s| s.to_str())
                .filter(|s| crate::config::vhc::is_identifier(s))
                .unwrap_or("src");
            let out = dir.join(format!("{i}-{stem}.i"));
            sources.push((src.clone(), out.clone()));
            all.push((src.clone(), out));
        }
        let adapter_name = adapter_c.to_string_lossy().into_owned();
        // Each file at the three optimisation levels, files and levels in
        // parallel; goto-cc compiles a file as soon as its -O1 text (the one
        // CBMC reads) is written, beside the other levels and the scans. Its
        // object is used only once every scan has accepted the unit.
        let per_file = all
            .par_iter()
            .map(|(src, out)| -> Result<PerFile, String> {
                let timed = |out: &Path, extra: &[&str]| {
                    let t = Instant::now();
                    preprocess(&pp, src, out, extra).map(|text| (text, t.elapsed().as_secs_f64()))
                };
                let others = |level: &str| -> Result<(Vec<Token>, f64), String> {
                    let alt = out.with_extension(&level[1..]);
                    let text = timed(&alt, &[level]);
                    let _ = std::fs::remove_file(&alt);
                    text.map(|(t, s)| (tokens(&t), s))
                };
                let (reference, (o0, os)) = rayon::join(
                    || {
                        timed(out, &[]).map(|r| {
                            let (goto, file, objects) =
                                (goto.clone(), out.clone(), objects.to_path_buf());
                            (
                                r,
                                std::thread::spawn(move || {
                                    calls::goto_object(&goto, &file, &objects)
                                }),
                            )
                        })
                    },
                    || rayon::join(|| others("-O0"), || others("-Os")),
                );
                let ((text, s1), compile) = reference?;
                let t = Instant::now();
                let toks = tokens(&text);
                let mut findings = scan(&toks, Some(adapter_name.as_str()));
                let (o0, os) = (o0?, os?);
                for (level, other) in [("-O0", &o0.0), ("-Os", &os.0)] {
                    findings.extend(first_difference(&toks, other, level));
                }
                Ok(PerFile {
                    findings,
                    seconds: [s1, o0.1, os.1],
                    scan: t.elapsed().as_secs_f64(),
                    compile,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        let mut preprocessing = [0.0; 3];
        let mut scans = 0.0;
        let mut findings = Vec::new();
        let mut compiles = Vec::new();
        for (f, (_, out)) in per_file.into_iter().zip(&all) {
            for (sum, s) in preprocessing.iter_mut().zip(f.seconds) {
                *sum += s;
            }
            scans += f.scan;
            findings.extend(f.findings);
            let name = out
                .file_stem()
                .map_or(String::new(), |s| s.to_string_lossy().into_owned());
            compiles.push((name, f.compile));
        }
        findings.dedup();
        if !findings.is_empty() {
            // The compiles of the refused text are left to finish (no stray temporaries).
            for (_, c) in compiles {
                let _ = c.join();
            }
            return Err(refusal(&findings));
        }
        // The link, the slow half, runs beside the job's native build.
        let (tools, objects) = (goto.clone(), objects.to_path_buf());
        Ok(Front {
            pp,
            dir: dir.to_path_buf(),
            adapter,
            sources,
            suffix,
            seconds: started.elapsed().as_secs_f64(),
            preprocessing,
            scans,
            waited_prepare: 0.0,
            linked: linked::Pending::spawn(move || judge(&tools, compiles, &objects, listings)),
            goto: goto.clone(),
        })
    }

    /// The preprocessed sources (the text CBMC reads), in the unit's order.
    pub fn sources(&self) -> Vec<PathBuf> {
        self.sources.iter().map(|(_, i)| i.clone()).collect()
    }

    /// The files of one CBMC run: `harness` preprocessed natively (its
    /// harness-owned symbols renamed with the per-run suffix), the adapter
    /// and the sources except `without` (an original source path), once the
    /// linked unit's facts are accepted ([`Front::linked`]).
    pub fn files(&self, harness: &Path, without: Option<&Path>) -> Result<Vec<PathBuf>, String> {
        self.linked()?;
        let out = harness.with_extension("i");
        let text = preprocess(&self.pp, harness, &out, &[])?;
        let renamed = rename_ident(
            &text,
            HARNESS_NONDET,
            &format!("{HARNESS_NONDET}_{}", self.suffix),
        );
        std::fs::write(&out, renamed).map_err(|e| format!("{}: {e}", out.display()))?;
        let mut files = vec![out, self.adapter.clone()];
        files.extend(
            self.sources
                .iter()
                .filter(|(s, _)| Some(s.as_path()) != without)
                .map(|(_, i)| i.clone()),
        );
        Ok(files)
    }

    /// The goto binary of the adapter and the sources, as goto-cc links them.
    pub fn goto_binary(&self) -> Result<&Path, String> {
        Ok(&self.linked()?.gb)
    }

    /// The linked unit, waiting for its thread; `Err` is the reason the job
    /// is INCONCLUSIVE (a refused call or static, or a failed link).
    pub fn linked(&self) -> Result<&Linked, String> {
        self.linked.wait()
    }

    /// Seconds the first [`Front::linked`] waited, once it returned.
    pub fn waited(&self) -> Option<f64> {
        self.linked.waited()
    }

    /// The goto evaluator's listings of the linked program, once its facts
    /// are accepted: read beside the facts when [`Front::prepare_for`] asked
    /// for them, else now.
    pub fn listings(&self) -> Result<Listings, String> {
        let l = self.linked()?;
        if let Some(x) = l.listings.lock().ok().and_then(|mut x| x.take()) {
            return Ok(x);
        }
        Ok(Listings {
            functions: self.goto.listing(&l.gb, Listing::Functions)?,
            symbol_table: self.goto.listing(&l.gb, Listing::SymbolTable)?,
        })
    }

    /// What the front end cost the job (a note of its result): the seconds
    /// it waited for it, and each step's own time.
    pub fn note(&self) -> String {
        let waited = self.waited_prepare + self.waited().unwrap_or(0.0);
        let [o1, o0, os] = self.preprocessing;
        let link = match self.linked() {
            Ok(l) => format!("{:.3} s ({})", l.seconds, l.stages),
            Err(_) => "refused".into(),
        };
        format!(
            "c front: {waited:.3} s before CBMC or the evaluator (waited for it); preprocessing and scans \
             {:.3} s beside the native build (cc -E summed over the files: -O1 {o1:.3} s, -O0 {o0:.3} s, \
             -Os {os:.3} s; scans and comparisons {:.3} s); goto-cc and facts {link} beside the native \
             build and falsification",
            self.seconds, self.scans
        )
    }

    /// The directory of the preprocessed files.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// `cc -E` of `src` into `out` with the unit's flags `pp` (and `extra` last).
fn preprocess(pp: &[OsString], src: &Path, out: &Path, extra: &[&str]) -> Result<String, String> {
    let mut cmd = Command::new(&pp[0]);
    cmd.args(&pp[1..])
        .args(extra)
        .arg("-E")
        .arg("-o")
        .arg(out)
        .arg(src);
    let o = cmd
        .output()
        .map_err(|e| format!("cannot run the C preprocessor {:?}: {e}", pp[0]))?;
    if !o.status.success() {
        return Err(format!(
            "the native C preprocessor failed on {} ({}):\n{}",
            src.display(),
            crate::process::display_command(&cmd),
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    std::fs::read_to_string(out).map_err(|e| format!("{}: {e}", out.display()))
}

/// One file of [`Front::prepare`]: its findings, `cc -E` seconds at -O1,
/// -O0 and -Os, scan seconds, and its goto-cc compile under way.
struct PerFile {
    findings: Vec<Finding>,
    seconds: [f64; 3],
    scan: f64,
    compile: JoinHandle<Result<Object, String>>,
}

/// Link the compiled files ([`crate::cbmc::calls::link`], objects cached
/// under `objects`) and refuse what the facts show CBMC does not model as
/// the native build runs it: a static whose struct has a const member, a
/// call without a body that is not on [`crate::cbmc::calls::ALLOWED`]. With
/// `listings`, the goto evaluator's listings are read beside the facts and
/// handed out only with accepted facts.
fn judge(
    goto: &GotoTools,
    compiles: Vec<(String, JoinHandle<Result<Object, String>>)>,
    objects: &Path,
    listings: bool,
) -> Result<Linked, String> {
    let mut stages = Stages::default();
    let mut objs = Vec::new();
    for (name, c) in compiles {
        let o = c.join().unwrap_or_else(|_| Err("goto-cc crashed".into()))?;
        stages.compiles.push((name, o.seconds));
        objs.push(o);
    }
    let prog = calls::link(goto, &objs, objects)?;
    stages.link = prog.seconds;
    let gb = &prog.gb;
    let (facts, functions) = std::thread::scope(|s| {
        let functions = listings.then(|| {
            s.spawn(|| {
                let t = Instant::now();
                goto.listing(gb, Listing::Functions)
                    .map(|l| (l, t.elapsed().as_secs_f64()))
            })
        });
        let facts = calls::facts(goto, &prog).and_then(|(f, table, s)| {
            // Cached facts read no symbol table: the evaluator's, beside its other listing.
            let table = match table {
                None if listings => Some(goto.listing(gb, Listing::SymbolTable)?),
                t => t,
            };
            Ok((f, table, s))
        });
        let functions = functions.map(|f| {
            f.join()
                .unwrap_or_else(|_| Err("goto-instrument crashed".into()))
        });
        (facts, functions)
    });
    let (facts, table, seconds) = facts?;
    stages.facts = seconds;
    if !facts.const_member_statics.is_empty() {
        let f: Vec<Finding> = facts
            .const_member_statics
            .iter()
            .map(|s| Finding {
                what: format!("the static `{}`, a struct with a const member", s.name),
                file: s.file.clone(),
                line: s.line,
                fix: "CBMC's --nondet-static leaves an object with a const member at its initial \
                      value, so its other members would be checked on the first call only; make the \
                      whole object const or move the const members out"
                    .into(),
            })
            .collect();
        return Err(refusal(&f));
    }
    let refused: Vec<Finding> = facts
        .body_less
        .iter()
        .filter(|c| !crate::cbmc::calls::allowed(&c.name))
        .map(|c| Finding {
            what: format!("a call of `{}`, which has no body in the sources", c.name),
            file: c.file.clone(),
            line: c.line,
            fix: crate::cbmc::calls::fix(&c.name),
        })
        .collect();
    if !refused.is_empty() {
        return Err(refusal(&refused));
    }
    let listings = match functions {
        Some(f) => {
            let (functions, s) = f?;
            stages.listings = Some(s);
            let symbol_table =
                table.ok_or("the symbol table of the linked program was not read")?;
            Some(Listings {
                functions,
                symbol_table,
            })
        }
        None => None,
    };
    Ok(Linked {
        gb: prog.gb.clone(),
        seconds: 0.0,
        stages,
        listings: Arc::new(std::sync::Mutex::new(listings)),
    })
}

/// Replace the identifier `from` by `to` outside literals (a token-level edit).
fn rename_ident(text: &str, from: &str, to: &str) -> String {
    let mut out = String::with_capacity(text.len() + 64);
    let b = text.as_bytes();
    let mut i = 0;
    let mut quote: Option<u8> = None;
    while i < b.len() {
        let c = b[i];
        if let Some(q) = quote {
            out.push(c as char);
            if c == b'\\' && i + 1 < b.len() {
                out.push(b[i + 1] as char);
                i += 2;
                continue;
            }
            if c == q || c == b'\n' {
                quote = None;
            }
            i += 1;
            continue;
        }
        if c == b'"' || c == b'\'' {
            quote = Some(c);
            out.push(c as char);
            i += 1;
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            let w = &text[start..i];
            out.push_str(if w == from { to } else { w });
            continue;
        }
        // Multi-byte UTF-8 is copied byte-wise through the char boundary.
        let ch = text[i..].chars().next().unwrap_or(' ');
        out.push(ch);
        i += ch.len_utf8().max(1);
    }
    out
}

/// The first project token where two preprocessings differ.
fn first_difference(reference: &[Token], other: &[Token], level: &str) -> Option<Finding> {
    let ours = |t: &&Token| !t.system;
    let a: Vec<&Token> = reference.iter().filter(ours).collect();
    let b: Vec<&Token> = other.iter().filter(ours).collect();
    let at = a
        .iter()
        .zip(&b)
        .position(|(x, y)| x.text != y.text || x.file != y.file)
        .or((a.len() != b.len()).then_some(a.len().min(b.len())))?;
    let t = a.get(at).or(b.get(at)).or(a.last())?;
    Some(Finding {
        what: format!(
            "code that depends on the optimisation level (the preprocessed text differs at {level} from the \
             checked -O1, here at `{}`)",
            t.text
        ),
        file: t.file.clone(),
        line: t.line,
        fix: "the shipped build's -O is not known to portcheck: do not test __OPTIMIZE__, \
              __OPTIMIZE_SIZE__ or __NO_INLINE__ in the controller's code"
            .into(),
    })
}

fn refusal(findings: &[Finding]) -> String {
    let shown: Vec<String> = findings.iter().take(5).map(|f| f.to_string()).collect();
    let more = if findings.len() > 5 {
        format!(" (and {} more)", findings.len() - 5)
    } else {
        String::new()
    };
    format!(
        "the controller uses what CBMC does not model as the native build runs it, so CBMC would check \
         another program than the one that ships: {}{more}",
        shown.join("; ")
    )
}
