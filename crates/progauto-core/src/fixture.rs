//! Penetrable virtual fixture (12)-(23): a sphere in SE(3) around the DMP's reference.
//!
//! ```text
//! zeta = |p~|^2 / r_bar^2 + (1 - eta_e) / (1 - cos(theta_bar/2))          (12)
//! U    = 10 zeta^3 - 15 zeta^4 + 6 zeta^5 for zeta <= 1, 1 otherwise       (17)
//! J_U  = dU/dzeta = 30 zeta^2 (1 - zeta)^2 inside, 0 outside               (18)
//! dzeta/dx~ = [2 p~ / m_p; eps_e / (eta_e m_o)]                            (22)
//! F_v  = -k_vf J_U M_6 x~,  M_6 = diag(2/m_p I_3, 1/(2 m_o) I_3)           (23)
//! ```
//!
//! The force pulls toward the reference inside the sphere, vanishes at its centre and
//! on and outside its boundary (so a firm push penetrates it and the person is free).

use nalgebra::Vector6;

use crate::params::Params;

/// The fixture's signals at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixture {
    /// `zeta` of (12), dimensionless.
    pub zeta: f64,
    /// `U` of (17), dimensionless.
    pub u: f64,
    /// `J_U` of (18).
    pub j_u: f64,
    /// `F_v` of (23), N and N m.
    pub f_v: Vector6<f64>,
}

/// `zeta` of (12) from the error `x~ = [p~; eps_e]` and `eta_e >= 0`.
///
/// `zeta >= 0` for a unit error quaternion (`eta_e <= 1`); rounding can give `eta_e` a
/// few ulps above 1 when the robot is on the reference, so the orientation part is
/// clamped at 0 (a negative `zeta` read as outside the sphere: `U` flickered between 0
/// and 1, a 0.1 J jump of the storage (38) per step, on a robot resting on its
/// reference in autonomy; Fig. 8, seed 4).
#[inline]
#[must_use]
pub fn zeta(x_err: &Vector6<f64>, eta_e: f64, p: &Params) -> f64 {
    let pp = x_err[0] * x_err[0] + x_err[1] * x_err[1] + x_err[2] * x_err[2];
    pp / p.m_p() + (1.0 - eta_e).max(0.0) / p.m_o()
}

/// `U(zeta)` of (17).
#[inline]
#[must_use]
pub fn potential(zeta: f64) -> f64 {
    if (0.0..=1.0).contains(&zeta) {
        zeta * zeta * zeta * (10.0 + zeta * (-15.0 + 6.0 * zeta))
    } else {
        1.0
    }
}

/// `J_U(zeta) = dU/dzeta` of (18).
#[inline]
#[must_use]
pub fn potential_gradient(zeta: f64) -> f64 {
    if (0.0..=1.0).contains(&zeta) {
        let a = zeta * (1.0 - zeta);
        30.0 * a * a
    } else {
        0.0
    }
}

/// `dzeta/dx~` of (22).
#[must_use]
pub fn dzeta_dx(x_err: &Vector6<f64>, eta_e: f64, p: &Params) -> Vector6<f64> {
    let a = 2.0 / p.m_p();
    let b = 1.0 / (eta_e * p.m_o());
    Vector6::new(
        a * x_err[0],
        a * x_err[1],
        a * x_err[2],
        b * x_err[3],
        b * x_err[4],
        b * x_err[5],
    )
}

