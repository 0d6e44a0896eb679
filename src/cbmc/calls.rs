//! The functions a controller calls without a body, from CBMC's own view of
//! the program, against an allow-list of functions whose CBMC 6.6 model is
//! the C library's function.
//!
//! The preprocessed translation units ([`crate::check::front`]) are compiled
//! ([`goto_object`]) and linked ([`link`]) by `goto-cc` (CBMC's compiler,
//! without CBMC's library) and the goto program is read back with
//! `goto-instrument --list-undefined-functions` (and `--show-goto-functions
//! --json-ui` to locate a refused call) ([`facts`]).
//! Every function symbol referenced from a function with a body (a call or
//! its address) whose definition is not in the sources is listed with the
//! file:line of the instruction that refers to it. Every function of the
//! program counts, not only those reachable from the entry point (an
//! over-approximation: a helper that is never called but uses `printf` is
//! refused too).
//!
//! The allow-list ([`ALLOWED`]) was read off CBMC 6.6's library
//! (`cbmc --show-goto-functions` on a file that calls each candidate):
//! * exact IEEE models: `fabs`, `sqrt` (correctly rounded), `fmin`/`fmax`,
//!   `floor`, `ceil`, `round`, `trunc`, `nearbyint`, `rint`, `lround`,
//!   `llround`, `lrint`, `fmod` (`floatbv_mod`), `copysign`, `fdim`, `modf`,
//!   their `float` versions, `abs`/`labs`, `memcpy`/`memset`/`memmove`/`memcmp`;
//! * sound enclosures: `sin`/`cos` (any value in [-1, 1], NaN for an
//!   infinite or NaN argument, exact at 0): a proof holds for glibc's value.
//!
//! Not allowed although CBMC has a body for them: `exp`, `log`, `pow`,
//! `exp2`, `log2`, `log10` (approximations, not shown to enclose glibc's
//! results), `fma` (CBMC 6.6 rounds the product first: not fused),
//! `remainder` (an approximation), `sleep`, `thrd_exit`, `getenv`, `rand`,
//! `printf`, `signal`, `setjmp`/`longjmp`, `__errno_location` (errno),
//! `fesetround`/`fesetenv` (the rounding mode is state outside the check) and
//! everything without a model (`tan`, `atan2`, `hypot`, ...): CBMC either
//! returns at once, ends the path silently or assumes nothing the library
//! guarantees, so a proof would not be about the program that runs. The
//! harness defines `abort`, `exit`, `_Exit`, `quick_exit` and `pthread_exit`
//! as failures, so they are allowed here.

use super::goto::{GotoTools, Listing};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, LazyLock, Mutex, OnceLock};
use std::time::Instant;

/// Functions the controller may call without a body in its sources.
pub const ALLOWED: &[&str] = &[
    "fabs",
    "fabsf",
    "sqrt",
    "sqrtf",
    "fmin",
    "fmax",
    "fminf",
    "fmaxf",
    "floor",
    "ceil",
    "round",
    "trunc",
    "floorf",
    "ceilf",
    "roundf",
    "truncf",
    "nearbyint",
    "nearbyintf",
    "rint",
    "lround",
    "llround",
    "lrint",
    "fmod",
    "fmodf",
    "copysign",
    "fdim",
    "modf",
    "sin",
    "cos",
    "sinf",
    "cosf",
    "abs",
    "labs",
    "memcpy",
    "memset",
    "memmove",
    "memcmp",
    "__builtin_huge_val",
    "__builtin_huge_valf",
    "__builtin_inf",
    "__builtin_inff",
    "__builtin_nan",
    "__builtin_nanf",
    "isnanf",
    "isinff", // the harness's program-end failures
    "abort",
    "exit",
    "_Exit",
    "quick_exit",
    "pthread_exit",
];

pub fn allowed(name: &str) -> bool {
    ALLOWED.contains(&name)
}

