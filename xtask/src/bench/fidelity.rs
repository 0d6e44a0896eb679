//! `cargo xtask bench fidelity [FILE..] [--samples N] [--seed S]
//! [--write-docs]`: how close each safe set is to the physical need.
//!
//! Per safe-set file (default `vhc/*.safeset.json`, either schema): the set's
//! statistics; at probe speeds `(v, v_T)` the smallest gap in `S` (an LP per
//! piece, the least over pieces) against the physical need ([`need`]); and
//! the volume of `S` against the reference of the largest safe set
//! ([`reference`]). Printed as plain text; `--write-docs` puts the same
//! tables as markdown into docs/benchmarks.md between its fidelity markers.

mod need;
mod reference;
mod set;

use anyhow::{bail, Context, Result};
use need::{Instants, Lead};
use set::{Buffer, Set};
use std::path::PathBuf;

/// 1 km/h.
const KMH: f64 = 1.0 / 3.6;

/// Probe speeds `(v, v_T)` of a class; `v_T` is raised to the set's floor
/// and lowered to its top, and repeated probes are dropped.
fn probes(class: &str) -> Result<&'static [(f64, f64)]> {
    Ok(match class {
        "car" => &[
            (30.0, KMH),
            (30.0, 0.0),
            (10.0, 0.0),
            (1.0, 0.5),
            (20.0, 10.0),
            (30.0, 30.0),
            (10.0, 30.0),
            (0.0, 20.0),
        ],
        "pedestrian" => &[
            (30.0, KMH),
            (30.0, 0.0),
            (15.0, 0.0),
            (1.0, 0.5),
            (10.0, 1.5),
            (5.0, 10.0 * KMH),
            (0.0, 10.0 * KMH),
        ],
        other => bail!("object class `{other}` has no probe speeds (car, pedestrian)"),
    })
}

/// The buffers a probe is measured at, with their column label.
const BUFFERS: [(&str, BufferAt); 3] = [
    ("buffer free", BufferAt::Min),
    ("buffer 0", BufferAt::Zero),
    ("buffer a_max", BufferAt::Max),
];

/// Which buffer a column fixes. The need is smallest with `a_min`
/// buffered (braking already under way), so that is the need of the
/// "buffer free" column, where `S`'s gap is minimised over the buffer too.
/// `Max` probes `a_max - 0.001`: a certified set keeps its margin off the
/// actuator limit (vhc3's `0.25 a_1 <= 0.524998`).
#[derive(Clone, Copy)]
enum BufferAt {
    Min,
    Zero,
    Max,
}

struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn plain(&self) -> String {
        let mut w: Vec<usize> = self.header.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate() {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let line = |cells: &[String]| {
            cells
                .iter()
                .zip(&w)
                .map(|(c, w)| format!("{c:>w$}"))
                .collect::<Vec<_>>()
                .join("  ")
        };
        let mut out = line(&self.header) + "\n";
        for r in &self.rows {
            out += &(line(r) + "\n");
        }
        out
    }

    fn markdown(&self) -> String {
        let cells = |r: &[String]| {
            r.iter()
                .map(|c| c.replace('|', "\\|"))
                .collect::<Vec<_>>()
                .join(" | ")
        };
        let mut out = format!("| {} |\n", cells(&self.header));
        out += &format!(
            "|{}\n",
            self.header
                .iter()
                .enumerate()
                .map(|(i, _)| if i < 2 { "---|" } else { "---:|" })
                .collect::<String>()
        );
        for r in &self.rows {
            out += &format!("| {} |\n", cells(r));
        }
        out
    }
}

fn gap(x: Option<f64>) -> String {
    x.map_or("none".into(), |x| format!("{x:.1}"))
}

fn ratio(s: Option<f64>, need: Option<f64>) -> String {
    match (s, need) {
        (Some(s), Some(n)) => format!("x{:.2}", s / n),
        _ => "-".into(),
    }
}

fn probe_table(s: &Set) -> Result<Table> {
    let p = &s.physics;
    let mut header = vec!["v m/s".to_string(), "v_T m/s".into()];
    for (label, _) in BUFFERS {
        header.push(format!("S min, {label}"));
        header.push("need".into());
        header.push("S / need".into());
    }
    let mut seen = Vec::new();
    let mut rows = Vec::new();
    for &(v, v_t) in probes(&s.class)? {
        let v_t = v_t.clamp(p.v_t_min, p.v_t_max);
        if v > p.v_max || seen.contains(&(v, v_t)) {
            continue;
        }
        seen.push((v, v_t));
        let mut row = vec![format!("{v:.1}"), format!("{v_t:.2}")];
        for (_, at) in BUFFERS {
            let (u, buffer) = match at {
                BufferAt::Min => (p.a_min, Buffer::Free),
                BufferAt::Zero => (0.0, Buffer::All(0.0)),
                BufferAt::Max => (p.a_max - 1e-3, Buffer::All(p.a_max - 1e-3)),
            };
            let in_s = s.min_gap(v, v_t, buffer);
            let need = p
                .braking(v, v_t, &vec![u; p.k], Lead::Brake, Instants::Every)
                .map(|b| b.need);
            row.extend([gap(in_s), gap(need), ratio(in_s, need)]);
        }
        rows.push(row);
    }
    Ok(Table { header, rows })
}

