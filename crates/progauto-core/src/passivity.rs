//! The storage function of Theorem 1 and its rate along the closed loop, from the core's
//! own terms, so that the proof can be checked at any state (tests in Rust and Python).
//!
//! ```text
//! V = 1/2 v~^T Lambda_x v~ + k_vf U + x_t                                     (38)
//! Lambda_x v~-dot = F_h + F_tau - (Lambda_x v'_d-dot + C_x v'_d) - C_x v~      (27), (30)
//! dV/dt = v~^T Lambda_x v~-dot + 1/2 v~^T Lambda-dot_x v~ + k_vf (dU/dx~)^T A v~ + x_t-dot
//! Theorem 1: dV/dt <= v~^T F_h - (mu_c - 1)/mu_c v~^T D v~                    (42)
//! ```
//!
//! `Lambda-dot_x = C_x + C_x^T` (the skew symmetry of `Lambda-dot_x - 2 C_x`). With the
//! fixtures switched off, `F_v = 0` and V has no `k_vf U` term.

use nalgebra::{Matrix6, Vector6};

use crate::fixture;
use crate::impedance;
use crate::params::Params;
use crate::quaternion::Quat;
use crate::stiffness;
use crate::tank;

/// The terms of `dV/dt` at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StorageRate {
    /// `V` of (38), J.
    pub storage: f64,
    /// `dV/dt`, W.
    pub dv_dt: f64,
    /// The right-hand side of (42), W.
    pub bound: f64,
    /// `v~^T Lambda v~-dot + 1/2 v~^T Lambda-dot v~`, W.
    pub kinetic: f64,
    /// `k_vf dU/dt`, W.
    pub potential: f64,
    /// `x_t-dot` of (31), W.
    pub tank: f64,
    /// `beta_r` used.
    pub beta_r: f64,
    /// `F_tau` of (30).
    pub f_tau: Vector6<f64>,
}

/// `dV/dt` and the bound of (42) for the state `(x~, eta_e, v~, kappa, x_t)`, the wrench
/// `F_h`, the dynamics `(Lambda_x, C_x)` and any reference `(v'_d, v'_d-dot)`.
/// `q_e` is the orientation error `[eta_e, eps_e]` (its vector part must equal `x~[3..]`).
#[allow(clippy::too_many_arguments)]
#[must_use]
pub fn storage_rate(
    p: &Params,
    lambda: &Matrix6<f64>,
    c_x: &Matrix6<f64>,
    x_err: &Vector6<f64>,
    q_e: &Quat,
    v_err: &Vector6<f64>,
    kappa: f64,
    x_t: f64,
    f_h: &Vector6<f64>,
    v_pd: &Vector6<f64>,
    a_pd: &Vector6<f64>,
) -> StorageRate {
    let eta_e = q_e[0];
    let fx = fixture::evaluate(x_err, eta_e, p);
    let k = stiffness::stiffness_diag(kappa, p);
    let d = impedance::damping(&k, lambda, p);
    let mut kx = Vector6::zeros();
    for i in 0..6 {
        kx[i] = k[i] * x_err[i];
    }
    let power = -v_err.dot(&kx) - kappa * v_err.dot(&fx.f_v);
    let beta_r = tank::beta_r(x_t, power, p);
    let law = impedance::law(
        lambda, c_x, &d, &k, v_pd, a_pd, v_err, x_err, &fx.f_v, kappa, beta_r,
    );
    let lam_vdot = f_h + law.f_tau - law.feedforward - c_x * v_err;
    let kinetic = v_err.dot(&lam_vdot) + v_err.dot(&(c_x * v_err));
    let (potential, u_term) = if p.fixtures_enabled {
        let du = fixture::dzeta_dx(x_err, eta_e, p) * fx.j_u;
        (
            p.k_vf * du.dot(&(impedance::a_matrix(q_e) * v_err)),
            p.k_vf * fx.u,
        )
    } else {
        (0.0, 0.0)
    };
    let tank_rate = tank::rate(x_t, law.dissipation, power, p);
    StorageRate {
        storage: 0.5 * v_err.dot(&(lambda * v_err)) + u_term + x_t,
        dv_dt: kinetic + potential + tank_rate,
        bound: v_err.dot(f_h) - (p.mu_c - 1.0) / p.mu_c * law.dissipation,
        kinetic,
        potential,
        tank: tank_rate,
        beta_r,
        f_tau: law.f_tau,
    }
}
