//! Unit quaternions `[w, x, y, z]` = `[eta, eps]` (the paper's and MuJoCo's order).
//!
//! * product `a * b`, inverse (conjugate for unit quaternions);
//! * `log(Q) = arccos(eta) eps / |eps|` (appendix A): the **half** angle times the axis;
//! * `exp(v) = [cos|v|, sin|v| v/|v|]`, its inverse, used by (A1);
//! * `J_Q` of (5) and the error (10)-(11) with the sign chosen so that `eta_e >= 0`.
//!
//! `Q` and `-Q` are the same orientation: every function that returns an orientation
//! *difference* picks the representative with a non-negative scalar part, so `-Q` given
//! anywhere gives the same result.

use nalgebra::{Matrix3, SMatrix, Vector3, Vector4};

/// A quaternion `[w, x, y, z]`.
pub type Quat = Vector4<f64>;

/// Tolerance on `| |Q| - 1 |` accepted from callers.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// The identity rotation.
#[must_use]
pub fn identity() -> Quat {
    Quat::new(1.0, 0.0, 0.0, 0.0)
}

/// Scalar part `eta`.
#[inline]
#[must_use]
pub fn eta(q: &Quat) -> f64 {
    q[0]
}

/// Vector part `eps`.
#[inline]
#[must_use]
pub fn eps(q: &Quat) -> Vector3<f64> {
    Vector3::new(q[1], q[2], q[3])
}

/// Builds `[eta, eps]`.
#[inline]
#[must_use]
pub fn from_parts(eta: f64, eps: &Vector3<f64>) -> Quat {
    Quat::new(eta, eps[0], eps[1], eps[2])
}

/// Skew-symmetric matrix `S(v)` with `S(v) u = v x u`.
#[inline]
#[must_use]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// Quaternion product `a * b`.
#[inline]
#[must_use]
pub fn mul(a: &Quat, b: &Quat) -> Quat {
    let (ea, va) = (a[0], eps(a));
    let (eb, vb) = (b[0], eps(b));
    from_parts(ea * eb - va.dot(&vb), &(ea * vb + eb * va + va.cross(&vb)))
}

/// Conjugate `[eta, -eps]`, the inverse of a unit quaternion.
#[inline]
#[must_use]
pub fn conj(q: &Quat) -> Quat {
    Quat::new(q[0], -q[1], -q[2], -q[3])
}

/// Inverse `Q^-1 = conj(Q) / |Q|^2`.
#[inline]
#[must_use]
pub fn inv(q: &Quat) -> Quat {
    conj(q) / q.norm_squared()
}

/// The representative of `q` with a non-negative scalar part.
#[inline]
#[must_use]
pub fn positive(q: &Quat) -> Quat {
    if q[0] < 0.0 {
        -q
    } else {
        *q
    }
}

/// Logarithmic map of appendix A: `log(Q) = arccos(eta) eps/|eps|`, `0` for `eps = 0`.
///
/// Returns the half rotation angle times the unit axis. Computed with `atan2` so that it
/// stays accurate near the identity (where `arccos` loses half the digits).
#[inline]
#[must_use]
pub fn log(q: &Quat) -> Vector3<f64> {
    let e = eps(q);
    let n = e.norm();
    if n < 1e-300 {
        return Vector3::zeros();
    }
    let half_angle = n.atan2(q[0]);
    e * (half_angle / n)
}

/// `log` of the representative with `eta >= 0`: half angle in `[0, pi/2]`.
#[inline]
#[must_use]
pub fn log_shortest(q: &Quat) -> Vector3<f64> {
    log(&positive(q))
}

/// Exponential map, inverse of [`log`]: `exp(v) = [cos|v|, sin|v| v/|v|]`.
#[inline]
#[must_use]
pub fn exp(v: &Vector3<f64>) -> Quat {
    let n = v.norm();
    if n < 1e-8 {
        // Taylor: sin(n)/n = 1 - n^2/6, cos(n) = 1 - n^2/2 (error O(n^4) < 1e-32).
        let s = 1.0 - n * n / 6.0;
        let c = 1.0 - n * n / 2.0;
        let q = from_parts(c, &(v * s));
        return q / q.norm();
    }
    from_parts(n.cos(), &(v * (n.sin() / n)))
}

/// `J_Q(Q)` of (5): `[-eps^T; eta I_3 - S(eps)]`, so that `Q-dot = 1/2 J_Q(Q) omega`.
#[must_use]
pub fn jq(q: &Quat) -> SMatrix<f64, 4, 3> {
    let e = eps(q);
    let lower = Matrix3::identity() * q[0] - skew(&e);
    let mut m = SMatrix::<f64, 4, 3>::zeros();
    m.fixed_view_mut::<1, 3>(0, 0).copy_from(&(-e.transpose()));
    m.fixed_view_mut::<3, 3>(1, 0).copy_from(&lower);
    m
}

