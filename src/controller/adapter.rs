//! The generated adapter `double portcheck_command(const double *z)` of one job
//! (see [`crate::controller`]): it fills the controller's own arguments and
//! structs from `z = [v, v_T, h, a_1..a_k]` and the job's fixed parameters
//! (exact hexadecimal literals), converts to `float` where the prototype says
//! so, calls the entry point and returns its command as a double.
//!
//! The C text comes from `templates/adapter.c.j2`; every name in it has been
//! validated as a C identifier by [`crate::controller::metadata`] or comes from libclang.

use crate::controller::metadata::{Controller, Role};
use crate::controller::prototype::{ArgPlan, Binding, CommandPlan, Scalar, Slot};
use crate::controller::{CUnit, Params};
use std::path::{Path, PathBuf};
use std::process::Command;

const TEMPLATE: &str = include_str!("../../templates/adapter.c.j2");

#[derive(Debug, thiserror::Error)]
pub enum AdapterError {
    #[error("{0}")]
    Job(String),
    #[error("{0}")]
    Compile(String),
}

/// Exact C99 hexadecimal literal of a finite double (`0x1.8p+1` for 3).
pub fn hex_float(x: f64) -> String {
    assert!(x.is_finite(), "parameters are validated finite");
    let bits = x.to_bits();
    let sign = if bits >> 63 == 1 { "-" } else { "" };
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let man = bits & ((1u64 << 52) - 1);
    match (exp, man) {
        (0, 0) => format!("{sign}0x0p+0"),
        (0, m) => format!("{sign}0x0.{m:013x}p-1022"),
        (e, m) => format!("{sign}0x1.{m:013x}p{:+}", e - 1023),
    }
}

struct Local {
    ty: String,
    name: String,
}

struct Assign {
    lhs: String,
    rhs: String,
}

fn local(arg: usize) -> String {
    format!("portcheck_a{arg}")
}

/// The C expression of a role's value for this job, converted to the slot's type.
fn value(
    c: &Controller,
    slot: &Slot,
    params: &Params,
    k: usize,
    vhc: &str,
) -> Result<String, AdapterError> {
    let lit = |x: f64| -> Result<String, AdapterError> {
        Ok(match slot.kind {
            Scalar::Double => hex_float(x),
            Scalar::Float => format!("(float){}", hex_float(x)),
            Scalar::Int => {
                if x.fract() != 0.0 || x.abs() > 9.0e15 {
                    return Err(AdapterError::Job(format!(
                        "{}: parameter value {x} goes to an integer argument/field but is not an integer; give whole numbers",
                        c.manifest.display()
                    )));
                }
                format!("{}", x as i64)
            }
        })
    };
    match &slot.role {
        Role::State(i) => {
            if *i >= 3 + k {
                return Err(AdapterError::Job(format!(
                    "{}: the controller reads its previous command a_{} (role `a_{}`), but VHC {vhc} has a delay of {k} \
                     cycle(s), so its state holds only {}; remove the role or check it against a VHC with a longer delay",
                    c.manifest.display(),
                    i - 2,
                    i - 2,
                    if k == 0 { "no previous commands".to_string() } else { format!("a_1..a_{k}") }
                )));
            }
            Ok(match slot.kind {
                Scalar::Float => format!("(float)z[{i}]"),
                _ => format!("z[{i}]"),
            })
        }
        Role::VD => lit(params.v_d),
        Role::THd => lit(params.t_hd),
        Role::Extra(name) => lit(*params.extra.get(name).ok_or_else(|| {
            AdapterError::Job(format!("parameter `{name}` has no value in this job"))
        })?),
        Role::Class => {
            let v = c.class_values.get(&params.class).copied().ok_or_else(|| {
                AdapterError::Job(format!(
                    "{}: class-values has no value for class {}",
                    c.manifest.display(),
                    params.class
                ))
            })?;
            Ok(v.to_string())
        }
        Role::Command => unreachable!("the command is no input"),
    }
}

