//! Generated supervisors against the library's admissible interval: the
//! reference filter, the generated Rust (compiled with rustc) and the
//! generated C (compiled with cc) on many states of the committed safe sets.

use portcheck::config::model::Model;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::geometry::admissible::Admissible;
use portcheck::safeset::{self, SafeSet};
use portcheck::supervisor::{self, Lang, Supervisor, DEFAULT_MARGIN_REL};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn load(name: &str, class: ObjectClass) -> (Model, SafeSet) {
    let file = vhc::load(&root().join(format!("vhc/{name}.toml"))).unwrap();
    let v = file.class(class).unwrap();
    let set =
        SafeSet::load_for(&root().join("vhc").join(safeset::file_name(name, class)), v).unwrap();
    (Model::new(v), set)
}

/// States of `S` (falsification samples, on facets and inside), a few
/// states just outside it, and proposals across (and beyond) the command range.
fn cases(model: &Model, set: &SafeSet, count: usize) -> Vec<(Vec<f64>, f64)> {
    let states = portcheck::check::falsify::samples(model, &set.a, &set.b, count, 7);
    let mut rng = portcheck::check::falsify::Rng::new(99);
    let (a_min, a_max) = (model.vhc.a_min, model.vhc.a_max);
    let mut out = Vec::new();
    for (i, z) in states.iter().enumerate() {
        let p = match i % 5 {
            0 => a_min - 1.0,
            1 => a_max + 1.0,
            2 => f64::NAN,
            _ => a_min + (a_max - a_min) * rng.unit(),
        };
        out.push((z.clone(), p));
        if i % 10 == 0 {
            // Push the gap down: outside S.
            let mut y = z.clone();
            y[2] -= 50.0;
            out.push((y, 0.0));
        }
    }
    out
}

/// The exact interval of the library, clamped.
fn exact(adm: &Admissible, set: &SafeSet, z: &[f64], p: f64) -> Option<f64> {
    if !set.contains(z, 0.0) {
        return None;
    }
    adm.interval(z)
        .map(|(lo, hi)| if p.is_nan() || p < lo { lo } else { p.min(hi) })
}

#[test]
fn reference_filter_is_the_admissible_interval() {
    for (name, class) in [
        ("vhc1", ObjectClass::Car),
        ("vhc1", ObjectClass::Pedestrian),
    ] {
        let (model, set) = load(name, class);
        let adm = Admissible::new(&model, &set.a, &supervisor::target_rhs(&model, &set));
        let sup = Supervisor::new(&model, &set, 0.0).unwrap();
        let marg = Supervisor::new(&model, &set, DEFAULT_MARGIN_REL).unwrap();
        let (u, l, s) = sup.kept();
        let lifted = sup.lifted_rows();
        eprintln!(
            "{name} {class}: {lifted} lifted rows, kept {u} upper, {l} lower, {s} state-only"
        );
        assert!(u + l + s < lifted, "pruning removed nothing");
        let mut inside = 0;
        let mut thin = 0;
        for (z, p) in cases(&model, &set, 3000) {
            let got = sup.filter(&z, p);
            match exact(&adm, &set, &z, p) {
                Some(want) => {
                    inside += 1;
                    assert!(
                        (got - want).abs() <= 1e-9,
                        "{name} {class} z={z:?} p={p}: {got} vs {want}"
                    );
                    // With the margin: inside the exact interval, moved by at most the margin.
                    let (lo, hi) = adm.interval(&z).unwrap();
                    // Where the interval is thinner than the margins: its midpoint.
                    let g = marg.filter(&z, p);
                    assert!(g >= lo && g <= hi, "z={z:?}: {g} outside [{lo}, {hi}]");
                    assert!((g - want).abs() <= 1e-4, "z={z:?}: {g} vs {want}");
                    thin += usize::from(hi - lo < 1e-4);
                }
                None => {
                    if !set.contains(&z, 1e-6) {
                        assert_eq!(got, model.vhc.a_min, "outside S: strongest braking");
                    }
                }
            }
        }
        assert!(inside > 2000, "only {inside} states inside S");
        eprintln!(
            "{name} {class}: {inside} states of S, {thin} with an interval thinner than 1e-4"
        );
    }
}

