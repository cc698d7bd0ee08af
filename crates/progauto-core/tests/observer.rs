//! The passivity observer (`Params::passivity_observer`) on a teaching session of a rigid
//! body: the discrete energy balance of DESIGN.md, computed from the controller's own
//! outputs, without and with the observer.

mod common;

use common::*;
use progauto_core::{Controller, Output, Params};

/// A coarse period, so that the discretisation residual is well above rounding.
const DT: f64 = 4e-3;

/// DESIGN.md's per-step residuals, in the cycles with a reference, `r_k = V_(k+1) - V_k - v~_k^T F_h,k dt + (1 - 1/mu_c)
/// v~_k^T D_k v~_k dt` over the cycles whose labels (mode, segment, cycle) do not change
/// between `k - 1` and `k + 1` (the metric's mask: V jumps at segment starts by design).
fn residuals(out: &[Output], mu_c: f64) -> Vec<f64> {
    let label = |o: &Output| (o.mode, o.segment, o.cycle);
    let mut r = Vec::new();
    for k in 1..out.len() - 1 {
        let (a, b, c) = (&out[k - 1], &out[k], &out[k + 1]);
        // Free (the first demonstration) and Idle have no reference: the tank, and with it
        // the observer, is untouched there (DESIGN.md).
        if label(a) != label(b) || label(b) != label(c) || matches!(b.mode.name(), "Idle" | "Free")
        {
            continue;
        }
        r.push(
            c.storage - b.storage - b.v_err.dot(&b.f_h) * DT
                + (1.0 - 1.0 / mu_c) * b.dissipation * DT,
        );
    }
    r
}

fn positive_sum(r: &[f64]) -> f64 {
    r.iter().map(|v| v.max(0.0)).sum()
}

#[test]
fn the_observer_pays_the_discrete_residual_from_the_tank() {
    let off = teach_at(
        Controller::new(Params::default()).unwrap(),
        250.0,
        30.0,
        true,
        DT,
    );
    let p = Params {
        passivity_observer: true,
        ..Params::default()
    };
    let mu_c = p.mu_c;
    let on = teach_at(Controller::new(p).unwrap(), 250.0, 30.0, true, DT);

    let r_off = residuals(&off.outputs, mu_c);
    let r_on = residuals(&on.outputs, mu_c);
    let (e_off, e_on) = (positive_sum(&r_off), positive_sum(&r_on));
    let debits: f64 = on.outputs.iter().map(|o| o.observer_debit).sum();
    eprintln!("positive residuals {e_off:e} J without the observer, {e_on:e} J with it; debited {debits:e} J");
    // Without the observer the sampled loop leaves positive residuals (the test can fail:
    // the session makes some); with it, what is left is rounding.
    assert!(
        e_off > 1e-7,
        "no residual without the observer: {e_off:e} J"
    );
    assert!(e_on < 1e-6 * e_off, "{e_on:e} J left with the observer");
    assert!(off.outputs.iter().all(|o| o.observer_debit == 0.0));

    // What it took is logged, non-negative, about what the loop without it left, and the
    // tank never goes below 0.
    assert!(on
        .outputs
        .iter()
        .all(|o| o.observer_debit >= 0.0 && o.x_t >= 0.0));
    assert!(
        debits > 0.5 * e_off && debits < 2.0 * e_off,
        "{debits:e} J against {e_off:e} J"
    );

    // The session still hands over: the debit is small against the tank.
    assert!(on.autonomy_cycle.is_some(), "no autonomy with the observer");
}
