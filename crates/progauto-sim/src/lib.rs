//! progauto-sim: the per-step arithmetic of progauto's simulated closed loop that runs
//! natively for speed: the simulated person's hand ([`hand`]) and the wrist sensor's
//! model ([`wrist`]). Pure Rust, no Python; not part of the method, which is
//! progauto-core. Each function is the Python it replaced, operation for operation, so
//! the runs are the same to the last bit; the models are documented and their state kept
//! in python/progauto (operator.py, plant.py). Bound by crates/progauto-py.

pub mod hand;
pub mod wrist;
