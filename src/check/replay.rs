//! Native replay: compile the controller unit with a small main and run it
//! on a batch of states, reading the commands back bit-exactly.
//!
//! Two builds: a plain one (fast; falsification) and a checked one with
//! AddressSanitizer/UndefinedBehaviorSanitizer and floating-point traps, to
//! reproduce the run-time errors CBMC reports (bounds, pointer, overflow,
//! division by zero, NaN). The decision whether a state and command violate
//! the safe set is [`judge`], built on [`Target::landing`].
//!
//! The batch runs all states in one process: a controller that keeps static
//! state between calls is outside the contract (a command is a function of
//! `z`), and is not detected here; CBMC runs with `--nondet-static`, so such
//! a controller is not proved ([`crate::check`] reports INCONCLUSIVE when
//! CBMC's command at a state differs from the native one).

use crate::config::model::Model;
use crate::controller::CUnit;
use crate::geometry::target::{Landing, Target};
use crate::process::{run_limited, Exit, Limits};
use portcheck_results::verdict::Violated;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("no C compiler found for the native replay ({0}); install gcc or clang, or set CC")]
    NoCompiler(String),
    #[error("the controller does not compile natively ({command}):\n{stderr}")]
    Compile { command: String, stderr: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A compiled replay program.
#[derive(Debug, Clone)]
pub struct Replay {
    pub exe: PathBuf,
    pub n: usize,
    /// Built with sanitizers and run with floating-point traps.
    pub checked: bool,
    dir: PathBuf,
}

/// How a batch ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// Every state was evaluated.
    Done,
    /// The program died at state `at` (a signal, a sanitizer report, ...).
    Crashed { at: usize, message: String },
    /// State `at` did not return within the time limit (a loop that does not end).
    Hung { at: usize },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Commands of the states before the stop, in order.
    pub commands: Vec<f64>,
    pub stop: Stop,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReplayError + '_ {
    move |source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The system C compiler as the `cc` crate finds it (honours `CC`).
pub fn compiler() -> Result<cc::Tool, ReplayError> {
    let target = format!("{}-unknown-linux-gnu", std::env::consts::ARCH);
    cc::Build::new()
        .target(&target)
        .host(&target)
        .opt_level(1)
        .debug(false)
        .cargo_metadata(false)
        .cargo_warnings(false)
        .emit_rerun_if_env_changed(false)
        .try_get_compiler()
        .map_err(|e| ReplayError::NoCompiler(e.to_string()))
}

impl Replay {
    /// Write the adapter and the replay main under `dir` and compile them
    /// with the unit's sources.
    pub fn build(unit: &CUnit, n: usize, dir: &Path, checked: bool) -> Result<Replay, ReplayError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let adapter = dir.join("adapter.c");
        std::fs::write(&adapter, &unit.adapter).map_err(io(&adapter))?;
        let main = dir.join("replay_main.c");
        std::fs::write(&main, crate::check::harness::replay_main(&unit.name, n))
            .map_err(io(&main))?;
        let exe = dir.join(if checked { "replay_checked" } else { "replay" });
        let mut cmd = compiler()?.to_command();
        // No FMA contraction: the native doubles must be CBMC's IEEE doubles
        // (the same flags as the crate's own build, portcheck-build).
        cmd.args(portcheck_build::c_library::FP_FLAGS);
        if checked {
            cmd.args([
                "-g",
                "-fsanitize=address,undefined,float-cast-overflow,float-divide-by-zero",
                "-fno-sanitize-recover=all",
            ]);
        }
        cmd.args(unit.cc_flags());
        cmd.arg("-o")
            .arg(&exe)
            .arg(&main)
            .arg(&adapter)
            .args(&unit.sources)
            .arg("-lm");
        let out = cmd
            .output()
            .map_err(|e| ReplayError::NoCompiler(e.to_string()))?;
        if !out.status.success() {
            return Err(ReplayError::Compile {
                command: crate::process::display_command(&cmd),
                stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            });
        }
        Ok(Replay {
            exe,
            n,
            checked,
            dir: dir.to_path_buf(),
        })
    }

    /// Evaluate the controller on `states`; `timeout` bounds the whole batch.
    pub fn run(&self, states: &[Vec<f64>], timeout: Duration) -> Result<Batch, ReplayError> {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static SEQ: AtomicUsize = AtomicUsize::new(0);
        let seq = SEQ.fetch_add(1, Ordering::Relaxed);
        let input = self
            .dir
            .join(format!("states-{}-{seq}.txt", std::process::id()));
        let output = self
            .dir
            .join(format!("commands-{}-{seq}.txt", std::process::id()));
        let mut text = String::with_capacity(states.len() * self.n * 17);
        for z in states {
            assert_eq!(z.len(), self.n, "state dimension");
            for x in z {
                text.push_str(&format!("{:016x} ", x.to_bits()));
            }
            text.push('\n');
        }
        std::fs::write(&input, text).map_err(io(&input))?;
        let mut cmd = Command::new(&self.exe);
        cmd.arg(&input).arg(&output);
        if self.checked {
            cmd.arg("--trap");
            cmd.env("ASAN_OPTIONS", "detect_leaks=0:abort_on_error=0");
        }
        let finished = run_limited(cmd, Limits::timeout(timeout)).map_err(io(&self.exe))?;
        let (kind, stderr) = (finished.exit, finished.stderr);
        let got = std::fs::read_to_string(&output).unwrap_or_default();
        let _ = std::fs::remove_file(&input);
        let _ = std::fs::remove_file(&output);
        let commands: Vec<f64> = got
            .lines()
            .filter_map(|l| u64::from_str_radix(l.trim(), 16).ok())
            .map(f64::from_bits)
            .collect();
        let at = commands.len();
        let stop = match kind {
            Exit::Code(0) if at == states.len() => Stop::Done,
            Exit::Timeout => Stop::Hung { at },
            other => {
                let err = String::from_utf8_lossy(&stderr);
                let line = err
                    .lines()
                    .find(|l| l.contains("runtime error") || l.contains("ERROR: AddressSanitizer"))
                    .or_else(|| err.lines().find(|l| !l.trim().is_empty()))
                    .unwrap_or("")
                    .trim()
                    .to_string();
                let how = match other {
                    Exit::Signal(s) if s == libc::SIGFPE => {
                        "floating-point exception (SIGFPE)".to_string()
                    }
                    Exit::Signal(s) if s == libc::SIGSEGV => {
                        "segmentation fault (SIGSEGV)".to_string()
                    }
                    Exit::Signal(s) => format!("killed by signal {s}"),
                    Exit::Code(c) => format!("exit status {c}"),
                    Exit::Timeout | Exit::Cancelled => "stopped".to_string(),
                };
                Stop::Crashed {
                    at,
                    message: if line.is_empty() {
                        how
                    } else {
                        format!("{how}: {line}")
                    },
                }
            }
        };
        Ok(Batch { commands, stop })
    }
}

