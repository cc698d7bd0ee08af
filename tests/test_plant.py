"""The MuJoCo plant (progauto.plant): torque control, applied wrench, grasping, wrist sensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from progauto.dynamics import Dynamics
from progauto.plant import Plant
from progauto.robot import ARM6_XML, SCENE_XML, load_robot

DAMPING_NMS_PER_RAD = 5.0


@pytest.fixture(scope="module")
def scene_spec():
    return load_robot(SCENE_XML)


@pytest.fixture()
def plant(scene_spec):
    return Plant(scene_spec)


@pytest.fixture(scope="module")
def dyn(scene_spec):
    return Dynamics(scene_spec)


def run(
    plant, dyn, seconds, *, q_target=None, kp=0.0, kd=DAMPING_NMS_PER_RAD, gravity=True, wrench=None
):
    """Joint-space control at the plant's rate: tau = g(q) + kp (q_target - q) - kd qd."""
    for _ in range(int(round(seconds / plant.dt))):
        q, qd = plant.q, plant.qd
        tau = -kd * qd
        if gravity:
            tau = tau + dyn.compute(q, qd).g
        if q_target is not None:
            tau = tau + kp * (q_target - q)
        plant.step(tau, wrench)


def move(plant, dyn, q_goal, seconds):
    """Joint-space PD along a smooth (minimum-jerk) interpolation to q_goal."""
    q_start = plant.q.copy()
    steps = int(round(seconds / plant.dt))
    for k in range(steps):
        s = (k + 1) / steps
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
        run(plant, dyn, plant.dt, q_target=q_start + s * (q_goal - q_start), kp=600.0, kd=40.0)
    run(plant, dyn, 0.3, q_target=q_goal, kp=600.0, kd=40.0)


@pytest.mark.parametrize("path", [SCENE_XML, ARM6_XML], ids=["lwr4plus_scene", "arm6"])
def test_gravity_compensation_with_damping_holds_the_arm_still(path):
    spec = load_robot(path)
    plant, dyn = Plant(spec), Dynamics(spec)
    assert plant.dt == 0.001
    p0 = plant.ee_position.copy()
    run(plant, dyn, 2.0)
    assert plant.time == pytest.approx(2.0)
    assert np.linalg.norm(plant.ee_position - p0) < 1e-3
    np.testing.assert_allclose(plant.q, spec.home_q, atol=1e-3)


@pytest.mark.parametrize("path", [SCENE_XML, ARM6_XML], ids=["lwr4plus_scene", "arm6"])
def test_without_gravity_compensation_the_arm_falls(path):
    spec = load_robot(path)
    plant, dyn = Plant(spec), Dynamics(spec)
    p0 = plant.ee_position.copy()
    run(plant, dyn, 0.5, gravity=False)
    assert p0[2] - plant.ee_position[2] > 0.05


def test_world_x_force_at_the_tool_accelerates_it_along_x(plant, dyn):
    """A 10 N push along world x on the gravity-compensated, otherwise free arm.

    From rest, p(t) - p(0) = 1/2 J M^-1 J^T F t^2 to first order; after N semi-implicit
    Euler steps of dt, 1/2 J M^-1 J^T F dt^2 N (N + 1).
    """
    force = np.array([10.0, 0, 0, 0, 0, 0])
    t = dyn.compute(plant.q, plant.qd)
    predicted_acc = (t.J @ np.linalg.solve(t.M, t.J.T @ force))[:3]
    p0 = plant.ee_position.copy()
    seconds = 0.02
    run(plant, dyn, seconds, kd=0.0, wrench=force)
    dp = plant.ee_position - p0
    assert dp[0] > 0 and dp[0] > 2 * np.abs(dp[1:]).max()
    n = int(round(seconds / plant.dt))
    predicted = 0.5 * predicted_acc * plant.dt**2 * n * (n + 1)
    np.testing.assert_allclose(dp, predicted, rtol=0, atol=0.005 * abs(dp[0]))
    # The twist is J qd (plant and model agree on frames and ordering).
    t = dyn.compute(plant.q, plant.qd)
    np.testing.assert_allclose(plant.ee_twist, t.J @ plant.qd, atol=1e-9)
    assert plant.ee_twist[0] > 0


def test_no_wrench_means_no_motion_and_wrench_is_cleared_each_step(plant, dyn):
    run(plant, dyn, 0.01, kd=0.0, wrench=np.array([10.0, 0, 0, 0, 0, 0]))
    assert np.any(plant.data.qfrc_applied != 0.0)
    run(plant, dyn, 0.001, kd=0.0)
    np.testing.assert_array_equal(plant.data.qfrc_applied, 0.0)


