"""Faults in the simulated loop, and what the controller does (README, "Safety")."""

from __future__ import annotations

import numpy as np
import pytest

import progauto as pa
from progauto import scenarios
from progauto.dynamics import Dynamics
from progauto.metrics import energy_residuals, run_metrics
from progauto.sim import Faults, SimConfig, simulate

DURATION = 16.5  # one free cycle (seed 4: to 12.9 s at the paper's pace), then guided (to 18.7 s)


def _run(faults: Faults, seed: int = 4, duration: float = DURATION) -> tuple[dict, object]:
    task = scenarios.pick_and_place_task()
    res = simulate(task, SimConfig(seed=seed, duration_s=duration, faults=faults))
    return run_metrics(res), res


def _sane(m: dict, res: object) -> None:
    log = res.log  # type: ignore[attr-defined]
    rows = log.rows[: len(log)]
    assert np.isfinite(rows).all(), "a NaN or inf in the step record"
    assert np.isfinite(res.joint_torque).all()  # type: ignore[attr-defined]
    k = log["kappa"]
    assert ((0.0 <= k) & (k <= 1.0)).all()
    x_t = log["x_t"]
    assert ((0.0 <= x_t) & (x_t <= pa.Params().x_bar)).all()
    ref = log["mode"] >= 2
    assert np.allclose(np.linalg.norm(log["q_d"][ref], axis=1), 1.0, atol=1e-12)


@pytest.fixture(scope="module")
def baseline() -> tuple[dict, object]:
    return _run(Faults())


def test_dropped_cycles_up_to_20(baseline: tuple[dict, object]) -> None:
    """20 lost cycles (the robot repeats its last torque) in the middle of a guided
    segment: the controller resumes with dt = the elapsed 21 ms, no jump in the torque
    beyond what 21 ms of motion explains, and the run stays passive."""
    faults = Faults(dropped_cycles=((13.5, 20), (15.0, 20), (15.7, 5)))
    m, res = _run(faults)
    _sane(m, res)
    assert m["energy_balance_max_J"] <= 0.02
    tau = res.joint_torque
    k = int(round(13.5 / 0.001))
    jump = np.abs(tau[k + 21] - tau[k - 1]).max()
    assert jump < 5.0, f"torque jumped by {jump} N m after the gap"
    assert abs(m["rms_tracking_error_m"] - baseline[0]["rms_tracking_error_m"]) < 2e-3
    # The controller caught up the whole 21 ms: 5 ms after the gap the phase is where the
    # run without the fault has it (mutation: passing the nominal 1 ms after the gap
    # leaves the phase 20 ms behind, a difference the size of `advance`).
    phase, phase_base = res.log["phase"], baseline[1].log["phase"]
    advance = abs(phase_base[k + 25] - phase_base[k + 5])
    assert abs(phase[k + 25] - phase_base[k + 25]) < 0.1 * advance


def test_dt_jitter_50_percent(baseline: tuple[dict, object]) -> None:
    m, res = _run(Faults(dt_jitter=0.5))
    _sane(m, res)
    assert res.step_dt.min() >= 0.0005 - 1e-12 and res.step_dt.max() <= 0.0015 + 1e-12
    assert res.step_dt.std() > 1e-4
    assert m["energy_balance_max_J"] <= 0.02
    assert m["max_tracking_error_m"] < pa.Params().r_bar


def test_wrench_spike_200_n_for_5_ms() -> None:
    """A 200 N reading for 5 ms: kappa is driven down (the cubic force term of (26)), the
    step stays finite, the reference is not disturbed beyond the fixture."""
    m, res = _run(Faults(wrench_spike=(14.5, 200.0, 0.005)), duration=15.5)
    _sane(m, res)
    log = res.log
    k = int(round(14.5 / 0.001))
    assert log["kappa"][k : k + 10].min() == 0.0
    assert np.linalg.norm(log["f_tau"][k : k + 20], axis=1).max() < 100.0
    # The robot is not thrown out of the fixture by it.
    assert np.linalg.norm(log["x_err"][k : k + 500, :3], axis=1).max() < pa.Params().r_bar
    assert m["energy_balance_max_J"] <= 0.02


