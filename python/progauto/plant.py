"""The simulated robot: a MuJoCo arm driven by joint torques at 1 kHz.

:class:`Plant` wraps a MuJoCo model described by a :class:`~progauto.robot.RobotSpec`
(default: the shipped LWR4+ scene). Each :meth:`Plant.step` applies the arm torques exactly
as given (the caller adds gravity compensation, e.g. ``Dynamics.compute(q, qd).g``; MuJoCo
clamps them to the motors' ranges, the joint torque limits) and the person's wrench at the
tool point, then advances one timestep (1 ms for the shipped models).

Grasping is a weld equality between the gripper body and a free object (one per object,
inactive at start, declared in the MJCF); :meth:`Plant.close` activates the weld of the
nearest object with the current relative pose, :meth:`Plant.open` deactivates it; the
fingers follow their position actuators for the look of it.

:meth:`Plant.wrist_wrench` is what a wrist force/torque sensor would report of the external
load: the person's wrench plus the held object's weight, minus a payload tare, with optional
noise and low-pass filtering.

Frames and units: world frame, metres, radians, newtons, newton-metres, seconds. A wrench
is ``[force (3); torque (3)]`` with the torque about the tool point, world axes. A twist is
``[p_dot (3); omega (3)]`` at the tool point, world axes. Quaternions are ``[w, x, y, z]``.

Performance: the step does no numpy allocation for the arm state; accessors fill arrays
owned by the plant and return them, so a returned array is overwritten by the next call of
the same accessor: copy it to keep a value.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from ._core import _wrist_wrench
from .robot import RobotModelError, RobotSpec, load_robot

__all__ = ["Plant"]


class Plant:
    """MuJoCo simulation of the arm, gripper and objects.

    Args:
        robot: a :class:`~progauto.robot.RobotSpec`, or an MJCF path (loaded with
            :func:`~progauto.robot.load_robot`); default: the shipped scene.
        ee_site: tool-point site name, used only when ``robot`` is a path.
        force_noise_std_n: standard deviation of the Gaussian noise added to each force
            component of :meth:`wrist_wrench` (N), >= 0.
        torque_noise_std_nm: same for each torque component (Nm), >= 0.
        filter_cutoff_hz: cutoff of the first-order low-pass filter applied to
            :meth:`wrist_wrench` (Hz), below the Nyquist frequency; None: no filter.
        seed: seed of the noise generator (used when ``rng`` is None).
        rng: the noise generator (a seeded :class:`numpy.random.Generator`).
        grasp_radius_m: :meth:`close` grasps the object whose centre of mass is nearest
            the tool point, if it is within this distance (m).

    Attributes:
        spec: the robot description.
        model: the plant's own MuJoCo model (a copy: grasping edits its weld data).
        data: the MuJoCo data.
        n: number of arm joints.
        dt: timestep (s), from the MJCF ``<option timestep>``.
        object_names: names of the graspable objects (free bodies with a weld to the robot).

    Raises:
        RobotModelError: as :func:`~progauto.robot.load_robot`.
        ValueError: a parameter out of its range.
    """

    def __init__(
        self,
        robot: RobotSpec | str | Path | None = None,
        *,
        ee_site: str = "ee",
        force_noise_std_n: float = 0.0,
        torque_noise_std_nm: float = 0.0,
        filter_cutoff_hz: float | None = None,
        seed: int = 0,
        rng: np.random.Generator | None = None,
        grasp_radius_m: float = 0.03,
    ) -> None:
        spec = robot if isinstance(robot, RobotSpec) else load_robot(robot, ee_site=ee_site)
        self.spec = spec
        self.model = m = copy.deepcopy(spec.model)
        self.data = d = mujoco.MjData(m)
        self.n = n = spec.n_arm
        self.dt = float(m.opt.timestep)
        for name, value in (
            ("force_noise_std_n", force_noise_std_n),
            ("torque_noise_std_nm", torque_noise_std_nm),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"`{name}` must be finite and >= 0, got {value!r}")
        if not (math.isfinite(grasp_radius_m) and grasp_radius_m > 0.0):
            raise ValueError(f"`grasp_radius_m` must be finite and > 0, got {grasp_radius_m!r}")
        nyquist = 0.5 / self.dt
        if filter_cutoff_hz is not None and not (0.0 < filter_cutoff_hz < nyquist):
            raise ValueError(
                f"`filter_cutoff_hz` must be in (0, {nyquist:g}) Hz (the Nyquist frequency at"
                f" dt = {self.dt:g} s) or None, got {filter_cutoff_hz!r}"
            )
        self._force_std = float(force_noise_std_n)
        self._torque_std = float(torque_noise_std_nm)
        self._noisy = self._force_std > 0.0 or self._torque_std > 0.0
        self._rng = rng if rng is not None else np.random.default_rng(seed)
        # Exact discretisation of the first-order filter y' = 2 pi fc (x - y).
        self._filter_alpha = (
            None
            if filter_cutoff_hz is None
            else 1.0 - math.exp(-2.0 * math.pi * filter_cutoff_hz * self.dt)
        )
        self._grasp_radius = float(grasp_radius_m)

        self._sid = spec.ee_site_id
        self._ee_body = spec.ee_body_id
        self._qadr = np.array(spec.arm_qpos_adr)
        self._vadr = np.array(spec.arm_dof_adr)
        # Views of MuJoCo's state (mjData's buffers never move), cached for speed.
        self._ee_xpos = d.site_xpos[self._sid]
        self._ee_xmat = d.site_xmat[self._sid]
        self._qfrc_applied = d.qfrc_applied
        self._qpos_view = _contiguous_view(d.qpos, self._qadr)
        self._qvel_view = _contiguous_view(d.qvel, self._vadr)
        self._act = np.array(spec.arm_actuator_ids)
        self._ctrl_view = _contiguous_view(d.ctrl, self._act)
        self._gear = np.array(spec.arm_actuator_gear)
        self._unit_gear = bool(np.all(self._gear == 1.0))
        self._grip_act = np.array(spec.gripper_actuator_ids)
        self._gravity_xyz = tuple(float(x) for x in m.opt.gravity)

        self._objects = _graspable_objects(spec, m)
        self.object_names = tuple(o[0] for o in self._objects)
        self._held: int | None = None
        self._closed = False

        # Preallocated outputs and scratch.
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._tau_buf = np.zeros(n)
        self._p = np.zeros(3)
        self._quat = np.array([1.0, 0.0, 0.0, 0.0])
        self._quat_new = np.zeros(4)
        self._has_quat_prev = False
        self._vel6 = np.zeros(6)
        self._twist = np.zeros(6)
        self._wrench = np.zeros(6)
        self._filtered = np.zeros(6)
        self._filter_started = False
        self._noise = np.zeros(6)
        self._zero3 = np.zeros(3)
        self._tare_mass = 0.0
        self._tare_com_ee = np.zeros(3)
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self, q0: ArrayLike | None = None) -> None:
        """Reset the whole simulation: arm at ``q0`` at rest, gripper open, objects back at
        their initial poses, no grasp, tare and sensor filter cleared, time 0.

        Args:
            q0: arm joint positions (rad), shape (n,); default the spec's home configuration.
        """
        q0 = np.array(self.spec.home_q if q0 is None else q0, dtype=float)
        if q0.shape != (self.n,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"`q0` must be {self.n} finite joint positions (rad), got {q0!r}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._qadr] = q0
        d.qpos[self.spec.gripper_qpos_adr] = self.spec.gripper_open
        d.ctrl[self._grip_act] = self.spec.gripper_open
        for _, _, eq, _ in self._objects:
            d.eq_active[eq] = 0
        self._held = None
        self._closed = False
        self._tare_mass = 0.0
        self._tare_com_ee[:] = 0.0
        self._filter_started = False
        self._has_quat_prev = False
        mujoco.mj_forward(m, d)

    def step(self, tau: ArrayLike, wrench: ArrayLike | None = None) -> None:
        """Advance one timestep.

        Args:
            tau: arm joint torques (Nm), shape (n,), applied as given through the motors
                (clamped by MuJoCo to the torque limits). No gravity compensation is added.
            wrench: the person's wrench on the tool ``[f (N); m (Nm)]`` in world axes, the
                moment about the tool point, shape (6,); None for no wrench. Applied with
                ``mj_applyFT`` at the tool point (``qfrc_applied`` is cleared every step).

        Raises:
            ValueError: ``tau`` or ``wrench`` has the wrong shape or is not finite.
        """
        if not isinstance(tau, np.ndarray) or tau.dtype != np.float64 or tau.shape != (self.n,):
            tau = np.asarray(tau, dtype=float)
            if tau.shape != (self.n,):
                raise ValueError(f"`tau` must have shape ({self.n},), got {tau.shape}")
            tau = np.ascontiguousarray(tau)
        if not math.isfinite(mujoco.mju_dot(tau, tau)):
            raise ValueError(f"`tau` must be finite, got {tau!r}")
        if wrench is not None:
            w = wrench
            if not isinstance(w, np.ndarray) or w.dtype != np.float64 or w.shape != (6,):
                w = np.asarray(w, dtype=float)
                if w.shape != (6,):
                    raise ValueError(f"`wrench` must have shape (6,), got {w.shape}")
            if not math.isfinite(mujoco.mju_dot(w, w)):
                raise ValueError(f"`wrench` must be finite, got {w!r}")
            wrench = w
        self._step_trusted(tau, wrench)

    def _step_trusted(self, tau: np.ndarray, wrench: np.ndarray | None) -> None:
        """:meth:`step` without the input checks: ``tau`` a finite float64 (n,) array,
        ``wrench`` a finite float64 (6,) array or None (the simulation loop's own arrays,
        made by the controller and the simulated person)."""
        m, d = self.model, self.data
        if self._ctrl_view is not None:
            if self._unit_gear:
                np.copyto(self._ctrl_view, tau)
            else:
                np.divide(tau, self._gear, out=self._ctrl_view)
        else:
            d.ctrl[self._act] = tau / self._gear
        self._qfrc_applied.fill(0.0)
        if wrench is not None:
            mujoco.mj_applyFT(
                m, d, wrench[:3], wrench[3:], self._ee_xpos, self._ee_body, self._qfrc_applied
            )
        # mj_step1 has already run for the current state (reset's mj_forward, or the end of
        # the previous step), so positions and velocities seen by the caller and by
        # mj_applyFT are those of the current time; mj_step2 integrates.
        mujoco.mj_step2(m, d)
        mujoco.mj_step1(m, d)

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """Arm joint positions (rad), shape (n,). Plant-owned array, refilled on access."""
        if self._qpos_view is not None:
            np.copyto(self._q, self._qpos_view)
        else:
            np.take(self.data.qpos, self._qadr, out=self._q)
        return self._q

    @property
    def qd(self) -> np.ndarray:
        """Arm joint velocities (rad/s), shape (n,). Plant-owned array, refilled on access."""
        if self._qvel_view is not None:
            np.copyto(self._qd, self._qvel_view)
        else:
            np.take(self.data.qvel, self._vadr, out=self._qd)
        return self._qd

    @property
    def ee_position(self) -> np.ndarray:
        """Tool-point position in the world (m), shape (3,). Plant-owned, refilled on access."""
        np.copyto(self._p, self._ee_xpos)
        return self._p

    @property
    def ee_quat(self) -> np.ndarray:
        """Tool orientation ``[w, x, y, z]``, shape (4,). Plant-owned, refilled on access.

        The sign is chosen continuous with the previous access (``q`` and ``-q`` are the
        same orientation), starting afresh at :meth:`reset`.
        """
        mujoco.mju_mat2Quat(self._quat_new, self._ee_xmat)
        if self._has_quat_prev and mujoco.mju_dot(self._quat_new, self._quat) < 0.0:
            np.negative(self._quat_new, out=self._quat)
        else:
            np.copyto(self._quat, self._quat_new)
        self._has_quat_prev = True
        return self._quat

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ee_position, ee_quat)``: see those properties."""
        return self.ee_position, self.ee_quat

    @property
    def ee_twist(self) -> np.ndarray:
        """Tool-point twist ``[p_dot (m/s); omega (rad/s)]``, world axes, shape (6,).

        Plant-owned, refilled on access. (MuJoCo's ``mj_objectVelocity`` gives ``[omega;
        p_dot]``; it is reordered here.)
        """
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._sid, self._vel6, 0
        )
        self._twist[:3] = self._vel6[3:]
        self._twist[3:] = self._vel6[:3]
        return self._twist

    # --------------------------------------------------------------- gripper
    @property
    def gripper_closed(self) -> bool:
        """True after :meth:`close`, False after :meth:`open` or :meth:`reset`."""
        return self._closed

    @property
    def held_object(self) -> str | None:
        """Name of the object held by the gripper, or None."""
        return None if self._held is None else self._objects[self._held][0]

    @property
    def held_object_mass(self) -> float:
        """Mass of the held object (kg), 0.0 when none."""
        if self._held is None:
            return 0.0
        return float(self.model.body_mass[self._objects[self._held][1]])

    def close(self) -> str | None:
        """Close the gripper; grasp the nearest object within ``grasp_radius_m``.

        The object is welded to the gripper at its current relative pose (no jump). The
        fingers are sent to their closed positions.

        Returns:
            The grasped object's name (or the one already held), or None.
        """
        m, d = self.model, self.data
        d.ctrl[self._grip_act] = self.spec.gripper_closed
        self._closed = True
        if self._held is not None:
            return self.held_object
        p = d.site_xpos[self._sid]
        best, best_dist = None, self._grasp_radius
        for i, (_, body, _, _) in enumerate(self._objects):
            dist = float(np.linalg.norm(d.xipos[body] - p))
            if dist <= best_dist:
                best, best_dist = i, dist
        if best is None:
            return None
        _, _, eq, _ = self._objects[best]
        b1, b2 = int(m.eq_obj1id[eq]), int(m.eq_obj2id[eq])
        # Weld data: anchor in body2's frame (0:3), pose of body2 in body1's frame (3:10).
        r1 = d.xmat[b1].reshape(3, 3)
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = r1.T @ (d.xpos[b2] - d.xpos[b1])
        q1_inv = np.empty(4)
        mujoco.mju_negQuat(q1_inv, d.xquat[b1])
        rel = np.empty(4)
        mujoco.mju_mulQuat(rel, q1_inv, d.xquat[b2])
        m.eq_data[eq, 6:10] = rel
        d.eq_active[eq] = 1
        self._held = best
        return self.held_object

    def open(self) -> str | None:
        """Open the gripper and release the held object (it then falls freely).

        Returns:
            The released object's name, or None.
        """
        d = self.data
        d.ctrl[self._grip_act] = self.spec.gripper_open
        self._closed = False
        released = self.held_object
        if self._held is not None:
            _, body, eq, _ = self._objects[self._held]
            d.eq_active[eq] = 0
            # A held object is kept awake by the (never sleeping) robot, but it may be
            # "ready to sleep" if it was held still: mark it maximally awake, else MuJoCo's
            # sleeping would freeze it in mid-air at release (it is awake, so this is the
            # documented state encoding, not a forced wake-up).
            tree = int(self.model.body_treeid[body])
            if d.tree_asleep[tree] < 0:
                d.tree_asleep[tree] = -(1 + mujoco.mjMINAWAKE)
            self._held = None
        return released

    # --------------------------------------------------------------- objects
    def object_position(self, name: str) -> np.ndarray:
        """Centre of mass of a graspable object in the world (m), shape (3,) (a fresh array)."""
        return self.data.xipos[self._objects[self._object_index(name)][1]].copy()

    def set_object_pose(
        self, name: str, position_m: ArrayLike, *, quat: ArrayLike = (1.0, 0.0, 0.0, 0.0)
    ) -> None:
        """Place a free object at rest at a pose (e.g. the next object on the feeder).

        Args:
            name: one of :attr:`object_names`; not the held object.
            position_m: world position of the object's body frame (m), shape (3,).
            quat: orientation ``[w, x, y, z]`` (normalised here).
        """
        i = self._object_index(name)
        if i == self._held:
            raise ValueError(f"object {name!r} is held by the gripper: open() first")
        m, d = self.model, self.data
        _, _, _, jnt = self._objects[i]
        adr, vadr = int(m.jnt_qposadr[jnt]), int(m.jnt_dofadr[jnt])
        quat = np.asarray(quat, dtype=float)
        d.qpos[adr : adr + 3] = np.asarray(position_m, dtype=float).reshape(3)
        d.qpos[adr + 3 : adr + 7] = quat / np.linalg.norm(quat)
        d.qvel[vadr : vadr + 6] = 0.0
        mujoco.mj_forward(m, d)

    def _object_index(self, name: str) -> int:
        for i, o in enumerate(self._objects):
            if o[0] == name:
                return i
        raise ValueError(f"no graspable object named {name!r}; objects: {list(self.object_names)}")

    # ---------------------------------------------------------------- sensor
    def tare(self) -> None:
        """Set the payload tare to the held object (nothing held: clear the tare).

        Like a real robot's load data, the tare stores the object's mass and centre of mass
        in the tool frame, and :meth:`wrist_wrench` subtracts the weight of that payload at
        the current pose: after ``tare()`` a held object's weight reads zero at any
        orientation. Call it after :meth:`close` and after :meth:`open`.
        """
        if self._held is None:
            self._tare_mass = 0.0
            self._tare_com_ee[:] = 0.0
            return
        d = self.data
        r = d.site_xmat[self._sid].reshape(3, 3)
        c = d.xipos[self._objects[self._held][1]]
        self._tare_mass = self.held_object_mass
        self._tare_com_ee[:] = r.T @ (c - d.site_xpos[self._sid])

    def _payload(self) -> tuple[int, float, float, tuple[float, float, float]]:
        """The held body (-1 for none) and its mass, the tared mass and centre of mass in
        the tool frame: the state :meth:`wrist_wrench` reads (for the native loop of
        ``progauto.sim``, which computes the same sensor model)."""
        body = -1 if self._held is None else int(self._objects[self._held][1])
        mass = 0.0 if body < 0 else float(self.model.body_mass[body])
        ex, ey, ez = self._tare_com_ee.tolist()
        return body, mass, float(self._tare_mass), (ex, ey, ez)

    @property
    def _sensor_ideal(self) -> bool:
        """The wrist sensor has neither noise nor a filter."""
        return not self._noisy and self._filter_alpha is None

    def wrist_wrench(self, person_wrench: ArrayLike | None = None) -> np.ndarray:
        """One sample of the wrist force/torque sensor's estimate of the external load.

        .. math:: w = w_P + w_{obj} - w_{tare} (+ \\text{noise}),\\ \\text{then low-pass}

        with :math:`w_P` the person's wrench, :math:`w_{obj} = [m g; (c - p) \\times m g]`
        the held object's weight (mass m (kg), centre of mass c (m), tool point p (m),
        gravity g (m/s^2)) and :math:`w_{tare}` the same for the tared payload at the
        current pose. The object's inertial forces and contact forces are not included.
        Each call is one sample and advances the filter by one timestep: call it once per
        :meth:`step`.

        Args:
            person_wrench: the person's wrench ``[f (N); m (Nm)]`` at the tool point, world
                axes, shape (6,) (what was passed to :meth:`step`); None for zero.

        Returns:
            ``[f (N); m (Nm)]`` at the tool point, world axes, shape (6,). Plant-owned,
            overwritten by the next call.
        """
        w = self._wrench
        held = self._held
        tare = self._tare_mass
        if held is None and tare == 0.0:
            if person_wrench is None:
                w[:] = 0.0
            else:
                np.copyto(w, person_wrench)
        else:
            # The model's arithmetic is progauto-sim's (crates/progauto-sim/src/wrist.rs),
            # which the native loop uses too.
            body = None if held is None else self._objects[held][1]
            w[:] = _wrist_wrench(
                (0.0,) * 6 if person_wrench is None else (
                    person_wrench.tolist() if type(person_wrench) is np.ndarray else person_wrench
                ),
                self._ee_xpos.tolist(),
                self._ee_xmat.tolist(),
                self._gravity_xyz,
                None if body is None else self.data.xipos[body].tolist(),
                0.0 if body is None else float(self.model.body_mass[body]),
                tare,
                self._tare_com_ee.tolist(),
            )  # fmt: skip
        if self._noisy:
            self._rng.standard_normal(out=self._noise)
            w[:3] += self._force_std * self._noise[:3]
            w[3:] += self._torque_std * self._noise[3:]
        alpha = self._filter_alpha
        if alpha is None:
            return w
        y = self._filtered
        if self._filter_started:
            y += alpha * (w - y)
        else:
            np.copyto(y, w)
            self._filter_started = True
        return y