/// The fix for a refused call, in one sentence.
pub fn fix(name: &str) -> String {
    match name {
        "__errno_location" => "errno is state outside the check (and CBMC's library sets it where glibc does \
                               not): do not read or write errno"
            .into(),
        "fesetround" | "fesetenv" | "feupdateenv" | "fesetexceptflag" | "feholdexcept" | "fegetround"
        | "fegetenv" | "feclearexcept" | "fetestexcept" | "feraiseexcept" => {
            "the floating-point environment is state outside the check: do not read or change it".into()
        }
        "sleep" | "usleep" | "nanosleep" | "thrd_exit" | "thrd_sleep" | "signal" | "raise" | "setjmp"
        | "_setjmp" | "longjmp" | "getenv" | "rand" | "srand" | "time" | "clock" => format!(
            "CBMC's model of `{name}` does not behave as the C library does (it returns at once, ends the \
             path or ignores state), so CBMC would check another program: a controller computes its \
             command from its inputs only; remove the call"
        ),
        _ => format!(
            "`{name}` is not on portcheck's list of library functions whose CBMC model is the C library's \
             (`cargo portcheck docs failure-modes`); define it in the sources or remove the call"
        ),
    }
}

/// A function referenced without a body, and where.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Call {
    pub name: String,
    pub file: String,
    pub line: u32,
}

/// A goto object or program computed once per process: the jobs of one run
/// that meet the same content (the other VHC's supervisor, the shared
/// adapter, one unit's parameter combinations) wait for one goto-cc run
/// instead of racing to the same file. The value is the seconds goto-cc ran
/// for the caller that ran it (`None`: found on disk).
type Once = Mutex<HashMap<PathBuf, Arc<OnceLock<Result<Option<f64>, String>>>>>;

fn once(
    map: &'static LazyLock<Once>,
    out: &Path,
    work: impl FnOnce() -> Result<(), String>,
) -> Result<Option<f64>, String> {
    let cell = map
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .entry(out.to_path_buf())
        .or_default()
        .clone();
    let mut mine = false;
    let done = cell.get_or_init(|| {
        if out.is_file() {
            return Ok(None);
        }
        mine = true;
        let t = Instant::now();
        work().map(|()| Some(t.elapsed().as_secs_f64()))
    });
    // Another job's goto-cc run is not this job's cost.
    done.clone().map(|s| s.filter(|_| mine))
}

static COMPILES: LazyLock<Once> = LazyLock::new(Default::default);
static LINKS: LazyLock<Once> = LazyLock::new(Default::default);

/// A goto object and the seconds goto-cc took for it (`None`: cached).
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub path: PathBuf,
    pub seconds: Option<f64>,
}

/// `file` compiled by goto-cc into a goto object under `objects`, named by
/// the SHA-256 of goto-cc's path and the file's bytes: the jobs of one run
/// (and later runs) compile a translation unit once ([`once`]). The object
/// is written under a temporary name and renamed, so concurrent processes
/// never read half of one.
pub fn goto_object(goto: &GotoTools, file: &Path, objects: &Path) -> Result<Object, String> {
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(file).map_err(|e| format!("{}: {e}", file.display()))?;
    let mut h = Sha256::new();
    h.update(goto.goto_cc.as_os_str().as_encoded_bytes());
    h.update([0]);
    h.update(&bytes);
    let name: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let obj = objects.join(format!("{name}.o"));
    let seconds = once(&COMPILES, &obj, || {
        std::fs::create_dir_all(objects).map_err(|e| format!("{}: {e}", objects.display()))?;
        goto_cc(goto, &[OsStr::new("-c"), file.as_os_str()], &obj)
    })?;
    Ok(Object { path: obj, seconds })
}

/// goto-cc with `args`, its output written to a temporary and moved to `out`
/// (concurrent jobs may write the same content-named file).
fn goto_cc(goto: &GotoTools, args: &[&OsStr], out: &Path) -> Result<(), String> {
    let tmp = crate::atomic_file::temporary(out);
    let o = Command::new(&goto.goto_cc)
        .args(args)
        .arg("-o")
        .arg(&tmp)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", goto.goto_cc.display()))?;
    if !o.status.success() {
        let _ = std::fs::remove_file(&tmp);
        return Err(goto_cc_failed(&o));
    }
    crate::atomic_file::commit(&tmp, out).map_err(|e| format!("{}: {e}", out.display()))
}

