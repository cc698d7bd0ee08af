"""The closed loop: MuJoCo plant, Pinocchio dynamics, the progauto controller and a
simulated person, at 1 kHz.

One cycle (``dt`` = the MJCF timestep, 1 ms)::

    q, q_dot            <- plant (MuJoCo)
    M, C, g, J, J_dot   <- Pinocchio at (q, q_dot), tool point LOCAL_WORLD_ALIGNED
    p, Q, v             <- tool pose and twist (what the robot measures)
    w_P, cue            <- operator.step(t, p, Q, v, autonomous)   (the person)
    F_h                 <- wrist sensor: w_P + held load - payload tare (+ noise, filter)
    tau                 <- controller.step_robot(...)  (core: Lambda_x, C_x, (30), J^T F + null space)
    plant.step(tau + g, w_P)   gravity compensated; the person's wrench at the tool point

The gripper follows the controller's command; at a grasp the payload tare is set the way
a real robot's load data would be (:meth:`progauto.plant.Plant.tare`). A feeder places the
next object on A when the previous one has been released.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
from numpy.typing import NDArray

from ._core import Controller, Params
from .dynamics import Dynamics
from .errors import StateError
from .operator import Modification, Operator, OperatorParams, Task
from .plant import Plant, _contiguous_view
from .record import SignalLog, signal_slices
from .robot import RobotSpec, load_robot

__all__ = ["SimConfig", "SimResult", "simulate"]

#: Where objects taken out of the container are put (on the table, out of the way).
_PARKING = np.array([0.2, -0.5, 0.021])


@dataclass
class Faults:
    """Faults injected into the simulated loop (README, "Safety").

    dropped_cycles: ``(t_start_s, n)`` pairs: from ``t_start_s`` on, ``n`` consecutive
        control cycles are lost (at most 20, as a real robot link tolerates): the robot
        repeats the last torque command and the controller runs again only afterwards,
        with ``dt`` the whole elapsed time.
    dt_jitter: each cycle lasts ``dt (1 + u)``, ``u`` uniform in ``[-dt_jitter, dt_jitter]``
        (plant step and the controller's ``dt`` alike); at most 0.5.
    wrench_spike: ``(t_s, force_n, duration_s)``: the wrench sensor reads an extra
        ``force_n`` along +x for ``duration_s`` (a glitch or a knock).
    stale_wrench: ``(t_s, duration_s)``: the wrench estimate freezes at its value at ``t_s``.
    let_go_at_s: the person lets go (zero wrench) from this time on.
    torque_limits: ``(max_torque (n,), max_rate (n,))`` applied by the controller to its
        joint torques (gravity compensation added after), e.g. 1000 N m/s.
    """

    dropped_cycles: tuple[tuple[float, int], ...] = ()
    dt_jitter: float = 0.0
    wrench_spike: Optional[tuple[float, float, float]] = None
    stale_wrench: Optional[tuple[float, float]] = None
    let_go_at_s: Optional[float] = None
    torque_limits: Optional[tuple[Any, Any]] = None

    def __post_init__(self) -> None:
        for t0, n in self.dropped_cycles:
            if not (0 <= int(n) <= 20) or not math.isfinite(t0):
                raise ValueError(f"Faults.dropped_cycles: ({t0}, {n}): n must be in [0, 20]")
        if not (0.0 <= self.dt_jitter <= 0.5):
            raise ValueError(f"Faults.dt_jitter = {self.dt_jitter}: allowed [0, 0.5]")


@dataclass
class SimConfig:
    """Settings of one simulated teaching session.

    params: controller parameters (the paper's by default).
    operator: the simulated person's parameters.
    seed: operator seed (path noise, timing) and sensor-noise seed.
    duration_s: simulated time, s.
    robot: MJCF path (default: the shipped LWR4+ scene) or a loaded RobotSpec.
    ee_site: the tool-point site of the MJCF.
    modification: optional modification imposed by the person.
    force_noise_std_n / torque_noise_std_nm / filter_cutoff_hz: wrist sensor model.
    gripper_closed_at_start: the gripper holds the first object at the start.
    stop_after_autonomous_cycles: end the run this many full task cycles after autonomy
        was entered (None: run for duration_s).
    """

    params: Params = field(default_factory=Params)
    operator: OperatorParams = field(default_factory=OperatorParams)
    seed: int = 0
    duration_s: float = 60.0
    robot: str | Path | RobotSpec | None = None
    ee_site: str = "ee"
    modification: Optional[Modification] = None
    force_noise_std_n: float = 0.0
    torque_noise_std_nm: float = 0.0
    filter_cutoff_hz: Optional[float] = None
    gripper_closed_at_start: bool = True
    stop_after_autonomous_cycles: Optional[int] = None
    faults: Faults = field(default_factory=Faults)
    native_loop: Optional[bool] = None
    """Run the steps natively (``progauto._core._LoopKernel.run``: per step ``v = J
    q_dot``, the simulated person's step, the wrist sensor, ``step_robot``, MuJoCo's step,
    the constraint and unmodelled wrenches, the log row and the next dynamics terms),
    returning to Python only for the loop's events (a cue, a segment end, the gripper, a
    fit, autonomy, progress), instead of the Python loop's dozen calls a step. The same
    numbers bit for bit (``tests/test_native_loop.py``).
    None: wherever it applies (the native dynamics path, no ``faults`` other than
    ``let_go_at_s``, a noiseless unfiltered sensor, the arm's joints and motors
    consecutive in MuJoCo's arrays, no subclass overriding a per-step method of ``Plant``,
    ``Dynamics`` or ``Operator``), else the Python loop; False: the Python loop; True: the native loop
    or a ``ValueError`` saying why not. A MuJoCo error inside a native step is a
    :class:`~progauto.errors.StateError` with MuJoCo's message (the Python loop raises
    MuJoCo's own ``FatalError``)."""
    unmodelled_wrench: bool = True
    """Record ``SimResult.unmodelled_wrench`` (the energy balance with the gripper's wrench
    counted needs it). One core call a step (:meth:`Controller.unmodelled_wrench`, about
    3 us in cProfile on the 2-core Intel Xeon 2.0 GHz VM of BENCHMARKS.md; ten NumPy
    calls before, about 50 us in an ad-hoc measurement); False skips it and leaves the
    array zero."""


@dataclass
class SimResult:
    """Everything a run produced."""

    log: SignalLog
    robot_p: NDArray[np.float64]
    robot_q: NDArray[np.float64]
    robot_v: NDArray[np.float64]
    person_wrench: NDArray[np.float64]
    external_wrench: NDArray[np.float64]
    operator_events: list[tuple[float, str, int, int]]
    controller: Controller
    spec: RobotSpec
    dt: float
    wall_time_s: float
    fits: list[tuple[float, int]]
    fit_dmps: list[Any]
    """The DMP each entry of ``fits`` produced (a ``CartesianDmp``, same order)."""
    segment_goals: list[tuple[int, NDArray[np.float64], NDArray[np.float64]]]
    """Per autonomous segment end: (step, goal position, goal orientation) of the DMP
    that ran it (the skill's DMP may be re-fitted afterwards)."""
    cue_errors: list[tuple[float, str]]
    joint_torque: NDArray[np.float64]
    controller_torque: NDArray[np.float64]
    step_dt: NDArray[np.float64]
    unmodelled_wrench: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 6)))
    """Per step, the task-space wrench the controller's dynamics model does not explain
    (the Pinocchio model's ``M qacc + C qdot + g`` less the commanded torque, the person's
    and the constraint forces, mapped with the dynamically consistent inverse): on the
    shipped arm the gripper's fingers, locked in the model and a position servo in
    MuJoCo, whose reaction on the wrist no model term carries. Zero to rounding on an
    arm without moving parts beyond its joints (``tests/test_sim.py``), and zero on a
    cycle the controller did not run (``Faults.dropped_cycles``; the energy balance
    leaves those out). Computed by :meth:`Controller.unmodelled_wrench`. Not part of
    ``external_wrench``; the energy balance is reported with and without it."""
    unmodelled_tracked: bool = False
    """Whether ``unmodelled_wrench`` was recorded (``SimConfig.unmodelled_wrench``)."""
    native_loop: bool = False
    """Whether the run used the native loop (:attr:`SimConfig.native_loop`)."""
    dynamics_native: bool = False
    """Whether the controller's dynamics terms came from the native path
    (:attr:`progauto.dynamics.Dynamics.native`; the same numbers either way on the shipped
    models, only the time differs)."""

    def arrays(self) -> dict[str, Any]:
        """The log plus the robot's measured pose, twist and the wrenches, for ``log.npz``."""
        n = len(self.log)
        return {
            "robot_p": self.robot_p[:n],
            "robot_q": self.robot_q[:n],
            "robot_v": self.robot_v[:n],
            "person_wrench": self.person_wrench[:n],
            "external_wrench": self.external_wrench[:n],
            "joint_torque": self.joint_torque[:n],
            "step_dt": self.step_dt[:n],
            "unmodelled_wrench": self.unmodelled_wrench[:n],
        }


