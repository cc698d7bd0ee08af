//! The impedance law (30), its damping design, and the reference velocity `v'_d`.
//!
//! ```text
//! F_tau = Lambda_x v'_d-dot + C_x v'_d - D v~ - beta_r K x~ + (1 - kappa beta_r) F_v  (30)
//! v~ = v - v'_d,  v'_d = [p_d-dot; omega'_d],  [0, omega'_d] = Q_e [0, omega_d] Q_e^-1
//! d/dt omega'_d = R(Q_e) omega_d-dot + omega x omega'_d
//! ```
//!
//! The last line follows from `R_e = R R_d^T`, `R_e-dot = S(omega) R_e - R_e S(omega_d)`:
//! the `R_e S(omega_d) omega_d` term vanishes. `omega` is the measured angular velocity.
//!
//! `D` is designed by double diagonalisation for the pair `(K, Lambda_x)` (Albu-Schaeffer
//! et al., ref. 35 of the paper): with `Lambda_x = L L^T` and
//! `L^-1 K L^-T = V diag(k_i) V^T`, `D = 2 zeta_d L V diag(sqrt(k_i)) V^T L^T + D_0`, i.e.
//! critically damped (`zeta_d = 1`) in every modal direction of the task-space inertia.
//! The floor `D_0` keeps `D` positive definite at `kappa = 0` (strict output passivity (42)
//! needs `lambda_min(D) > 0`).

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector3, Vector6};

use crate::params::Params;
use crate::quaternion::{self as quat, Quat};

/// `D_0` as a diagonal.
#[must_use]
pub fn d0(p: &Params) -> Matrix6<f64> {
    Matrix6::from_diagonal(&Vector6::new(
        p.d0_translation,
        p.d0_translation,
        p.d0_translation,
        p.d0_rotation,
        p.d0_rotation,
        p.d0_rotation,
    ))
}

/// Critical damping for `(K, Lambda_x)` by double diagonalisation, plus `D_0`.
///
/// `k_diag` is the diagonal of `K` (24); `lambda` must be symmetric positive definite
/// (checked by the caller). Returns `D_0` alone if the Cholesky factorisation fails.
#[must_use]
pub fn damping(k_diag: &[f64; 6], lambda: &Matrix6<f64>, p: &Params) -> Matrix6<f64> {
    let floor = d0(p);
    if k_diag.iter().all(|&k| k <= 0.0) {
        return floor;
    }
    let Some(chol) = lambda.cholesky() else {
        return floor;
    };
    let l = chol.l();
    // A = L^-1 K L^-T (symmetric, positive semi-definite).
    let Some(l_inv) = l.try_inverse() else {
        return floor;
    };
    let k = Matrix6::from_diagonal(&Vector6::from_column_slice(k_diag));
    let mut a = l_inv * k * l_inv.transpose();
    a = (a + a.transpose()) * 0.5;
    let eig = SymmetricEigen::new(a);
    let sq = eig
        .eigenvalues
        .map(|e| e.max(0.0).sqrt() * 2.0 * p.damping_ratio);
    let v = eig.eigenvectors;
    let lv = l * v;
    let mut d = lv * Matrix6::from_diagonal(&sq) * lv.transpose();
    d = (d + d.transpose()) * 0.5;
    d + floor
}

/// `v'_d` and its time derivative from the DMP reference `(v_d, v_d-dot)`, the
/// orientation error `Q_e` and the measured angular velocity `omega`.
#[must_use]
pub fn reference_velocity(
    v_d: &Vector6<f64>,
    a_d: &Vector6<f64>,
    q_e: &Quat,
    omega: &Vector3<f64>,
) -> (Vector6<f64>, Vector6<f64>) {
    let w_d = Vector3::new(v_d[3], v_d[4], v_d[5]);
    let wd_dot = Vector3::new(a_d[3], a_d[4], a_d[5]);
    let w_p = quat::rotate(q_e, &w_d);
    let w_p_dot = quat::rotate(q_e, &wd_dot) + omega.cross(&w_p);
    (
        Vector6::new(v_d[0], v_d[1], v_d[2], w_p[0], w_p[1], w_p[2]),
        Vector6::new(a_d[0], a_d[1], a_d[2], w_p_dot[0], w_p_dot[1], w_p_dot[2]),
    )
}

/// `A(x~)` of (20), which maps `v~` to `x~-dot` (21).
#[must_use]
pub fn a_matrix(q_e: &Quat) -> Matrix6<f64> {
    let e = quat::eps(q_e);
    let lower = (Matrix3::identity() * q_e[0] - quat::skew(&e)) * 0.5;
    let mut a = Matrix6::identity();
    a.fixed_view_mut::<3, 3>(3, 3).copy_from(&lower);
    a
}

/// The terms of (30) at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTerms {
    /// `F_tau` of (30).
    pub f_tau: Vector6<f64>,
    /// Feedforward `Lambda_x v'_d-dot + C_x v'_d`.
    pub feedforward: Vector6<f64>,
    /// Power `v` of (34), W.
    pub power: f64,
    /// Dissipated power `v~^T D v~`, W.
    pub dissipation: f64,
}