def test_plant_and_dynamics_agree_on_the_tool_pose(plant, dyn):
    run(plant, dyn, 0.05, kd=0.0, wrench=np.array([5.0, -3.0, 2.0, 0.5, 0.2, -0.3]))
    t = dyn.compute(plant.q, plant.qd)
    p, quat = plant.ee_pose()
    np.testing.assert_allclose(p, t.p, atol=1e-12)
    assert min(np.linalg.norm(quat - t.quat), np.linalg.norm(quat + t.quat)) < 1e-12


def _grasp_pose(spec, height=0.02):
    res = spec.inverse_kinematics(spec.feeder_a + [0, 0, height], tool_x=(-1, 0, 0))
    assert res.success
    return res.q


def test_grasp_carries_the_object_and_release_drops_it(scene_spec, dyn):
    plant = Plant(scene_spec)
    plant.reset(_grasp_pose(scene_spec))
    run(plant, dyn, 0.05, q_target=_grasp_pose(scene_spec), kp=600.0, kd=40.0)
    obj0 = plant.object_position("object_0")
    assert np.linalg.norm(obj0 - plant.ee_position) < 0.01
    assert plant.held_object is None and plant.held_object_mass == 0.0

    assert plant.close() == "object_0"
    assert plant.gripper_closed and plant.held_object == "object_0"
    assert plant.held_object_mass == pytest.approx(0.1)
    offset = plant.object_position("object_0") - plant.ee_position

    q_up = _grasp_pose(scene_spec, height=0.17)
    move(plant, dyn, q_up, 1.0)
    lifted = plant.object_position("object_0")
    assert lifted[2] - obj0[2] > 0.14
    np.testing.assert_allclose(lifted - plant.ee_position, offset, atol=3e-3)
    # The neighbours stayed on the feeder.
    for other in ("object_1", "object_2"):
        assert plant.object_position(other)[2] == pytest.approx(obj0[2], abs=2e-3)
    # Finger joints closed to the object's width.
    np.testing.assert_allclose(
        plant.data.qpos[scene_spec.gripper_qpos_adr], scene_spec.gripper_closed, atol=2e-3
    )

    # Held still long enough for MuJoCo to mark the object "ready to sleep" (the robot keeps
    # it awake): the release must still let it fall, not freeze it in mid-air.
    run(plant, dyn, 0.5, q_target=q_up, kp=600.0, kd=40.0)
    tree = plant.model.body_treeid[plant.model.body("object_0").id]
    assert plant.data.tree_asleep[tree] == -1

    assert plant.open() == "object_0"
    assert plant.held_object is None and not plant.gripper_closed
    ee_before = plant.ee_position.copy()
    run(plant, dyn, 0.8, q_target=q_up, kp=600.0, kd=40.0)
    dropped = plant.object_position("object_0")
    assert dropped[2] == pytest.approx(obj0[2], abs=5e-3)  # back on the feeder
    assert np.linalg.norm(plant.ee_position - ee_before) < 5e-3
    assert plant.close() is None  # nothing within reach of the raised tool


def test_close_far_from_objects_grasps_nothing(plant):
    assert plant.close() is None
    assert plant.gripper_closed and plant.held_object is None


def test_wrist_wrench_includes_the_held_weight_and_tare_removes_it(scene_spec, dyn):
    plant = Plant(scene_spec)
    q = _grasp_pose(scene_spec)
    plant.reset(q)
    np.testing.assert_array_equal(plant.wrist_wrench(), 0.0)
    person = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3])
    np.testing.assert_allclose(plant.wrist_wrench(person), person)
    plant.close()
    w = plant.wrist_wrench().copy()
    weight = np.array([0, 0, -0.1 * 9.81])
    np.testing.assert_allclose(w[:3], weight, atol=1e-12)
    r = plant.object_position("object_0") - plant.ee_position
    np.testing.assert_allclose(w[3:], np.cross(r, weight), atol=1e-12)

    plant.tare()
    np.testing.assert_allclose(plant.wrist_wrench(), 0.0, atol=1e-12)
    np.testing.assert_allclose(plant.wrist_wrench(person), person, atol=1e-12)
    # The tare follows the tool: still zero after turning the wrist with the object.
    q_turned = q.copy()
    q_turned[-1] += 1.0
    move(plant, dyn, q_turned, 0.5)
    assert abs(plant.q[-1] - q_turned[-1]) < 0.01
    np.testing.assert_allclose(plant.wrist_wrench(), 0.0, atol=1e-4)
    # Released, with the tare cleared, the sensor reads the person only.
    plant.open()
    plant.tare()
    np.testing.assert_allclose(plant.wrist_wrench(person), person, atol=1e-12)


