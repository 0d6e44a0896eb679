//! Values as a person reads them: states `z = [v, v_T, h, a_1..a_k]` with
//! their units (speeds also in km/h), boxes of states, violations and whole
//! counterexamples. Every message, report and job label writes these through
//! here; the JSON keeps the exact values.

use crate::label::Label;
use crate::verdict::{Counterexample, Violated};
use std::time::Duration;

/// m/s -> km/h.
const KMH_PER_MPS: f64 = 3.6;

/// The name of coordinate `i` of a state (DESIGN.md section 1).
pub fn coordinate(i: usize) -> String {
    match i {
        0 => "v".into(),
        1 => "v_T".into(),
        2 => "h".into(),
        j => format!("a_{}", j - 2),
    }
}

/// A value with one decimal; tiny non-zero values in scientific notation so
/// they do not read as zero.
pub fn short(x: f64) -> String {
    if x != 0.0 && x.is_finite() && x.abs() < 0.05 {
        format!("{x:.1e}")
    } else {
        format!("{x:.1}")
    }
}

/// A value exactly (shortest decimal that reads back as the same double).
pub fn exact(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A value for an identifier: at most 6 significant digits, no trailing
/// zeros (`36.111111111111114` -> `36.1111`, `30.0` -> `30`).
pub fn compact(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (5 - x.abs().log10().floor() as i32).clamp(0, 17) as usize;
    let s = format!("{x:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// A speed in m/s and km/h: `12.6 m/s (45.4 km/h)`.
pub fn speed(v: f64) -> String {
    format!("{} m/s ({} km/h)", short(v), short(v * KMH_PER_MPS))
}

/// An acceleration: `2.2 m/s²`.
pub fn acceleration(a: f64) -> String {
    format!("{} m/s²", short(a))
}

/// Coordinate `i` of a state with its unit, `x` written by `value`.
fn with_unit(i: usize, x: f64, value: fn(f64) -> String) -> String {
    match i {
        0 | 1 => format!("{} m/s ({} km/h)", value(x), value(x * KMH_PER_MPS)),
        2 => format!("{} m", value(x)),
        _ => format!("{} m/s²", value(x)),
    }
}

/// Coordinate `i` of a state exactly, with its unit (for `explain`).
pub fn coordinate_exact(i: usize, x: f64) -> String {
    with_unit(i, x, exact)
}

/// A state: `v 12.6 m/s (45.4 km/h), v_T 10.0 m/s (36.0 km/h), h 11.3 m, a_1 2.2 m/s²`.
pub fn state(z: &[f64]) -> String {
    z.iter()
        .enumerate()
        .map(|(i, &x)| format!("{} {}", coordinate(i), with_unit(i, x, short)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A box of states: `v 12.0..12.5 m/s, v_T 10.0..10.1 m/s, h 11.0..11.3 m`.
pub fn state_box(lo: &[f64], hi: &[f64]) -> String {
    lo.iter()
        .zip(hi)
        .enumerate()
        .map(|(i, (&l, &h))| {
            let unit = match i {
                0 | 1 => "m/s",
                2 => "m",
                _ => "m/s²",
            };
            format!("{} {}..{} {unit}", coordinate(i), exact(l), exact(h))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A linear inequality over a state: `0.5 v - h + 2 a_1 <= 3.2`.
pub fn inequality(a: &[f64], b: f64) -> String {
    let mut s = String::new();
    for (i, &c) in a.iter().enumerate().filter(|(_, c)| **c != 0.0) {
        let sign = if c < 0.0 { "-" } else { "+" };
        if s.is_empty() {
            s.push_str(if c < 0.0 { "-" } else { "" });
        } else {
            s.push_str(&format!(" {sign} "));
        }
        if c.abs() != 1.0 {
            s.push_str(&compact(c.abs()));
            s.push(' ');
        }
        s.push_str(&coordinate(i));
    }
    if s.is_empty() {
        s.push('0');
    }
    format!("{s} <= {}", compact(b))
}

/// A duration in seconds: `30.0 s`.
pub fn duration(d: Duration) -> String {
    format!("{:.1} s", d.as_secs_f64())
}

/// An excess in a physical unit: three decimals, tiny or huge values in
/// scientific notation so they do not read as zero.
fn amount(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.3}")
    } else {
        format!("{x:.3e}")
    }
}

/// A violated safe-set row with what it protects: `braking distance to the
/// lead exceeds the gap by 0.020 m after one step (safe-set row 152)`; a row
/// without a physical label keeps its own units and says so.
fn containment(
    row: usize,
    excess: f64,
    label: Label,
    physical: Option<f64>,
    piece: Option<usize>,
) -> String {
    let row = match piece {
        Some(p) => format!("{row} of piece {p}, the piece z+ misses least"),
        None => row.to_string(),
    };
    match (label.quantity(), physical) {
        (Some(q), Some(x)) => {
            let how = match label {
                Label::CollisionMargin | Label::Headway => "short by",
                Label::BrakingDistance => "exceeds the gap by",
                _ => "exceeded by",
            };
            format!(
                "{} {how} {} {} after one step (safe-set row {row})",
                label.words(),
                amount(x),
                q.unit()
            )
        }
        _ => format!(
            "safe-set row {row} exceeded by {excess:.3e} after one step (in the row's own units: the row has no \
             physical label)"
        ),
    }
}

/// What a counterexample violates: `collision margin (h >= h_min) short by
/// 0.020 m after one step (safe-set row 0)`.
pub fn violated(v: &Violated) -> String {
    match v {
        Violated::Containment {
            row,
            excess,
            label,
            physical_excess,
            piece,
        } => containment(*row, *excess, *label, *physical_excess, *piece),
        Violated::NonFiniteCommand => "the command is NaN or infinite".to_string(),
        Violated::RuntimeError {
            property,
            description,
        } => format!("run-time error {property}: {description}"),
    }
}

/// One line on a counterexample: what it violates, where, and whether its
/// native replay confirmed it.
pub fn counterexample(c: &Counterexample) -> String {
    format!(
        "{} at {}; a_T {}, w {}, command {}{}",
        violated(&c.violated),
        state(&c.state),
        acceleration(c.a_t),
        acceleration(c.w),
        acceleration(c.command),
        if c.replayed {
            " (replayed natively)"
        } else {
            " (NOT replayed)"
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_reads_in_its_units() {
        assert_eq!(
            state(&[12.6, 10.0, 11.3, 2.2]),
            "v 12.6 m/s (45.4 km/h), v_T 10.0 m/s (36.0 km/h), h 11.3 m, a_1 2.2 m/s²"
        );
        assert_eq!(acceleration(-0.001), "-1.0e-3 m/s²");
        assert_eq!(acceleration(f64::NAN), "NaN m/s²");
        assert_eq!(
            inequality(&[0.5, 0.0, -1.0, 2.0], 3.2),
            "0.5 v - h + 2 a_1 <= 3.2"
        );
        assert_eq!(inequality(&[-1.0, 0.0, 0.0], -5.0), "-v <= -5");
    }

    #[test]
    fn a_violated_row_reads_as_what_it_protects() {
        use crate::label::RowMeaning;
        let braking = RowMeaning {
            label: Label::BrakingDistance,
            per_unit: 0.004,
        };
        assert_eq!(
            violated(&Violated::containment(152, 8e-5, braking)),
            "braking distance to the lead exceeds the gap by 0.020 m after one step (safe-set row 152)"
        );
        let speed = RowMeaning {
            label: Label::SpeedLimit,
            per_unit: 0.5,
        };
        assert_eq!(
            violated(&Violated::containment(4, 1.0, speed)),
            "speed limit (v <= v_max) exceeded by 2.000 m/s after one step (safe-set row 4)"
        );
        assert_eq!(
            violated(&Violated::containment(7, 0.02, RowMeaning::OTHER)),
            "safe-set row 7 exceeded by 2.000e-2 after one step (in the row's own units: the row has no physical label)"
        );
        // A result file written without labels still reads, as `other`.
        let old: Violated =
            serde_json::from_str(r#"{"kind":"containment","row":3,"excess":0.5}"#).unwrap();
        assert!(
            violated(&old).starts_with("safe-set row 3 exceeded by 5.000e-1"),
            "{}",
            violated(&old)
        );
    }

    #[test]
    fn exact_values_read_back() {
        for x in [
            36.111111111111114,
            1e-7,
            -2.5,
            0.0,
            1e300,
            5.000000000000001,
        ] {
            assert_eq!(exact(x).parse::<f64>().unwrap(), x, "{}", exact(x));
        }
    }

    #[test]
    fn compact_values_have_six_significant_digits() {
        assert_eq!(compact(130.0 / 3.6), "36.1111");
        assert_eq!(compact(30.0), "30");
        assert_eq!(compact(1.8), "1.8");
        assert_eq!(compact(250.0 / 9.0), "27.7778");
        assert_eq!(compact(-0.00001), "-0.00001");
        assert_eq!(compact(123456789.0), "123456789");
    }
}