/// Generate the adapter of one job: `k` is the delay of the job's VHC.
pub fn generate(
    c: &Controller,
    b: &Binding,
    params: &Params,
    k: usize,
    vhc: &str,
) -> Result<CUnit, AdapterError> {
    let mut locals = Vec::new();
    let mut assigns = Vec::new();
    let mut args = Vec::new();
    for (i, plan) in b.args.iter().enumerate() {
        match plan {
            ArgPlan::Scalar(slot) => args.push(value(c, slot, params, k, vhc)?),
            ArgPlan::PointerTo { spelling, slots } | ArgPlan::StructValue { spelling, slots } => {
                locals.push(Local {
                    ty: spelling.clone(),
                    name: local(i),
                });
                for s in slots {
                    let lhs = match &s.field {
                        Some(f) => format!("{}.{f}", local(i)),
                        None => local(i),
                    };
                    assigns.push(Assign {
                        lhs,
                        rhs: value(c, s, params, k, vhc)?,
                    });
                }
                args.push(if matches!(plan, ArgPlan::PointerTo { .. }) {
                    format!("&{}", local(i))
                } else {
                    local(i)
                });
            }
        }
    }
    let (returns, result) = match &b.command {
        CommandPlan::Return(_) => (true, String::new()),
        CommandPlan::Out {
            arg,
            field: Some(f),
            ..
        } => (false, format!("{}.{f}", local(*arg))),
        CommandPlan::Out {
            arg, field: None, ..
        } => (false, local(*arg)),
    };
    // `(void)z;` only silences an unused parameter: left out where an
    // argument reads z (the goto evaluator models no bare expression statements).
    let reads_z =
        args.iter().any(|a| a.contains("z[")) || assigns.iter().any(|a| a.rhs.contains("z["));
    let mut env = minijinja::Environment::new();
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env.add_template("adapter.c", TEMPLATE)
        .expect("the adapter template parses");
    let text = env
        .get_template("adapter.c")
        .and_then(|t| {
            t.render(minijinja::context! {
                controller => c.name.clone(),
                job => format!("{vhc}, {}, {}", params.class, params.label()),
                signature => b.signature.clone(),
                zeroed => b.zeroed.clone(),
                header => b.header.display().to_string(),
                locals => locals.iter().map(|l| minijinja::context! { ty => l.ty.clone(), name => l.name.clone() }).collect::<Vec<_>>(),
                assigns => assigns.iter().map(|a| minijinja::context! { lhs => a.lhs.clone(), rhs => a.rhs.clone() }).collect::<Vec<_>>(),
                entry => b.entry.clone(),
                args => args,
                returns => returns,
                result => result,
                reads_z => reads_z,
            })
        })
        .expect("the adapter template renders");
    Ok(CUnit {
        name: c.name.clone(),
        sources: c.sources.clone(),
        include_dirs: c.include_dirs.clone(),
        defines: c.defines.clone(),
        adapter: text + "\n",
        reads_previous: c.reads_previous() > 0,
    })
}

/// The C compiler portcheck uses: `$CC` or `cc`.
pub fn c_compiler() -> std::ffi::OsString {
    std::env::var_os("CC")
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "cc".into())
}

