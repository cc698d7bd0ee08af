"""Tests of the simulated operator (progauto.operator) and its minimum-jerk trajectories
(progauto.trajectory). Pure numpy: no compiled core, no MuJoCo."""

from __future__ import annotations

import math
from typing import Callable, List, Optional, Tuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from progauto.operator import (
    OFF,
    PUSHING,
    Modification,
    Operator,
    OperatorParamError,
    OperatorParams,
    Segment,
    Task,
)
from progauto.trajectory import (
    MinJerkPath,
    min_jerk_fractions,
    min_jerk_profile,
    min_jerk_via_times,
    quat_angle,
    quat_conj,
    quat_mul,
    quat_to_rotvec,
    rotvec_to_quat,
)
from progauto.trajectory import _spline_jerk_cost

# ----------------------------------------------------------------------------- helpers


def same_orientation(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.all(quat_angle(a, b) < tol))


def fd_omega(path: MinJerkPath, t: np.ndarray, h: float = 1e-6) -> np.ndarray:
    _, q1 = path.pose(t + h)
    _, q0 = path.pose(t - h)
    return quat_to_rotvec(quat_mul(q1, quat_conj(q0))) / (2 * h)


@st.composite
def via_sets(draw: st.DrawFn) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = draw(st.integers(min_value=2, max_value=6))
    durs = draw(st.lists(st.floats(0.2, 2.0), min_size=n - 1, max_size=n - 1))
    times = np.concatenate([[0.0], np.cumsum(durs)]) + draw(st.floats(-5.0, 5.0))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    pos = rng.normal(scale=0.3, size=(n, 3))
    q0 = rotvec_to_quat(rng.normal(size=3))
    rel = rng.normal(size=(n, 3))
    rel *= (rng.uniform(0.0, 1.5, size=n) / np.maximum(np.linalg.norm(rel, axis=1), 1e-9))[:, None]
    rel[0] = 0.0
    quat = quat_mul(rotvec_to_quat(rel), q0)
    quat *= rng.choice([-1.0, 1.0], size=(n, 1))  # signs need not be consistent
    return times, pos, quat


# ----------------------------------------------------------------- min-jerk trajectory