/// Evaluates (30) and (34).
#[allow(clippy::too_many_arguments)]
#[must_use]
pub fn law(
    lambda: &Matrix6<f64>,
    c_x: &Matrix6<f64>,
    d: &Matrix6<f64>,
    k_diag: &[f64; 6],
    v_pd: &Vector6<f64>,
    a_pd: &Vector6<f64>,
    v_err: &Vector6<f64>,
    x_err: &Vector6<f64>,
    f_v: &Vector6<f64>,
    kappa: f64,
    beta_r: f64,
) -> LawTerms {
    let feedforward = lambda * a_pd + c_x * v_pd;
    let dv = d * v_err;
    let mut kx = Vector6::zeros();
    for i in 0..6 {
        kx[i] = k_diag[i] * x_err[i];
    }
    let f_tau = feedforward - dv - kx * beta_r + f_v * (1.0 - kappa * beta_r);
    let power = -v_err.dot(&kx) - kappa * v_err.dot(f_v);
    LawTerms {
        f_tau,
        feedforward,
        power,
        dissipation: v_err.dot(&dv),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(seed: u64) -> Matrix6<f64> {
        // Deterministic SPD matrix.
        let mut s = seed;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let a = Matrix6::from_fn(|_, _| r());
        a * a.transpose() + Matrix6::identity() * 0.5
    }

    #[test]
    fn damping_is_critical_in_modal_coordinates() {
        let p = Params::default();
        let lambda = spd(3);
        let k = [1000.0, 1500.0, 2000.0, 50.0, 80.0, 100.0];
        let d = damping(&k, &lambda, &p) - d0(&p);
        // In modal coordinates Q (Lambda = Q^T Q, K = Q^T diag(k_i) Q) D is 2 sqrt(k_i).
        let l = lambda.cholesky().unwrap().l();
        let li = l.try_inverse().unwrap();
        let km = Matrix6::from_diagonal(&Vector6::from_column_slice(&k));
        let eig = SymmetricEigen::new(li * km * li.transpose());
        let modal = eig.eigenvectors.transpose() * li * d * li.transpose() * eig.eigenvectors;
        for i in 0..6 {
            assert!((modal[(i, i)] - 2.0 * eig.eigenvalues[i].sqrt()).abs() < 1e-8);
        }
        // Positive definite, and D_0 alone at kappa = 0.
        assert!(damping(&k, &lambda, &p).cholesky().is_some());
        assert_eq!(damping(&[0.0; 6], &lambda, &p), d0(&p));
    }

    #[test]
    fn a_matrix_maps_velocity_error_to_error_rate() {
        // (21) by finite differences: Q(t) = exp(t/2 w) Q0, Q_d(t) = exp(t/2 w_d) Q_d0.
        let q0 = quat::exp(&Vector3::new(0.1, 0.2, -0.1));
        let qd0 = quat::exp(&Vector3::new(-0.05, 0.1, 0.05));
        let w = Vector3::new(0.3, -0.4, 0.2);
        let w_d = Vector3::new(-0.2, 0.1, 0.5);
        let p_dot = Vector3::new(0.1, 0.0, -0.2);
        let pd_dot = Vector3::new(0.0, 0.3, 0.1);
        let err = |h: f64| {
            let q = quat::mul(&quat::exp(&(w * (h / 2.0))), &q0);
            let qd = quat::mul(&quat::exp(&(w_d * (h / 2.0))), &qd0);
            let e = quat::error(&q, &qd);
            let pt = (p_dot - pd_dot) * h;
            Vector6::new(pt[0], pt[1], pt[2], e[1], e[2], e[3])
        };
        let h = 1e-6;
        let fd = (err(h) - err(-h)) / (2.0 * h);
        let qe = quat::error(&q0, &qd0);
        let v_d = Vector6::new(pd_dot[0], pd_dot[1], pd_dot[2], w_d[0], w_d[1], w_d[2]);
        let (v_pd, _) = reference_velocity(&v_d, &Vector6::zeros(), &qe, &w);
        let v = Vector6::new(p_dot[0], p_dot[1], p_dot[2], w[0], w[1], w[2]);
        let an = a_matrix(&qe) * (v - v_pd);
        assert!((fd - an).norm() < 1e-8, "{fd} vs {an}");
    }

    #[test]
    fn reference_velocity_derivative_matches_finite_differences() {
        // Q(t) = exp(t/2 w) Q0 (constant w); Q_d(t) = exp(t/2 w_d(t)) ... use a rotating
        // w_d(t) = w_d0 + t a_d and integrate Q_d with small steps for the FD.
        let q0 = quat::exp(&Vector3::new(0.2, -0.1, 0.15));
        let qd0 = quat::exp(&Vector3::new(-0.1, 0.05, 0.1));
        let w = Vector3::new(0.5, -0.2, 0.3);
        let wd0 = Vector3::new(-0.3, 0.4, 0.2);
        let ad = Vector3::new(0.7, -0.5, 0.9);
        let omega_prime = |h: f64| {
            // Integrate Q_d over [0, h] with 1000 exp-map substeps (exact for the FD's order).
            let n = 1000;
            let dt = h / n as f64;
            let mut qd = qd0;
            for k in 0..n {
                let wd = wd0 + ad * (dt * (k as f64 + 0.5));
                qd = quat::mul(&quat::exp(&(wd * (dt / 2.0))), &qd);
            }
            let q = quat::mul(&quat::exp(&(w * (h / 2.0))), &q0);
            let qe = quat::error(&q, &qd);
            let wd = wd0 + ad * h;
            let v_d = Vector6::new(0.0, 0.0, 0.0, wd[0], wd[1], wd[2]);
            reference_velocity(&v_d, &Vector6::zeros(), &qe, &w).0
        };
        let h = 1e-5;
        let fd = (omega_prime(h) - omega_prime(-h)) / (2.0 * h);
        let qe = quat::error(&q0, &qd0);
        let v_d = Vector6::new(0.0, 0.0, 0.0, wd0[0], wd0[1], wd0[2]);
        let a_d = Vector6::new(0.0, 0.0, 0.0, ad[0], ad[1], ad[2]);
        let (_, an) = reference_velocity(&v_d, &a_d, &qe, &w);
        assert!((fd - an).norm() < 1e-6, "{fd} vs {an}");
    }
}
