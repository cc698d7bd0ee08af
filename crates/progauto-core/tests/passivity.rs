//! Theorem 1 at random states: along the closed loop (36) with `Lambda-dot = C_x + C_x^T`,
//! `dV/dt <= v~^T F_h - (mu_c - 1)/mu_c v~^T D v~` for V of (38), every term computed by
//! the core (fixture, stiffness, damping, tank, and F_tau from the impedance law itself).

use nalgebra::{Matrix6, Vector3, Vector6};
use progauto_core::quaternion as quat;
use progauto_core::{fixture, impedance, passivity, stiffness, tank, Params};
use proptest::prelude::*;

/// dV/dt and the bound, for the state drawn, from the core's `passivity::storage_rate`.
#[allow(clippy::too_many_arguments)]
fn dv_and_bound(
    p: &Params,
    lambda: &Matrix6<f64>,
    c_x: &Matrix6<f64>,
    x_err_p: Vector3<f64>,
    rot: Vector3<f64>,
    v_err: Vector6<f64>,
    kappa: f64,
    x_t: f64,
    f_h: Vector6<f64>,
) -> (f64, f64) {
    let q_e = quat::positive(&quat::exp(&rot));
    let x_err = Vector6::new(x_err_p[0], x_err_p[1], x_err_p[2], q_e[1], q_e[2], q_e[3]);
    // Any reference: the law's feedforward cancels in Lambda v~-dot.
    let v_pd = Vector6::new(0.1, -0.2, 0.05, 0.3, 0.0, -0.1);
    let a_pd = Vector6::new(1.0, 0.5, -0.3, 0.2, 0.1, 0.4);
    let r = passivity::storage_rate(
        p, lambda, c_x, &x_err, &q_e, &v_err, kappa, x_t, &f_h, &v_pd, &a_pd,
    );
    (r.dv_dt, r.bound)
}

fn spd(a: [f64; 36], diag: [f64; 6]) -> Matrix6<f64> {
    let m = Matrix6::from_row_slice(&a);
    m * m.transpose() + Matrix6::from_diagonal(&Vector6::from_column_slice(&diag))
}

fn v3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..r, -r..r, -r..r).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

fn v6(r: f64, w: f64) -> impl Strategy<Value = Vector6<f64>> {
    (v3(r), v3(w)).prop_map(|(a, b)| Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2]))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn theorem_1_holds_at_random_states(
        a in prop::array::uniform32(-1.5..1.5f64),
        a2 in prop::array::uniform4(-1.5..1.5f64),
        diag in prop::array::uniform6(0.01..5.0f64),
        c in prop::array::uniform32(-3.0..3.0f64),
        c2 in prop::array::uniform4(-3.0..3.0f64),
        x_err_p in v3(0.04),
        rot in v3(0.15),
        v_err in v6(0.5, 1.0),
        kappa in prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64],
        x_t in prop_oneof![Just(0.0), Just(10.0), 0.0..0.15f64, 9.85..10.0f64, 0.0..10.0f64],
        f_h in v6(20.0, 3.0),
        fixtures in any::<bool>(),
    ) {
        let mut full = [0.0; 36];
        full[..32].copy_from_slice(&a);
        full[32..].copy_from_slice(&a2);
        let lambda = spd(full, diag);
        let mut cf = [0.0; 36];
        cf[..32].copy_from_slice(&c);
        cf[32..].copy_from_slice(&c2);
        let c_x = Matrix6::from_row_slice(&cf);
        let mut p = Params::default();
        p.fixtures_enabled = fixtures;
        let (dv, bound) = dv_and_bound(&p, &lambda, &c_x, x_err_p, rot, v_err, kappa, x_t, f_h);
        let scale = 1.0 + bound.abs() + dv.abs();
        prop_assert!(dv <= bound + 1e-9 * scale, "dV/dt = {} > bound {}", dv, bound);
    }
}

#[test]
fn a_tank_that_ignores_beta_breaks_the_inequality() {
    // The property test can fail: with beta_r forced to 1 at an empty tank and v > 0 the
    // spring is powered from nothing and dV/dt exceeds the bound.
    let p = Params::default();
    let lambda = Matrix6::identity();
    let c_x = Matrix6::zeros();
    let x_err_p = Vector3::new(0.03, 0.0, 0.0);
    let v_err = Vector6::new(-0.2, 0.0, 0.0, 0.0, 0.0, 0.0); // v = -v~^T K x~ > 0
    let kappa = 1.0;
    let k = stiffness::stiffness_diag(kappa, &p);
    let d = impedance::damping(&k, &lambda, &p);
    let x_err = Vector6::new(x_err_p[0], 0.0, 0.0, 0.0, 0.0, 0.0);
    let fx = fixture::evaluate(&x_err, 1.0, &p);
    let broken = impedance::law(
        &lambda,
        &c_x,
        &d,
        &k,
        &Vector6::zeros(),
        &Vector6::zeros(),
        &v_err,
        &x_err,
        &fx.f_v,
        kappa,
        1.0,
    );
    let power = -v_err.dot(&Vector6::new(k[0] * x_err[0], 0.0, 0.0, 0.0, 0.0, 0.0));
    assert!(power > 0.0);
    let lam_vdot = broken.f_tau - broken.feedforward;
    let dv = v_err.dot(&lam_vdot) + tank::rate(0.0, broken.dissipation, power, &p);
    let bound = -(p.mu_c - 1.0) / p.mu_c * broken.dissipation;
    assert!(dv > bound + 1.0, "{dv} vs {bound}");
    // And the real beta_r at that state is 0.
    let (dv_ok, bound_ok) = dv_and_bound(
        &p,
        &lambda,
        &c_x,
        x_err_p,
        Vector3::zeros(),
        v_err,
        kappa,
        0.0,
        Vector6::zeros(),
    );
    assert!(dv_ok <= bound_ok + 1e-9);
}