fn goto_cc_failed(o: &std::process::Output) -> String {
    format!(
        "goto-cc could not compile the controller ({}): {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
            .lines()
            .chain(String::from_utf8_lossy(&o.stdout).lines())
            .filter(|l| !l.trim().is_empty())
            .take(6)
            .collect::<Vec<_>>()
            .join(" | ")
    )
}

/// What the front end reads off the linked goto program of one unit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Facts {
    /// Functions referenced without a body ([`body_less`]).
    pub body_less: Vec<Call>,
    /// Statics with a `const` member ([`const_member_statics`]).
    pub const_member_statics: Vec<Call>,
}

/// The linked goto program of a unit, and the seconds its link took
/// (`None`: cached).
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    pub gb: PathBuf,
    pub seconds: Option<f64>,
}

/// The goto objects `objs` ([`goto_object`]) linked by goto-cc into a
/// program cached under `objects`, named by the SHA-256 of both tools' paths
/// and the objects' names (which name their bytes): the other jobs of a
/// controller on the same preprocessed text, and later runs, read it back.
pub fn link(goto: &GotoTools, objs: &[Object], objects: &Path) -> Result<Program, String> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for part in [&goto.goto_cc, &goto.goto_instrument] {
        h.update(part.as_os_str().as_encoded_bytes());
        h.update([0]);
    }
    for o in objs {
        h.update(o.path.as_os_str().as_encoded_bytes());
        h.update([0]);
    }
    let key: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let gb = objects.join(format!("{key}.gb"));
    let args: Vec<&OsStr> = objs.iter().map(|o| o.path.as_os_str()).collect();
    let seconds = once(&LINKS, &gb, || goto_cc(goto, &args, &gb))?;
    Ok(Program { gb, seconds })
}

/// The [`Facts`] of a linked program, cached next to it (`<key>.facts.json`):
/// the two questions asked of the program at once. With the facts, the
/// symbol table's JSON when it was read here (the goto evaluator reads the
/// same listing), and the seconds it took (`None`: cached).
pub fn facts(
    goto: &GotoTools,
    prog: &Program,
) -> Result<(Facts, Option<Vec<u8>>, Option<f64>), String> {
    let cached = prog.gb.with_extension("facts.json");
    if let Some(f) = std::fs::read(&cached)
        .ok()
        .and_then(|b| serde_json::from_slice::<Facts>(&b).ok())
    {
        return Ok((f, None, None));
    }
    let t = Instant::now();
    let gb = &prog.gb;
    // Plain threads, not rayon: this runs on the front end's own thread
    // ([`crate::check::front`]) while rayon workers may wait for it.
    let (calls, table) = std::thread::scope(|s| {
        let table = s.spawn(|| goto.listing(gb, Listing::SymbolTable));
        let calls = body_less(goto, gb);
        let table = table
            .join()
            .unwrap_or_else(|_| Err("goto-instrument crashed".into()));
        (calls, table)
    });
    let table = table?;
    let facts = Facts {
        body_less: calls?,
        const_member_statics: const_member_statics(&table)?,
    };
    // A cache: a failed write costs the next job the facts, nothing else.
    if let Ok(json) = serde_json::to_vec(&facts) {
        let _ = crate::atomic_file::write(&cached, &json);
    }
    Ok((facts, Some(table), Some(t.elapsed().as_secs_f64())))
}

