//! One closed-loop run: the controller ([`Native`]) and the vehicles
//! ([`Model::step_standstill`]) from a counterexample, under a
//! piecewise-constant lead acceleration and disturbance, until a hazard
//! (DESIGN.md section 2), the lead leaving sensor range, the controller
//! giving no command, or the horizon.
//!
//! The first step always takes the counterexample's own lead acceleration
//! and disturbance (the step that leaves the set); the lead acceleration of
//! later steps is clipped to what a lead within its speed range can do
//! (`[v_Tmin, v_Tmax]`, the speed-limited model, a subset of the box model).

use crate::config::model::{Model, H, V, VT};
use crate::config::vhc::Vhc;
use crate::consequence::native::Native;
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
pub use portcheck_results::consequence::{End, Hazard, Segment, Trajectory};
use portcheck_results::verdict::Counterexample;

/// The smallest distance of `z` to a hazard and which one, in metres (the
/// speed margin counts one second of driving per m/s); negative: reached.
/// At equal margins the collision margin comes first, then the headway.
pub fn margin(v: &Vhc, z: &[f64]) -> (f64, Hazard) {
    [
        (z[H] - v.h_min, Hazard::CollisionMargin),
        (z[H] - v.t_hmin * z[V], Hazard::Headway),
        (v.v_max - z[V], Hazard::Speeding),
    ]
    .into_iter()
    .fold((f64::INFINITY, Hazard::CollisionMargin), |best, m| {
        if m.0 < best.0 {
            m
        } else {
            best
        }
    })
}

/// The hazard `z` is in, if any: the collision margin before the headway
/// before speeding.
pub fn hazard(v: &Vhc, z: &[f64]) -> Option<Hazard> {
    if z[H] < v.h_min {
        Some(Hazard::CollisionMargin)
    } else if z[H] < v.t_hmin * z[V] {
        Some(Hazard::Headway)
    } else if z[V] > v.v_max {
        Some(Hazard::Speeding)
    } else {
        None
    }
}

/// Admissible lead acceleration at lead speed `v_t` with the lead kept in its speed range.
pub fn lead_range(v: &Vhc, v_t: f64) -> (f64, f64) {
    let lo = v.a_t_min.max((v.v_t_min - v_t) / v.t_s);
    let hi = v.a_t_max.min((v.v_t_max - v_t) / v.t_s);
    (lo.min(hi), hi)
}

/// Run `cycles` steps from `cx` under `inputs` (sorted by `from`; cycles
/// before the first segment keep the counterexample's inputs).
pub fn run(
    model: &Model,
    (set, reach): (&SafeSet, &Reach),
    ctl: &mut Native,
    cx: &Counterexample,
    inputs: &[Segment],
    cycles: usize,
) -> Trajectory {
    let v = &model.vhc;
    let mut z = cx.state.clone();
    let mut tr = Trajectory {
        t: vec![0.0],
        z: vec![z.clone()],
        command: vec![],
        a_t: vec![],
        w: vec![],
        excess: vec![reach.excess(set, &z)],
        end: End::Horizon,
    };
    let mut seg = (cx.a_t, cx.w);
    let mut next = inputs.iter().peekable();
    for k in 0..cycles {
        let a = match ctl.command(&z) {
            Ok(a) if a.is_finite() => a,
            Ok(a) => {
                tr.end = End::NoCommand {
                    reason: format!("the command is {a}"),
                };
                break;
            }
            Err(reason) => {
                tr.end = End::NoCommand { reason };
                break;
            }
        };
        while let Some(s) = next.next_if(|s| s.from <= k) {
            seg = (s.a_t, s.w);
        }
        let (a_t, w) = if k == 0 {
            (cx.a_t, cx.w)
        } else {
            let (lo, hi) = lead_range(v, z[VT]);
            (seg.0.clamp(lo, hi), seg.1.clamp(v.w_min, v.w_max))
        };
        tr.command.push(a);
        tr.a_t.push(a_t);
        tr.w.push(w);
        z = model.step_standstill(&z, model.sat(a), a_t, w);
        tr.t.push((k + 1) as f64 * v.t_s);
        tr.excess.push(reach.excess(set, &z));
        tr.z.push(z.clone());
        if let Some(hazard) = hazard(v, &z) {
            tr.end = End::Hazard { hazard };
            break;
        }
        if z[H] > v.h_max {
            tr.end = End::LeadOutOfRange;
            break;
        }
    }
    tr
}