/// Compile `main_src` (which uses the generated code) and run it on `cases`:
/// one line of `z` and `p` in hex bits, one line of the command back.
fn run_native(exe: &Path, cases: &[(Vec<f64>, f64)]) -> Vec<f64> {
    let mut text = String::new();
    for (z, p) in cases {
        for x in z.iter().chain([p]) {
            text.push_str(&format!("{:016x} ", x.to_bits()));
        }
        text.push('\n');
    }
    let input = exe.with_extension("in");
    std::fs::write(&input, text).unwrap();
    let out = Command::new(exe).arg(&input).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| f64::from_bits(u64::from_str_radix(l.trim(), 16).unwrap()))
        .collect()
}

fn write_all(dir: &Path, files: &[(String, String)]) {
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
}

#[test]
fn generated_rust_matches_admissible_interval() {
    let (model, set) = load("vhc1", ObjectClass::Car);
    let adm = Admissible::new(&model, &set.a, &supervisor::target_rhs(&model, &set));
    let cases = cases(&model, &set, 3000);
    for margin in [0.0, DEFAULT_MARGIN_REL] {
        let sup = Supervisor::new(&model, &set, margin).unwrap();
        assert_eq!(sup.render(Lang::Rust).unwrap()[0].0, "sup_vhc1_car.rs");
        let got = native_rust(&sup, &cases);
        let mut compared = 0;
        for ((z, p), g) in cases.iter().zip(&got) {
            // The generated code is the reference, bit for bit.
            assert_eq!(g.to_bits(), sup.filter(z, *p).to_bits(), "z={z:?} p={p}");
            if margin == 0.0 {
                if let Some(want) = exact(&adm, &set, z, *p) {
                    assert!((g - want).abs() <= 1e-9, "z={z:?} p={p}: {g} vs {want}");
                    compared += 1;
                }
            }
        }
        assert!(margin > 0.0 || compared > 2000, "{compared}");
    }
}

#[test]
fn generated_c_matches_reference() {
    let (model, set) = load("vhc1", ObjectClass::Car);
    let sup = Supervisor::new(&model, &set, DEFAULT_MARGIN_REL).unwrap();
    let cases = cases(&model, &set, 3000);
    for ((z, p), g) in cases.iter().zip(&native_c(&sup, &cases)) {
        assert_eq!(g.to_bits(), sup.filter(z, *p).to_bits(), "z={z:?} p={p}");
    }
}

/// The generated C filter of `sup`, compiled with cc (no FMA contraction,
/// warnings as errors), at each case.
fn native_c(sup: &Supervisor, cases: &[(Vec<f64>, f64)]) -> Vec<f64> {
    let dir = tempfile::tempdir().unwrap();
    write_all(dir.path(), &sup.render(Lang::C).unwrap());
    let p = sup.prefix();
    let up = p.to_uppercase();
    let main = dir.path().join("main.c");
    std::fs::write(
        &main,
        format!(
            "#include <stdio.h>\n#include <stdint.h>\n#include <string.h>\n#include \"{p}.h\"\n\
             static double d(uint64_t b) {{ double x; memcpy(&x, &b, 8); return x; }}\n\
             static uint64_t u(double x) {{ uint64_t b; memcpy(&b, &x, 8); return b; }}\n\
             int main(int argc, char **argv) {{\n\
               FILE *f = fopen(argv[1], \"r\"); unsigned long long b[{up}_N + 1]; int i;\n\
               (void)argc;\n\
               for (;;) {{\n\
                 double z[{up}_N];\n\
                 for (i = 0; i <= {up}_N; i++) if (fscanf(f, \"%llx\", &b[i]) != 1) return 0;\n\
                 for (i = 0; i < {up}_N; i++) z[i] = d(b[i]);\n\
                 printf(\"%016llx\\n\", (unsigned long long)u({p}_filter(z, d(b[{up}_N]))));\n\
               }}\n\
             }}\n"
        ),
    )
    .unwrap();
    let exe = dir.path().join("sup-c");
    let cc = portcheck::check::replay::compiler().unwrap();
    let mut cmd = cc.to_command();
    cmd.args([
        "-O2",
        "-ffp-contract=off",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-o",
    ])
    .arg(&exe)
    .arg(&main)
    .arg(dir.path().join(format!("{p}.c")));
    built(cmd.output().unwrap(), &exe, cases)
}