/// Evaluates the fixture: zeta, U, J_U and F_v (zero when fixtures are disabled).
#[must_use]
pub fn evaluate(x_err: &Vector6<f64>, eta_e: f64, p: &Params) -> Fixture {
    let z = zeta(x_err, eta_e, p);
    let u = potential(z);
    let j_u = potential_gradient(z);
    let mut f_v = Vector6::zeros();
    if p.fixtures_enabled && j_u > 0.0 {
        let m6 = p.m6();
        let g = -p.k_vf * j_u;
        for k in 0..6 {
            f_v[k] = g * m6[k] * x_err[k];
        }
    }
    Fixture {
        zeta: z,
        u,
        j_u,
        f_v,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quaternion as quat;
    use nalgebra::Vector3;

    fn err_of(p_err: Vector3<f64>, rot: Vector3<f64>) -> (Vector6<f64>, f64) {
        let qe = quat::positive(&quat::exp(&rot));
        (
            Vector6::new(p_err[0], p_err[1], p_err[2], qe[1], qe[2], qe[3]),
            qe[0],
        )
    }

    #[test]
    fn on_the_reference_the_fixture_is_at_rest_whatever_the_rounding() {
        // eta_e a few ulps above 1 (a quaternion product of nearly equal unit
        // quaternions): zeta, U, J_U and F_v are 0, not "outside the sphere".
        let p = Params::default();
        for eta in [1.0, 1.0 + 4.0 * f64::EPSILON, 1.0 + 1e-14] {
            let fx = evaluate(&Vector6::zeros(), eta, &p);
            assert_eq!(fx.zeta, 0.0, "eta {eta}");
            assert_eq!(fx.u, 0.0, "eta {eta}");
            assert_eq!(fx.j_u, 0.0, "eta {eta}");
            assert_eq!(fx.f_v, Vector6::zeros(), "eta {eta}");
        }
    }

    #[test]
    fn ju_is_the_derivative_of_u() {
        for &z in &[0.05, 0.3, 0.5, 0.77, 0.95] {
            let h = 1e-6;
            let fd = (potential(z + h) - potential(z - h)) / (2.0 * h);
            assert!((fd - potential_gradient(z)).abs() < 1e-8);
        }
        assert_eq!(potential(1.5), 1.0);
        assert_eq!(potential_gradient(1.5), 0.0);
    }

    #[test]
    fn dzeta_matches_finite_differences() {
        let p = Params::default();
        let (x, eta) = err_of(
            Vector3::new(0.004, -0.003, 0.002),
            Vector3::new(0.01, 0.02, -0.015),
        );
        let an = dzeta_dx(&x, eta, &p);
        // zeta as a function of x~ alone: eta_e = sqrt(1 - |eps_e|^2).
        let f = |x: &Vector6<f64>| {
            let e2 = x[3] * x[3] + x[4] * x[4] + x[5] * x[5];
            zeta(x, (1.0 - e2).sqrt(), &p)
        };
        for k in 0..6 {
            let mut xp = x;
            let mut xm = x;
            let h = 1e-7;
            xp[k] += h;
            xm[k] -= h;
            let fd = (f(&xp) - f(&xm)) / (2.0 * h);
            assert!(
                (fd - an[k]).abs() < 1e-5 * (1.0 + an[k].abs()),
                "k={k}: {fd} vs {}",
                an[k]
            );
        }
    }

    #[test]
    fn force_is_minus_kvf_a_transpose_grad_u() {
        // (19) with A of (20) equals (23).
        let p = Params::default();
        let (x, eta) = err_of(
            Vector3::new(0.006, 0.002, -0.001),
            Vector3::new(0.02, -0.01, 0.03),
        );
        let fx = evaluate(&x, eta, &p);
        let grad = dzeta_dx(&x, eta, &p) * fx.j_u;
        let e = Vector3::new(x[3], x[4], x[5]);
        let a_o = (nalgebra::Matrix3::identity() * eta - quat::skew(&e)) * 0.5;
        let mut f19 = Vector6::zeros();
        f19.fixed_rows_mut::<3>(0)
            .copy_from(&(-p.k_vf * grad.fixed_rows::<3>(0)));
        f19.fixed_rows_mut::<3>(3)
            .copy_from(&(-p.k_vf * a_o.transpose() * grad.fixed_rows::<3>(3)));
        assert!((f19 - fx.f_v).norm() < 1e-10 * (1.0 + fx.f_v.norm()));
        // Points toward the reference: F_v . x~ < 0 inside.
        assert!(fx.f_v.dot(&x) < 0.0);
    }

    #[test]
    fn zero_outside_and_at_centre() {
        let p = Params::default();
        let (x, eta) = err_of(Vector3::new(0.03, 0.0, 0.0), Vector3::zeros());
        let f = evaluate(&x, eta, &p);
        assert!(f.zeta > 1.0 && f.u == 1.0 && f.f_v == Vector6::zeros());
        let (x, eta) = err_of(Vector3::zeros(), Vector3::zeros());
        assert_eq!(evaluate(&x, eta, &p).f_v, Vector6::zeros());
    }
}
