//! `_HandImpedance`: the binding of the simulated person's per-step hand arithmetic
//! (`progauto_sim::hand`, the Python of `Operator._impedance` it replaced, operation for
//! operation), private to `progauto.operator`, which documents the model and keeps every
//! piece of the person's state; this converts only.

use progauto_sim::hand::{self, HandConstants, HandInput};
use pyo3::prelude::*;

/// The hand's constants (OperatorParams), fixed for an operator.
#[pyclass(module = "progauto._core", name = "_HandImpedance", frozen)]
pub struct PyHandImpedance {
    c: HandConstants,
}

#[pymethods]
impl PyHandImpedance {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        k: f64,
        d: f64,
        kr: f64,
        dr: f64,
        ty: f64,
        vref2: f64,
        wref2: f64,
        rest_yield: f64,
        inv_pace_f: f64,
        pace_lo: f64,
        pace_hi: f64,
    ) -> Self {
        Self {
            c: HandConstants {
                k,
                d,
                kr,
                dr,
                ty,
                vref2,
                wref2,
                rest_yield,
                inv_pace_f,
                pace_lo,
                pace_hi,
            },
        }
    }

    /// One step (`progauto_sim::hand::wrench`): returns `(F (3), tau (3), yp (3),
    /// yr (3), r, o (3), Y (3))`.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (sample, s, rest_t1, rest_t2, g, al, alpha_p, r, adapt_pace, yp, yr, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz))]
    fn wrench(
        &self,
        sample: [f64; 13],
        s: f64,
        rest_t1: f64,
        rest_t2: f64,
        g: f64,
        al: f64,
        alpha_p: f64,
        r: f64,
        adapt_pace: bool,
        yp: [f64; 3],
        yr: [f64; 3],
        px: f64,
        py: f64,
        pz: f64,
        qw: f64,
        qx: f64,
        qy: f64,
        qz: f64,
        vx: f64,
        vy: f64,
        vz: f64,
        wx: f64,
        wy: f64,
        wz: f64,
    ) -> [f64; 19] {
        hand::wrench(
            &self.c,
            &HandInput {
                sample,
                s,
                rest_t1,
                rest_t2,
                g,
                al,
                alpha_p,
                r,
                adapt_pace,
                yp,
                yr,
                p: [px, py, pz],
                q: [qw, qx, qy, qz],
                v: [vx, vy, vz, wx, wy, wz],
            },
        )
    }
}