/// The generated `f64` Rust filter of `sup`, compiled with rustc, at each
/// case (its `Supervisor::step` run once as well).
fn native_rust(sup: &Supervisor, cases: &[(Vec<f64>, f64)]) -> Vec<f64> {
    let dir = tempfile::tempdir().unwrap();
    write_all(dir.path(), &sup.render(Lang::Rust).unwrap());
    let main = dir.path().join("main.rs");
    std::fs::write(
        &main,
        format!(
            "#[path = \"{}.rs\"] mod sup;\n\
             fn main() {{\n\
                 let text = std::fs::read_to_string(std::env::args().nth(1).unwrap()).unwrap();\n\
                 for line in text.lines() {{\n\
                     let v: Vec<f64> = line.split_whitespace().map(|w| f64::from_bits(u64::from_str_radix(w, 16).unwrap())).collect();\n\
                     let mut z = [0.0; sup::N];\n\
                     z.copy_from_slice(&v[..sup::N]);\n\
                     println!(\"{{:016x}}\", sup::filter(&z, v[sup::N]).to_bits());\n\
                 }}\n\
                 let mut s = sup::Supervisor::new(0.0);\n\
                 let a = s.step(20.0, 20.0, 60.0, 5.0);\n\
                 assert!(a <= sup::A_MAX && s.issued.first().map_or(true, |&x| x == a));\n\
             }}\n",
            sup.prefix()
        ),
    )
    .unwrap();
    let exe = dir.path().join("sup-rs");
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc)
        .args(["--edition", "2021", "-O", "-o"])
        .arg(&exe)
        .arg(&main)
        .output()
        .unwrap();
    built(out, &exe, cases)
}

/// The commands of `exe`, which the compiler's `out` says was built, at each case.
fn built(out: std::process::Output, exe: &Path, cases: &[(Vec<f64>, f64)]) -> Vec<f64> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = run_native(exe, cases);
    assert_eq!(got.len(), cases.len());
    got
}

/// Known answers, by construction: the filter into a union returns, at
/// every state of every piece and for any proposal, a command that keeps
/// `z+` in one piece for every admissible lead and disturbance (the union's
/// certificate gives each state a piece with a command; the filter clamps
/// into the nearest such piece's interval, moved inward by its margins),
/// and keeps a proposal inside a piece's interval. Two unions: vhc1's
/// physical pedestrian set split by lead speed
/// ([`super::union_sets::certified_split`]), and the hand-made pieces of
/// [`super::union_check::credited`], where the piece with the wider command
/// interval (`|e+| <= 4`) cannot hold a state of the other at a fast lead
/// (its lead-speed row): a filter that skipped a piece's state rows would
/// clamp into it there. The generated C and `f64` Rust compute the same
/// doubles; the generic Rust refuses a union by name.
#[test]
fn the_filter_into_a_union_keeps_the_next_state_in_it() {
    use portcheck::check::replay::{judge, Judgement};
    use portcheck::geometry::target::Target;
    use portcheck::safeset::certificate::verify_pieces;
    use portcheck::safeset::union::{Reach, SafeUnion};
    let (v, split) = super::union_sets::certified_split();
    let hand = crate::engine::vhc();
    let mut meta = crate::engine::set(&hand);
    let pieces = super::union_check::credited(&meta);
    meta.certificate = verify_pieces(&pieces, &meta, &hand).unwrap();
    for (v, union) in [(v, split), (hand, SafeUnion::new(meta, pieces))] {
        let model = Model::new(&v);
        let sup =
            Supervisor::reaching(&model, &union.set, &union.reach(), DEFAULT_MARGIN_REL).unwrap();
        assert_eq!(sup.pieces.len(), 2);
        let target = Target::union(&model, &union.pieces);
        let mut all = Vec::new();
        let mut kept = 0;
        for piece in &union.pieces {
            for (z, p) in cases(&model, &Reach::piece_as_set(&union.set, piece), 1500) {
                let a = sup.filter(&z, p);
                if union.contains(&z, 0.0) {
                    assert_eq!(
                        judge(&model, &target, &z, a, 0.0),
                        Judgement::Admissible,
                        "{}: z={z:?} p={p} a={a}",
                        v.name
                    );
                    kept += usize::from(a.to_bits() == p.to_bits());
                }
                all.push((z, p));
            }
        }
        assert!(kept > 100, "{}: only {kept} proposals kept", v.name);
        for got in [native_c(&sup, &all), native_rust(&sup, &all)] {
            for ((z, p), g) in all.iter().zip(&got) {
                assert_eq!(g.to_bits(), sup.filter(z, *p).to_bits(), "z={z:?} p={p}");
            }
        }
        // The generic one as `cargo portcheck` builds it, at `f64`: the same
        // numbers (a zero bound may take the other sign, docs/supervisor.md).
        for ((z, p), g) in all.iter().zip(generic_rust(&sup, &all)) {
            assert!(g == sup.filter(z, *p), "z={z:?} p={p}: {g}");
        }
    }
}

