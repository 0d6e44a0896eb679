//! What a row `r . z <= b` of a safe set protects, read off its coefficients
//! and the VHC's model (state `z = [v, v_T, h, a_1, ..., a_k]`).
//!
//! Safe sets are computed and stored as bare inequalities, scaled by any
//! positive factor, so the label is derived on reading and no file changes.
//! The rules are an allow-list of sign patterns; a row that matches none is
//! [`Label::Other`], never a guess. "Only `x`" means every other coefficient
//! is exactly zero; `~` is equality up to a relative `1e-9` (the rows of a
//! computed set are rounded after scaling).
//!
//! | shape of `r` | label | unit of the excess |
//! |---|---|---|
//! | only `h`, `r_h < 0` (the ODD's `-h <= -h_min`, any bound) | collision margin | `/|r_h|`, m |
//! | only `h` and `v`, `r_h < 0 < r_v`, `r_v / -r_h ~ t_hmin` (the ODD's `t_hmin v - h <= 0`) | headway | `/|r_h|`, m |
//! | `r_h < 0`, `r_v > 0`, `r_vT < 0`, every `r_aj >= 0`: the gap needed grows with the ego's speed and the commands it has buffered and shrinks with the lead's speed (rows the iteration derives from the gap bounds) | braking distance | `/|r_h|`, m |
//! | only `h`, `r_h > 0` (the ODD's `h <= h_max`) | sensor range | `/|r_h|`, m |
//! | `r_h > 0`, `r_v < 0`, `r_vT > 0`, every `r_aj <= 0`: an upper bound on the gap a few steps on | sensor range | `/|r_h|`, m |
//! | only `v` and buffered commands, `r_v > 0`, every `r_aj` zero or `~ c1 t_s r_v`: `v` after applying some buffered commands `<= b / r_v` (the ODD's `v <= v_max` and its predecessors) | speed limit | `/|r_v|`, m/s |
//! | the same with `r_v < 0` (`v >= v_min` and its predecessors) | standstill | `/|r_v|`, m/s |
//! | only `v_T` | lead-speed bound | `/|r_vT|`, m/s |
//! | only one `a_j` | actuator limit | `/|r_aj|`, m/s² |
//!
//! The labels depend on the row's direction, not its bound: a row that
//! points as an ODD row but is tighter protects the same quantity. Dividing
//! the excess by the coefficient of the label's quantity gives the amount
//! that quantity is off with the other coordinates fixed (the gap that is
//! missing, the speed that is too high).

use crate::config::model::{Model, H, V, VT};
use portcheck_results::label::{Label, RowMeaning};

/// `x ~ y` up to a relative `1e-9`.
fn near(x: f64, y: f64) -> bool {
    (x - y).abs() <= 1e-9 * x.abs().max(y.abs())
}

/// The label of row `row` of a safe set over `model`'s state.
pub fn meaning(model: &Model, row: &[f64]) -> RowMeaning {
    let label = label(model, row);
    let per_unit = match label.quantity() {
        Some(_) => coefficient(label, row).abs(),
        None => return RowMeaning::OTHER,
    };
    RowMeaning { label, per_unit }
}

/// The coefficient of the quantity a (non-`Other`) label bounds.
fn coefficient(label: Label, row: &[f64]) -> f64 {
    match label {
        Label::CollisionMargin | Label::Headway | Label::BrakingDistance | Label::SensorRange => {
            row[H]
        }
        Label::SpeedLimit | Label::Standstill => row[V],
        Label::LeadSpeed => row[VT],
        Label::Actuator => row[3..].iter().copied().find(|x| *x != 0.0).unwrap_or(0.0),
        Label::Other => 1.0,
    }
}

