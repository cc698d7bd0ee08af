"""Invariants under hypothesis-generated sequences of measurements, cues and parameter sets
(any set that Params accepts, so the validation itself is put to the test)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import progauto as pa

DT = 0.001


@st.composite
def param_sets(draw: st.DrawFn) -> pa.Params:
    """Random parameter sets; those Params rejects are skipped (the rejection itself is
    the validation under test elsewhere)."""
    kw = {
        "k_t": draw(st.floats(0.0, 5000.0)),
        "k_r": draw(st.floats(0.0, 300.0)),
        "k_vf": draw(st.floats(0.0, 1.0)),
        "r_bar": draw(st.floats(0.005, 0.1)),
        "theta_bar": draw(st.floats(0.02, 1.0)),
        "mu_c": draw(st.floats(1.01, 100.0)),
        "x_bar": draw(st.floats(0.5, 50.0)),
        "delta_t": draw(st.floats(0.01, 0.2)),
        "delta_v": draw(st.floats(0.05, 2.0)),
        "n_y": draw(st.floats(0.0, 200.0)),
        "a_tau": draw(st.floats(1.0, 200.0)),
        "max_speedup": draw(st.floats(1.0, 4.0)),
        "max_phase_accel": draw(st.floats(0.5, 50.0)),
        "f_min": draw(st.floats(0.001, 1.0)),
        "d0_translation": draw(st.floats(0.1, 50.0)),
        "d0_rotation": draw(st.floats(0.01, 5.0)),
        "fixtures_enabled": draw(st.booleans()),
        "passivity_observer": draw(st.booleans()),
        "sync_law": draw(st.sampled_from(["phase_rate", "printed"])),
        "sync_form": draw(st.sampled_from(["projection", "time_offset", "paper"])),
        "sync_torque_compliance": draw(st.floats(0.0, 2.0)),
        "sync_projection_speed_ref": draw(st.floats(0.0, 0.2)),
        "phase_accel_lin": draw(st.sampled_from([0.0, 0.05, 0.2, 2.0])),
        "phase_accel_ang": draw(st.sampled_from([0.0, 0.3, 1.0, 10.0])),
        "ref_accel_lin": draw(st.sampled_from([0.0, 0.05, 1.0, 10.0])),
        "ref_accel_ang": draw(st.sampled_from([0.0, 0.1, 3.0, 30.0])),
        "ref_wrench_force": draw(st.sampled_from([0.0, 0.5, 15.0, 200.0])),
        "ref_wrench_torque": draw(st.sampled_from([0.0, 0.05, 1.5, 20.0])),
        "sync_offset_rate": draw(st.floats(0.0, 50.0)),
        "sync_offset_rate_free": draw(st.floats(0.0, 50.0)),
        "sync_force_compliance": draw(st.floats(0.0, 0.05)),
        "damping_update_period": draw(st.integers(1, 20)),
        "recording_capacity": 4000,
    }
    kw["x_t0"] = draw(st.floats(0.0, 1.0)) * kw["x_bar"]
    try:
        return pa.Params(**kw)
    except pa.ParameterError:
        from hypothesis import reject

        reject()
        raise AssertionError("unreachable")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(
    params=param_sets(),
    seed=st.integers(0, 2**31 - 1),
    steps=st.integers(200, 1500),
    cue_every=st.integers(50, 600),
    push=st.floats(0.0, 80.0),
)
def test_invariants_over_random_sequences(params: pa.Params, seed: int, steps: int, cue_every: int, push: float) -> None:
    rng = np.random.default_rng(seed)
    ctrl = pa.Controller(params)
    ctrl_neg = pa.Controller(params)  # the same sequence, each quaternion's sign random
    p = np.array([0.5, 0.0, 0.3])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    started = False
    for k in range(steps):
        # A random walk of the pose, random twists, wrenches and an SPD Lambda_x.
        p = p + rng.normal(0.0, 5e-4, 3)
        w = rng.normal(0.0, 0.01, 3)
        angle = np.linalg.norm(w)
        dq = np.array([np.cos(angle / 2), *(np.sin(angle / 2) * w / max(angle, 1e-12))])
        q = _unit(np.array([
            dq[0] * q[0] - dq[1:] @ q[1:],
            *(dq[0] * q[1:] + q[0] * dq[1:] + np.cross(dq[1:], q[1:])),
        ]))
        v = rng.normal(0.0, 0.1, 6)
        f_h = rng.normal(0.0, 1.0, 6) + (push if rng.random() < 0.01 else 0.0)
        a = rng.normal(0.0, 1.0, (6, 6))
        lam = a @ a.T + np.diag([2.0, 2.0, 2.0, 0.05, 0.05, 0.05])
        c_x = rng.normal(0.0, 0.5, (6, 6))
        dt = DT * (1.0 + 0.5 * rng.uniform(-1, 1))
        r = ctrl.step(dt, p, q, v, f_h, lam, c_x)
        sign = 1.0 if rng.random() < 0.5 else -1.0
        rn = ctrl_neg.step(dt, p, sign * q, v, f_h, lam, c_x)
        assert 0.0 <= r.kappa <= 1.0
        assert 0.0 <= r.x_t <= params.x_bar
        assert abs(np.linalg.norm(r.q_d) - 1.0) < 1e-12
        assert np.isfinite(r.f_tau).all()
        assert r.d_min_eig > 0.0  # D positive definite (D >= D_0 > 0)
        assert r.observer_debit >= 0.0 and (params.passivity_observer or r.observer_debit == 0.0)
        if r.mode not in ("Idle", "Free"):
            assert r.tau > 0.0 and np.isfinite(r.tau)
            assert r.tau <= r.tau_s / params.delta * (1 + 1e-9) + 1e-12 or params.sync_law == "printed"
        if r.zeta >= 1.0:
            assert np.all(r.f_v == 0.0)
        # -Q anywhere: the same wrench and the same internal signals.
        np.testing.assert_allclose(rn.f_tau, r.f_tau, rtol=1e-9, atol=1e-9)
        assert rn.kappa == r.kappa and rn.x_t == r.x_t
        if not started and k == 5:
            ctrl.start_teaching(2)
            ctrl_neg.start_teaching(2)
            started = True
        if started and k % cue_every == cue_every - 1:
            for c in (ctrl, ctrl_neg):
                try:
                    c.cue()
                except (pa.StateError, pa.DemonstrationError, pa.RecordingFullError):
                    pass
                c.fit_pending()