def test_min_jerk_profile_rest_to_rest() -> None:
    x, xd, xdd = min_jerk_profile(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(x, [0.0, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(xd[[0, 2]], 0.0, atol=1e-15)
    np.testing.assert_allclose(xdd[[0, 2]], 0.0, atol=1e-15)
    assert xd[1] == pytest.approx(1.875)  # peak speed of the 10-15-6 profile


@pytest.mark.parametrize("stop_at_via", [False, True])
@settings(max_examples=40, deadline=None)
@given(vs=via_sets())
def test_path_hits_vias_rests_at_ends_and_derivatives_match_fd(
    stop_at_via: bool, vs: Tuple[np.ndarray, np.ndarray, np.ndarray]
) -> None:
    times, pos, quat = vs
    path = MinJerkPath(times, pos, quat, stop_at_via=stop_at_via)
    p, q, tw, acc = path.evaluate(times)
    np.testing.assert_allclose(p, pos, atol=1e-9)
    assert same_orientation(q, quat, 1e-8)
    # at rest at both ends (velocity and acceleration), and before/after
    for k in (0, -1):
        np.testing.assert_allclose(tw[k], 0.0, atol=1e-9)
        np.testing.assert_allclose(acc[k], 0.0, atol=1e-8)
    out = path.evaluate(np.array([times[0] - 1.0, times[-1] + 1.0]))
    np.testing.assert_allclose(out[0], pos[[0, -1]], atol=1e-9)
    np.testing.assert_allclose(out[2], 0.0, atol=0)
    if stop_at_via:
        np.testing.assert_allclose(tw, 0.0, atol=1e-9)
    # unit norm everywhere
    ts = np.linspace(times[0], times[-1], 397)[1:-1]
    # (finite differences straddling a via time see the jump of the jerk in stop_at_via)
    ts = ts[np.min(np.abs(ts[:, None] - times[None, :]), axis=1) > 1e-4]
    p, q, tw, acc = path.evaluate(ts)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    # velocity, angular velocity (world frame), acceleration versus finite differences
    h = 1e-6
    vfd = (path.pose(ts + h)[0] - path.pose(ts - h)[0]) / (2 * h)
    scale_v = 1.0 + np.abs(tw).max()
    np.testing.assert_allclose(tw[:, :3], vfd, atol=2e-6 * scale_v)
    np.testing.assert_allclose(tw[:, 3:], fd_omega(path, ts, h), atol=2e-6 * scale_v)
    afd = (path.velocity(ts + h) - path.velocity(ts - h)) / (2 * h)
    np.testing.assert_allclose(acc, afd, atol=2e-5 * (1.0 + np.abs(acc).max()))
    # the per-step sampler agrees with the vectorised evaluation
    smp = np.array([path.sample(float(x)) for x in ts[::7]])
    np.testing.assert_allclose(smp[:, :3], p[::7], atol=1e-12)
    np.testing.assert_allclose(smp[:, 3:7], q[::7], atol=1e-12)
    np.testing.assert_allclose(smp[:, 7:], tw[::7], atol=1e-9 * scale_v)


def test_spline_does_not_stop_at_via_points_and_is_smooth_across_them() -> None:
    times = np.array([0.0, 1.0, 2.2, 3.0])
    pos = np.array([[0, 0, 0], [0.3, 0.1, 0], [0.5, 0.4, 0.1], [0.4, 0.6, 0.0]], float)
    quat = rotvec_to_quat(np.array([[0, 0, 0], [0, 0, 0.4], [0.2, 0, 0.6], [0, 0.1, 0.9]]))
    path = MinJerkPath(times, pos, quat)
    _, _, tw, _ = path.evaluate(times[1:-1])
    assert np.all(np.linalg.norm(tw[:, :3], axis=1) > 0.05)  # passes through, does not stop
    assert np.all(np.linalg.norm(tw[:, 3:], axis=1) > 0.05)
    eps = 1e-7
    for tk in times[1:-1]:
        l = path.evaluate(np.array([tk - eps]))
        r = path.evaluate(np.array([tk + eps]))
        np.testing.assert_allclose(l[2], r[2], atol=1e-5)  # velocity continuous
        np.testing.assert_allclose(l[3], r[3], atol=1e-5)  # acceleration continuous


def test_collinear_vias_reproduce_a_single_min_jerk_segment() -> None:
    a, b = np.array([0.1, -0.2, 0.3]), np.array([0.6, 0.2, 0.1])
    u = np.array([0.0, 0.15, 0.5, 0.8, 1.0])
    pos = a + np.outer(u, b - a)
    T = 2.5
    times = min_jerk_fractions(pos) * T
    path = MinJerkPath(times, pos)
    ts = np.linspace(0, T, 101)
    x, xd, _ = min_jerk_profile(ts / T)
    np.testing.assert_allclose(path.pose(ts)[0], a + np.outer(x, b - a), atol=1e-9)
    np.testing.assert_allclose(path.velocity(ts)[:, :3], np.outer(xd / T, b - a), atol=1e-8)


def _position_jerk(fractions: np.ndarray, pos: np.ndarray, T: float) -> float:
    return _spline_jerk_cost(fractions * T, pos, np.zeros(3), np.ones(3))


def test_least_jerk_via_times_on_a_line_are_the_single_movement() -> None:
    # Via points on one straight rest-to-rest movement: no times can do better than the
    # single minimum-jerk movement, whose jerk integral is 720 L^2 / T^5.
    a, b = np.array([0.1, -0.2, 0.3]), np.array([0.6, 0.2, 0.1])
    pos = a + np.outer([0.0, 0.15, 0.5, 0.8, 1.0], b - a)
    T = 2.5
    u = min_jerk_via_times(pos, duration_s=T)
    np.testing.assert_allclose(u, min_jerk_fractions(pos), atol=1e-4)
    L2 = float(np.sum((b - a) ** 2))
    assert _position_jerk(u, pos, T) == pytest.approx(720.0 * L2 / T**5, rel=1e-6)


# A via point 8 cm beside a lifted A -> B path (the modification's geometry).
_OFF_LINE = np.array(
    [[0.55, -0.25, 0.12], [0.539, -0.145, 0.25], [0.63, 0.0, 0.3], [0.55, 0.15, 0.28], [0.551, 0.25, 0.13]]
)


def test_least_jerk_via_times_are_a_local_minimum_below_the_length_rule() -> None:
    T = 5.5
    u = min_jerk_via_times(_OFF_LINE, duration_s=T)
    assert u[0] == 0.0 and u[-1] == 1.0 and np.all(np.diff(u) > 0.0)
    best = _position_jerk(u, _OFF_LINE, T)
    assert best < 0.8 * _position_jerk(min_jerk_fractions(_OFF_LINE), _OFF_LINE, T)
    for k in range(1, len(u) - 1):
        for h in (-0.01, 0.01):
            moved = u.copy()
            moved[k] += h
            assert _position_jerk(moved, _OFF_LINE, T) > best
    # The start velocity and the duration enter once the movement does not start at rest.
    u_v = min_jerk_via_times(_OFF_LINE, duration_s=T, v0=[0.0, 0.2, 0.1])
    assert np.abs(u_v - u).max() > 1e-3


def test_least_jerk_via_times_halve_the_swing_around_an_off_line_via() -> None:
    # The spline through the off-line via swings to the other side of the A -> B line
    # (x = 0.55) before and after it; with the least-jerk times the swing is halved.
    T = 5.5
    ts = np.linspace(0.0, T, 2001)

    def swing(fr: np.ndarray) -> float:
        return 0.55 - float(MinJerkPath(fr * T, _OFF_LINE).pose(ts)[0][:, 0].min())

    length_rule, least_jerk = swing(min_jerk_fractions(_OFF_LINE)), swing(min_jerk_via_times(_OFF_LINE))
    assert length_rule > 0.05
    assert least_jerk < 0.55 * length_rule


def test_least_jerk_via_times_count_the_rotation() -> None:
    # The tool stays put and turns about z, with the middle orientation off the geodesic:
    # only the rotation channels carry jerk, so the least-jerk times must see them.
    T = 3.0
    angles = [[0.0, 0.0, 0.0], [0.6, 0.0, 0.3], [0.0, 0.0, 0.6], [0.0, 0.0, 1.2]]
    quat = rotvec_to_quat(np.array(angles))
    pos = np.tile([0.5, 0.0, 0.4], (4, 1))
    phis = quat_to_rotvec(quat_mul(quat, quat_conj(quat[0])))
    w = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])

    def cost(fr: np.ndarray) -> float:
        return _spline_jerk_cost(fr * T, np.concatenate([pos, phis], axis=1), np.zeros(6), w)

    u = min_jerk_via_times(pos, quat, duration_s=T)
    best = cost(u)
    assert best < 0.95 * cost(min_jerk_fractions(pos, quat))
    for k in (1, 2):
        for h in (-0.01, 0.01):
            moved = u.copy()
            moved[k] += h
            assert cost(moved) > best


def test_least_jerk_via_times_flag_sets_the_modified_plan_and_the_rest_after_a_push() -> None:
    task = pick_and_place()
    mod = Modification(segment=0, from_cycle=1, via_point=(np.array([0.5, 0.0, 0.6]), QUP), grab_after_s=0.5)
    op = Operator(task, OperatorParams(least_jerk_via_times=True, **QUIET), seed=3, modification=mod)
    plan = op.plan(1, 0)
    assert plan.modified and plan.insert_at is not None
    np.testing.assert_array_equal(plan.fractions, min_jerk_via_times(plan.positions, plan.quaternions))
    # After the push: from the robot's pose and velocity through the new via point.
    op._set_cycle_segment(1, 0)
    p, q = np.array([0.45, -0.15, 0.45]), QA
    v = np.array([0.0, 0.15, 0.1, 0.0, 0.0, 0.2])
    t = 7.0
    op._start_modified_rest(t, p, q, v)
    pos = np.vstack([p[None, :], plan.positions[plan.insert_at :]])
    quat = np.vstack([q[None, :], plan.quaternions[plan.insert_at :]])
    times = op.path.times - t
    expected = min_jerk_via_times(pos, quat, duration_s=float(times[-1]), v0=v[:3], omega0=v[3:])
    np.testing.assert_allclose(times / times[-1], expected, rtol=0, atol=1e-12)
    assert np.abs(expected - min_jerk_via_times(pos, quat, duration_s=float(times[-1]))).max() > 1e-3


def test_least_jerk_via_times_flag_sets_the_persons_plans() -> None:
    task = pick_and_place()
    differ = 0.0
    for flag in (False, True):
        op = Operator(task, OperatorParams(least_jerk_via_times=flag), seed=4)
        for seg in range(len(task.segments)):
            plan = op.plan(2, seg)
            rule = min_jerk_via_times if flag else min_jerk_fractions
            np.testing.assert_array_equal(plan.fractions, rule(plan.positions, plan.quaternions))
            other = min_jerk_fractions(plan.positions, plan.quaternions)
            differ = max(differ, float(np.abs(plan.fractions - other).max()))
    assert differ > 1e-3  # the two rules give different times on this task
    with pytest.raises(OperatorParamError, match=r"least_jerk_via_times = 1: must be True or False"):
        OperatorParams(least_jerk_via_times=1)  # type: ignore[arg-type]


def test_single_axis_rotation_stays_on_the_geodesic() -> None:
    axis = np.array([0.2, -0.5, 0.8]) / np.linalg.norm([0.2, -0.5, 0.8])
    q0 = rotvec_to_quat([0.3, 0.1, -0.2])
    angles = np.array([0.0, 0.4, 1.1, 1.6])
    quat = quat_mul(rotvec_to_quat(np.outer(angles, axis)), q0)
    path = MinJerkPath([0.0, 0.8, 1.9, 2.5], np.zeros((4, 3)), quat)
    ts = np.linspace(0.01, 2.49, 200)
    _, q, tw, _ = path.evaluate(ts)
    rel = quat_to_rotvec(quat_mul(q, quat_conj(q0)))
    np.testing.assert_allclose(np.cross(rel, axis), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(tw[:, 3:], axis), 0.0, atol=1e-12)


def test_start_velocity_is_respected_and_bad_inputs_raise() -> None:
    path = MinJerkPath([0.0, 1.0, 2.0], np.array([[0, 0, 0], [0.2, 0, 0], [0.3, 0.1, 0]]), v0=[0.2, 0.0, 0.1], omega0=[0, 0, 0.3])
    np.testing.assert_allclose(path.velocity(0.0), [0.2, 0.0, 0.1, 0, 0, 0.3], atol=1e-12)
    np.testing.assert_allclose(path.velocity(2.0), 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="times"):
        MinJerkPath([0.0, 0.0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="positions"):
        MinJerkPath([0.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="unit norm"):
        MinJerkPath([0.0, 1.0], np.zeros((2, 3)), [[1, 0, 0, 0], [2, 0, 0, 0]])
    with pytest.raises(ValueError, match="via 1"):
        MinJerkPath([0.0, 1.0], np.zeros((2, 3)), rotvec_to_quat(np.array([[0, 0, 0], [0, 0, 3.0]])))
    MinJerkPath([0.0, 1.0], np.zeros((2, 3)), rotvec_to_quat(np.array([[0, 0, 0], [0, 0, 3.0]])), stop_at_via=True)


# --------------------------------------------------------------------- the operator

A = np.array([0.5, -0.2, 0.3])
UP = np.array([0.5, 0.0, 0.45])
B = np.array([0.5, 0.2, 0.3])
QA = np.array([1.0, 0.0, 0.0, 0.0])
QB = rotvec_to_quat([0.0, 0.0, 0.5])
QUP = rotvec_to_quat([0.0, 0.0, 0.25])


def pick_and_place(duration: float = 3.0) -> Task:
    return Task(
        [
            Segment(via=[(A, QA), (UP, QUP), (B, QB)], duration_s=duration),
            Segment(via=[(B, QB), (UP, QUP), (A, QA)], duration_s=duration),
        ]
    )


QUIET = dict(via_noise_m=0.0, via_noise_rad=0.0, end_noise_m=0.0, end_noise_rad=0.0, timing_std=0.0)


class PointMass:
    """A free rigid body (3 kg, 0.02 kg m^2 isotropic), no controller; semi-implicit Euler."""

    def __init__(self, p: np.ndarray, q: np.ndarray, mass: float = 3.0, inertia: float = 0.02) -> None:
        self.p = p.astype(float).copy()
        self.q = q.astype(float).copy()
        self.v = np.zeros(6)
        self.m, self.I = mass, inertia

    def advance(self, w: np.ndarray, dt: float) -> None:
        self.v[:3] += w[:3] / self.m * dt
        self.v[3:] += w[3:] / self.I * dt
        self.p += self.v[:3] * dt
        self.q = quat_mul(rotvec_to_quat(self.v[3:] * dt), self.q)
        self.q /= np.linalg.norm(self.q)


def simulate(
    op: Operator,
    T: float,
    robot: Optional[PointMass] = None,
    autonomous: Callable[[float], bool] = lambda t: False,
    dt: float = 1e-3,
) -> Tuple[np.ndarray, np.ndarray, List[float], PointMass]:
    robot = robot or PointMass(A, QA)
    ts, ws, cues = [], [], []
    for k in range(int(round(T / dt))):
        t = k * dt
        w, cue = op.step(t, robot.p, robot.q, robot.v, autonomous=autonomous(t))
        if cue:
            cues.append(t)
        robot.advance(w, dt)
        ts.append(t)
        ws.append(w.copy())
    return np.array(ts), np.array(ws), cues, robot


def test_rigid_robot_on_the_intended_trajectory_feels_no_force() -> None:
    op = Operator(pick_and_place(), OperatorParams(), seed=3)
    dt = 1e-3
    p, q, v = A.copy(), QA.copy(), np.zeros(6)
    fmax = tmax = 0.0
    cues = 0
    for k in range(int(9.0 / dt)):
        t = k * dt
        if op.path is not None:  # the robot is exactly where the person intends it
            s = op.path.sample(t)
            p, q, v = np.array(s[:3]), np.array(s[3:7]), np.array(s[7:])
            if k % 500 == 0:
                ip = op.intended_pose(t)
                assert ip is not None
                np.testing.assert_allclose(ip[0], p, atol=1e-12)
                np.testing.assert_allclose(ip[1], q, atol=1e-12)
        w, cue = op.step(t, p, q, v)
        cues += cue
        fmax = max(fmax, float(np.linalg.norm(w[:3])))
        tmax = max(tmax, float(np.linalg.norm(w[3:])))
    assert cues >= 2  # segment transitions were crossed
    assert fmax < 1e-9 and tmax < 1e-9


def test_wrench_is_the_hand_impedance() -> None:
    prm = OperatorParams(start_delay_s=10.0)  # holds the start pose, intended speed 0
    op = Operator(pick_and_place(), prm, seed=0)
    dp = np.array([0.01, -0.02, 0.005])
    dq = rotvec_to_quat([0.0, 0.05, 0.0])
    v = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.2])
    op.step(0.0, A, QA, np.zeros(6))  # the person's trajectory starts at the robot's pose
    w, _ = op.step(0.0, A + dp, quat_mul(dq, QA), v)
    np.testing.assert_allclose(w[:3], -200.0 * dp - 25.0 * v[:3], atol=1e-12)
    np.testing.assert_allclose(w[3:], -3.0 * np.array([0.0, 0.05, 0.0]) - 0.2 * v[3:], atol=1e-12)
    # -Q is the same orientation: same wrench
    w2, _ = op.step(0.0, A + dp, -quat_mul(dq, QA), v)
    np.testing.assert_allclose(w2, w, atol=1e-12)


def test_yields_across_the_path_but_not_along_it() -> None:
    """A robot held off the intended point while the person moves: the force across the
    path fades with the yield time, the force along the path stays."""
    # (a tiny v_ref: full perpendicular projection at any speed, for the analytic check;
    # the slow pace adaptation off: this is the fast yield alone, see test_pace_* below)
    prm = OperatorParams(start_delay_s=0.0, yield_speed_ref_m_per_s=1e-6, pace_force_N=None, **QUIET)
    C = A + np.array([0.3, 0.25, -0.2])  # a path along no axis
    straight = Task(
        [
            Segment(via=[(A, QA), (C, QA)], duration_s=3.0),
            Segment(via=[(C, QA), (A, QA)], duration_s=3.0),
        ]
    )
    along = (C - A) / np.linalg.norm(C - A)
    across = np.cross(along, [0.3, -0.5, 0.8])
    across /= np.linalg.norm(across)
    for direction, expect_yield in ((across, True), (along, False)):
        op = Operator(straight, prm, seed=0)
        op.step(0.0, A, QA, np.zeros(6))
        assert op.path is not None
        f_at = {}
        dt = 1e-3
        for k in range(1, 1601):
            t = k * dt
            s = op.path.sample(t)
            p = np.array(s[:3]) + (0.01 * direction if t >= 1.0 else 0.0)
            w, _ = op.step(t, p, np.array(s[3:7]), np.array(s[7:]))
            f_at[k] = float(np.dot(w[:3], direction))
        if expect_yield:
            # y relaxes to the deviation e with T_y, and the hand moves with it (the damper
            # follows the hand): F = -(K_h - D_h / T_y) e exp(-(t - 1) / T_y)
            for k in (1000, 1200, 1400, 1600):
                expect = -(200.0 - 25.0 / 0.2) * 0.01 * math.exp(-(k - 1000) * 1e-3 / 0.2)
                assert f_at[k] == pytest.approx(expect, abs=0.02)
            assert abs(f_at[1600]) < 0.05
            # the hand target has moved onto the robot (across the path)
            assert op.hand_target is not None
            assert np.linalg.norm(op.hand_target[0] - p) < 1e-3
        else:
            for k in (1000, 1200, 1600):
                assert f_at[k] == pytest.approx(-2.0, abs=1e-6)  # K_h * 1 cm, for good
        # ... and the force stays on the line of the displacement
        np.testing.assert_allclose(np.cross(w[:3], direction), 0.0, atol=1e-6)


def test_rotation_yields_across_the_rotation_axis_but_not_along_it() -> None:
    prm = OperatorParams(start_delay_s=0.0, yield_rate_ref_rad_per_s=1e-6, **QUIET)
    q1 = rotvec_to_quat([0.0, 0.0, 1.0])
    turn = Task([Segment(via=[(A, QA), (A, q1)], duration_s=3.0), Segment(via=[(A, q1), (A, QA)], duration_s=3.0)])
    for axis, expect_yield in ((np.array([1.0, 0, 0]), True), (np.array([0, 0, 1.0]), False)):
        op = Operator(turn, prm, seed=0)
        op.step(0.0, A, QA, np.zeros(6))
        assert op.path is not None
        tau_at = {}
        for k in range(1, 1601):
            t = k * 1e-3
            s = op.path.sample(t)
            q = np.array(s[3:7])
            if t >= 1.0:
                q = quat_mul(rotvec_to_quat(0.05 * axis), q)
            w, _ = op.step(t, np.array(s[:3]), q, np.array(s[7:]))
            tau_at[k] = float(np.dot(w[3:], axis))
        if expect_yield:
            for k in (1000, 1300, 1600):
                expect = -(3.0 - 0.2 / 0.2) * 0.05 * math.exp(-(k - 1000) * 1e-3 / 0.2)
                assert tau_at[k] == pytest.approx(expect, abs=0.005)
        else:
            for k in (1000, 1300, 1600):
                assert tau_at[k] == pytest.approx(-0.15, abs=1e-6)


def test_no_yield_while_the_intended_motion_is_at_rest() -> None:
    """Held away from the start during the start delay, or from the goal during the dwell,
    the person keeps pulling toward it (no yield at zero intended speed)."""
    prm = OperatorParams(start_delay_s=2.0, **QUIET)
    op = Operator(pick_and_place(), prm, seed=0)
    op.step(0.0, A, QA, np.zeros(6))
    off = np.array([0.0, 0.0, 0.01])
    tilt = quat_mul(rotvec_to_quat([0.03, 0.0, 0.0]), QA)
    for k in range(1, 1500):
        w, _ = op.step(k * 1e-3, A + off, tilt, np.zeros(6))
    np.testing.assert_allclose(w[:3], -200.0 * off, atol=1e-9)
    np.testing.assert_allclose(w[3:], [-3.0 * 0.03, 0.0, 0.0], atol=1e-9)


def test_yields_in_every_direction_at_an_interior_rest_but_holds_the_goal() -> None:
    """Fig. 8's segment: a translation, a pure rotation in place, a translation, the via
    points passed at rest. Held 1 cm off in position during the turn, the person yields
    (the force fades with the yield time); with rest_yield = 0 (the earlier model) they
    keep pulling the robot to their own via point; at the goal they hold it either way."""
    B = A + np.array([0.0, 0.2, 0.0])
    C = B + np.array([0.0, 0.2, 0.0])
    q1 = quat_mul(rotvec_to_quat([0.0, 0.0, 1.0]), QA)
    seg = Segment(
        via=[(A, QA), (B, QA), (B, q1), (C, q1)], duration_s=6.0, stop_at_via=True, via_fractions=[0.0, 1 / 3, 2 / 3, 1.0]
    )
    task = Task([seg, Segment(via=[(C, q1), (A, QA)], duration_s=6.0)])
    off = np.array([0.0, 0.0, 0.01])
    for rest_yield in (1.0, 0.0):
        prm = OperatorParams(start_delay_s=0.0, pace_force_N=None, rest_yield=rest_yield, dwell_min_s=2.0, dwell_max_s=2.0, **QUIET)
        op = Operator(task, prm, seed=0)
        op.step(0.0, A, QA, np.zeros(6))
        assert op.path is not None
        f_turn, f_goal = [], []
        for k in range(1, 7500):
            t = k * 1e-3
            s = op.path.sample(min(t, 6.0))
            held = 2.5 <= t < 3.9 or t >= 6.5  # during the turn, and at the goal in the dwell
            p = np.array(s[:3]) + (off if held else 0.0)
            w, _ = op.step(t, p, np.array(s[3:7]), np.zeros(6) if held else np.array(s[7:]))
            if 3.5 <= t < 3.9:
                f_turn.append(w[2])
            if 7.2 <= t < 7.4:
                f_goal.append(w[2])
        assert np.allclose(f_goal, -200.0 * 0.01, atol=0.05), f_goal[-1]  # the goal is held
        if rest_yield:
            assert abs(np.mean(f_turn)) < 0.1, np.mean(f_turn)  # yielded within 1 s (T_y = 0.2 s)
        else:
            assert np.allclose(f_turn, -200.0 * 0.01, atol=0.05), f_turn[-1]


def test_point_mass_robot_is_led_to_the_segment_ends_and_cued_once_per_segment() -> None:
    op = Operator(pick_and_place(), OperatorParams(), seed=5)
    ts, ws, cues, robot = simulate(op, 14.0)
    cue_events = [e for e in op.events if e[1] == "cue"]
    assert [e[0] for e in cue_events] == cues
    assert [(c, s) for _, _, c, s in cue_events] == [(0, 0), (0, 1), (1, 0), (1, 1)][: len(cues)]
    assert len(cues) >= 3
    # each cue comes after the segment's planned motion and dwell
    # re-run and check the robot's position at each cue against the plan's end point
    op2 = Operator(pick_and_place(), OperatorParams(), seed=5)
    robot2 = PointMass(A, QA)
    k_cue = 0
    dt = 1e-3
    for k in range(int(14.0 / dt)):
        t = k * dt
        seg = (op2.cycle, op2.segment)
        w, cue = op2.step(t, robot2.p, robot2.q, robot2.v)
        if cue:
            plan = op2.plan(*seg)
            assert np.linalg.norm(robot2.p - plan.positions[-1]) < 0.01
            assert quat_angle(robot2.q, plan.quaternions[-1]) < 0.02
            assert t == pytest.approx(cues[k_cue])
            k_cue += 1
        robot2.advance(w, dt)
    assert k_cue == len(cues)
    # the person leads: the force stays moderate (a relaxed arm)
    assert np.abs(ws[:, :3]).max() < 10.0


def test_no_cue_while_autonomous_and_cues_resume_after() -> None:
    prm = OperatorParams(let_go_after_s=10.0, **QUIET)  # never lets go in this test
    op = Operator(pick_and_place(), prm, seed=0)
    first = op.plan(0, 0)
    t_end0 = prm.start_delay_s + first.duration_s + first.dwell_s
    window = (t_end0 - 0.5, t_end0 + 0.5)
    ts, ws, cues, _ = simulate(op, 12.0, autonomous=lambda t: window[0] <= t < window[1])
    assert all(not (window[0] <= c < window[1]) for c in cues)
    kinds = [(e[1], e[2], e[3]) for e in op.events if e[1] in ("cue", "segment_end")]
    assert kinds[0] == ("segment_end", 0, 0)
    assert ("cue", 0, 1) in kinds and ("cue", 1, 0) in kinds
    assert op.holding


def test_lets_go_after_the_robot_moves_by_itself_and_stays_off() -> None:
    prm = OperatorParams()
    op = Operator(pick_and_place(), prm, seed=1)
    t_auto, t_back = 2.0, 6.0
    ts, ws, cues, _ = simulate(op, 10.0, autonomous=lambda t: t_auto <= t < t_back)
    t_off = t_auto + prm.let_go_after_s + prm.release_time_s
    fnorm = np.linalg.norm(ws, axis=1)
    assert fnorm[ts < t_auto].max() > 0.1  # was guiding
    assert np.all(fnorm[ts >= t_off + 1e-3] == 0.0)
    released = [e for e in op.events if e[1] == "release"]
    let_go = [e for e in op.events if e[1] == "let_go"]
    assert released[0][0] == pytest.approx(t_auto + prm.let_go_after_s, abs=1.5e-3)
    assert let_go[0][0] == pytest.approx(t_off, abs=1.5e-3)
    assert not op.holding and op.mode == OFF
    assert all(c < t_auto for c in cues)
    # the release is a ramp, not a jump
    k_rel = int(np.searchsorted(ts, released[0][0]))
    k_mid = int(np.searchsorted(ts, released[0][0] + 0.5 * prm.release_time_s))
    assert 0.3 < fnorm[k_mid] / max(fnorm[k_rel], 1e-12) < 0.7


def test_lets_go_at_once_when_an_autonomous_robot_starts_the_next_segment() -> None:
    """The person is in the dwell at a segment end, the robot (autonomous) moves off on its
    own: the person does not hold it back for the rest of let_go_after_s."""
    prm = OperatorParams(let_go_after_s=2.0, **QUIET)
    op = Operator(pick_and_place(), prm, seed=0)
    robot = PointMass(A, QA)
    dt = 1e-3
    t_auto = t_move = None
    released = None
    for k in range(int(8.0 / dt)):
        t = k * dt
        if t_auto is None and op.path is not None and t >= op.path.t1 - 0.1:
            t_auto = t
            t_move = op.path.t1 + 0.2  # during the dwell
        auto = t_auto is not None
        if t_move is not None and t >= t_move:
            robot.v[:] = [0.0, -0.1, 0.0, 0.0, 0.0, 0.0]  # the robot drives itself
            robot.p += robot.v[:3] * dt
            w, cue = op.step(t, robot.p, robot.q, robot.v, autonomous=auto)
        else:
            w, cue = op.step(t, robot.p, robot.q, robot.v, autonomous=auto)
            robot.advance(w, dt)
        assert not (auto and cue)
        if op.mode != "guiding" and released is None:
            released = t
    assert t_auto is not None and t_move is not None and released is not None
    # 0.1 m/s: the robot is 1 cm (pull_away_m) from the held point after about 0.1 s
    assert t_move + 0.05 <= released < t_move + 0.15
    assert released < t_auto + prm.let_go_after_s
    assert op.mode == OFF


def test_a_flickering_autonomy_flag_does_not_make_the_person_let_go() -> None:
    prm = OperatorParams(let_go_after_s=0.5)
    op = Operator(pick_and_place(), prm, seed=1)
    # 0.4 s on, 0.1 s off, repeatedly
    simulate(op, 6.0, autonomous=lambda t: (t % 0.5) < 0.4)
    assert op.holding and not any(e[1] == "release" for e in op.events)


def test_repetitions_vary_with_the_seed_and_are_reproducible() -> None:
    task = pick_and_place()
    a1, a2, b = Operator(task, seed=7), Operator(task, seed=7), Operator(task, seed=8)
    pa, pa2, pb = a1.plan(2, 1), a2.plan(2, 1), b.plan(2, 1)
    np.testing.assert_array_equal(pa.positions, pa2.positions)
    np.testing.assert_array_equal(pa.quaternions, pa2.quaternions)
    assert (pa.duration_s, pa.dwell_s) == (pa2.duration_s, pa2.dwell_s)
    assert np.abs(pa.positions - pb.positions).max() > 1e-4
    assert pa.duration_s != pb.duration_s and pa.dwell_s != pb.dwell_s
    # cycles differ from each other; nominal start untouched; noise of the nominal size
    assert np.abs(a1.plan(0, 1).positions - a1.plan(1, 1).positions).max() > 1e-4
    np.testing.assert_array_equal(pa.positions[0], task.segments[1].positions[0])
    plans = [Operator(task, seed=s).plan(1, 0) for s in range(300)]
    mids = np.array([pl.positions[1] - UP for pl in plans])
    assert np.std(mids) == pytest.approx(0.01, rel=0.15)  # via_noise_m
    ends = np.array([pl.positions[-1] - B for pl in plans])
    assert np.std(ends) == pytest.approx(0.002, rel=0.15)  # end_noise_m
    tilt = np.array([quat_to_rotvec(quat_mul(pl.quaternions[1], quat_conj(QUP))) for pl in plans])
    assert np.std(tilt) == pytest.approx(0.03, rel=0.15)  # via_noise_rad
    tilt_end = np.array([quat_to_rotvec(quat_mul(pl.quaternions[-1], quat_conj(QB))) for pl in plans])
    assert np.std(tilt_end) == pytest.approx(0.01, rel=0.15)  # end_noise_rad
    durs = np.array([Operator(task, seed=s).plan(1, 0).duration_s for s in range(300)])
    assert np.std(np.log(durs / 3.0)) == pytest.approx(0.05, rel=0.15)
    dwells = np.array([Operator(task, seed=s).plan(1, 0).dwell_s for s in range(300)])
    assert dwells.min() >= 0.3 and dwells.max() <= 0.6
    # the same seed gives the same run, step for step
    w1 = simulate(Operator(task, seed=4), 5.0)[1]
    w2 = simulate(Operator(task, seed=4), 5.0)[1]
    w3 = simulate(Operator(task, seed=5), 5.0)[1]
    np.testing.assert_array_equal(w1, w2)
    assert np.abs(w1 - w3).max() > 1e-3


class Playback:
    """An autonomous robot replaying the nominal task (stiff: ignores the person) with a
    rest of `rest_s` between segments; switched to a free point mass on demand."""

    def __init__(self, task: Task, t_start: float, rest_s: float = 0.5) -> None:
        self.paths = []
        t = t_start
        for _ in range(4):
            for seg in task.segments:
                fr = min_jerk_fractions(seg.positions, seg.quaternions)
                path = MinJerkPath(t + fr * seg.duration_s, seg.positions, seg.quaternions)
                self.paths.append(path)
                t = path.t1 + rest_s
        self.free: Optional[PointMass] = None
        s = self.paths[0].sample(0.0)
        self.p, self.q, self.v = np.array(s[:3]), np.array(s[3:7]), np.zeros(6)

    def at(self, t: float) -> None:
        if self.free is not None:
            self.p, self.q, self.v = self.free.p, self.free.q, self.free.v
            return
        path = self.paths[-1]
        for candidate in self.paths:
            if t <= candidate.t1 + 0.4:
                path = candidate
                break
        s = path.sample(t)
        self.p, self.q, self.v = np.array(s[:3]), np.array(s[3:7]), np.array(s[7:])


def test_modification_push_rises_to_10N_within_0p2s_then_guides_the_new_path() -> None:
    task = pick_and_place()
    new_via = (np.array([0.5, 0.0, 0.6]), QUP)
    mod = Modification(segment=0, from_cycle=1, via_point=new_via, grab_after_s=0.5)
    prm = OperatorParams(**QUIET)
    op = Operator(task, prm, seed=2, modification=mod)
    robot = Playback(task, t_start=1.0)
    dt = 1e-3
    autonomous = True
    pushes: List[Tuple[float, np.ndarray]] = []
    cues: List[float] = []
    track: List[np.ndarray] = []
    t_yield = None
    for k in range(int(24.0 / dt)):
        t = k * dt
        robot.at(t)
        w, cue = op.step(t, robot.p, robot.q, robot.v, autonomous=autonomous)
        if cue:
            cues.append(t)
        if op.mode == PUSHING:
            pushes.append((t, w.copy()))
            # the robot gives way once the push exceeds 8 N (kappa fell): becomes compliant
            if np.linalg.norm(w[:3]) > 8.0 and t_yield is None:
                t_yield = t
                robot.free = PointMass(robot.p, robot.q)
                robot.free.v = robot.v.copy()
                autonomous = False
        if robot.free is not None:
            robot.free.advance(w, dt)
            track.append(robot.free.p.copy())
    # let go at the start, watched the robot, grabbed in segment 0 of cycle 1
    kinds = [e[1] for e in op.events]
    assert kinds.index("let_go") < kinds.index("grab")
    grab = next(e for e in op.events if e[1] == "grab")
    assert (grab[2], grab[3]) == (1, 0)
    t_seg = robot.paths[2].t0  # cycle 1, segment 0 starts moving
    assert t_seg + 0.5 <= grab[0] < t_seg + 1.0
    assert op.push_start_time == grab[0]
    # push: smooth rise, about 10 N at 0.2 s, toward the new via point, no torque
    t0 = pushes[0][0]
    assert t_yield is not None
    f = {round((t - t0) / dt): w for t, w in pushes}
    assert np.linalg.norm(f[0][:3]) < 0.1
    assert 4.0 < np.linalg.norm(f[100][:3]) < 6.0
    mags = [np.linalg.norm(f[i][:3]) for i in sorted(f)]
    assert all(b >= a - 1e-12 for a, b in zip(mags, mags[1:]))
    assert t_yield - t0 < 0.2
    # without the yield the force would reach 10 N at 0.2 s: check the profile directly
    op_b = Operator(task, prm, seed=2, modification=mod)
    robot_b = Playback(task, t_start=1.0)
    peak = {}
    for k in range(int(24.0 / dt)):
        t = k * dt
        robot_b.at(t)
        w, _ = op_b.step(t, robot_b.p, robot_b.q, robot_b.v, autonomous=True)
        if op_b.mode == PUSHING:
            assert op_b.push_start_time is not None
            peak[round((t - op_b.push_start_time) / dt)] = w.copy()
    assert np.linalg.norm(peak[200][:3]) == pytest.approx(10.0, abs=1e-9)
    assert np.linalg.norm(peak[300][:3]) == pytest.approx(10.0, abs=1e-9)
    np.testing.assert_allclose(peak[200][3:], 0.0)
    assert op_b.push_start_time is not None
    d = new_via[0] - robot_b.paths[2].pose(op_b.push_start_time)[0]
    assert np.dot(peak[200][:3], d / np.linalg.norm(d)) == pytest.approx(10.0, rel=0.02)
    assert any(e[1] == "give_up" for e in op_b.events)  # the stiff robot never gave way
    # after the robot gave way: guided through the new via point, cue at the segment end
    track_a = np.array(track)
    assert np.linalg.norm(track_a - new_via[0], axis=1).min() < 0.03
    later_cues = [c for c in cues if c > t_yield]
    assert later_cues, "no cue after the modified segment"
    cue_ev = next(e for e in op.events if e[1] == "cue" and e[0] > t_yield)
    assert (cue_ev[2], cue_ev[3]) == (1, 0)
    assert op.holding  # guiding again (the robot is not autonomous)


def test_modification_while_still_teaching_is_simply_guided() -> None:
    task = pick_and_place()
    new_via = (np.array([0.5, 0.0, 0.6]), QUP)
    op = Operator(task, OperatorParams(**QUIET), seed=0, modification=Modification(0, 1, new_via))
    assert not op.plan(0, 0).modified and op.plan(1, 0).modified and op.plan(3, 0).modified
    assert not op.plan(1, 1).modified
    np.testing.assert_allclose(op.plan(1, 0).positions[1], new_via[0])
    ts, ws, cues, robot = simulate(op, 12.0)
    assert op.push_start_time is None
    assert op.cycle >= 1


def test_the_person_insists_on_a_modification_only_the_first_time_they_execute_it() -> None:
    """Yielding is off (the person insists) in the first modified execution of the
    segment only: in later cycles the robot has re-learned the modified path, and a person
    who kept insisting would fight the fixture around it for ever (measured: teaching the
    modified path from the first cycle on then never reached autonomy in 100 s; with this
    rule in 7-8 demonstrations; both at the earlier 4.5 s pace)."""
    task = pick_and_place()
    new_via = (np.array([0.5, 0.0, 0.6]), QUP)
    op = Operator(task, OperatorParams(**QUIET), seed=0, modification=Modification(0, 1, new_via))
    robot = PointMass(A, QA)
    seen: dict[tuple[int, int], set[bool]] = {}
    dt = 1e-3
    for k in range(int(40.0 / dt)):
        w, _ = op.step(k * dt, robot.p, robot.q, robot.v)
        robot.advance(w, dt)
        seen.setdefault((op.cycle, op.segment), set()).add(op._core.insisting)
        if op.cycle >= 3:
            break
    assert (2, 0) in seen, sorted(seen)
    assert True in seen[(1, 0)]
    for key, values in seen.items():
        if key != (1, 0):
            assert values == {False}, (key, values)


def test_step_writes_into_out_and_validates_its_inputs() -> None:
    op = Operator(pick_and_place(), seed=0)
    out = np.full(6, np.nan)
    w, _ = op.step(0.0, A + 0.01, QA, np.zeros(6), out=out)
    assert w is out and np.all(np.isfinite(out))
    with pytest.raises(ValueError, match="unit quaternion"):
        op.step(0.1, A, QA * 1.1, np.zeros(6))
    with pytest.raises(ValueError, match="non-finite"):
        op.step(0.1, np.array([np.nan, 0, 0]), QA, np.zeros(6))
    with pytest.raises(ValueError, match="v \\(6,\\)"):
        op.step(0.1, A, QA, np.zeros(5))
    op.step(0.2, A, QA, np.zeros(6))
    with pytest.raises(ValueError, match="earlier"):
        op.step(0.1, A, QA, np.zeros(6))


@pytest.mark.parametrize(
    "field, value",
    [
        ("hand_stiffness_N_per_m", 0.0),
        ("hand_stiffness_N_per_m", -5.0),
        ("hand_damping_Ns_per_m", float("nan")),
        ("hand_rot_stiffness_Nm_per_rad", float("inf")),
        ("yield_time_s", 0.0),
        ("yield_gain", 1.5),
        ("via_noise_m", -0.01),
        ("rest_yield", 1.5),
        ("timing_std", "0.1"),
        ("dwell_max_s", 0.1),  # below dwell_min_s = 0.3
        ("move_speed_m_per_s", 0.001),  # below rest_speed_m_per_s
        ("push_force_N", True),
        ("push_timeout_s", 0.1),  # below push_rise_s
        ("arrival_tol_rad", 4.0),
        ("pace_force_N", 0.0),
        ("pace_force_N", -10.0),
        ("pace_force_N", float("nan")),
        ("pace_force_N", float("-inf")),
        ("pace_time_s", 0.0),
        ("pace_time_s", float("inf")),
        ("pace_min", 0.0),
        ("pace_min", 1.2),
        ("pace_max", 0.9),
        ("pace_max", None),
    ],
)
def test_invalid_params_raise_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(OperatorParamError, match=rf"OperatorParams\.{field} = .*out of range") as exc:
        OperatorParams(**{field: value})  # type: ignore[arg-type]
    assert isinstance(exc.value, ValueError)
    assert repr(value) in str(exc.value)


def test_params_accept_the_bounds_and_ints() -> None:
    prm = OperatorParams(yield_gain=0, dwell_min_s=0.5, dwell_max_s=0.5, hand_stiffness_N_per_m=300)
    assert prm.hand_stiffness_N_per_m == 300.0 and isinstance(prm.hand_stiffness_N_per_m, float)
    prm = OperatorParams(pace_force_N=5, pace_min=1, pace_max=1)
    assert prm.pace_force_N == 5.0 and isinstance(prm.pace_force_N, float)
    assert OperatorParams(pace_force_N=None).pace_force_N is None
    assert OperatorParams(pace_force_N=math.inf).pace_force_N == math.inf
    with pytest.raises(OperatorParamError, match=r"pace_force_N = 0.*or None"):
        OperatorParams(pace_force_N=0)


def test_invalid_task_segment_and_modification_raise() -> None:
    with pytest.raises(OperatorParamError, match="Segment.via"):
        Segment(via=[(A, QA)], duration_s=1.0)
    with pytest.raises(OperatorParamError, match="Segment.duration_s"):
        Segment(via=[(A, QA), (B, QA)], duration_s=0.0)
    with pytest.raises(OperatorParamError, match=r"Segment.via\[1\]: quaternion must have unit norm"):
        Segment(via=[(A, QA), (B, 2 * QA)], duration_s=1.0)
    with pytest.raises(OperatorParamError, match="via_fractions"):
        Segment(via=[(A, QA), (B, QA)], duration_s=1.0, via_fractions=[0.0, 0.5])
    with pytest.raises(OperatorParamError, match="segment 0 ends"):
        Task([Segment(via=[(A, QA), (B, QA)], duration_s=1.0), Segment(via=[(UP, QA), (A, QA)], duration_s=1.0)])
    with pytest.raises(OperatorParamError, match="segment 1 ends"):
        Task([Segment(via=[(A, QA), (B, QA)], duration_s=1.0), Segment(via=[(B, QA), (UP, QA)], duration_s=1.0)])
    task = pick_and_place()
    with pytest.raises(OperatorParamError, match="Modification.segment"):
        Operator(task, modification=Modification(2, 1, (UP, QA)))
    with pytest.raises(OperatorParamError, match="Modification.insert_at"):
        Operator(task, modification=Modification(0, 1, (UP, QA), insert_at=3))
    with pytest.raises(OperatorParamError, match="Modification.from_cycle"):
        Operator(task, modification=Modification(0, -1, (UP, QA)))
    with pytest.raises(OperatorParamError, match="seed"):
        Operator(task, seed=-1)


# ------------------------------------------------------------------- pace adaptation

C_STRAIGHT = A + np.array([0.3, 0.25, -0.2])  # a straight path along no axis
U_STRAIGHT = (C_STRAIGHT - A) / np.linalg.norm(C_STRAIGHT - A)


def straight_task(duration: float = 3.0) -> Task:
    return Task(
        [
            Segment(via=[(A, QA), (C_STRAIGHT, QA)], duration_s=duration),
            Segment(via=[(C_STRAIGHT, QA), (A, QA)], duration_s=duration),
        ]
    )


def run_pulled(
    op: Operator, offset_m: float, T: float, dt: float = 1e-3
) -> Tuple[List[Tuple[float, float, float, np.ndarray]], List[float]]:
    """A robot that stays `offset_m` ahead (> 0) of or behind (< 0) the person's intended
    point along the straight path of segment 0, at the person's paced velocity: the
    person feels K_h * offset_m along the path, nothing across it. Returns per step
    (t, pace, path time, wrench) and the cue times."""
    p, q, v = A + offset_m * U_STRAIGHT, QA.copy(), np.zeros(6)
    log, cues = [], []
    for k in range(int(round(T / dt))):
        t = k * dt
        if op.path is not None and op.segment == 0:
            # the path time this step will use (advanced at the pace during the motion)
            s_prev = op.path_time
            s = s_prev + (op.pace if s_prev < op.path.t1 else 1.0) * dt
            smp = op.path.sample(s)
            p = np.array(smp[:3]) + offset_m * U_STRAIGHT
            q = np.array(smp[3:7])
            v = op.pace * np.array(smp[7:])
        w, cue = op.step(t, p, q, v)
        if cue:
            cues.append(t)
        log.append((t, op.pace, op.path_time, w.copy()))
    return log, cues


def expected_motion_end(
    length_m: float, duration_s: float, f_along: float, prm: OperatorParams, h: float = 1e-4
) -> float:
    """Wall-clock time (from the segment start) at which the path time reaches the end of
    a straight rest-to-rest minimum-jerk motion (speed 30 u^2 (1 - u)^2 L / T), by
    integrating ds/dt = r, dr/dt = (target(s) - r) / T_p independently (forward Euler,
    a finer step than the operator's)."""
    assert prm.pace_force_N is not None
    pulled = min(max(1.0 + f_along / prm.pace_force_N, prm.pace_min), prm.pace_max)
    s = t = 0.0
    r = 1.0
    while s < duration_s:
        u = s / duration_s
        speed = 30.0 * u * u * (1.0 - u) ** 2 * length_m / duration_s
        target = pulled if speed > prm.yield_speed_ref_m_per_s else 1.0
        s += r * h
        r += (target - r) * h / prm.pace_time_s
        t += h
    return t


@pytest.mark.parametrize("pull_N", [2.0, -2.0])
def test_pace_follows_a_constant_pull_along_the_path(pull_N: float) -> None:
    """Pulled forward with 2 N along the path the person speeds up and the segment's motion
    ends earlier than planned; held back with 2 N it ends later (by the amount the pace
    law gives); the dwell stays its wall-clock length and the pace is reset to 1 at the
    next segment start."""
    prm = OperatorParams(start_delay_s=0.0, pace_force_N=10.0, **QUIET)
    op = Operator(straight_task(), prm, seed=0)
    plan = op.plan(0, 0)
    # the robot exerts pull_N on the hand along the path: it is K_h * offset ahead
    log, cues = run_pulled(op, pull_N / prm.hand_stiffness_N_per_m, T=plan.duration_s + plan.dwell_s + 0.5)
    ts = np.array([e[0] for e in log])
    r = np.array([e[1] for e in log])
    s = np.array([e[2] for e in log])
    F = np.array([e[3][:3] for e in log])
    in_motion = s < plan.duration_s
    in_motion[0] = False  # the first step: the person's trajectory starts at the robot
    # the person feels exactly pull_N along the path (the robot is where it should be)
    np.testing.assert_allclose(F[in_motion] @ U_STRAIGHT, -pull_N, atol=1e-6)
    np.testing.assert_allclose(np.cross(F[in_motion], U_STRAIGHT), 0.0, atol=1e-6)
    # the motion ends (path time reaches the planned duration) earlier / later
    k_end = int(np.argmax(s >= plan.duration_s))
    t_end = ts[k_end]
    # (the intended motion starts at the robot, offset from A: its length is shorter)
    length = float(np.linalg.norm(C_STRAIGHT - (A + pull_N / prm.hand_stiffness_N_per_m * U_STRAIGHT)))
    t_expect = expected_motion_end(length, plan.duration_s, pull_N, prm)
    assert t_end == pytest.approx(t_expect, abs=5e-3)
    shift = t_end - plan.duration_s
    if pull_N > 0:
        assert -0.6 < shift < -0.2 and r.max() > 1.1 and r.max() <= 1.2 + 1e-12
    else:
        assert 0.2 < shift < 0.8 and r.min() < 0.9 and r.min() >= 0.8 - 1e-12
    # the dwell runs in wall-clock time: the cue comes dwell_s after the motion's end
    assert cues and cues[0] == pytest.approx(t_end + plan.dwell_s, abs=1.5e-3)
    # ... and the next segment starts at pace 1 and path time = wall time
    k_next = int(np.searchsorted(ts, cues[0]))
    assert op.segment == 1
    assert log[k_next][1] == 1.0  # (the new intended motion starts at rest: target 1)
    assert log[k_next][2] == ts[k_next]


def test_pace_stays_within_its_bounds() -> None:
    prm = OperatorParams(start_delay_s=0.0, pace_force_N=10.0, pace_time_s=0.1, **QUIET)
    for pull_N, bound in ((20.0, prm.pace_max), (-20.0, prm.pace_min)):
        op = Operator(straight_task(), prm, seed=0)
        log, _ = run_pulled(op, pull_N / prm.hand_stiffness_N_per_m, T=2.5)
        r = np.array([e[1] for e in log])
        assert r.min() >= prm.pace_min and r.max() <= prm.pace_max
        assert np.abs(r - bound).min() < 1e-3  # the clip is reached (target 3 or -1)


def test_no_pace_change_without_a_felt_force_and_disabled_is_the_old_model() -> None:
    """A robot that is exactly where the person intends it, at the intended velocity: no
    force, the pace stays exactly 1, every segment ends at its planned time, and the
    outputs are bit-identical to the operator without pace adaptation."""
    task = pick_and_place()
    runs = {}
    for pf in (10.0, None):
        op = Operator(task, OperatorParams(pace_force_N=pf), seed=3)
        dt = 1e-3
        p, q, v = A.copy(), QA.copy(), np.zeros(6)
        ws, paces = [], []
        for k in range(int(13.0 / dt)):
            t = k * dt
            if op.path is not None:
                smp = op.path.sample(t)
                p, q, v = np.array(smp[:3]), np.array(smp[3:7]), np.array(smp[7:])
            w, _ = op.step(t, p, q, v)
            ws.append(w.copy())
            paces.append(op.pace)
        runs[pf] = (np.array(ws), paces, list(op.events))
    w_on, paces, events = runs[10.0]
    assert set(paces) == {1.0}
    np.testing.assert_array_equal(w_on, runs[None][0])
    assert events == runs[None][2]
    # segment ends at the planned times: start delay + duration + dwell, one after another
    op = Operator(task, OperatorParams(), seed=3)
    t_plan = OperatorParams().start_delay_s
    cue_times = [e[0] for e in events if e[1] == "cue"]
    assert len(cue_times) >= 3
    for k, tc in enumerate(cue_times):
        pl = op.plan(k // 2, k % 2)
        t_plan += pl.duration_s + pl.dwell_s
        assert tc == pytest.approx(t_plan, abs=1.5e-3 * (k + 1))
        t_plan = tc


def test_pace_adaptation_disabled_by_none_or_inf_is_identical() -> None:
    """With a point-mass robot (real forces): pace_force_N=None and inf give the same run,
    the pace stays 1 (None is the default); 10 N adapts."""
    task = pick_and_place()
    ws = {}
    assert OperatorParams().pace_force_N is None
    for pf in (None, math.inf, 10.0):
        op = Operator(task, OperatorParams(pace_force_N=pf), seed=5)
        ws[pf] = simulate(op, 6.0)[1]
        if pf != 10.0:
            assert op.pace == 1.0
    np.testing.assert_array_equal(ws[None], ws[math.inf])
    assert np.abs(ws[None] - ws[10.0]).max() > 1e-3


def test_no_pace_adaptation_while_off_or_pushing() -> None:
    """After letting go the pace is held (no felt force is applied to it)."""
    prm = OperatorParams(start_delay_s=0.0, let_go_after_s=0.2, pace_force_N=10.0, **QUIET)
    op = Operator(straight_task(), prm, seed=0)
    # pulled forward (pace > 1), then the robot turns autonomous and the person lets go
    off = 2.0 / prm.hand_stiffness_N_per_m
    dt = 1e-3
    r_at_off = None
    for k in range(2500):
        t = k * dt
        assert op.path is not None or k == 0
        if op.path is not None:
            s = op.path_time + op.pace * dt
            smp = op.path.sample(s)
            p, q, v = np.array(smp[:3]) + off * U_STRAIGHT, np.array(smp[3:7]), op.pace * np.array(smp[7:])
        else:
            p, q, v = A + off * U_STRAIGHT, QA, np.zeros(6)
        op.step(t, p, q, v, autonomous=t >= 1.5)
        if op.mode == OFF:
            if r_at_off is None:
                r_at_off = op.pace
            assert op.pace == r_at_off
    assert r_at_off is not None and r_at_off > 1.05


def _impedance_oracle(c, S, s, rest_t1, rest_t2, g, al, alpha_p, r, adapt_pace, yp, yr,
                      px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz):  # fmt: skip
    """The hand's arithmetic as Operator._impedance computed it in Python before it moved
    to progauto._core._HandImpedance (commit f325394, operation for operation; self._*
    are arguments, `adapt and self._pace_on` is `adapt_pace`, the second `hc` is `hq`):
    the oracle of the port. c = (K, D, Kr, Dr, Ty, vref2, wref2, rest_yield, inv_pace_F,
    pace_lo, pace_hi)."""
    K, D, Kr, Dr, Ty, vref2, wref2, rest_yield, inv_pace_F, pace_lo, pace_hi = c
    pix, piy, piz, aw, ax, ay, az, vix, viy, viz, wix, wiy, wiz = S

    def smooth01(x):
        return 0.0 if x <= 0.0 else 1.0 if x >= 1.0 else x * x * x * (10.0 + x * (-15.0 + 6.0 * x))

    if s <= rest_t1:
        hc = rest_yield
    elif s < rest_t2:
        hc = rest_yield * (1.0 - smooth01((s - rest_t1) / (rest_t2 - rest_t1)))
    else:
        hc = 0.0
    ex, ey, ez = px - pix, py - piy, pz - piz
    s2 = vix * vix + viy * viy + viz * viz
    den = 1.0 / (s2 + vref2)
    s2e = s2 + hc * vref2
    d = (vix * ex + viy * ey + viz * ez) * g
    tx = (s2e * g * ex - vix * d) * den
    ty = (s2e * g * ey - viy * d) * den
    tz = (s2e * g * ez - viz * d) * den
    yx, yy, yz = yp
    yx += al * (tx - yx)
    yy += al * (ty - yy)
    yz += al * (tz - yz)
    yp_new = (yx, yy, yz)
    d = vix * yx + viy * yy + viz * yz
    ox = (s2e * yx - vix * d) * den
    oy = (s2e * yy - viy * d) * den
    oz = (s2e * yz - viz * d) * den
    ux, uy, uz = (tx - yx) / Ty, (ty - yy) / Ty, (tz - yz) / Ty
    d = vix * ux + viy * uy + viz * uz
    Fx = K * (pix + ox - px) + D * (r * vix + (s2e * ux - vix * d) * den - vx)
    Fy = K * (piy + oy - py) + D * (r * viy + (s2e * uy - viy * d) * den - vy)
    Fz = K * (piz + oz - pz) + D * (r * viz + (s2e * uz - viz * d) * den - vz)
    r_new = r
    if adapt_pace:
        if s2 > vref2:
            rt = 1.0 - (Fx * vix + Fy * viy + Fz * viz) * inv_pace_F / math.sqrt(s2)
            rt = pace_lo if rt < pace_lo else (pace_hi if rt > pace_hi else rt)
        else:
            rt = 1.0
        r_new = r + alpha_p * (rt - r)
    ew = aw * qw + ax * qx + ay * qy + az * qz
    ea = -aw * qx + ax * qw - ay * qz + az * qy
    eb = -aw * qy + ax * qz + ay * qw - az * qx
    ec = -aw * qz - ax * qy + ay * qx + az * qw
    if ew < 0.0:
        ew, ea, eb, ec = -ew, -ea, -eb, -ec
    n = math.sqrt(ea * ea + eb * eb + ec * ec)
    k = 2.0 / ew if n < 1e-9 else 2.0 * math.atan2(n, ew) / n
    rx, ry, rz = k * ea, k * eb, k * ec
    w2 = wix * wix + wiy * wiy + wiz * wiz
    rden = 1.0 / (w2 + wref2)
    w2e = w2 + hc * wref2
    d = (wix * rx + wiy * ry + wiz * rz) * g
    w2g = w2e * g
    tx = (wix * d - w2g * rx) * rden
    ty = (wiy * d - w2g * ry) * rden
    tz = (wiz * d - w2g * rz) * rden
    yx, yy, yz = yr
    yx += al * (tx - yx)
    yy += al * (ty - yy)
    yz += al * (tz - yz)
    yr_new = (yx, yy, yz)
    d = wix * yx + wiy * yy + wiz * yz
    Yx = (w2e * yx - wix * d) * rden
    Yy = (w2e * yy - wiy * d) * rden
    Yz = (w2e * yz - wiz * d) * rden
    th2 = Yx * Yx + Yy * Yy + Yz * Yz
    if th2 > 1e-18:
        th = math.sqrt(th2)
        cw = math.cos(0.5 * th)
        sk = math.sin(0.5 * th) / th
        bx_, by_, bz_ = sk * Yx, sk * Yy, sk * Yz
        hw = cw * ew - bx_ * ea - by_ * eb - bz_ * ec
        ha = cw * ea + bx_ * ew + by_ * ec - bz_ * eb
        hb = cw * eb - bx_ * ec + by_ * ew + bz_ * ea
        hq = cw * ec + bx_ * eb - by_ * ea + bz_ * ew
        if hw < 0.0:
            hw, ha, hb, hq = -hw, -ha, -hb, -hq
        n = math.sqrt(ha * ha + hb * hb + hq * hq)
        k = 2.0 / hw if n < 1e-9 else 2.0 * math.atan2(n, hw) / n
        rx, ry, rz = k * ha, k * hb, k * hq
    ux, uy, uz = (tx - yx) / Ty, (ty - yy) / Ty, (tz - yz) / Ty
    d = wix * ux + wiy * uy + wiz * uz
    Tx = Kr * rx + Dr * (r * wix + (w2e * ux - wix * d) * rden - wx)
    Ty_ = Kr * ry + Dr * (r * wiy + (w2e * uy - wiy * d) * rden - wy)
    Tz = Kr * rz + Dr * (r * wiz + (w2e * uz - wiz * d) * rden - wz)
    return [Fx, Fy, Fz, Tx, Ty_, Tz, *yp_new, *yr_new, r_new, ox, oy, oz, Yx, Yy, Yz]


_unit = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def _quat(draw):  # type: ignore[no-untyped-def]
    v = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(4)]) + np.array([1e-3, 0.0, 0.0, 0.0])
    return (v / np.linalg.norm(v)).tolist()


