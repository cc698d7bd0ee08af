"""The native loop (``SimConfig.native_loop``, ``progauto._core._LoopKernel``): the same
run as the Python loop to the last bit, where it applies, and a clear reason where not."""

from __future__ import annotations

from dataclasses import replace

import math

import numpy as np
import pytest

import progauto as pa
from progauto import _core, scenarios
from progauto.errors import ShapeError
from progauto.metrics import run_metrics
from progauto.operator import Operator, OperatorParams, Segment, Task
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


def _same_bits(x, y, what: str) -> None:
    """Equal to the last bit (assert_array_equal would take -0.0 for 0.0 and any NaN for
    any other): the float64 arrays compared as their 64-bit patterns."""
    x, y = np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(y, dtype=np.float64)
    assert x.shape == y.shape, what
    np.testing.assert_array_equal(x.view(np.int64), y.view(np.int64), err_msg=what)


def _assert_same_run(a, b) -> None:
    n = len(a.log)
    assert n == len(b.log)
    _same_bits(a.log.rows[:n], b.log.rows[:n], "log")
    _same_bits(a.log.time[:n], b.log.time[:n], "time")
    for name, x in a.arrays().items():
        _same_bits(x, b.arrays()[name], name)
    _same_bits(a.controller_torque, b.controller_torque, "controller_torque")
    assert a.operator_events == b.operator_events
    assert a.fits == b.fits and a.cue_errors == b.cue_errors
    assert len(a.segment_goals) == len(b.segment_goals)
    for (ka, pa_, qa), (kb, pb, qb) in zip(a.segment_goals, b.segment_goals):
        assert ka == kb
        _same_bits(pa_, pb, "goal position")
        _same_bits(qa, qb, "goal orientation")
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


def test_motors_with_gear_bit_for_bit(tmp_path) -> None:
    """The 6-DoF arm with every motor geared 2:1 (ctrl = tau / gear, the limits halved):
    the kernel's division is the Python loop's."""
    from progauto.robot import ARM6_XML

    text = ARM6_XML.read_text().replace('gear="1"', 'gear="2"')
    assert text.count('gear="2"') == 6
    geared = tmp_path / "arm6_geared.xml"
    geared.write_text(text)
    spec = load_robot(str(geared))
    assert np.all(np.asarray(spec.arm_actuator_gear) == 2.0)
    a, b = _both(scenarios.pick_and_place_task(spec), params=pa.Params(), seed=0, duration_s=3.0, robot=spec)
    assert np.abs(a.joint_torque).max() > 1.0
    _assert_same_run(a, b)