/// A Rust controller that returns the generic filter into a union of
/// full acceleration, checked as code (no contract) by the branch and
/// bound into the union of the hand-made pieces: SAFE, since the filter
/// is safe by construction there.
#[test]
fn a_rust_controller_behind_the_generic_filter_into_a_union_is_proved() {
    use portcheck::controller::Params;
    use portcheck::rust::bnb::{self, BnbJob, BnbOptions};
    use portcheck::safeset::certificate::verify_pieces;
    use portcheck::safeset::union::SafeUnion;
    use portcheck_results::verdict::Verdict;
    let hand = crate::engine::vhc();
    let mut meta = crate::engine::set(&hand);
    let pieces = super::union_check::credited(&meta);
    meta.certificate = verify_pieces(&pieces, &meta, &hand).unwrap();
    let union = SafeUnion::new(meta, pieces);
    let model = Model::new(&hand);
    let sup = Supervisor::reaching(&model, &union.set, &union.reach(), DEFAULT_MARGIN_REL).unwrap();
    let (_dir, driver) = generic_driver(&sup, 0, "T::from(8.0).unwrap()");
    let job = BnbJob {
        driver,
        model,
        set: union.set.clone(),
        reach: union.reach(),
        params: Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: Default::default(),
        },
    };
    let opts = BnbOptions {
        threads: 2,
        falsify_samples: 200,
        ..BnbOptions::default()
    };
    let r = bnb::check(&job, &opts, &|_| {});
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
}

/// The commands of the generic Rust filter at each case, through the
/// driver `cargo portcheck` builds for a generic entry point (the filter
/// passed the allow-list, its `f64` instantiation run). The proposal is
/// read from the state: `z[N]`, beyond the filter's own coordinates.
fn generic_rust(sup: &Supervisor, cases: &[(Vec<f64>, f64)]) -> Vec<f64> {
    use portcheck::rust::driver::{self, Client};
    let n = cases[0].0.len();
    // `prev` carries the rest of the state and then the proposal.
    let (_dir, d) = generic_driver(sup, n - 2, "prev[sup::N - 3]");
    let params = portcheck::controller::Params {
        v_d: 30.0,
        t_hd: 1.8,
        class: ObjectClass::Car,
        extra: Default::default(),
    };
    let mut client = Client::spawn(&d, &params, std::time::Duration::from_secs(30)).unwrap();
    cases
        .iter()
        .map(|(z, p)| {
            let mut s = z.clone();
            s.push(*p);
            match client.command(&s).unwrap() {
                driver::Point::Command(a) => a,
                other => panic!("z={z:?} p={p}: {other:?}"),
            }
        })
        .collect()
}

/// The generic Rust supervisor, instantiated with `f64` (as
/// examples/acc-gap-supervised-rs ships it), is the reference bit for bit.
#[test]
fn generic_rust_supervisor_is_the_reference_for_f64() {
    use acc_gap_supervised_rs::sup_vhc1_car;
    let (model, set) = load("vhc1", ObjectClass::Car);
    let sup = Supervisor::new(&model, &set, DEFAULT_MARGIN_REL).unwrap();
    let cases = cases(&model, &set, 3000);
    for (z, p) in &cases {
        let zz: [f64; sup_vhc1_car::N] = z[..sup_vhc1_car::N].try_into().unwrap();
        let got = sup_vhc1_car::filter(&zz, *p);
        assert_eq!(got.to_bits(), sup.filter(z, *p).to_bits(), "z={z:?} p={p}");
    }
}