@settings(max_examples=400, deadline=None)
@given(
    c=st.tuples(*(st.floats(0.1, 500.0) for _ in range(5)), st.floats(1e-6, 0.1), st.floats(1e-6, 1.0),
                st.floats(0.0, 1.0), st.floats(0.0, 0.2), st.floats(0.3, 1.0), st.floats(1.0, 2.0)),
    pos=st.tuples(_unit, _unit, _unit), qi=_quat(), vi=st.tuples(*(_unit for _ in range(6))),
    s=st.floats(0.0, 10.0), rest=st.sampled_from([(-math.inf, -math.inf), (2.0, 4.0), (5.0, 5.5)]),
    g=st.floats(0.0, 1.0), al=st.floats(1e-4, 1.0), alpha_p=st.floats(0.0, 1.0), r=st.floats(0.3, 2.0),
    adapt=st.booleans(), yp=st.tuples(_unit, _unit, _unit), yr=st.tuples(_unit, _unit, _unit),
    p=st.tuples(_unit, _unit, _unit), q=_quat(), v=st.tuples(*(_unit for _ in range(6))),
)  # fmt: skip
def test_the_native_hand_arithmetic_is_the_python_it_replaced_to_the_last_bit(
    c, pos, qi, vi, s, rest, g, al, alpha_p, r, adapt, yp, yr, p, q, v
) -> None:  # type: ignore[no-untyped-def]
    """progauto._core._HandImpedance (crates/progauto-py/src/person.rs) against the
    Python it replaced: every output equal, bit for bit, at arbitrary states (the README's
    tables were measured with the Python arithmetic)."""
    from progauto._core import _HandImpedance

    S = (*pos, *qi, *vi)
    args = (S, s, *rest, g, al, alpha_p, r, adapt, yp, yr, *p, *q, *v)
    got = _HandImpedance(*c).wrench(*args)
    want = _impedance_oracle(c, *args)
    assert got == want


