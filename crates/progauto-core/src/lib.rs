//! progauto-core: the per-cycle mathematics of progressive automation (Dimeas et al.,
//! "Kinesthetic Guidance Utilizing DMP Synchronization and Assistive Virtual Fixtures for
//! Progressive Automation"). Pure Rust on nalgebra; no Python.

pub mod dmp;
pub mod error;
pub mod params;
pub mod passivity;
pub mod path;
pub mod quaternion;

pub use dmp::CartesianDmp;
pub use error::{Error, Result};
pub use params::{Params, SyncForm, SyncLaw};
pub mod controller;
pub mod fixture;
pub mod impedance;
pub mod skill;
pub mod stiffness;
pub mod sync;
pub mod tank;
pub mod taskspace;

pub use controller::{Controller, Measurement, Mode, Output};
pub use skill::Skill;
