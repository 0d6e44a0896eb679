//! What a Rust controller crate needs so that `cargo portcheck` can *prove*
//! it (docs/metadata.md, section "Rust entry points").
//!
//! A controller written generically over the float type,
//!
//! ```
//! use portcheck_float::{Float, Params};
//! pub fn control<T: Float>(v: T, v_t: T, h: T, p: &Params<T>) -> T {
//!     let k = T::from(0.5).unwrap();
//!     (k * (p.v_d - v)).max(T::from(-3.0).unwrap())
//! }
//! ```
//!
//! ships as `control::<f64>`; portcheck also instantiates it with
//! [`Interval`] and [`Affine`], sound enclosure types (outward rounding on
//! every operation; the affine one keeps the dependency on the state), and
//! proves containment in the safe set by branch and bound.
//! A comparison whose outcome is not the same on the whole box does not pick
//! a side: it stops the evaluation (see [`interval`]) and the box is split.

pub mod affine;
pub mod driver;
pub mod interval;

pub use affine::Affine;
pub use interval::Interval;
pub use num_traits::Float;

/// The object class the controller is configured for (DESIGN.md section 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Class {
    Car,
    Pedestrian,
}

/// One parameter combination of a check, in the controller's float type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params<T> {
    /// Desired speed [m/s].
    pub v_d: T,
    /// Desired time gap [s].
    pub t_hd: T,
    pub class: Class,
}

impl<T: Float> Params<T> {
    /// The same parameters in another float type (exact for `f64` -> [`Interval`], [`Affine`]).
    pub fn cast<U: Float>(&self) -> Params<U> {
        let c = |x: T| U::from(x).expect("a parameter is representable");
        Params {
            v_d: c(self.v_d),
            t_hd: c(self.t_hd),
            class: self.class,
        }
    }
}