/// What in the sources makes CBMC's program differ from the native one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Hazards {
    /// Functions a source defines weak (`__attribute__((weak))`, `#pragma
    /// weak`) and that are defined again among the sources: the linker takes
    /// the strong definition, CBMC 6.6 the weak body whatever the file order
    /// (measured).
    pub weak: Vec<String>,
    /// Sources with inline assembly: CBMC 6.6 skips a GNU `asm` statement
    /// with output operands silently (the outputs keep their old values).
    pub inline_asm: Vec<PathBuf>,
}

/// The [`Hazards`] of `unit`'s sources: each is compiled to assembly (GCC and
/// Clang mark inline assembly with `APP` comments) and to an object read with
/// `nm`, under `dir`.
pub fn hazards(unit: &CUnit, dir: &Path) -> Result<Hazards, ReplayError> {
    use std::collections::BTreeMap;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let cc = compiler()?;
    let compile = |src: &Path, out: &Path, mode: &str| -> Result<(), ReplayError> {
        let mut cmd = cc.to_command();
        cmd.args(unit.cc_flags());
        cmd.arg(mode).arg("-o").arg(out).arg(src);
        let o = cmd
            .output()
            .map_err(|e| ReplayError::NoCompiler(e.to_string()))?;
        if !o.status.success() {
            return Err(ReplayError::Compile {
                command: crate::process::display_command(&cmd),
                stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
            });
        }
        Ok(())
    };
    let mut found = Hazards::default();
    // symbol -> (definitions, any of them weak)
    let mut defs: BTreeMap<String, (usize, bool)> = BTreeMap::new();
    for (i, src) in unit.sources.iter().enumerate() {
        let asm = dir.join(format!("src-{i}.s"));
        compile(src, &asm, "-S")?;
        let text = std::fs::read_to_string(&asm).map_err(io(&asm))?;
        if text.lines().any(|l| {
            l.trim_start_matches(|c: char| c.is_whitespace() || "#@/;".contains(c))
                .trim_end()
                == "APP"
        }) {
            found.inline_asm.push(src.clone());
        }
        let _ = std::fs::remove_file(&asm);
        let obj = dir.join(format!("src-{i}.o"));
        compile(src, &obj, "-c")?;
        let nm = Command::new("nm").arg(&obj).output().map_err(|e| {
            ReplayError::NoCompiler(format!(
                "`nm` (binutils) is needed to find weak symbols: {e}; install binutils"
            ))
        })?;
        if !nm.status.success() {
            return Err(ReplayError::Compile {
                command: format!("nm {}", obj.display()),
                stderr: String::from_utf8_lossy(&nm.stderr).into_owned(),
            });
        }
        for line in String::from_utf8_lossy(&nm.stdout).lines() {
            let f: Vec<&str> = line.split_whitespace().collect();
            let (ty, name) = match f.as_slice() {
                [_, ty, name] => (*ty, *name),
                _ => continue, // undefined symbols have no address
            };
            let weak = matches!(ty, "W" | "V");
            if weak || matches!(ty, "T" | "D" | "B" | "R" | "C" | "G" | "S") {
                let e = defs.entry(name.to_string()).or_default();
                e.0 += 1;
                e.1 |= weak;
            }
        }
        let _ = std::fs::remove_file(&obj);
    }
    found.weak = defs
        .into_iter()
        .filter(|(_, (n, weak))| *weak && *n > 1)
        .map(|(s, _)| s)
        .collect();
    Ok(found)
}