fn label(model: &Model, row: &[f64]) -> Label {
    if row.len() != model.n || row.iter().any(|x| !x.is_finite()) {
        return Label::Other;
    }
    let (rv, rt, rh) = (row[V], row[VT], row[H]);
    let cmds = &row[3..];
    let only = |keep: &[usize]| {
        row.iter()
            .enumerate()
            .all(|(j, x)| keep.contains(&j) || *x == 0.0)
    };
    let ts_c1 = model.vhc.c1 * model.vhc.t_s;
    if only(&[H]) && rh != 0.0 {
        return if rh < 0.0 {
            Label::CollisionMargin
        } else {
            Label::SensorRange
        };
    }
    if only(&[VT]) && rt != 0.0 {
        return Label::LeadSpeed;
    }
    if rv == 0.0 && rt == 0.0 && rh == 0.0 && cmds.iter().filter(|x| **x != 0.0).count() == 1 {
        return Label::Actuator;
    }
    if only(&[V, H]) && rh < 0.0 && rv > 0.0 && near(rv / -rh, model.vhc.t_hmin) {
        return Label::Headway;
    }
    if rt == 0.0 && rh == 0.0 && rv != 0.0 && cmds.iter().all(|&c| c == 0.0 || near(c, ts_c1 * rv))
    {
        return if rv > 0.0 {
            Label::SpeedLimit
        } else {
            Label::Standstill
        };
    }
    if rh < 0.0 && rv > 0.0 && rt < 0.0 && cmds.iter().all(|&c| c >= 0.0) {
        return Label::BrakingDistance;
    }
    if rh > 0.0 && rv < 0.0 && rt > 0.0 && cmds.iter().all(|&c| c <= 0.0) {
        return Label::SensorRange;
    }
    Label::Other
}