def test_stale_wrench_estimate() -> None:
    """The estimate freezes for 0.5 s: nothing diverges, and the controller is fed the
    value the sensor read when it froze (it cannot tell a frozen reading from a real one)."""
    m, res = _run(Faults(stale_wrench=(14.0, 0.5)), duration=15.5)
    _sane(m, res)
    f = res.log["f_h"]
    k = int(round(14.0 / 0.001))
    assert np.all(f[k + 1 : k + 498] == f[k + 1])  # frozen (the first index may fall either side of t0)
    # ... at the value the sensor read when it froze (the person is pushing then), not at
    # zero or at some other value: 1 ms before, the reading was within a few mN of it.
    assert np.linalg.norm(f[k + 1, :3]) > 0.1
    assert np.linalg.norm(f[k + 1] - f[k - 1]) < 0.02
    assert m["energy_balance_max_J"] <= 0.02


def test_operator_lets_go_mid_demonstration() -> None:
    """The person lets go in the middle of the second (guided) demonstration, kappa near
    0. The robot carries on along the reference: the damping D acts on v - v'_d, with the
    feedforward, so it is drawn along the DMP, not stopped where it was let go; with no
    force on it kappa rises; the robot comes to rest at the segment's goal. Nothing
    jumps, the record stays sane."""
    t_go = 14.5
    m, res = _run(Faults(let_go_at_s=t_go), duration=19.0)
    _sane(m, res)
    log = res.log
    k = int(round(t_go / 0.001))
    # Nobody pushes: the sensor reads the tare residual only.
    assert np.linalg.norm(log["f_h"][k + 1 :, :3], axis=1).max() < 0.5
    kappa = log["kappa"][k + 1 :]
    assert (np.diff(kappa) >= -1e-12).all(), "kappa fell with nobody pushing"
    assert kappa[-1] > kappa[0] + 0.02
    err = np.linalg.norm(log["x_err"][k:, :3], axis=1)
    assert err.max() < pa.Params().r_bar, "left the fixture after being let go"
    v_end = np.linalg.norm(res.robot_v[-1, :3])
    assert v_end < 0.05, f"still moving at {v_end} m/s"
    # Drawn along: the robot covers the reference's path after the let-go (a robot that
    # stopped where it was let go would cover none of it).
    p_d = log["p_d"][k:]
    ref_travel = np.linalg.norm(p_d[-1] - p_d[0])
    robot_travel = np.linalg.norm(res.robot_p[len(log) - 1] - res.robot_p[k])
    assert ref_travel > 0.05
    assert abs(robot_travel - ref_travel) < 0.1 * ref_travel
    assert m["energy_balance_max_J"] <= 0.02


def test_torque_limits_hold_and_the_accounting_stays_honest() -> None:
    """Per-joint torque and torque-rate limits (1000 N m/s as on common torque-controlled
    arms): they hold, and what they clip is counted as a wrench the controller did not
    command, so the energy balance stays at discretisation level."""
    max_t = np.full(7, 1.5)  # tight, so that the limits do clip
    max_r = np.full(7, 1000.0)
    _, free = _run(Faults(), duration=13.0)
    # Without limits the controller asks for more than the limit: the test can fail.
    assert np.abs(free.controller_torque[1000:]).max() > 1.5
    m, res = _run(Faults(torque_limits=(max_t, max_r)), duration=13.0)
    _sane(m, res)
    ctrl_tau = res.controller_torque[1000:]  # once teaching runs
    assert np.abs(ctrl_tau).max() <= 1.5 + 1e-9
    assert np.abs(np.diff(ctrl_tau, axis=0)).max() <= 1000.0 * 0.001 + 1e-9
    r, keep = energy_residuals(res)
    assert float(np.clip(r[keep], 0, None).sum()) <= 0.02


def test_near_singularity_damped_inverse_and_flag() -> None:
    """At the stretched-out LWR4+ (q = 0: shoulder, elbow and wrist aligned) the task-space
    inverse is damped and flagged; the torque is finite."""
    dyn = Dynamics()
    q = np.zeros(7)
    qd = np.full(7, 0.1)
    t = dyn.compute(q, qd)
    ts = pa.task_space(t.M.copy(), t.C.copy(), t.J.copy(), t.Jdot.copy(), qd)
    assert ts.singular
    assert np.isfinite(ts.lambda_x).all() and np.isfinite(ts.c_x).all()
    c = pa.Controller()
    tau = np.zeros(7)
    c.step_robot(0.001, t.p, t.quat, np.zeros(6), t.M, t.C, t.J, t.Jdot, qd, tau)
    assert np.isfinite(tau).all()
    assert c.last_record().singular