/// The body-less functions referenced by the functions of the linked goto
/// program `out`, each with its first reference.
fn body_less(goto: &GotoTools, out: &Path) -> Result<Vec<Call>, String> {
    // The cheap list first (names only); the goto program as JSON (large for
    // generated supervisors) only to locate a refused function.
    let o = Command::new(&goto.goto_instrument)
        .arg("--list-undefined-functions")
        .arg(out)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", goto.goto_instrument.display()))?;
    if !o.status.success() {
        return Err(format!(
            "goto-instrument could not list the controller's undefined functions ({})",
            o.status
        ));
    }
    let listed: Vec<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty() && !l.contains(' ') && !l.starts_with("__CPROVER"))
        .collect();
    if listed.iter().all(|n| allowed(n)) {
        return Ok(listed
            .into_iter()
            .map(|name| Call {
                name,
                file: String::new(),
                line: 0,
            })
            .collect());
    }
    let o = Command::new(&goto.goto_instrument)
        .args(["--show-goto-functions", "--json-ui"])
        .arg(out)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", goto.goto_instrument.display()))?;
    if !o.status.success() {
        return Err(format!(
            "goto-instrument could not list the controller's functions ({})",
            o.status
        ));
    }
    let mut found = parse(&o.stdout)?;
    for name in listed {
        if !found.iter().any(|c| c.name == name) {
            found.push(Call {
                name,
                file: "?".into(),
                line: 0,
            });
        }
    }
    Ok(found)
}

/// [`body_less`] on the JSON of `goto-instrument --show-goto-functions --json-ui`.
pub fn parse(json: &[u8]) -> Result<Vec<Call>, String> {
    let v: serde_json::Value = serde_json::from_slice(json)
        .map_err(|e| format!("goto-instrument's output is not JSON: {e}"))?;
    let functions: Vec<&serde_json::Value> = v
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m.get("functions").and_then(|f| f.as_array()))
        .flatten()
        .collect();
    if functions.is_empty() {
        return Err("goto-instrument listed no functions".into());
    }
    let with_body: std::collections::BTreeSet<&str> = functions
        .iter()
        .filter(|f| f["isBodyAvailable"].as_bool() == Some(true))
        .filter_map(|f| f["name"].as_str())
        .collect();
    let mut found: Vec<Call> = Vec::new();
    for f in functions
        .iter()
        .filter(|f| f["isBodyAvailable"].as_bool() == Some(true))
    {
        for ins in f["instructions"].as_array().into_iter().flatten() {
            let mut names = Vec::new();
            code_symbols(&ins["operands"], &mut names);
            for name in names {
                if with_body.contains(name.as_str())
                    || name.starts_with("__CPROVER")
                    || found.iter().any(|c| c.name == name)
                {
                    continue;
                }
                let loc = &ins["sourceLocation"];
                found.push(Call {
                    name,
                    file: loc["file"].as_str().unwrap_or("?").to_string(),
                    line: loc["line"]
                        .as_str()
                        .and_then(|l| l.parse().ok())
                        .unwrap_or(0),
                });
            }
        }
    }
    Ok(found)
}

/// Identifiers of symbols of function type in an operand tree.
fn code_symbols(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Array(a) => a.iter().for_each(|x| code_symbols(x, out)),
        serde_json::Value::Object(o) => {
            if o.get("id").and_then(|i| i.as_str()) == Some("symbol") {
                let ns = &o["namedSub"];
                if ns["type"]["id"] == "code" {
                    if let Some(id) = ns["identifier"]["id"].as_str() {
                        out.push(id.to_string());
                    }
                }
            }
            for (k, x) in o {
                if k != "type" {
                    code_symbols(x, out);
                }
            }
        }
        _ => {}
    }
}

