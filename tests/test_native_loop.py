"""The native loop (``SimConfig.native_loop``, ``progauto._core._LoopKernel``): the same
run as the Python loop to the last bit, where it applies, and a clear reason where not."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import progauto as pa
from progauto import _core, scenarios
from progauto.errors import ShapeError
from progauto.metrics import run_metrics
from progauto.operator import OperatorParams
from progauto.robot import ARM6_XML, load_robot
from progauto.sim import Faults, SimConfig, simulate

pytestmark = pytest.mark.skipif(not _core.NATIVE_DYNAMICS, reason="the build has no native dynamics path")


def _both(task, **kwargs):
    runs = {}
    for native in (True, False):
        res = simulate(task, SimConfig(native_loop=native, **kwargs))
        assert res.native_loop is native
        runs[native] = res
    return runs[True], runs[False]


def _assert_same_run(a, b) -> None:
    n = len(a.log)
    assert n == len(b.log)
    np.testing.assert_array_equal(a.log.rows[:n], b.log.rows[:n])
    np.testing.assert_array_equal(a.log.time[:n], b.log.time[:n])
    for name, x in a.arrays().items():
        np.testing.assert_array_equal(x, b.arrays()[name], err_msg=name)
    np.testing.assert_array_equal(a.controller_torque, b.controller_torque)
    assert a.operator_events == b.operator_events
    assert a.fits == b.fits and a.cue_errors == b.cue_errors
    assert len(a.segment_goals) == len(b.segment_goals)
    for (ka, pa_, qa), (kb, pb, qb) in zip(a.segment_goals, b.segment_goals):
        assert ka == kb
        np.testing.assert_array_equal(pa_, pb)
        np.testing.assert_array_equal(qa, qb)
    ma, mb = run_metrics(a), run_metrics(b)
    for key in ("wall_time_s", "loop_path"):
        ma.pop(key, None), mb.pop(key, None)
    assert ma == mb


def test_grasps_releases_and_the_feeder_bit_for_bit() -> None:
    """Pick-and-place with the object held from the start, two cues (a release at B, a
    grasp at A, the feeder's next object): every logged signal, wrench and torque equal."""
    spec = load_robot(None)
    a, b = _both(scenarios.pick_and_place_task(spec), params=pa.Params(), seed=3, duration_s=14.0, robot=spec)
    assert len(a.operator_events) >= 3  # start and two cues
    assert np.abs(a.external_wrench - a.person_wrench).max() > 0.5  # the held object's weight
    _assert_same_run(a, b)


def test_autonomy_and_segment_ends_by_convergence_bit_for_bit() -> None:
    """Up to one autonomous cycle (segment ends by the DMP's goal test, the supervisor's
    own gripper toggles, the person letting go), with the person's let-go time set."""
    spec = load_robot(None)
    task = scenarios.pick_and_place_task(spec)
    kw = dict(params=pa.Params(), seed=2, duration_s=60.0, robot=spec, stop_after_autonomous_cycles=1)
    a, b = _both(task, **kw)
    assert a.segment_goals, "the run reached no autonomous segment end"
    _assert_same_run(a, b)
    a, b = _both(task, **{**kw, "duration_s": 8.0, "faults": Faults(let_go_at_s=5.0)})
    assert not a.person_wrench[5100:].any()
    _assert_same_run(a, b)


def test_a_six_joint_arm_without_gripper_bit_for_bit() -> None:
    spec = load_robot(str(ARM6_XML))
    a, b = _both(scenarios.pick_and_place_task(spec), params=pa.Params(), seed=0, duration_s=4.0, robot=spec)
    assert a.spec.n_arm == 6
    _assert_same_run(a, b)


def test_it_is_the_default_where_it_applies_and_says_why_not() -> None:
    spec = load_robot(None)
    task = scenarios.pick_and_place_task(spec)
    base = dict(params=pa.Params(), seed=0, duration_s=0.05, robot=spec)
    assert simulate(task, SimConfig(**base)).native_loop
    cases = [
        ({"force_noise_std_n": 0.5}, "noise and filter"),
        ({"filter_cutoff_hz": 30.0}, "noise and filter"),
        ({"faults": Faults(dt_jitter=0.1)}, "fault injection"),
        ({"faults": Faults(dropped_cycles=((0.01, 2),))}, "fault injection"),
        ({"faults": Faults(stale_wrench=(0.01, 0.01))}, "fault injection"),
    ]
    for extra, why in cases:
        assert not simulate(task, SimConfig(**base, **extra)).native_loop, extra
        with pytest.raises(ValueError, match=why):
            simulate(task, SimConfig(**base, **extra, native_loop=True))
    # The Python dynamics path: the Python loop.
    from progauto import sim

    class PythonDynamics(sim.Dynamics):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, native=False, **kwargs)

    orig = sim.Dynamics
    sim.Dynamics = PythonDynamics
    try:
        assert not simulate(task, SimConfig(**base)).native_loop
        with pytest.raises(ValueError, match="Python path"):
            simulate(task, SimConfig(**base, native_loop=True))
    finally:
        sim.Dynamics = orig


def test_the_kernel_rejects_arrays_of_the_wrong_shape_and_resized_ones() -> None:
    """Built only by progauto.sim, but its array checks are what keeps its raw writes in
    bounds: a wrong shape at construction and an array resized afterwards are errors."""
    from progauto import sim
    from progauto.dynamics import Dynamics
    from progauto.plant import Plant

    spec = load_robot(None)
    dyn, plant = Dynamics(spec), Plant(spec)
    ctrl = pa.Controller(pa.Params())
    rows = 10
    n = spec.n_arm
    arrays = {
        "person": np.zeros((rows, 6)),
        "log_rows": np.zeros((rows, _core.signal_length())),
        "log_time": np.zeros(rows),
        "robot_p": np.zeros((rows, 3)),
        "robot_q": np.zeros((rows, 4)),
        "torques": np.zeros((rows, n)),
        "ctrl_torques": np.zeros((rows, n)),
        "external": np.zeros((rows, 6)),
        "unmodelled": np.zeros((rows, 6)),
    }
    cfg = SimConfig(robot=spec)
    for name, bad in [("robot_q", np.zeros((rows, 3))), ("torques", np.zeros((rows, n), order="F")), ("log_time", np.zeros(rows, dtype=np.float32))]:
        with pytest.raises(ShapeError, match=name):
            sim._native_loop(cfg, dyn, plant, {**arrays, name: bad}, ctrl)
    kernel, why = sim._native_loop(cfg, dyn, plant, arrays, ctrl)
    assert kernel is not None, why
    ctrl.set_null_space_posture(plant.q)
    dyn.compute(plant.q, plant.qd)
    assert kernel.step(0, 0.0, plant.dt) in (0, 1, 2, 3)
    assert arrays["log_time"][0] == 0.0 and arrays["torques"][0].any()
    with pytest.raises(IndexError):
        kernel.step(rows, 0.0, plant.dt)
    arrays["torques"].resize((rows - 5, n), refcheck=False)
    with pytest.raises(pa.StateError, match="resized"):
        kernel.step(1, 0.001, plant.dt)


def test_practised_operator_runs_the_same_in_both_loops_with_least_jerk_via_times() -> None:
    """An operator option that changes the person's path code (least-jerk via times): the
    person is Python in both loops, so the runs agree."""
    spec = load_robot(None)
    op = replace(OperatorParams(), timing_std=0.0, least_jerk_via_times=True)
    a, b = _both(scenarios.pick_and_place_task(spec), params=pa.Params(), operator=op, seed=1, duration_s=7.0, robot=spec)
    _assert_same_run(a, b)