def test_reference_jumping_across_the_fixture_boundary() -> None:
    """The measured pose jumps from the reference to 5 cm off it (outside the 2 cm
    sphere), back to 1.9 cm (inside), then creeps out across the boundary: F_v is zero
    outside, goes continuously to zero at the boundary (J_U(1) = 0), and the commanded
    force stays below the fixture's largest force plus the damping (no spike)."""
    lam = np.diag([3.0, 3.0, 3.0, 0.05, 0.05, 0.05])
    z6 = np.zeros((6, 6))
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    p0 = np.array([0.5, 0.0, 0.3])
    t = np.arange(0, 1.0, 0.001)
    positions = p0 + np.outer(t, [0.1, 0.0, 0.0])
    dmp = pa.CartesianDmp.fit(t, positions, np.tile(q0, (len(t), 1)))
    teacher = pa.Controller()
    teacher.step(0.001, p0, q0, np.zeros(6), np.zeros(6), lam, z6)
    teacher.start_teaching(1)
    for p in positions:
        teacher.step(0.001, p, q0, np.zeros(6), np.zeros(6), lam, z6)
    teacher.cue()
    assert teacher.fit_pending() == 0
    c = pa.Controller()
    c.load_skill_json(teacher.skill_json())
    c.step(0.001, p0, q0, np.zeros(6), np.zeros(6), lam, z6)
    c.start_teaching(1)
    assert c.mode == "Guided"
    p_d = p0.copy()
    rows = []
    for k in range(800):
        if k < 200:
            off = 0.0
        elif k < 400:
            off = 0.05
        elif k < 600:
            off = 0.019
        else:
            off = 0.0195 + (k - 600) * 0.001 / 200  # 19.5 -> 20.5 mm
        # Offset across the path from where the reference is (the pose follows it).
        r = c.step(0.001, p_d + np.array([0.0, off, 0.0]), q0, np.zeros(6), np.zeros(6), lam, z6)
        p_d = np.array(r.p_d)
        rows.append(
            (
                r.zeta,
                np.linalg.norm(r.f_v[:3]),
                np.linalg.norm(r.f_tau[:3]),
                off,
                np.linalg.norm(r.v_err[:3]),
                np.linalg.norm(r.feedforward[:3]),
                r.kappa,
                np.linalg.norm(r.x_err[:3]),
            )
        )
    arr = np.array(rows)
    assert np.isfinite(arr).all()
    zeta, fv, ftau, v_err, ff = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 4], arr[:, 5]
    assert (zeta[210:400] > 1.0).all() and (zeta[410:600] < 1.0).all()  # out, then in
    assert (fv[zeta >= 1.0] == 0.0).all()
    assert fv[410:600].min() > 0.1  # inside, the fixture pulls
    # -> 0 at the boundary, as (1 - zeta)^2: |F_v| = k_vf J_U |M_6 x~| with
    # J_U = 30 zeta^2 (1 - zeta)^2 and |M_6 x~| <= 5000 * 0.0205, so
    # |F_v| <= 0.1 * 30 * 102.5 (1 - zeta)^2 (no step at zeta = 1).
    near = (zeta > 0.99) & (zeta < 1.0)
    assert near.sum() >= 5
    assert (fv[near] <= 0.1 * 30.0 * 102.5 * (1.0 - zeta[near]) ** 2 + 1e-12).all()
    assert fv[near].min() < 1e-3
    # The fixture never exceeds its largest force, k_vf max(J_U) |M_6 x~| =
    # 0.1 * 1.875 * 5000 * r_bar / sqrt(2) = 13.3 N (at zeta = 1/2).
    assert fv.max() < 13.3
    # No spike: at every step the commanded force is explained by (30)'s terms, the
    # fixture, the damping on v~ (D = D_0 + sqrt(kappa) G, G = 2 zeta sqrt(k_T Lambda)
    # for this diagonal Lambda; kappa stays below 1e-3 here), the stiffness kappa K |x~|
    # and the feedforward. Measured: 2.2 N at most, against 13.3 + 1 N for any state.
    kappa, x_err = arr[:, 6], arr[:, 7]
    prm = pa.Params()
    g = 2.0 * prm.damping_ratio * np.sqrt(prm.k_t * 3.0)
    damping = (prm.d0_translation + np.sqrt(kappa) * g) * v_err
    assert (ftau <= fv + damping + kappa * prm.k_t * x_err + ff + 0.01).all()