/// The supervisors committed in examples/acc-gap-supervised and
/// examples/acc-gap-supervised-rs are what the generator makes from the
/// committed vhc1 car set (regenerate with
/// `cargo portcheck supervisor --vhc vhc/vhc1.toml --class car --lang c --out examples/acc-gap-supervised/c`
/// and `--lang rust-generic --out examples/acc-gap-supervised-rs/src`).
#[test]
fn committed_example_supervisor_is_fresh() {
    let (model, set) = load("vhc1", ObjectClass::Car);
    let sup = Supervisor::new(&model, &set, DEFAULT_MARGIN_REL).unwrap();
    let c = sup
        .render(Lang::C)
        .unwrap()
        .into_iter()
        .map(|f| ("examples/acc-gap-supervised/c", f));
    let rust = sup
        .render(Lang::RustGeneric)
        .unwrap()
        .into_iter()
        .map(|f| ("examples/acc-gap-supervised-rs/src", f));
    for (dir, (name, text)) in c.chain(rust) {
        let path = root().join(dir).join(&name);
        let committed = std::fs::read_to_string(&path).unwrap();
        assert!(
            committed == text,
            "{} is stale: regenerate it (see this test's docs)",
            path.display()
        );
    }
}

/// The subcommand: files written, and errors that say what to do.
#[test]
fn cli_writes_the_supervisor_and_explains_errors() {
    let bin = env!("CARGO_BIN_EXE_cargo-portcheck");
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin)
        .args(["portcheck", "supervisor", "--vhc"])
        .arg(root().join("vhc/vhc1.toml"))
        .args(["--class", "pedestrian", "--lang", "rust", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.path().join("sup_vhc1_pedestrian.rs")).unwrap();
    assert!(text.contains("pub fn filter(z: &[f64; N], proposed: f64) -> f64"));
    let bad = Command::new(bin)
        .args(["portcheck", "supervisor", "--vhc", "nosuch", "--lang", "c"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("no VHC file for `nosuch`") && err.contains("--vhc path/to/nosuch.toml"),
        "{err}"
    );
}

/// A generic Rust entry point that returns `sup`'s generic filter of the
/// proposal `proposal` (Rust over `v, v_t, h, prev`), reading `previous`
/// commands; built as `cargo portcheck` builds it. The directory holds
/// the crate. Each call is a crate of its own name, so tests that run at
/// once never build or run each other's driver.
pub fn generic_driver(
    sup: &Supervisor,
    previous: usize,
    proposal: &str,
) -> (tempfile::TempDir, portcheck::rust::driver::Driver) {
    use portcheck::controller::metadata;
    use portcheck::rust::driver;
    use std::sync::atomic::{AtomicUsize, Ordering};
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let name = format!("sup_generic_{}", NEXT.fetch_add(1, Ordering::Relaxed));
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    std::fs::create_dir(&src).unwrap();
    write_all(&src, &sup.render(Lang::RustGeneric).unwrap());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let float = root.join("crates/portcheck-float");
    std::fs::write(
        dir.path().join("Cargo.toml"),
        format!(
            "[package]\nname = \"{name}\"\nversion = \"0.1.0\"\nedition = \"2021\"\n\n\
             [dependencies]\nportcheck-float = {{ path = \"{}\" }}\n\n[workspace]\n\n\
             [package.metadata.portcheck]\nvhc = [\"{}\"]\n\n\
             [package.metadata.portcheck.rust]\nfunction = \"{name}::control\"\nprevious = {}\n",
            float.display(),
            root.join("vhc/vhc1.toml").display(),
            previous
        ),
    )
    .unwrap();
    // (The driver passes `prev` only to an entry point that reads commands.)
    let (prev, rest) = match previous {
        0 => ("", ""),
        _ => ("prev: &[T], ", "for i in 3..sup::N { z[i] = prev[i - 3]; }"),
    };
    std::fs::write(
        src.join("lib.rs"),
        format!(
            "use portcheck_float::{{Float, Params}};\n\
             #[rustfmt::skip]\nmod sup;\n\
             #[allow(unused_mut)]\n\
             pub fn control<T: Float>(v: T, v_t: T, h: T, {prev}_p: &Params<T>) -> T {{\n\
                 let mut z = [v; sup::N];\n\
                 z[1] = v_t;\n\
                 z[2] = h;\n\
                 {rest}\n\
                 sup::filter(&z, {proposal})\n\
             }}\n",
        ),
    )
    .unwrap();
    std::fs::rename(src.join(format!("{}.rs", sup.prefix())), src.join("sup.rs")).unwrap();
    let mut c = metadata::read(&name, &dir.path().join("Cargo.toml")).unwrap();
    c.target_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sup-generic");
    let d = driver::build(&c).unwrap_or_else(|e| panic!("{e}"));
    assert!(d.generic && d.refused.is_none(), "{:?}", d.refused);
    (dir, d)
}
