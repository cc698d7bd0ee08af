//! progauto-sim: the per-step arithmetic of progauto's simulated closed loop that runs
//! natively for speed: the simulated person's behaviour ([`operator`]), hand ([`hand`])
//! and intended trajectory ([`path`]), and the wrist sensor's model ([`wrist`]). Pure
//! Rust, no Python; not part of the method, which is progauto-core. Each is the Python it
//! replaced, operation for operation, so the runs are the same to the last bit; the models
//! and their parameters are documented in python/progauto (operator.py, trajectory.py,
//! plant.py), which also keeps what the person plans (each repetition's path, handed over
//! through [`operator::Host`]). Bound by crates/progauto-py.

pub mod hand;
pub mod operator;
pub mod path;
pub mod wrist;