def _contiguous_view(a: np.ndarray, idx: np.ndarray) -> np.ndarray | None:
    """A slice view of ``a`` at ``idx`` if the indices are consecutive, else None."""
    if len(idx) and np.all(np.diff(idx) == 1):
        return a[int(idx[0]) : int(idx[-1]) + 1]
    return None


def _graspable_objects(spec: RobotSpec, m: mujoco.MjModel) -> list[tuple[str, int, int, int]]:
    """(name, body id, weld equality id, free joint id) of each graspable object.

    A graspable object is a body with a free joint that a weld equality ties to a body of
    the robot's tree.
    """
    robot_root = int(m.body_rootid[spec.ee_body_id])
    objects = []
    for eq in range(m.neq):
        if int(m.eq_type[eq]) != int(mujoco.mjtEq.mjEQ_WELD):
            continue
        b1, b2 = int(m.eq_obj1id[eq]), int(m.eq_obj2id[eq])
        for robot_body, obj in ((b1, b2), (b2, b1)):
            if (
                int(m.body_rootid[robot_body]) != robot_root
                or int(m.body_rootid[obj]) == robot_root
            ):
                continue
            jnt = int(m.body_jntadr[obj])
            if m.body_jntnum[obj] != 1 or int(m.jnt_type[jnt]) != int(mujoco.mjtJoint.mjJNT_FREE):
                raise RobotModelError(
                    f"robot model file {spec.path}: weld equality"
                    f" {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, eq)!r} ties the robot to"
                    f" body {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, obj)!r}, which is not a"
                    " free body"
                )
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, obj) or f"body_{obj}"
            objects.append((name, obj, eq, jnt))
    return objects