/// Orientation error (10)-(11): `Q_e = Q * Q_d^-1 = [Q^T Q_d, J_Q(Q_d)^T Q]`, with the sign
/// of `Q` chosen so that `eta_e >= 0` (the shorter way round).
#[inline]
#[must_use]
pub fn error(q: &Quat, q_d: &Quat) -> Quat {
    positive(&mul(q, &conj(q_d)))
}

/// Rotates `v` by the unit quaternion `q`: `q * [0, v] * q^-1`.
#[inline]
#[must_use]
pub fn rotate(q: &Quat, v: &Vector3<f64>) -> Vector3<f64> {
    let e = eps(q);
    let t = 2.0 * e.cross(v);
    v + q[0] * t + e.cross(&t)
}

/// Checks that `q` is finite and of unit norm within [`UNIT_TOLERANCE`].
pub fn check_unit(argument: &'static str, q: &Quat) -> crate::Result<()> {
    crate::error::check_finite(argument, q.as_slice())?;
    let norm = q.norm();
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(crate::Error::NonUnitQuaternion { argument, norm });
    }
    Ok(())
}

/// Geodesic angle between two orientations, `theta_e` in `[0, pi]` (appendix B).
#[inline]
#[must_use]
pub fn angle_between(a: &Quat, b: &Quat) -> f64 {
    2.0 * log_shortest(&mul(a, &conj(b))).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unit(a: f64, b: f64, c: f64, d: f64) -> Quat {
        let q = Quat::new(a, b, c, d);
        q / q.norm()
    }

    fn arb_quat() -> impl Strategy<Value = Quat> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("non-degenerate", |(a, b, c, d)| {
                a * a + b * b + c * c + d * d > 1e-2
            })
            .prop_map(|(a, b, c, d)| unit(a, b, c, d))
    }

    #[test]
    fn product_matches_rotation_composition() {
        let a = exp(&Vector3::new(0.3, -0.2, 0.1));
        let b = exp(&Vector3::new(-0.1, 0.4, 0.25));
        let v = Vector3::new(0.2, -1.0, 0.5);
        let lhs = rotate(&mul(&a, &b), &v);
        let rhs = rotate(&a, &rotate(&b, &v));
        assert!((lhs - rhs).norm() < 1e-14);
    }

    #[test]
    fn exp_of_half_angle_is_rotation_by_angle() {
        // exp((theta/2) z) rotates x to (cos theta, sin theta, 0).
        let theta = 0.7_f64;
        let q = exp(&Vector3::new(0.0, 0.0, theta / 2.0));
        let r = rotate(&q, &Vector3::x());
        assert!((r - Vector3::new(theta.cos(), theta.sin(), 0.0)).norm() < 1e-15);
    }

    #[test]
    fn jq_gives_quaternion_derivative() {
        // Q(t) = exp(t/2 w) Q0 has Q-dot = 1/2 [0, w] * Q = 1/2 J_Q(Q) w.
        let q0 = unit(0.4, -0.3, 0.8, 0.2);
        let w = Vector3::new(0.5, -1.2, 0.3);
        let h = 1e-6;
        let qp = mul(&exp(&(w * (h / 2.0))), &q0);
        let qm = mul(&exp(&(w * (-h / 2.0))), &q0);
        let fd = (qp - qm) / (2.0 * h);
        let an = jq(&q0) * w * 0.5;
        assert!((fd - an).norm() < 1e-9, "{fd} vs {an}");
    }

    proptest! {
        #[test]
        fn log_exp_roundtrip(q in arb_quat()) {
            let back = exp(&log(&q));
            prop_assert!((back - q).norm() < 1e-12);
        }

        #[test]
        fn error_formula_11_and_sign(q in arb_quat(), qd in arb_quat()) {
            let e = error(&q, &qd);
            prop_assert!(e[0] >= 0.0);
            // (11): eta_e = Q^T Q_d, eps_e = J_Q(Q_d)^T Q, up to the common sign.
            let sign = if q.dot(&qd) < 0.0 { -1.0 } else { 1.0 };
            prop_assert!((e[0] - sign * q.dot(&qd)).abs() < 1e-12);
            let eps11 = jq(&qd).transpose() * q * sign;
            prop_assert!((eps(&e) - eps11).norm() < 1e-12);
            // -Q anywhere gives the same error.
            prop_assert!((error(&-q, &qd) - e).norm() < 1e-15);
            prop_assert!((error(&q, &-qd) - e).norm() < 1e-15);
        }

        #[test]
        fn log_shortest_is_at_most_quarter_turn(q in arb_quat()) {
            let l = log_shortest(&q);
            prop_assert!(l.norm() <= std::f64::consts::FRAC_PI_2 + 1e-12);
            prop_assert!((log_shortest(&-q) - l).norm() < 1e-15);
        }
    }
}