def test_wrist_wrench_noise_is_seeded_gaussian():
    spec = load_robot(SCENE_XML)
    readings = []
    for _ in range(2):
        plant = Plant(spec, force_noise_std_n=0.5, torque_noise_std_nm=0.05, seed=7)
        readings.append(np.array([plant.wrist_wrench().copy() for _ in range(4000)]))
    np.testing.assert_array_equal(readings[0], readings[1])
    std = readings[0].std(axis=0)
    np.testing.assert_allclose(std[:3], 0.5, rtol=0.05)
    np.testing.assert_allclose(std[3:], 0.05, rtol=0.05)
    np.testing.assert_allclose(readings[0].mean(axis=0), 0.0, atol=0.05)
    other = Plant(spec, force_noise_std_n=0.5, torque_noise_std_nm=0.05, seed=8)
    assert not np.array_equal(other.wrist_wrench(), readings[0][0])


def test_wrist_wrench_low_pass_filter_has_the_given_time_constant():
    cutoff_hz = 10.0
    plant = Plant(load_robot(SCENE_XML), filter_cutoff_hz=cutoff_hz)
    np.testing.assert_array_equal(plant.wrist_wrench(), np.zeros(6))  # the filter starts at rest
    step = np.array([10.0, 0, 0, 0, 0, 1.0])
    tau_samples = int(round(1.0 / (2 * math.pi * cutoff_hz) / plant.dt))
    for _ in range(tau_samples):
        y = plant.wrist_wrench(step)
    np.testing.assert_allclose(y, step * (1 - math.exp(-1)), rtol=0.02)
    for _ in range(20 * tau_samples):
        y = plant.wrist_wrench(step)
    np.testing.assert_allclose(y, step, rtol=1e-6)
    plant.reset()
    np.testing.assert_allclose(plant.wrist_wrench(), 0.0)  # filter restarted


def test_set_object_pose_places_and_wakes_an_object(plant, dyn):
    target = plant.spec.container_b + [0, 0, 0.1]
    plant.set_object_pose("object_1", target)
    np.testing.assert_allclose(plant.object_position("object_1"), target, atol=1e-12)
    run(plant, dyn, 0.6)
    # It fell into the container and rests on its floor.
    np.testing.assert_allclose(
        plant.object_position("object_1"), plant.spec.container_b + [0, 0, 0.02], atol=3e-3
    )
    with pytest.raises(ValueError, match="no graspable object named 'nope'"):
        plant.set_object_pose("nope", target)


def test_reset_restores_the_initial_state(plant, dyn):
    objects0 = [plant.object_position(n) for n in plant.object_names]
    plant.set_object_pose("object_2", plant.spec.container_b + [0, 0, 0.1])
    run(plant, dyn, 0.1, gravity=False)
    plant.close()
    plant.reset()
    assert plant.time == 0.0 and not plant.gripper_closed and plant.held_object is None
    np.testing.assert_allclose(plant.q, plant.spec.home_q)
    np.testing.assert_array_equal(plant.qd, 0.0)
    for name, p in zip(plant.object_names, objects0, strict=True):
        np.testing.assert_allclose(plant.object_position(name), p)


def test_torques_are_clamped_to_the_limits(plant):
    tau = np.full(7, 1e4)
    plant.step(tau)
    np.testing.assert_allclose(
        plant.data.actuator_force[plant.spec.arm_actuator_ids], plant.spec.torque_limits_nm
    )


def test_bad_step_input_raises(plant):
    with pytest.raises(ValueError, match=r"`tau` must have shape \(7,\)"):
        plant.step(np.zeros(6))
    with pytest.raises(ValueError, match="`tau` must be finite"):
        plant.step(np.array([0, 0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match=r"`wrench` must have shape \(6,\)"):
        plant.step(np.zeros(7), np.zeros(3))
    with pytest.raises(ValueError, match="`wrench` must be finite"):
        plant.step(np.zeros(7), np.array([np.inf, 0, 0, 0, 0, 0]))
    assert plant.time == 0.0  # nothing was stepped
    plant.step([0.0] * 7)  # sequences are accepted
    with pytest.raises(ValueError, match="`q0` must be 7 finite"):
        plant.reset(np.zeros(3))


def test_bad_parameters_raise(scene_spec):
    with pytest.raises(ValueError, match="`force_noise_std_n`"):
        Plant(scene_spec, force_noise_std_n=-1.0)
    with pytest.raises(ValueError, match=r"`filter_cutoff_hz` must be in \(0, 500\) Hz"):
        Plant(scene_spec, filter_cutoff_hz=600.0)
    with pytest.raises(ValueError, match="`grasp_radius_m`"):
        Plant(scene_spec, grasp_radius_m=0.0)


def test_arm6_plant_has_no_gripper_or_objects():
    plant = Plant(ARM6_XML)
    assert plant.object_names == () and plant.close() is None and plant.open() is None
    plant.step(np.zeros(6), np.zeros(6))