def test_v_is_numpys_matmul_to_the_last_bit() -> None:
    """The Python loop computes v = J q_dot with ndarray.dot, the native loop with numpy's
    own cblas_dgemv (progauto._blas; tests/test_operator.py checks it against
    ndarray.dot); the README's runs were measured with np.matmul: the same gemv, equal to
    the last bit (here at 20 000 random 6 x 7 and 6 x 6 cases; on five whole runs when it
    changed)."""
    rng = np.random.default_rng(3)
    v1, v2 = np.zeros(6), np.zeros(6)
    for n in (7, 6):
        for _ in range(10_000):
            J = rng.normal(size=(6, n)) * rng.uniform(1e-3, 10.0)
            qd = rng.normal(size=n) * rng.uniform(1e-4, 5.0)
            np.matmul(J, qd, out=v1)
            J.dot(qd, out=v2)
            _same_bits(v1, v2, "J q_dot")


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
    # A plant whose sensor model is overridden, a kernel that cannot be set up: the Python
    # loop, and native_loop=True says why.
    from progauto import sim

    class OwnSensor(sim.Plant):
        def wrist_wrench(self, person_wrench=None):
            return super().wrist_wrench(person_wrench)

    class Unloadable:
        def __init__(self, *args):
            raise OSError("libmujoco.so: cannot open shared object file")

    class OwnPerson(sim.Operator):
        def step(self, *args, **kwargs):
            return super().step(*args, **kwargs)

    for name, value, why in (
        ("Plant", OwnSensor, "OwnSensor.wrist_wrench overrides"),
        ("Operator", OwnPerson, "OwnPerson.step overrides"),
        ("_core", None, "could not be set up"),
    ):
        if name in ("Plant", "Operator"):
            orig_value, target = getattr(sim, name), sim
        else:
            orig_value, target = _core._LoopKernel, _core
            name, value = "_LoopKernel", Unloadable
        setattr(target, name, value)
        try:
            assert not simulate(task, SimConfig(**base)).native_loop
            with pytest.raises(ValueError, match=why):
                simulate(task, SimConfig(**base, native_loop=True))
        finally:
            setattr(target, name, orig_value)
    # The Python dynamics path: the Python loop.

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
        "robot_v": np.zeros((rows, 6)),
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
    flags = kernel.step(0, 0.0, plant.dt)
    assert flags & 2 == (2 if ctrl.gripper_closed else 0) and flags & ~3 == 0
    assert arrays["log_time"][0] == 0.0 and arrays["torques"][0].any()
    with pytest.raises(IndexError):
        kernel.step(rows, 0.0, plant.dt)
    # The run loop: the person first, then the step, until the end of the arrays (k_end
    # beyond the rows is cut to them; nothing else stops this idle run before).
    p0, q0 = dyn.terms.p.copy(), dyn.terms.quat.copy()
    p1 = p0 + [0.0, 0.1, 0.0]
    op = Operator(Task([Segment(via=[(p0, q0), (p1, q0)], duration_s=1.0), Segment(via=[(p1, q0), (p0, q0)], duration_s=1.0)]))
    assert kernel.timing() is None
    kernel.set_timing(True)
    k, t, flags, cue = kernel.run(1, rows + 100, 0.001, plant.dt, op._core, op, True, 0.0, math.inf, False, False, False, -1, 0)
    assert (k, cue) == (rows, False) and t == pytest.approx(rows * plant.dt)
    timed, parts = kernel.timing()  # the kernel's own split of the steps it ran
    assert timed == rows - 1 and len(parts) == 5 and all(us >= 0.0 for _, us in parts)
    assert dict(parts)["MuJoCo (mj_applyFT, mj_step2, mj_step1)"] > 0.0
    assert np.all(arrays["robot_v"][1:].any(axis=1)) and arrays["log_time"][rows - 1] > 0.0
    assert kernel.run(rows, rows, t, plant.dt, op._core, op, True, 0.0, math.inf, False, False, False, -1, 0)[0] == rows
    arrays["torques"].resize((rows - 5, n), refcheck=False)
    with pytest.raises(pa.StateError, match="`torques` was resized"):
        kernel.step(1, 0.001, plant.dt)


def test_a_mujoco_error_in_the_kernel_is_an_exception_not_an_exit() -> None:
    """MuJoCo's default error handler ends the process; the kernel intercepts errors as
    the bindings do, so an error inside mj_step2 (an unknown solver type) is a StateError
    with MuJoCo's message, and the process goes on."""
    from progauto import sim
    from progauto.dynamics import Dynamics
    from progauto.plant import Plant

    spec = load_robot(None)
    dyn, plant = Dynamics(spec), Plant(spec)
    ctrl = pa.Controller(pa.Params())
    rows, n = 4, spec.n_arm
    arrays = {
        "person": np.zeros((rows, 6)), "log_rows": np.zeros((rows, _core.signal_length())),
        "log_time": np.zeros(rows), "robot_p": np.zeros((rows, 3)), "robot_q": np.zeros((rows, 4)),
        "robot_v": np.zeros((rows, 6)), "torques": np.zeros((rows, n)), "ctrl_torques": np.zeros((rows, n)),
        "external": np.zeros((rows, 6)), "unmodelled": np.zeros((rows, 6)),
    }  # fmt: skip
    kernel, why = sim._native_loop(SimConfig(robot=spec), dyn, plant, arrays, ctrl)
    assert kernel is not None, why
    dyn.compute(plant.q, plant.qd)
    kernel.step(0, 0.0, plant.dt)
    plant.model.opt.solver = 99
    with pytest.raises(pa.StateError, match="unknown solver type 99"):
        kernel.step(1, 0.001, plant.dt)
    plant.model.opt.solver = 2
    kernel.step(2, 0.002, plant.dt)  # the kernel and MuJoCo still work


def test_practised_operator_runs_the_same_in_both_loops_with_least_jerk_via_times() -> None:
    """An operator option that changes the person's path code (least-jerk via times): the
    person is Python in both loops, so the runs agree."""
    spec = load_robot(None)
    op = replace(OperatorParams(), timing_std=0.0, least_jerk_via_times=True)
    a, b = _both(scenarios.pick_and_place_task(spec), params=pa.Params(), operator=op, seed=1, duration_s=7.0, robot=spec)
    _assert_same_run(a, b)