/// Compile the adapter and every source with the header forced in, so that a
/// prototype the sources contradict (e.g. `float` in the header, `double` in
/// the definition) is an error before any check runs.
pub fn preflight(unit: &CUnit, header: &Path, work: &Path) -> Result<(), AdapterError> {
    std::fs::create_dir_all(work)
        .map_err(|e| AdapterError::Compile(format!("{}: cannot create: {e}", work.display())))?;
    let adapter = work.join(format!("{}_adapter.c", unit.name));
    std::fs::write(&adapter, &unit.adapter)
        .map_err(|e| AdapterError::Compile(format!("{}: cannot write: {e}", adapter.display())))?;
    let cc = c_compiler();
    let mut inputs = vec![(adapter.clone(), false)];
    inputs.extend(unit.sources.iter().map(|s| (s.clone(), true)));
    // (success, every `error:` line)
    let compile = |src: &Path, force: bool| -> Result<(bool, Vec<String>), AdapterError> {
        let mut cmd = Command::new(&cc);
        cmd.args([
            "-fsyntax-only",
            "-std=gnu11",
            "-Werror=implicit-function-declaration",
            "-Werror=incompatible-pointer-types",
        ]);
        cmd.args(unit.cc_flags());
        if force {
            cmd.arg("-include").arg(header);
        }
        cmd.arg(src);
        let out = cmd.output().map_err(|e| {
            AdapterError::Compile(format!(
                "cannot run the C compiler {:?}: {e}; install one (`apt-get install gcc`) or set CC",
                cc
            ))
        })?;
        let msg = String::from_utf8_lossy(&out.stderr);
        let errors = msg
            .lines()
            .filter(|l| l.contains("error:"))
            .map(str::to_string)
            .collect();
        Ok((out.status.success(), errors))
    };
    for (src, force) in inputs {
        // A source that includes the header itself is checked against it by the
        // compiler; forcing it in again would break headers without guards.
        let force = force && !includes(unit, &src, header);
        let (ok, errors) = compile(&src, force)?;
        if ok {
            continue;
        }
        return Err(AdapterError::Compile(format!(
            "{} does not compile against header {} ({}); make the header's prototype of the entry point and its \
             definition agree (types, float vs double), or fix include-dirs/defines",
            src.display(),
            header.display(),
            errors.iter().take(3).cloned().collect::<Vec<_>>().join(" | "),
        )));
    }
    link_check(unit, header, &adapter, work)
}

