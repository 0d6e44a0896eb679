//! What a row of a safe set protects, in a vehicle engineer's words.
//!
//! portcheck derives the label of a row from the row's coefficients and the
//! VHC's model (the rules are in portcheck's `geometry::label`); this crate
//! only names the labels and converts a row's excess into the label's
//! physical unit.

use serde::{Deserialize, Serialize};

/// The physical meaning of a safe-set row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Label {
    /// `h >= h_min`.
    CollisionMargin,
    /// `h >= t_hmin v`.
    Headway,
    /// A gap that grows with the ego's speed and shrinks with the lead's:
    /// the distance needed to brake behind a braking or stopping lead.
    BrakingDistance,
    /// `v <= v_max`, now or after the buffered commands are applied.
    SpeedLimit,
    /// `v >= v_min`, now or after the buffered commands are applied.
    Standstill,
    /// `h <= h_max`, now or as forecast by the row.
    SensorRange,
    /// `v_T` within `[v_Tmin, v_Tmax]`.
    LeadSpeed,
    /// A buffered command within `[a_min, a_max]`.
    Actuator,
    /// No rule recognises the row (also every result file written before
    /// rows had labels).
    #[default]
    Other,
}

/// The physical quantity a label's row bounds, with its unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// The gap `h`, m.
    Gap,
    /// The ego's speed `v`, m/s.
    EgoSpeed,
    /// The lead's speed `v_T`, m/s.
    LeadSpeed,
    /// A buffered command, m/s².
    Command,
}

impl Quantity {
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Gap => "m",
            Quantity::EgoSpeed | Quantity::LeadSpeed => "m/s",
            Quantity::Command => "m/s²",
        }
    }
}

impl Label {
    /// The quantity whose coefficient converts the row's excess into a
    /// physical amount; `None` for [`Label::Other`].
    pub fn quantity(self) -> Option<Quantity> {
        match self {
            Label::CollisionMargin
            | Label::Headway
            | Label::BrakingDistance
            | Label::SensorRange => Some(Quantity::Gap),
            Label::SpeedLimit | Label::Standstill => Some(Quantity::EgoSpeed),
            Label::LeadSpeed => Some(Quantity::LeadSpeed),
            Label::Actuator => Some(Quantity::Command),
            Label::Other => None,
        }
    }

    /// What the row protects: "braking distance to the lead".
    pub fn words(self) -> &'static str {
        match self {
            Label::CollisionMargin => "collision margin (h >= h_min)",
            Label::Headway => "headway (h >= t_hmin v)",
            Label::BrakingDistance => "braking distance to the lead",
            Label::SpeedLimit => "speed limit (v <= v_max)",
            Label::Standstill => "lower speed bound (v >= v_min)",
            Label::SensorRange => "sensor range (h <= h_max)",
            Label::LeadSpeed => "lead-speed bound (v_Tmin <= v_T <= v_Tmax)",
            Label::Actuator => "buffered-command limit (a_min <= a_j <= a_max)",
            Label::Other => "safe-set row without a physical label",
        }
    }

    /// The label's name in JSON: `braking-distance`.
    pub fn as_str(self) -> &'static str {
        match self {
            Label::CollisionMargin => "collision-margin",
            Label::Headway => "headway",
            Label::BrakingDistance => "braking-distance",
            Label::SpeedLimit => "speed-limit",
            Label::Standstill => "standstill",
            Label::SensorRange => "sensor-range",
            Label::LeadSpeed => "lead-speed",
            Label::Actuator => "actuator",
            Label::Other => "other",
        }
    }
}

/// A row's label and the size of its coefficient on the label's quantity:
/// `excess / per_unit` is the excess in that quantity's unit (the gap that
/// is missing, the speed that is too high, ... with the other coordinates
/// fixed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowMeaning {
    pub label: Label,
    /// `|row[quantity]| > 0`; unused for [`Label::Other`].
    pub per_unit: f64,
}

impl RowMeaning {
    /// A row no rule recognises.
    pub const OTHER: RowMeaning = RowMeaning {
        label: Label::Other,
        per_unit: 1.0,
    };

    /// The excess `row . z - rhs` in the label's unit; `None` when the row
    /// has no physical label.
    pub fn physical(&self, excess: f64) -> Option<f64> {
        self.label.quantity().map(|_| excess / self.per_unit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_name_themselves_as_in_json() {
        for l in [
            Label::CollisionMargin,
            Label::Headway,
            Label::BrakingDistance,
            Label::SpeedLimit,
            Label::Standstill,
            Label::SensorRange,
            Label::LeadSpeed,
            Label::Actuator,
            Label::Other,
        ] {
            assert_eq!(
                serde_json::to_string(&l).unwrap(),
                format!("\"{}\"", l.as_str())
            );
        }
    }

    #[test]
    fn the_excess_converts_by_the_coefficient() {
        let m = RowMeaning {
            label: Label::BrakingDistance,
            per_unit: 0.004,
        };
        assert_eq!(m.physical(8e-5), Some(8e-5 / 0.004));
        assert_eq!(RowMeaning::OTHER.physical(0.3), None);
    }
}
