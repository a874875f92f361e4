//! What one agent's controller is built from and what it exchanges each tick, free of any
//! runtime and of the heap: the wire messages ([`messages`]), input bounds ([`InputLimit`]), the
//! formation's plan ([`Plan`]), the controller's parameters ([`config`]) and the vector types
//! and few primitives they use, in the plane and in space ([`geometry`]).
//!
//! `#![no_std]` without the default `std` feature, so a controller built on it fits an onboard
//! computer; with `serde`, the parameter tables deserialise from scenario files.

#![cfg_attr(not(feature = "std"), no_std)]

pub mod bounds;
pub mod config;
pub mod geometry;
pub mod messages;
pub mod parameters;
pub mod plan;

pub use bounds::{InputBox, InputLimit, LimitKind};
pub use config::ControllerConfig;
pub use geometry::{Vec2, Vec3, Vector};
pub use parameters::Dimension;
pub use plan::{Plan, PlanSample};

/// Float functions that `core` lacks: std's own where it is linked (bit for bit what every
/// build of the runtime computes), libm's through nalgebra's traits where it is not.
pub mod float {
    #[cfg(not(feature = "std"))]
    pub use nalgebra::{ComplexField as _, RealField as _};
}