def _initial_configuration(spec: RobotSpec, task: Task) -> NDArray[np.float64]:
    """Joint configuration at the task's first via pose (tool pose by IK)."""
    p0 = task.segments[0].positions[0]
    q0 = task.segments[0].quaternions[0]
    w, x, y, z = q0
    # Tool axes from the quaternion.
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    ik = spec.inverse_kinematics(p0, tool_z=r[:, 2], tool_x=r[:, 0], q_seed=spec.home_q)
    if not ik.success:
        from .robot import RobotModelError

        raise RobotModelError(
            f"{spec.path}: the task's start pose {np.round(p0, 4).tolist()} is not reachable "
            f"(IK error {ik.position_error_m:.3g} m, {ik.angle_error_rad:.3g} rad)"
        )
    return np.asarray(ik.q, dtype=float)


# The classes whose per-step methods the native loop performs (module names can be
# patched, e.g. by the benchmarks' instrumentation; these stay the originals).
_PLANT, _DYNAMICS, _OPERATOR = Plant, Dynamics, Operator


def _native_loop(
    config: SimConfig,
    dyn: Dynamics,
    plant: Plant,
    arrays: dict[str, NDArray[np.float64]],
    ctrl: Controller,
    op: Optional[Operator] = None,
) -> tuple[Any, str]:
    """The native loop kernel for this run, or None and why it does not apply."""
    import os

    import mujoco

    from . import _core

    faults = config.faults
    why = ""
    if not hasattr(_core, "_LoopKernel"):
        why = "this build of progauto._core has no _LoopKernel"
    elif not dyn.native:
        why = f"the dynamics run on the Python path ({dyn.native_unavailable})"
    elif faults.dropped_cycles or faults.dt_jitter or faults.wrench_spike is not None:
        why = "fault injection (dropped cycles, dt jitter or a wrench spike) runs in the Python loop"
    elif faults.stale_wrench is not None or faults.torque_limits is not None:
        why = "fault injection (a stale wrench or torque limits) runs in the Python loop"
    elif not plant._sensor_ideal:
        why = "the wrist sensor's noise and filter run in the Python loop"
    m, d = plant.model, plant.data
    arm_dof = np.asarray(plant.spec.arm_dof_adr, dtype=int)
    views = {
        "qpos": plant._qpos_view,
        "qvel": plant._qvel_view,
        "ctrl": plant._ctrl_view,
        "qfrc_applied": d.qfrc_applied,
        "qfrc_applied_arm": _contiguous_view(d.qfrc_applied, arm_dof),
        "qfrc_constraint_arm": _contiguous_view(d.qfrc_constraint, arm_dof),
        "ee_xpos": plant._ee_xpos,
        "ee_xmat": plant._ee_xmat,
        "xipos": d.xipos,
        **arrays,
    }
    if not why and any(v is None for v in views.values()):
        why = "the arm's joints or motors are not consecutive in MuJoCo's arrays"
    lib = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    if not why and not os.path.isfile(lib):
        why = f"no {lib} (the native loop calls MuJoCo's library directly; Linux wheels)"
    if not why and not isinstance(ctrl, Controller):
        why = f"the controller is a {type(ctrl).__name__}, not a progauto.Controller"
    # A subclass that overrides a per-step method would be bypassed by the kernel.
    for obj, base, methods in (
        (plant, _PLANT, ("wrist_wrench", "_step_trusted", "step")),
        (dyn, _DYNAMICS, ("compute",)),
        *(() if op is None else ((op, _OPERATOR, ("step",)),)),
    ):
        for name in methods:
            if not why and getattr(type(obj), name) is not getattr(base, name):
                why = f"{type(obj).__name__}.{name} overrides {base.__name__}.{name}"
    if why:
        return None, why
    try:
        kernel = _core._LoopKernel(
            ctrl,
            dyn._native,
            m,
            d,
            lib,
            views,
            None if plant._unit_gear else [float(x) for x in plant._gear],
            int(plant._ee_body),
            tuple(plant._gravity_xyz),
            signal_slices()["segment_ended"].start,
            bool(config.unmodelled_wrench),
        )
    except (OSError, AttributeError, TypeError, RuntimeError, StateError) as e:
        # (libmujoco not loadable by name, a function missing, another MuJoCo version)
        return None, f"the native loop could not be set up: {e}"
    kernel.set_payload(*plant._payload())
    return kernel, ""


