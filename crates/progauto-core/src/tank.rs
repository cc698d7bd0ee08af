//! Energy tank (31)-(35) with the smooth functions (A3)-(A6).
//!
//! ```text
//! x_t-dot = mu(x_t)/mu_c v~^T D v~ - beta(x_t, v) v                              (31)
//! v = -v~^T K x~ - kappa v~^T F_v                                              (34)
//! z(y; a, b) = 0 for y <= a, 6c^5 - 15c^4 + 10c^3 with c = (y-a)/(b-a), 1 for y >= b (A3)
//! h(x_t) = 1 - z(x_t; x_bar - delta_t, x_bar)                                    (A4)
//! g(x_t, v) = 1 - z(v; -delta_v, 0)(1 - z(x_t; 0, delta_t))
//!               - (1 - z(v; 0, delta_v)) z(x_t; x_bar - delta_t, x_bar)          (A5)
//! beta_r = (1 - z(v; -delta_v, 0)(1 - z(x_t; 0, delta_t)))
//!          (1 - z(v; -delta_v, 0)(1 - z(v; 0, delta_v)) z(x_t; x_bar - delta_t, x_bar)) (A6)
//! ```
//!
//! (A3) is read with the arguments `(lower, upper)` as DESIGN.md settles. `mu` and `beta`
//! take the values of (32)-(33) at the boundaries ('or' in (33)). The level is integrated
//! with explicit Euler and kept in `[0, x_bar]`.

use crate::params::Params;

/// The smooth step (A3): 0 below `lo`, 1 above `hi`, quintic in between.
#[inline]
#[must_use]
pub fn smooth_step(y: f64, lo: f64, hi: f64) -> f64 {
    if y <= lo {
        0.0
    } else if y >= hi {
        1.0
    } else {
        let c = (y - lo) / (hi - lo);
        c * c * c * (10.0 + c * (-15.0 + 6.0 * c))
    }
}

/// `h(x_t)` of (A4).
#[inline]
#[must_use]
pub fn h(x_t: f64, p: &Params) -> f64 {
    1.0 - smooth_step(x_t, p.x_bar - p.delta_t, p.x_bar)
}

/// `g(x_t, v)` of (A5).
#[inline]
#[must_use]
pub fn g(x_t: f64, v: f64, p: &Params) -> f64 {
    let a = smooth_step(v, -p.delta_v, 0.0);
    let b = smooth_step(x_t, 0.0, p.delta_t);
    let c = smooth_step(v, 0.0, p.delta_v);
    let d = smooth_step(x_t, p.x_bar - p.delta_t, p.x_bar);
    1.0 - a * (1.0 - b) - (1.0 - c) * d
}

/// `beta_r(x_t, v)` of (A6).
#[inline]
#[must_use]
pub fn beta_r(x_t: f64, v: f64, p: &Params) -> f64 {
    let a = smooth_step(v, -p.delta_v, 0.0);
    let b = smooth_step(x_t, 0.0, p.delta_t);
    let c = smooth_step(v, 0.0, p.delta_v);
    let d = smooth_step(x_t, p.x_bar - p.delta_t, p.x_bar);
    (1.0 - a * (1.0 - b)) * (1.0 - a * (1.0 - c) * d)
}

/// `mu(x_t)` of (32).
#[inline]
#[must_use]
pub fn mu(x_t: f64, p: &Params) -> f64 {
    if x_t >= p.x_bar {
        0.0
    } else {
        h(x_t, p)
    }
}

/// `beta(x_t, v)` of (33).
#[inline]
#[must_use]
pub fn beta(x_t: f64, v: f64, p: &Params) -> f64 {
    if (x_t >= p.x_bar && v <= 0.0) || (x_t <= 0.0 && v >= 0.0) {
        0.0
    } else {
        g(x_t, v, p)
    }
}

/// `x_t-dot` of (31) for the dissipated power `v~^T D v~` and the stiffness power `v`.
#[inline]
#[must_use]
pub fn rate(x_t: f64, dissipation: f64, v: f64, p: &Params) -> f64 {
    mu(x_t, p) / p.mu_c * dissipation - beta(x_t, v, p) * v
}

/// One Euler step of (31), kept in `[0, x_bar]`.
#[inline]
#[must_use]
pub fn step(x_t: f64, dissipation: f64, v: f64, dt: f64, p: &Params) -> f64 {
    (x_t + dt * rate(x_t, dissipation, v, p)).clamp(0.0, p.x_bar)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// (35): beta_r = beta for v >= 0, beta_r >= beta for v < 0, all in [0, 1].
        #[test]
        fn beta_r_satisfies_35(x_t in 0.0..10.0f64, v in -3.0..3.0f64) {
            let p = Params::default();
            let br = beta_r(x_t, v, &p);
            let b = beta(x_t, v, &p);
            prop_assert!((0.0..=1.0).contains(&br));
            prop_assert!((0.0..=1.0).contains(&b));
            if v >= 0.0 {
                prop_assert!((br - b).abs() < 1e-12, "x_t {} v {}: {} vs {}", x_t, v, br, b);
            } else {
                prop_assert!(br >= b - 1e-12);
            }
            prop_assert!((br - b) * v <= 1e-12);
        }
    }

    #[test]
    fn empty_tank_is_not_drained_full_tank_not_filled() {
        let p = Params::default();
        assert_eq!(beta(0.0, 1.0, &p), 0.0);
        assert_eq!(beta_r(0.0, 1.0, &p), 0.0);
        assert_eq!(mu(p.x_bar, &p), 0.0);
        assert_eq!(beta(p.x_bar, -1.0, &p), 0.0);
        assert_eq!(step(0.0, 0.0, 5.0, 1e-3, &p), 0.0);
        assert_eq!(step(p.x_bar, 100.0, -5.0, 1e-3, &p), p.x_bar);
    }

    #[test]
    fn a6_violates_35_when_x_bar_is_too_small() {
        // The reason Params demands x_bar > 2 delta_t: with the two ramps overlapping,
        // beta_r > beta at small v > 0 (the tank would create energy).
        let mut p = Params::default();
        p.x_bar = 0.15;
        let x_t = 0.075;
        let v = 0.1;
        assert!(beta_r(x_t, v, &p) > beta(x_t, v, &p) + 1e-3);
    }
}
