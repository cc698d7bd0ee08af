//! Variable stiffness (24)-(26): the progressive-automation level `kappa`.
//!
//! ```text
//! K = kappa diag(k_T I_3, k_R I_3)                                            (24)
//! kappa_r = (kappa/f_r + f_min)(1 - (|F_P| + gamma_1 |F_R|)^3 / lambda_2
//!                                - (|p~| + gamma_2 |eps_e|) / lambda_1)         (26)
//! kappa-dot = max(kappa_r, 0) at kappa = 0, kappa_r inside, min(kappa_r, 0) at 1 (25)
//! ```
//!
//! Integrated with explicit Euler and projected on `[0, 1]` (the discrete form of (25)).

use nalgebra::Vector6;

use crate::params::Params;

/// `kappa_r` of (26) from the human wrench `F_h = [F_P; F_R]` and the error `x~`.
#[must_use]
pub fn kappa_rate(kappa: f64, f_h: &Vector6<f64>, x_err: &Vector6<f64>, p: &Params) -> f64 {
    let fp = f_h.fixed_rows::<3>(0).norm();
    let fr = f_h.fixed_rows::<3>(3).norm();
    let ep = x_err.fixed_rows::<3>(0).norm();
    let eo = x_err.fixed_rows::<3>(3).norm();
    let force = fp + p.gamma_1 * fr;
    (kappa / p.f_r + p.f_min)
        * (1.0 - force * force * force / p.lambda_2 - (ep + p.gamma_2 * eo) / p.lambda_1)
}

/// `kappa-dot` of (25): the rate projected so that `kappa` stays in `[0, 1]`.
#[inline]
#[must_use]
pub fn projected_rate(kappa: f64, rate: f64) -> f64 {
    if kappa <= 0.0 {
        rate.max(0.0)
    } else if kappa >= 1.0 {
        rate.min(0.0)
    } else {
        rate
    }
}

/// One Euler step of (25), the result clamped to `[0, 1]`.
#[inline]
#[must_use]
pub fn step(kappa: f64, rate: f64, dt: f64) -> f64 {
    (kappa + dt * projected_rate(kappa, rate)).clamp(0.0, 1.0)
}

/// Diagonal of the stiffness `K` of (24) for level `kappa`.
#[inline]
#[must_use]
pub fn stiffness_diag(kappa: f64, p: &Params) -> [f64; 6] {
    let t = kappa * p.k_t;
    let r = kappa * p.k_r;
    [t, t, t, r, r, r]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rises_without_force_and_falls_with_a_push() {
        let p = Params::default();
        let z = Vector6::zeros();
        assert!((kappa_rate(0.0, &z, &z, &p) - p.f_min).abs() < 1e-15);
        let push = Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(kappa_rate(1.0, &push, &z, &p) < -20.0);
        // 2.15 N is about where growth stops: (2.154)^3 / 10 = 1.
        let f = Vector6::new(10f64.cbrt(), 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(kappa_rate(0.5, &f, &z, &p).abs() < 1e-12);
    }

    #[test]
    fn projection_keeps_kappa_in_unit_interval() {
        assert_eq!(projected_rate(0.0, -3.0), 0.0);
        assert_eq!(projected_rate(1.0, 3.0), 0.0);
        assert_eq!(step(0.999, 10.0, 1e-3), 1.0);
        assert_eq!(step(0.001, -10.0, 1e-3), 0.0);
    }
}