# --------------------------------------------------------------------------------------
# The native state machine against the Python it replaced


def _drive(op_cls: type, case: str) -> Tuple[list, list, list]:
    """Drives one operator of ``op_cls`` through ``case``; returns its wrenches (as int64
    bit patterns), cues with pace, path time and hand target, and events."""
    task = pick_and_place()
    new_via = (np.array([0.5, 0.0, 0.6]), QUP)
    dt = 1e-3
    if case == "push":
        # Let go at the start, watched the robot, grabbed and pushed, the robot gives way.
        mod = Modification(segment=0, from_cycle=1, via_point=new_via, grab_after_s=0.5)
        op = op_cls(task, OperatorParams(**QUIET), seed=2, modification=mod)
        robot = Playback(task, t_start=1.0)
        T = 24.0
    elif case == "give_up":
        mod = Modification(segment=0, from_cycle=1, via_point=new_via, grab_after_s=0.5)
        op = op_cls(task, OperatorParams(**QUIET), seed=2, modification=mod)
        robot = Playback(task, t_start=1.0)
        T = 20.0  # a stiff robot that never gives way
    else:
        # Guiding a free point mass with noise, pace adaptation and rests at the vias,
        # autonomy on and off (release, let go, watch, cues again).
        rests = Task(
            [
                Segment(via=[(A, QA), (UP, QUP), (B, QB)], duration_s=2.5, stop_at_via=True),
                Segment(via=[(B, QB), (UP, QUP), (A, QA)], duration_s=2.5),
            ]
        )
        prm = OperatorParams(pace_force_N=8.0, least_jerk_via_times=case == "least_jerk")
        op = op_cls(rests, prm, seed=5, modification=Modification(1, 1, new_via))
        robot = PointMass(A, QA)
        T = 18.0
    autonomous = case != "guide"
    ws, info = [], []
    out = np.zeros(6)
    for k in range(int(round(T / dt))):
        t = k * dt
        if case in ("guide", "least_jerk"):
            autonomous = 13.2 <= t < 16.0
            p, q, v = robot.p, robot.q, robot.v
        else:
            robot.at(t)
            p, q, v = robot.p, robot.q, robot.v
        w, cue = op.step(t, p, q, v, autonomous=autonomous, out=out)
        ws.append(w.view(np.int64).copy())
        ht = op.hand_target
        info.append((cue, op.mode, op.pace, op.path_time, None if ht is None else np.concatenate(ht).tolist()))
        if case == "push" and op.mode == PUSHING and np.linalg.norm(w[:3]) > 8.0 and robot.free is None:
            robot.free = PointMass(robot.p, robot.q)
            robot.free.v = robot.v.copy()
            autonomous = False
        if isinstance(robot, PointMass):
            robot.advance(w, dt)
        elif robot.free is not None:
            robot.free.advance(w, dt)
    return ws, info, list(op.events)