/// Link the adapter and the sources with the C library and libm: a function
/// that is declared and called (the entry point above all) but defined
/// nowhere is an input error naming its declaration, found here before any
/// checker runs.
fn link_check(
    unit: &CUnit,
    header: &Path,
    adapter: &Path,
    work: &Path,
) -> Result<(), AdapterError> {
    let main = work.join("portcheck_link_main.c");
    std::fs::write(&main, "int main(void) { return 0; }\n")
        .map_err(|e| AdapterError::Compile(format!("{}: cannot write: {e}", main.display())))?;
    let mut cmd = Command::new(c_compiler());
    cmd.arg("-std=gnu11")
        .args(unit.cc_flags())
        .arg("-o")
        .arg(work.join("portcheck_link_check"))
        .arg(&main)
        .arg(adapter)
        .args(&unit.sources)
        .arg("-lm");
    let out = cmd.output().map_err(|e| {
        AdapterError::Compile(format!(
            "cannot run the C compiler {:?}: {e}; install one (`apt-get install gcc`) or set CC",
            c_compiler()
        ))
    })?;
    if out.status.success() {
        return Ok(());
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let mut missing: Vec<&str> = stderr
        .lines()
        .filter_map(|l| {
            l.split_once("undefined reference to `")?
                .1
                .split_once('\'')
                .map(|(n, _)| n)
        })
        .collect();
    missing.sort_unstable();
    missing.dedup();
    let sources = unit
        .sources
        .iter()
        .map(|s| s.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    if missing.is_empty() {
        let first = stderr
            .lines()
            .find(|l| l.contains("error"))
            .unwrap_or("")
            .trim();
        return Err(AdapterError::Compile(format!(
            "the sources [{sources}] do not link with the C library and libm ({first}); fix the sources or \
             include-dirs/defines in [package.metadata.portcheck]"
        )));
    }
    let files: Vec<&Path> = std::iter::once(header)
        .chain(unit.sources.iter().map(PathBuf::as_path))
        .collect();
    let named = missing
        .iter()
        .map(|name| match declaration(&files, name) {
            Some(at) => format!("`{name}` (declared at {at})"),
            None => format!("`{name}`"),
        })
        .collect::<Vec<_>>()
        .join(", ");
    Err(AdapterError::Compile(format!(
        "{named} is called but defined in none of the sources [{sources}]; add its definition to a file listed \
         in `sources` of [package.metadata.portcheck] (or fix `entry`)"
    )))
}

/// `file:line` of the first line of `files` that names `name(`: where a
/// function that is called but never defined is declared.
fn declaration(files: &[&Path], name: &str) -> Option<String> {
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    files.iter().find_map(|f| {
        let text = std::fs::read_to_string(f).ok()?;
        text.lines().enumerate().find_map(|(i, line)| {
            let names_it = line.match_indices(name).any(|(at, _)| {
                let before = line[..at].chars().next_back();
                let after = line[at + name.len()..].trim_start();
                !before.is_some_and(is_ident) && after.starts_with('(')
            });
            names_it.then(|| format!("{}:{}", f.display(), i + 1))
        })
    })
}

/// Whether `src` includes `header` (from the preprocessor's dependency list).
fn includes(unit: &CUnit, src: &Path, header: &Path) -> bool {
    let want = header
        .canonicalize()
        .unwrap_or_else(|_| header.to_path_buf());
    dependencies(unit, Some(src)).is_some_and(|deps| {
        deps.iter()
            .any(|t| t.canonicalize().is_ok_and(|p| p == want))
    })
}

/// Every file the C preprocessor reads for `src` (the unit's adapter text
/// when `None`) with the unit's include directories and defines, from
/// `$CC -M`: the file and every header it includes, transitively, system
/// headers too. `None` when the compiler cannot list them.
pub fn dependencies(unit: &CUnit, src: Option<&Path>) -> Option<Vec<PathBuf>> {
    let mut cmd = Command::new(c_compiler());
    cmd.args(["-M", "-MT", "portcheck-deps"])
        .args(unit.cc_flags());
    let out = match src {
        Some(src) => cmd.arg(src).output().ok()?,
        None => {
            use std::io::Write;
            let mut child = cmd
                .args(["-x", "c", "-"])
                .stdin(std::process::Stdio::piped())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::null())
                .spawn()
                .ok()?;
            // Dropping stdin ends the input; the listing is printed at the end.
            let written = child
                .stdin
                .take()
                .map(|mut i| i.write_all(unit.adapter.as_bytes()));
            let out = child.wait_with_output().ok()?;
            written?.ok()?;
            out
        }
    };
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    Some(make_prerequisites(text.split_once(':')?.1))
}

/// The prerequisites of a make rule as `cc -M` writes them (`\ ` and `\#`
/// escape a space and `#`, `$$` is `$`, backslash-newline continues the line).
fn make_prerequisites(rule: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = rule.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' if matches!(chars.peek(), Some(' ' | '#')) => cur.extend(chars.next()),
            '\\' if matches!(chars.peek(), Some('\n' | '\r')) => {}
            '$' if chars.peek() == Some(&'$') => cur.extend(chars.next()),
            c if c.is_whitespace() => {
                if !cur.is_empty() {
                    out.push(PathBuf::from(std::mem::take(&mut cur)));
                }
            }
            c => cur.push(c),
        }
    }
    if !cur.is_empty() {
        out.push(PathBuf::from(cur));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_literals_are_exact() {
        assert_eq!(hex_float(3.0), "0x1.8000000000000p+1");
        assert_eq!(hex_float(-0.5), "-0x1.0000000000000p-1");
        assert_eq!(hex_float(0.0), "0x0p+0");
        assert_eq!(hex_float(-0.0), "-0x0p+0");
        assert_eq!(
            hex_float(f64::MIN_POSITIVE / 2.0),
            "0x0.8000000000000p-1022"
        );
        assert_eq!(hex_float(0.1), "0x1.999999999999ap-4");
    }

    #[test]
    fn make_prerequisites_unescape_what_cc_escapes() {
        assert_eq!(
            make_prerequisites(" a.c /usr/include/x.h \\\n  c\\ d/e.h f$$g.h \\#h.h\n"),
            ["a.c", "/usr/include/x.h", "c d/e.h", "f$g.h", "#h.h"]
                .map(PathBuf::from)
                .to_vec()
        );
    }
}