/// What a command at a state means for the safe set.
#[derive(Debug, Clone, PartialEq)]
pub enum Judgement {
    /// The saturated command keeps `z+` in `S` for every `(a_T, w)`.
    Admissible,
    /// Violated, but by no more than the tolerance (numerically undecided).
    WithinTolerance { row: usize, excess: f64 },
    /// A union: every piece is missed for some `(a_T, w)` (the least worst
    /// case `excess`), yet no single `(a_T, w)` found misses all of them.
    AcrossPieces { excess: f64 },
    /// A real violation, with the worst-case lead acceleration and disturbance.
    Violated {
        violated: Violated,
        a_t: f64,
        w: f64,
    },
}

/// Judge the controller's `command` at `z` (before saturation).
pub fn judge(model: &Model, target: &Target, z: &[f64], command: f64, tol: f64) -> Judgement {
    if !command.is_finite() {
        return Judgement::Violated {
            violated: Violated::NonFiniteCommand,
            a_t: 0.0,
            w: 0.0,
        };
    }
    match target.landing(model, z, model.sat(command), tol) {
        Landing::Outside { violation, piece } => {
            let violated = violation.violated();
            Judgement::Violated {
                violated: match piece {
                    Some(p) => violated.in_piece(p),
                    None => violated,
                },
                a_t: violation.a_t,
                w: violation.w,
            }
        }
        Landing::WithinTolerance { row, excess } => Judgement::WithinTolerance { row, excess },
        Landing::AcrossPieces { excess } => Judgement::AcrossPieces { excess },
        Landing::Inside => Judgement::Admissible,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(dir: &Path, body: &str) -> CUnit {
        let src = dir.join("ctl.c");
        std::fs::write(&src, body).unwrap();
        CUnit {
            name: "t".into(),
            sources: vec![src],
            include_dirs: vec![],
            defines: vec![("GAIN".into(), Some("0.5".into()))],
            adapter: "double ctl(double v, double h);\ndouble portcheck_command(const double *z) { return ctl(z[0], z[2]); }\n".into(),
            reads_previous: false,
        }
    }

    #[test]
    fn batch_is_bit_exact_and_crashes_are_located() {
        let dir = tempfile::tempdir().unwrap();
        let u = unit(
            dir.path(),
            "static int t[2];\ndouble ctl(double v, double h) { if (h < 0) return t[(int)(-h) + 5]; return GAIN * v / 3.0 + h; }\n",
        );
        let r = Replay::build(&u, 3, &dir.path().join("plain"), false).unwrap();
        let states = vec![vec![0.1, 0.0, 0.2], vec![1.0 / 3.0, 9.0, 7.0]];
        let b = r.run(&states, Duration::from_secs(10)).unwrap();
        assert_eq!(b.stop, Stop::Done);
        assert_eq!(
            b.commands,
            vec![0.5 * 0.1 / 3.0 + 0.2, 0.5 * (1.0 / 3.0) / 3.0 + 7.0]
        );
        let c = Replay::build(&u, 3, &dir.path().join("checked"), true).unwrap();
        let bad = vec![
            vec![1.0, 0.0, 1.0],
            vec![1.0, 0.0, -3.0],
            vec![1.0, 0.0, 1.0],
        ];
        let b = c.run(&bad, Duration::from_secs(30)).unwrap();
        assert!(matches!(&b.stop, Stop::Crashed { at: 1, .. }), "{b:?}");
        assert_eq!(b.commands.len(), 1);
    }

    #[test]
    fn hangs_and_compile_errors() {
        let dir = tempfile::tempdir().unwrap();
        let u = unit(
            dir.path(),
            "double ctl(double v, double h) { while (h > 0) { v += 1.0; } return v; }\n",
        );
        let r = Replay::build(&u, 3, dir.path(), false).unwrap();
        let b = r
            .run(
                &[vec![1.0, 1.0, -1.0], vec![1.0, 1.0, 1.0]],
                Duration::from_millis(500),
            )
            .unwrap();
        assert_eq!(b.stop, Stop::Hung { at: 1 });
        let bad = unit(
            dir.path(),
            "double ctl(double v, double h) { return v +; }\n",
        );
        let e = Replay::build(&bad, 3, &dir.path().join("bad"), false).unwrap_err();
        assert!(e.to_string().contains("does not compile"), "{e}");
    }
}