@pytest.mark.parametrize("case", ["push", "give_up", "guide", "least_jerk"])
def test_native_state_machine_is_the_python_it_replaced(case: str) -> None:
    """progauto._core._OperatorCore (crates/progauto-sim/src/operator.rs) against the
    faee495 Python of Operator.step (tests/_operator_oracle.py): every wrench bit for bit,
    every cue, mode, pace, path time and hand target, every event, over a push the robot
    gives way to, a push it does not (give up), and guiding with noise, pace adaptation,
    rests at the vias, a modification while teaching and autonomy on and off (release,
    let go, watching the robot, cues again)."""
    from _operator_oracle import OldOperator

    ws_new, info_new, ev_new = _drive(Operator, case)
    ws_old, info_old, ev_old = _drive(OldOperator, case)
    kinds = {e[1] for e in ev_old}
    want = {"push": {"let_go", "grab", "push_end", "cue"}, "give_up": {"grab", "give_up"},
            "guide": {"release", "let_go", "cue"}, "least_jerk": {"release", "cue"}}[case]  # fmt: skip
    assert want <= kinds, (case, kinds)  # the case exercises what it claims
    if case in ("guide", "least_jerk"):
        assert any(e[1] == "cue" and e[2:] == (1, 1) for e in ev_old)  # the modified segment
    assert ev_new == ev_old
    for k, (a, b) in enumerate(zip(ws_new, ws_old)):
        assert np.array_equal(a, b), (case, k, a.view(np.float64), b.view(np.float64))
    assert info_new == info_old