/// Objects of static lifetime of the project (not system headers, not
/// `const` as a whole) whose type holds a `const` member: CBMC 6.6's
/// `--nondet-static` leaves such an object at its initial value (measured),
/// so its writable members would be checked on the first call only. Read
/// from the symbol table of the linked goto binary (`goto-instrument
/// --show-symbol-table --json-ui`).
fn const_member_statics(symbol_table: &[u8]) -> Result<Vec<Call>, String> {
    let v: serde_json::Value = serde_json::from_slice(symbol_table)
        .map_err(|e| format!("goto-instrument's symbol table is not JSON: {e}"))?;
    let table = v
        .as_array()
        .and_then(|m| m.iter().find_map(|x| x.get("symbolTable")))
        .and_then(|t| t.as_object())
        .ok_or("goto-instrument printed no symbol table")?;
    let flag = |s: &serde_json::Value, k: &str| s[k].as_bool().unwrap_or(false);
    let mut found = Vec::new();
    for s in table.values() {
        if !flag(s, "isStaticLifetime") || !flag(s, "isLvalue") || flag(s, "isType") {
            continue;
        }
        let name = s["prettyName"]
            .as_str()
            .or(s["name"].as_str())
            .unwrap_or("?");
        if name.starts_with("__CPROVER") {
            continue;
        }
        let ty = &s["type"];
        if is_const(ty) || !has_const_member(ty, table, 0) {
            continue;
        }
        let loc = &s["location"]["namedSub"];
        let file = loc["file"]["id"].as_str().unwrap_or("?");
        if file.starts_with("/usr/") || file.starts_with('<') {
            continue;
        }
        found.push(Call {
            name: name.to_string(),
            file: file.to_string(),
            line: loc["line"]["id"]
                .as_str()
                .and_then(|l| l.parse().ok())
                .unwrap_or(0),
        });
    }
    found.sort_by(|a, b| (&a.file, a.line).cmp(&(&b.file, b.line)));
    Ok(found)
}

fn is_const(ty: &serde_json::Value) -> bool {
    let mut t = ty;
    while t["id"] == "array" {
        t = &t["sub"][0];
    }
    t["namedSub"]["#constant"]["id"] == "1"
}

/// A struct or union type (through arrays and tags) with a `const` member.
fn has_const_member(
    ty: &serde_json::Value,
    table: &serde_json::Map<String, serde_json::Value>,
    depth: usize,
) -> bool {
    if depth > 32 {
        return true; // fail closed on a pathological nesting
    }
    let mut t = ty;
    while t["id"] == "array" {
        t = &t["sub"][0];
    }
    let resolved;
    if matches!(t["id"].as_str(), Some("struct_tag" | "union_tag")) {
        let Some(tag) = t["namedSub"]["identifier"]["id"].as_str() else {
            return true;
        };
        let Some(sym) = table.get(tag) else {
            return true;
        };
        resolved = sym["type"].clone();
        t = &resolved;
    }
    if !matches!(t["id"].as_str(), Some("struct" | "union")) {
        return false;
    }
    t["namedSub"]["components"]["sub"]
        .as_array()
        .into_iter()
        .flatten()
        .any(|c| {
            let ct = &c["namedSub"]["type"];
            is_const(ct) || has_const_member(ct, table, depth + 1)
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn front_goto_cc_runs_once_per_output_and_shares_its_failure() {
        static MAP: LazyLock<Once> = LazyLock::new(Default::default);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("x.o");
        let runs = AtomicUsize::new(0);
        let results: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|_| {
                    s.spawn(|| {
                        once(&MAP, &out, || {
                            runs.fetch_add(1, Ordering::SeqCst);
                            std::thread::sleep(std::time::Duration::from_millis(50));
                            std::fs::write(&out, b"o").map_err(|e| e.to_string())
                        })
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(runs.load(Ordering::SeqCst), 1);
        // Only the caller that ran goto-cc is charged its seconds.
        assert_eq!(
            results.iter().filter(|r| matches!(r, Ok(Some(_)))).count(),
            1
        );
        assert_eq!(results.iter().filter(|r| matches!(r, Ok(None))).count(), 3);
        // A file already on disk is not compiled again; a failure is every caller's.
        let cached = dir.path().join("y.o");
        std::fs::write(&cached, b"o").unwrap();
        assert_eq!(once(&MAP, &cached, || panic!("compiled again")), Ok(None));
        let bad = dir.path().join("z.o");
        assert!(once(&MAP, &bad, || Err("goto-cc failed".into())).is_err());
        assert_eq!(
            once(&MAP, &bad, || Ok(())),
            Err("goto-cc failed".to_string())
        );
    }
}