/// The meaning of every row of a set.
pub fn meanings(model: &Model, rows: &[Vec<f64>]) -> Vec<RowMeaning> {
    rows.iter().map(|r| meaning(model, r)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(k: usize) -> Model {
        Model::new(&crate::config::vhc::test_vhc(k))
    }

    fn label_of(m: &Model, row: &[f64]) -> Label {
        meaning(m, row).label
    }

    #[test]
    fn the_odd_rows_get_their_odd_labels() {
        for k in 0..3 {
            let m = model(k);
            let (rows, _) = m.odd();
            let mut want = vec![
                Label::CollisionMargin,
                Label::Headway,
                Label::SensorRange,
                Label::Standstill,
                Label::SpeedLimit,
                Label::LeadSpeed,
                Label::LeadSpeed,
            ];
            want.extend(std::iter::repeat_n(Label::Actuator, 2 * k));
            let got: Vec<Label> = rows.iter().map(|r| label_of(&m, r)).collect();
            assert_eq!(got, want, "k = {k}");
            // Scaling by a positive factor keeps the label and the unit.
            for r in &rows {
                let scaled: Vec<f64> = r.iter().map(|x| 0.004 * x).collect();
                let (a, b) = (meaning(&m, r), meaning(&m, &scaled));
                assert_eq!(a.label, b.label);
                assert!((b.per_unit - 0.004 * a.per_unit).abs() < 1e-15, "{r:?}");
            }
        }
    }

    #[test]
    fn hand_rows_get_their_labels() {
        let m = model(1);
        let (ts, c1) = (m.vhc.t_s, m.vhc.c1);
        // h >= 12: a tighter gap bound is still the collision margin.
        assert_eq!(label_of(&m, &[0.0, 0.0, -2.0, 0.0]), Label::CollisionMargin);
        // 0.9 v - h <= 0 scaled by 0.5.
        assert_eq!(label_of(&m, &[0.45, 0.0, -0.5, 0.0]), Label::Headway);
        // h >= v - v_T + 0.1 a_1 + 5, as the iteration derives it.
        let braking = meaning(&m, &[0.0044, -0.0044, -0.0044, 0.0008]);
        assert_eq!(braking.label, Label::BrakingDistance);
        assert_eq!(braking.per_unit, 0.0044);
        assert_eq!(
            label_of(&m, &[0.0044, -0.0009, -0.0045, 0.0]),
            Label::BrakingDistance
        );
        // The vhc2 row: v_T - v + 0.0625 h - 0.09 a_1 <= 24.
        assert_eq!(
            label_of(&m, &[-1.0, 1.0, 0.0625, -0.09]),
            Label::SensorRange
        );
        // v + c1 t_s a_1 <= v_max and v + c1 t_s a_1 >= 0, scaled.
        let s = 0.0257;
        let limit = meaning(&m, &[s, 0.0, 0.0, s * c1 * ts]);
        assert_eq!((limit.label, limit.per_unit), (Label::SpeedLimit, s));
        assert_eq!(
            label_of(&m, &[-s, 0.0, 0.0, -s * c1 * ts]),
            Label::Standstill
        );
        assert_eq!(label_of(&m, &[0.0, 3.0, 0.0, 0.0]), Label::LeadSpeed);
        let act = meaning(&m, &[0.0, 0.0, 0.0, -0.5]);
        assert_eq!((act.label, act.per_unit), (Label::Actuator, 0.5));
    }

    /// The committed case-study sets: every ODD row they keep gets its ODD
    /// label, and the derived rows are labelled by their shapes.
    #[test]
    fn committed_sets_get_labels() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("vhc");
        for name in ["vhc1", "vhc2", "vhc3"] {
            let classes = crate::config::vhc::load(&dir.join(format!("{name}.toml")))
                .unwrap()
                .classes;
            for (class, vhc) in classes {
                let m = Model::new(&vhc);
                let file = dir.join(crate::safeset::file_name(name, class));
                let set = crate::safeset::SafeSet::load(&file).unwrap();
                let got = meanings(&m, &set.a);
                let (odd, _) = m.odd();
                let odd_labels: Vec<Label> = odd.iter().map(|r| label_of(&m, r)).collect();
                let mut kept = 0;
                for (row, l) in set.a.iter().zip(&got) {
                    if let Some(i) = odd.iter().position(|o| o == row) {
                        assert_eq!(l.label, odd_labels[i], "{name} {class}: ODD row {row:?}");
                        kept += 1;
                    }
                }
                let count = |want: Label| got.iter().filter(|g| g.label == want).count();
                assert!(count(Label::BrakingDistance) >= 1, "{name} {class}");
                assert_eq!(count(Label::Other), 0, "{name} {class}: {got:?}");
                if (name, class) == ("vhc1", crate::config::vhc::ObjectClass::Car) {
                    // All nine ODD rows are the file's first rows, in the ODD's order.
                    assert_eq!(kept, odd.len());
                    assert_eq!(&set.a[..odd.len()], &odd[..]);
                    let first: Vec<Label> = got[..odd.len()].iter().map(|g| g.label).collect();
                    assert_eq!(first, odd_labels);
                    // Row 9: 0.0044 (v - v_T - h) <= -0.022, i.e. h >= v - v_T + 5:
                    // the collision margin one step ahead, a braking row in metres.
                    assert_eq!(got[9].label, Label::BrakingDistance);
                    assert!((got[9].per_unit + set.a[9][H]).abs() == 0.0);
                    // Rows 13 and 14 bound v + c1 t_s a_1 from both sides.
                    assert_eq!(
                        (got[13].label, got[14].label),
                        (Label::Standstill, Label::SpeedLimit)
                    );
                    assert!(
                        count(Label::SensorRange) > 1,
                        "derived sensor-range rows: {got:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn rows_no_rule_recognises_are_other() {
        let m = model(2);
        for row in [
            // headway at another time gap
            [0.5, 0.0, -1.0, 0.0, 0.0],
            // a gap that must grow with the lead's speed
            [1.0, 1.0, -1.0, 0.0, 0.0],
            // braking-distance signs but a buffered command that lowers the need
            [1.0, -1.0, -1.0, -0.1, 0.0],
            // speed with a command weight that is not c1 t_s
            [1.0, 0.0, 0.0, 0.5, 0.0],
            // two buffered commands
            [0.0, 0.0, 0.0, 1.0, 1.0],
            // v and v_T alone
            [1.0, -1.0, 0.0, 0.0, 0.0],
            [0.0; 5],
        ] {
            assert_eq!(meaning(&m, &row), RowMeaning::OTHER, "{row:?}");
        }
        // A row of the wrong length is not read.
        assert_eq!(label_of(&m, &[0.0, 0.0, -1.0]), Label::Other);
    }
}