def test_native_gemv_is_numpys_dot_bit_for_bit() -> None:
    """The person's trajectory sample and the native loop's J q_dot call numpy's own BLAS
    gemv (progauto._blas): the same bits as ndarray.dot, on the shapes they use; a plain
    sum differs (so the comparison can fail)."""
    import glob
    import os

    from progauto import _blas, _core

    if not glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "lib*openblas*")):
        pytest.skip(f"numpy without its bundled OpenBLAS: {_blas.SOURCE}")
    assert _core._blas_dgemv_set() and _blas.SOURCE.startswith("numpy's BLAS"), _blas.SOURCE
    rng = np.random.default_rng(7)
    plain_differs = 0
    for rows, cols in ((12, 6), (6, 7), (6, 6)):
        for _ in range(2000):
            m = rng.standard_normal((rows, cols)) * 10.0 ** rng.uniform(-4, 4)
            x = rng.standard_normal(cols)
            got = _core._gemv(m, x)
            assert np.array_equal(got.view(np.int64), m.dot(x).view(np.int64))
            plain = np.array([sum(m[i, j] * x[j] for j in range(cols)) for i in range(rows)])
            plain_differs += not np.array_equal(plain, got)
    assert plain_differs > 100


def test_a_planner_error_is_raised_again_and_a_nan_time_is_refused() -> None:
    """A failing plan at the first step leaves no person without a path: the next step
    raises it again. A path sampled at NaN is a ValueError, and the path still samples."""

    class Failing(Operator):
        def _segment_path(self, *args):  # type: ignore[no-untyped-def]
            raise RuntimeError("no plan")

    op = Failing(pick_and_place(), seed=0)
    for t in (0.0, 0.001):
        with pytest.raises(RuntimeError, match="no plan"):
            op.step(t, A, QA, np.zeros(6))
    assert op.events == []
    path = MinJerkPath([0.0, 1.0], np.array([A, B]), np.array([QA, QA]))
    with pytest.raises(ValueError, match="NaN"):
        path.sample(math.nan)
    np.testing.assert_allclose(path.sample(0.5)[:3], 0.5 * (A + B), atol=1e-12)
    with pytest.raises(ValueError, match="contiguous"):
        op.step(0.002, A, QA, np.zeros(6), out=np.zeros(12)[::2])