fn percent(f: &reference::Fraction) -> String {
    format!("{:.2} ± {:.2} %", 100.0 * f.value(), 100.0 * f.half_width())
}

/// A fraction that should be about 0: the count itself, and the percentage
/// with enough digits.
fn rare(f: &reference::Fraction) -> String {
    if f.count == 0 {
        return format!("0 (< {:.4} %)", 100.0 * f.half_width());
    }
    format!(
        "{} ({:.4} ± {:.4} %)",
        f.count,
        100.0 * f.value(),
        100.0 * f.half_width()
    )
}

fn summary_row(s: &Set, vol: &reference::Volume) -> Vec<String> {
    vec![
        s.vhc.clone(),
        s.class.clone(),
        format!(
            "{} {}",
            s.schema.trim_start_matches("portcheck."),
            s.profile
        ),
        s.pieces.len().to_string(),
        s.rows().to_string(),
        format!("{:.2}", s.physics.v_t_min),
        s.v_reacq.map_or("-".into(), |v| format!("{v:.1}")),
        vol.in_odd.to_string(),
        vol.covered.of.to_string(),
        vol.outside.of.to_string(),
        percent(&vol.covered),
        rare(&vol.outside),
        rare(&vol.outside_sampled),
    ]
}

fn outlier_lines(s: &Set, vol: &reference::Volume) -> Vec<String> {
    vol.outliers
        .iter()
        .map(|o| {
            let z: Vec<String> = o.z.iter().map(|x| format!("{x:.3}")).collect();
            let why = match o.why {
                reference::Unsafe::Gap { lead, need } => format!(
                    "needs {need:.3} m against a lead that {} (short by {:.1} mm)",
                    match lead {
                        Lead::Brake => "brakes to its floor",
                        Lead::Keep => "keeps its speed",
                        Lead::Accelerate => "accelerates",
                    },
                    1e3 * (need - o.z[2])
                ),
                reference::Unsafe::Speeding { v_peak } => {
                    format!("reaches {v_peak:.3} m/s > v_max")
                }
                reference::Unsafe::NoBraking => "cannot stop".into(),
            };
            format!("{} {}: z = ({}) {why}", s.vhc, s.class, z.join(", "))
        })
        .collect()
}

pub struct Options {
    pub files: Vec<PathBuf>,
    pub samples: usize,
    pub seed: u64,
    pub write_docs: bool,
}

fn default_files() -> Result<Vec<PathBuf>> {
    let dir = crate::rcis::root().join("vhc");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".safeset.json"))
        .collect();
    files.sort();
    Ok(files)
}

const BEGIN: &str = "<!-- fidelity:begin (cargo xtask bench fidelity --write-docs) -->";
const END: &str = "<!-- fidelity:end -->";

pub fn run(o: Options) -> Result<()> {
    let default = o.files.is_empty();
    let files = if default { default_files()? } else { o.files };
    let mut command = format!(
        "cargo xtask bench fidelity --samples {} --seed {}",
        o.samples, o.seed
    );
    if !default {
        for f in &files {
            command += &format!(" {}", f.display());
        }
    }
    let mut summary = Table {
        header: [
            "VHC",
            "class",
            "schema",
            "pieces",
            "rows",
            "v_T floor m/s",
            "v_reacq m/s",
            "in ODD",
            "in R",
            "in S",
            "|S ∩ R| / |R|",
            "|S \\ R| / |S|",
            "same, hazards at samples",
        ]
        .map(String::from)
        .to_vec(),
        rows: Vec::new(),
    };
    let mut md = format!("`{command}`\n\n");
    let mut outliers = Vec::new();
    for f in &files {
        let s = set::read(f)?;
        let table = probe_table(&s)?;
        let vol = reference::volume(&s, o.samples, o.seed);
        println!("{} {} ({}):", s.vhc, s.class, f.display());
        print!("{}", table.plain());
        summary.rows.push(summary_row(&s, &vol));
        md += &format!(
            "{} {}, smallest gap in m:\n\n{}\n",
            s.vhc,
            s.class,
            table.markdown()
        );
        for l in outlier_lines(&s, &vol) {
            println!("  in S, unsafe for the reference: {l}");
            outliers.push(l);
        }
        println!();
    }
    println!("{command}:");
    print!("{}", summary.plain());
    md += &format!(
        "Volume ({} samples per set, seed {}) and set statistics:\n\n{}",
        o.samples,
        o.seed,
        summary.markdown()
    );
    if !outliers.is_empty() {
        md += "\nStates of S the reference calls unsafe (the first few per set):\n\n";
        for l in &outliers {
            md += &format!("- {l}\n");
        }
    }
    if o.write_docs {
        let path = crate::rcis::root().join("docs/benchmarks.md");
        let text = std::fs::read_to_string(&path)?;
        let (Some(i), Some(j)) = (text.find(BEGIN), text.find(END)) else {
            bail!(
                "{}: no fidelity markers; add the lines `{BEGIN}` and `{END}` where the tables go",
                path.display()
            );
        };
        let new = format!("{}{BEGIN}\n{md}{}", &text[..i], &text[j..]);
        std::fs::write(&path, new)?;
        println!("wrote the tables into {}", path.display());
    }
    Ok(())
}