def simulate(
    task: Task,
    config: SimConfig,
    *,
    progress: bool | Callable[[int, int], None] = False,
    description: str = "simulating",
) -> SimResult:
    """Runs one teaching session of ``task`` and returns the logs.

    ``progress``: True for a tqdm progress bar, or a callable ``(done_steps, total)``.
    """
    import time

    spec = config.robot if isinstance(config.robot, RobotSpec) else load_robot(config.robot, ee_site=config.ee_site)
    dyn = Dynamics(spec)
    plant = Plant(
        spec,
        force_noise_std_n=config.force_noise_std_n,
        torque_noise_std_nm=config.torque_noise_std_nm,
        filter_cutoff_hz=config.filter_cutoff_hz,
        seed=config.seed,
    )
    q_start = _initial_configuration(spec, task)
    plant.reset(q_start)
    dt = float(plant.dt)
    has_gripper = len(spec.gripper_joint_names) > 0 and len(plant.object_names) > 0
    objects = list(plant.object_names)
    feeder_slot = None
    if has_gripper and config.gripper_closed_at_start:
        # The first object is in the gripper at the start pose.
        p_tool = plant.ee_position.copy()
        plant.set_object_pose(objects[0], p_tool)
        plant.close()
        plant.tare()
        feeder_slot = p_tool
    arm_dof = np.asarray(spec.arm_dof_adr, dtype=int)
    data = plant.data
    # A view of the arm's constraint forces when its dofs are consecutive (a copy per step
    # otherwise).
    qc_arm = _contiguous_view(data.qfrc_constraint, arm_dof)
    qapp_arm = _contiguous_view(data.qfrc_applied, arm_dof)
    faults = config.faults
    drops = sorted(faults.dropped_cycles)
    next_drop = 0
    drop_left = 0
    missed = 0.0
    jitter = float(faults.dt_jitter)
    rng = np.random.default_rng(config.seed + 7919)
    stale: Optional[NDArray[np.float64]] = None
    limits = faults.torque_limits is not None
    external_clip = np.zeros(6)
    op = Operator(task, params=config.operator, seed=config.seed, modification=config.modification)
    ctrl = Controller(config.params)
    # Null-space posture: the arm's configuration at the start of the task.
    ctrl.set_null_space_posture(q_start)
    if config.faults.torque_limits is not None:
        ctrl.set_torque_limits(*config.faults.torque_limits)
    n = spec.n_arm
    steps = int(round(config.duration_s / dt))
    log = SignalLog(capacity=steps + 1)
    robot_p = np.zeros((steps + 1, 3))
    robot_q = np.zeros((steps + 1, 4))
    robot_v = np.zeros((steps + 1, 6))
    person = np.zeros((steps + 1, 6))
    torques = np.zeros((steps + 1, spec.n_arm))
    ctrl_torques = np.zeros((steps + 1, spec.n_arm))
    dts = np.full(steps + 1, dt)
    external = np.zeros((steps + 1, 6))
    unmodelled = np.zeros((steps + 1, 6))
    track_unmodelled = bool(config.unmodelled_wrench)
    tau = np.zeros(n)
    fits: list[tuple[float, int]] = []
    fit_dmps: list[Any] = []
    segment_goals: list[tuple[int, NDArray[np.float64], NDArray[np.float64]]] = []
    ended_col = signal_slices()["segment_ended"].start
    segment_col = signal_slices()["segment"].start
    cue_errors: list[tuple[float, str]] = []
    bar = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=description, unit="step", unit_scale=True, leave=False, mininterval=0.5)
    callback = progress if callable(progress) else None

    kernel = None
    if config.native_loop is not False:
        arrays = {
            "person": person,
            "log_rows": log.rows,
            "log_time": log.time,
            "robot_p": robot_p,
            "robot_q": robot_q,
            "robot_v": robot_v,
            "torques": torques,
            "ctrl_torques": ctrl_torques,
            "external": external,
            "unmodelled": unmodelled,
        }
        kernel, why = _native_loop(config, dyn, plant, arrays, ctrl, op)
        if kernel is None and config.native_loop:
            raise ValueError(f"SimConfig.native_loop=True: {why}")
    krun = kernel.run if kernel is not None else None

    # One step in Idle to tell the controller where the robot is, then start teaching.
    terms = dyn.compute(plant.q, plant.qd)
    ctrl.step_robot(dt, terms.p, terms.quat, np.zeros(6), terms.M, terms.C, terms.J, terms.Jdot, plant.qd, tau)
    # Teaching starts when the person starts the first demonstration (after the
    # operator's start delay); until then the controller is Idle (free, damped).
    t_teach = float(config.operator.start_delay_s)
    teaching = False
    in_container: Optional[str] = None
    parked = 0
    autonomy_cycle: Optional[int] = None
    t = 0.0
    # Hoisted out of the loop (attribute lookups cost per step).
    let_go_at = faults.let_go_at_s
    spike = faults.wrench_spike
    stale_at = faults.stale_wrench
    # The arm's joint state as live views of MuJoCo's arrays when its joints are
    # consecutive (read before the plant steps, so no copy is needed), else copies.
    q_view, qd_view = plant._qpos_view, plant._qvel_view
    log_rows, log_time = log.rows, log.time
    op_step, dyn_compute, step_robot = op.step, dyn.compute, ctrl.step_robot
    unmodelled_wrench = ctrl.unmodelled_wrench
    plant_closed = plant.gripper_closed  # (only the block below closes and opens it)
    wall0 = time.perf_counter()
    k_done = 0
    op_core = op._core
    let_go_native = math.inf if let_go_at is None else float(let_go_at)
    stop_after = config.stop_after_autonomous_cycles
    progress_every = 1000 if (bar is not None or callback is not None) else 0
    k = 0
    while k < steps:
        if not teaching and t >= t_teach - 1e-12:
            ctrl.start_teaching(len(task.segments), gripper_closed=bool(has_gripper and config.gripper_closed_at_start))
            teaching = True
        if krun is not None:
            # The native loop (SimConfig.native_loop): steps run natively, the person's
            # included, until one has something for Python below (an event, progress);
            # terms holds the dynamics of the current state (the kernel computed them).
            stop_cycle = -1
            if stop_after is not None and autonomy_cycle is not None:
                stop_cycle = autonomy_cycle + stop_after + 1
            k_next, t, flags, cue = krun(
                k, steps, t, dt, op_core, op, teaching, t_teach, let_go_native,
                teaching and has_gripper, plant_closed, autonomy_cycle is None, stop_cycle,
                progress_every,
            )  # fmt: skip
            if k_next == k:
                continue  # (teaching starts, or the run's end)
            k = k_next - 1
            if flags & 1:
                # The goal of the DMP that ran (a re-fit may replace it within this step).
                seg_dmp = ctrl.segment_dmp(int(log_rows[k, segment_col]))
                if seg_dmp is not None:
                    segment_goals.append((k, seg_dmp.goal_position, seg_dmp.goal_orientation))
            rec_closed = bool(flags & 2)
            k_done = k + 1
        else:
            # The Python loop.
            q = q_view if q_view is not None else plant.q
            qd = qd_view if qd_view is not None else plant.qd
            terms = dyn_compute(q, qd)
            p = terms.p
            quat = terms.quat
            v = robot_v[k]
            terms.J.dot(qd, out=v)
            w_person = person[k]
            _, cue = op_step(t, p, quat, v, ctrl.autonomous, w_person)
            if let_go_at is not None and t >= let_go_at:
                w_person[:] = 0.0
                cue = False
            f_h = plant.wrist_wrench(w_person)
            if spike is not None:
                t0, fs, dur = spike
                if t0 <= t < t0 + dur:
                    f_h = f_h.copy()
                    f_h[0] += fs
            if stale_at is not None:
                t0, dur = stale_at
                if t0 <= t < t0 + dur:
                    if stale is None:
                        stale = f_h.copy()
                    f_h = stale
            step_dt = dt
            if jitter > 0.0:
                step_dt = dt * (1.0 + float(rng.uniform(-jitter, jitter)))
                plant.model.opt.timestep = step_dt
                dts[k] = step_dt
            ran = False
            if drop_left > 0:
                # Lost cycle: the robot repeats the last command, the controller does not run.
                drop_left -= 1
                missed += step_dt
            else:
                # The first step at (or, under dt jitter, past) a drop's start time starts it.
                while next_drop < len(drops) and t >= drops[next_drop][0] - 0.5 * dt:
                    drop_left = max(drop_left, drops[next_drop][1])
                    next_drop += 1
                if drop_left > 0:
                    drop_left -= 1
                    missed += step_dt
                else:
                    ctrl_tau = ctrl_torques[k]
                    step_robot(step_dt + missed, p, quat, f_h, terms.M, terms.C, terms.J, terms.Jdot, qd, ctrl_tau, q)
                    missed = 0.0
                    ran = True
                    np.add(ctrl_tau, terms.g, out=tau)
                    if limits:
                        external_clip[:] = ctrl.clip_wrench
            if not ran and k > 0:
                ctrl_torques[k] = ctrl_torques[k - 1]
            torques[k] = tau
            # The loop's own arrays, finite by construction (the core's output plus Pinocchio's
            # g; the operator's validated wrench): the plant's input checks are skipped.
            plant._step_trusted(tau, w_person)
            # External wrench on the robot over this step (for the energy balance): the
            # person's (applied at the tool point), plus every constraint force MuJoCo applied
            # to the arm's joints (a held object's weight, inertia and contacts through the
            # weld; joint limits), mapped to the task space with the dynamically consistent
            # inverse, F = J_bar^T tau = Lambda J M^-1 tau.
            # (The person's part is added after the loop: external = person + this.)
            # (Every step: qfrc_constraint is what this step's constraints applied, zero
            # where none acted; data.nefc already counts the next state's.)
            qc = qc_arm if qc_arm is not None else data.qfrc_constraint[arm_dof]
            ctrl.task_force(qc, external[k])
            if limits:
                # What the torque limits removed is a wrench the controller did not command.
                external[k, :] += external_clip
            if track_unmodelled and ran:
                # What the controller's model does not explain: M qacc + C qdot + g (Pinocchio, at
                # this step's state; qacc the step's own velocity change over dt, which MuJoCo's
                # implicit integration of the finger servo makes differ from d.qacc) less every
                # generalised force accounted for (the command tau_out + g, the person's wrench,
                # the constraint forces; g cancels); one core call (Controller.unmodelled_wrench).
                unmodelled_wrench(
                    qd_view if qd_view is not None else plant.qd,
                    step_dt,
                    qapp_arm if qapp_arm is not None else data.qfrc_applied[arm_dof],
                    qc,
                    unmodelled[k],
                )
            # (SignalLog.append, inlined; the log's length is set after the loop.)
            row = log_rows[k]
            ctrl.record_into(row)
            log_time[k] = t
            if row[ended_col] > 0.5:
                # The goal of the DMP that ran (a re-fit may replace it within this step).
                seg_dmp = ctrl.segment_dmp(int(row[segment_col]))
                if seg_dmp is not None:
                    segment_goals.append((k, seg_dmp.goal_position, seg_dmp.goal_orientation))
            t += step_dt - dt
            robot_p[k] = p
            robot_q[k] = quat
            t += dt
            k_done = k + 1
            rec_closed = ctrl.gripper_closed
        if teaching and has_gripper and rec_closed != plant_closed:
            plant_closed = rec_closed
            if rec_closed:
                plant.close()
                plant.tare()
                # The container is emptied once the gripper is back at A: the object
                # placed one segment earlier is taken out (placed objects do not pile up).
                if in_container is not None:
                    plant.set_object_pose(in_container, _PARKING + np.array([0.06 * parked, 0.0, 0.0]))
                    parked = (parked + 1) % 4
                    in_container = None
            else:
                released = plant.held_object
                plant.open()
                plant.tare()
                in_container = released
                # The feeder brings the next object to A.
                if feeder_slot is not None and released is not None and len(objects) > 1:
                    nxt = objects[(objects.index(released) + 1) % len(objects)]
                    plant.set_object_pose(nxt, feeder_slot)
            if kernel is not None:
                kernel.set_payload(*plant._payload())
        if cue:
            try:
                ctrl.cue()
            except StateError as e:
                cue_errors.append((t, str(e)))
        if ctrl.has_pending_fit:
            seg = ctrl.fit_pending()
            if seg is not None:
                fits.append((t, int(seg)))
                fit_dmps.append(ctrl.segment_dmp(int(seg)))
        if autonomy_cycle is None and ctrl.autonomous:
            autonomy_cycle = ctrl.cycle
        if (
            config.stop_after_autonomous_cycles is not None
            and autonomy_cycle is not None
            and ctrl.cycle >= autonomy_cycle + config.stop_after_autonomous_cycles + 1
        ):
            break
        if bar is not None and k % 1000 == 999:
            bar.update(1000)
        if callback is not None and k % 1000 == 999:
            callback(k + 1, steps)
        k += 1
    log.n = k_done
    external[:k_done] += person[:k_done]
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    return SimResult(
        log=log,
        robot_p=robot_p[:k_done],
        robot_q=robot_q[:k_done],
        robot_v=robot_v[:k_done],
        person_wrench=person[:k_done],
        external_wrench=external[:k_done],
        operator_events=list(op.events),
        controller=ctrl,
        spec=spec,
        dt=dt,
        wall_time_s=wall,
        fits=fits,
        fit_dmps=fit_dmps,
        segment_goals=segment_goals,
        cue_errors=cue_errors,
        joint_torque=torques[:k_done],
        controller_torque=ctrl_torques[:k_done],
        step_dt=dts[:k_done],
        unmodelled_wrench=unmodelled[:k_done],
        unmodelled_tracked=track_unmodelled,
        native_loop=kernel is not None,
        dynamics_native=dyn.native,
    )


def real_time_factor(result: SimResult) -> float:
    """Simulated seconds per wall-clock second of :func:`simulate`'s loop."""
    return len(result.log) * result.dt / max(result.wall_time_s, 1e-9)


def rotation_angle(q_err_eps: NDArray[np.float64]) -> NDArray[np.float64]:
    """theta_e = 2 asin |eps_e| for rows of eps_e."""
    return 2.0 * np.arcsin(np.clip(np.linalg.norm(q_err_eps, axis=-1), 0.0, 1.0))

