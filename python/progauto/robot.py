"""Robot description: load an MJCF arm, validate it, and say which parts are which.

A :class:`RobotSpec` is built once from an MJCF file (by default the shipped scene: a KUKA
LWR4+ with a two-finger gripper on a table, a feeder A and a container B). It names

* the *arm joints*: the hinge joints on the kinematic chain from the world to the
  end-effector site (root to tip), with their ``qpos``/``dof`` addresses and motors;
* the *gripper joints*: the other joints below the last arm link (slide fingers, may be
  none), with their position actuators and open/closed targets;
* the home configuration, the positions of feeder A and container B (if the scene has
  sites or bodies named ``feeder_A`` / ``container_B``).

Both the MuJoCo plant (:mod:`progauto.plant`) and the Pinocchio model
(:mod:`progauto.dynamics`) are built from the same file, so the file must also suit
Pinocchio 4.1's MJCF parser: the robot is the first body under ``<worldbody>``, placed in a
body with identity pose (Pinocchio ignores the pose of a body placed directly under
``<worldbody>``), with no ``<include>`` (Pinocchio ignores it) and no ``<keyframe>`` when
the scene has free bodies. The checks here reject files that break these rules, with a
message that names the file and the problem.

Units: metres, radians, kilograms, newtons, newton-metres, seconds. Frames: world unless
stated. Quaternions are ``[w, x, y, z]``.

Custom MJCF data read here (``<custom><numeric .../></custom>``, ignored by Pinocchio):

``progauto_home``
    home configuration of the arm joints (rad), one value per arm joint.
``progauto_gripper_closed``
    closed position of each gripper joint (m or rad), one value per gripper joint.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "ASSETS_DIR",
    "ARM6_XML",
    "LWR4PLUS_XML",
    "SCENE_XML",
    "IkResult",
    "RobotModelError",
    "RobotSpec",
    "load_robot",
]

#: Directory of the shipped MJCF models.
ASSETS_DIR = Path(__file__).resolve().parent / "assets"
#: The default scene: LWR4+ with gripper on a table, feeder A, container B, objects.
SCENE_XML = ASSETS_DIR / "scene.xml"
#: The LWR4+ with gripper alone.
LWR4PLUS_XML = ASSETS_DIR / "lwr4plus.xml"
#: A simpler UR-like 6-DoF arm without gripper.
ARM6_XML = ASSETS_DIR / "arm6.xml"

#: Heights (m) above feeder A and container B that the tool point must reach with the tool
#: pointing down for a scene to be accepted: the centre of a 4 cm object resting there,
#: and an approach point above it.
REACH_CHECK_HEIGHTS_M = (0.02, 0.20)

#: Names of the optional scene points.
FEEDER_NAME = "feeder_A"
CONTAINER_NAME = "container_B"

_HOME_NUMERIC = "progauto_home"
_GRIPPER_CLOSED_NUMERIC = "progauto_gripper_closed"

_IK_POSITION_TOL_M = 1e-4
_IK_ANGLE_TOL_RAD = 1e-3


class RobotModelError(ValueError):
    """A robot model file is missing, malformed, or does not describe a usable arm.

    The message names the file and what is wrong with it.
    """


class IkResult(NamedTuple):
    """Result of :meth:`RobotSpec.inverse_kinematics`.

    Attributes:
        q: arm joint positions (rad), shape (n,), within the joint limits.
        success: True if both tolerances were met.
        position_error_m: remaining tool-point position error (m).
        angle_error_rad: remaining orientation error (rad).
    """

    q: np.ndarray
    success: bool
    position_error_m: float
    angle_error_rad: float


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


def _name(model: mujoco.MjModel, objtype: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, objtype, i) or f"<unnamed #{i}>"


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """What the controller loop needs to know about an MJCF arm. Build with :func:`load_robot`.

    Arrays are read-only. ``n`` is the number of arm joints. Arm joints are ordered from the
    root to the tip; every per-joint array follows that order.

    Attributes:
        path: absolute path of the MJCF file.
        model: the compiled MuJoCo model (shared; :class:`~progauto.plant.Plant` works on
            its own copy).
        ee_site: name of the end-effector (tool point) site.
        ee_site_id: MuJoCo id of that site.
        ee_body_id: MuJoCo id of the body carrying the site.
        arm_joint_names: names of the arm joints, root to tip.
        arm_joint_ids: MuJoCo joint ids, shape (n,).
        arm_qpos_adr: addresses in ``qpos``, shape (n,).
        arm_dof_adr: addresses in ``qvel``/``qfrc_*``, shape (n,).
        arm_actuator_ids: the motor driving each arm joint, shape (n,).
        arm_actuator_gear: the motors' gear ratios (torque = gear * ctrl), shape (n,).
        torque_limits_nm: symmetric torque limit of each arm joint (Nm), shape (n,)
            (``inf`` where the file sets none).
        position_lower_rad, position_upper_rad: joint position limits (rad), shape (n,)
            (``-inf``/``inf`` for unlimited joints).
        gripper_joint_names: names of the gripper joints (may be empty).
        gripper_joint_ids, gripper_qpos_adr, gripper_dof_adr: as for the arm, shape (k,).
        gripper_actuator_ids: the position actuator of each gripper joint, shape (k,).
        gripper_open: open target of each gripper joint (its reference position ``qpos0``).
        gripper_closed: closed target of each gripper joint.
        home_q: home configuration of the arm joints (rad), shape (n,).
        feeder_a: world position of feeder A (m), shape (3,), or None.
        container_b: world position of container B (m), shape (3,), or None.
    """

    path: Path
    model: mujoco.MjModel
    ee_site: str
    ee_site_id: int
    ee_body_id: int
    arm_joint_names: tuple[str, ...]
    arm_joint_ids: np.ndarray
    arm_qpos_adr: np.ndarray
    arm_dof_adr: np.ndarray
    arm_actuator_ids: np.ndarray
    arm_actuator_gear: np.ndarray
    torque_limits_nm: np.ndarray
    position_lower_rad: np.ndarray
    position_upper_rad: np.ndarray
    gripper_joint_names: tuple[str, ...]
    gripper_joint_ids: np.ndarray
    gripper_qpos_adr: np.ndarray
    gripper_dof_adr: np.ndarray
    gripper_actuator_ids: np.ndarray
    gripper_open: np.ndarray
    gripper_closed: np.ndarray
    home_q: np.ndarray
    feeder_a: np.ndarray | None
    container_b: np.ndarray | None

    @property
    def n_arm(self) -> int:
        """Number of arm joints."""
        return len(self.arm_joint_names)

    def ee_pose(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of the tool point (MuJoCo, gripper at its reference).

        Args:
            q: arm joint positions (rad), shape (n,).

        Returns:
            ``(p, quat)``: world position (m), shape (3,), and orientation quaternion
            ``[w, x, y, z]``, shape (4,). Fresh arrays (not meant for the 1 kHz loop).
        """
        data = mujoco.MjData(self.model)
        data.qpos[self.arm_qpos_adr] = np.asarray(q, dtype=float)
        mujoco.mj_kinematics(self.model, data)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[self.ee_site_id])
        return data.site_xpos[self.ee_site_id].copy(), quat

    def inverse_kinematics(
        self,
        position_m: ArrayLike,
        *,
        tool_z: ArrayLike | None = (0.0, 0.0, -1.0),
        tool_x: ArrayLike | None = None,
        q_seed: ArrayLike | None = None,
        max_iterations: int = 500,
    ) -> IkResult:
        """Damped least-squares inverse kinematics of the tool point (MuJoCo kinematics).

        Not for the 1 kHz loop: for home poses, start poses and reachability checks.

        Args:
            position_m: desired tool-point position, world frame (m), shape (3,).
            tool_z: desired direction of the tool site's z axis in the world (unit vector,
                default pointing down), or None to leave the orientation free.
            tool_x: desired direction of the tool site's x axis (with ``tool_z``, fixes the
                whole orientation), or None to leave the rotation about ``tool_z`` free.
            q_seed: initial arm configuration (rad), default :attr:`home_q`.
            max_iterations: iteration limit.

        Returns:
            An :class:`IkResult`; ``success`` is True when the position is within 1e-4 m and
            the orientation within 1e-3 rad. Joint limits are respected throughout.
        """
        p_des = np.asarray(position_m, dtype=float).reshape(3)
        z_des = None if tool_z is None else _unit(np.asarray(tool_z, dtype=float))
        x_des = None
        if tool_x is not None:
            if z_des is None:
                raise ValueError("`tool_x` needs `tool_z` as well")
            x_des = np.asarray(tool_x, dtype=float)
            x_des = _unit(x_des - z_des * float(x_des @ z_des))
        q = np.array(self.home_q if q_seed is None else q_seed, dtype=float).reshape(self.n_arm)
        return _ik(self, p_des=p_des, z_des=z_des, x_des=x_des, q=q, max_iterations=max_iterations)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    if not math.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"expected a non-zero finite direction, got {v!r}")
    return v / norm


def _ik(
    spec: RobotSpec,
    *,
    p_des: np.ndarray,
    z_des: np.ndarray | None,
    x_des: np.ndarray | None,
    q: np.ndarray,
    max_iterations: int,
) -> IkResult:
    m = spec.model
    data = mujoco.MjData(m)
    lo = np.where(np.isfinite(spec.position_lower_rad), spec.position_lower_rad + 1e-3, -np.inf)
    hi = np.where(np.isfinite(spec.position_upper_rad), spec.position_upper_rad - 1e-3, np.inf)
    q = np.clip(q, lo, hi)
    q_seed = q.copy()
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    dofs = spec.arm_dof_adr
    sid = spec.ee_site_id
    pos_err = ang_err = math.inf
    damping = 1e-2
    for _ in range(max_iterations):
        data.qpos[spec.arm_qpos_adr] = q
        mujoco.mj_kinematics(m, data)
        mujoco.mj_comPos(m, data)
        p = data.site_xpos[sid]
        r = data.site_xmat[sid].reshape(3, 3)
        e_pos = p_des - p
        pos_err = float(np.linalg.norm(e_pos))
        rows = [e_pos]
        mujoco.mj_jacSite(m, data, jacp, jacr, sid)
        jac_rows = [jacp[:, dofs]]
        ang_err = 0.0
        if z_des is not None:
            z = r[:, 2]
            if x_des is None:
                e_rot = np.cross(z, z_des)
                ang_err = math.atan2(float(np.linalg.norm(e_rot)), float(z @ z_des))
                proj = np.eye(3) - np.outer(z, z)
                jac_rows.append(proj @ jacr[:, dofs])
            else:
                r_des = np.column_stack([x_des, np.cross(z_des, x_des), z_des])
                e_rot = _rotvec(r_des @ r.T)
                ang_err = float(np.linalg.norm(e_rot))
                jac_rows.append(jacr[:, dofs])
            rows.append(e_rot)
        if pos_err < _IK_POSITION_TOL_M and ang_err < _IK_ANGLE_TOL_RAD:
            return IkResult(q.copy(), True, pos_err, ang_err)
        err = np.concatenate(rows)
        jac = np.vstack(jac_rows)
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + damping**2 * np.eye(len(err)))
        # Task step, plus a pull towards the seed in the null space (keeps the posture).
        dq = pinv @ err + 0.1 * (q_seed - q - pinv @ (jac @ (q_seed - q)))
        step = float(np.max(np.abs(dq)))
        if step > 0.2:
            dq *= 0.2 / step
        q = np.clip(q + dq, lo, hi)
    return IkResult(q.copy(), False, pos_err, ang_err)


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad) of a rotation matrix."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(r).reshape(9))
    if quat[0] < 0.0:
        quat = -quat
    s = float(np.linalg.norm(quat[1:]))
    if s < 1e-12:
        return np.zeros(3)
    return 2.0 * math.atan2(s, float(quat[0])) * quat[1:] / s


def load_robot(path: str | Path | None = None, *, ee_site: str = "ee") -> RobotSpec:
    """Load and validate an MJCF arm.

    Args:
        path: MJCF file; default :data:`SCENE_XML` (the shipped LWR4+ scene).
        ee_site: name of the end-effector (tool point) site.

    Returns:
        The :class:`RobotSpec`.

    Raises:
        RobotModelError: the file is missing or not well-formed XML, MuJoCo rejects it, it
            uses ``<include>``, it has no site named ``ee_site``, fewer than 6 hinge joints
            lie on the chain from the world to that site, the chain holds a joint other than
            a hinge, an arm joint is unnamed or has no motor, the robot is not the first
            body under ``<worldbody>`` or that body's pose is not the identity, the custom
            home or gripper data are malformed, or feeder A or container B cannot be reached
            with the tool pointing down.
    """
    path = Path(SCENE_XML if path is None else path).expanduser().resolve()
    if not path.is_file():
        raise RobotModelError(f"robot model file {path} does not exist (or is not a file)")
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise RobotModelError(f"robot model file {path} is not well-formed XML: {exc}") from exc
    if tree.getroot().tag != "mujoco":
        raise RobotModelError(
            f"robot model file {path} is not MJCF: its root element is <{tree.getroot().tag}>,"
            " expected <mujoco>"
        )
    if tree.getroot().find(".//include") is not None:
        raise RobotModelError(
            f"robot model file {path} uses <include>, which Pinocchio's MJCF parser ignores:"
            " put the robot in the file itself"
        )
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise RobotModelError(f"MuJoCo could not load robot model file {path}: {exc}") from exc
    return _build_spec(path, model, ee_site=ee_site)


def _build_spec(path: Path, m: mujoco.MjModel, *, ee_site: str) -> RobotSpec:
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, ee_site)
    if sid < 0:
        sites = [_name(m, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(m.nsite)]
        raise RobotModelError(
            f"robot model file {path} has no site named {ee_site!r} for the end-effector;"
            f" sites present: {sites if sites else 'none'}"
        )
    ee_body = int(m.site_bodyid[sid])

    # Chain of bodies from the root of the robot's tree to the site's body.
    chain = []
    b = ee_body
    while b != 0:
        chain.append(b)
        b = int(m.body_parentid[b])
    chain.reverse()
    if not chain:
        raise RobotModelError(
            f"robot model file {path}: site {ee_site!r} is attached to the world body,"
            " not to an arm"
        )
    root = chain[0]
    if root != 1:
        raise RobotModelError(
            f"robot model file {path}: the arm (root body"
            f" {_name(m, mujoco.mjtObj.mjOBJ_BODY, root)!r}) must be the first body under"
            " <worldbody>; Pinocchio's MJCF parser reads only that one"
        )
    if np.any(m.body_pos[root] != 0.0) or np.any(m.body_quat[root] != [1.0, 0.0, 0.0, 0.0]):
        raise RobotModelError(
            f"robot model file {path}: body {_name(m, mujoco.mjtObj.mjOBJ_BODY, root)!r} is placed"
            f" directly under <worldbody> with pos {m.body_pos[root].tolist()} and quat"
            f" {m.body_quat[root].tolist()}; Pinocchio ignores that pose: wrap the robot in a"
            " body with identity pose and put the pose on the robot's base inside it"
        )

    arm_joints: list[int] = []
    for b in chain:
        for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
            if int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                kind = mujoco.mjtJoint(int(m.jnt_type[j])).name
                raise RobotModelError(
                    f"robot model file {path}: joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)!r}"
                    f" on the chain from the world to site {ee_site!r} is of type {kind};"
                    " only hinge joints are supported on the arm"
                )
            arm_joints.append(j)
    if len(arm_joints) < 6:
        names = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in arm_joints]
        raise RobotModelError(
            f"robot model file {path}: found {len(arm_joints)} hinge joint(s) {names} on the"
            f" chain from the world to site {ee_site!r}; an arm needs at least 6"
        )
    arm_names = []
    for j in arm_joints:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        if not name:
            raise RobotModelError(
                f"robot model file {path}: arm joint #{j} on body"
                f" {_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j]))!r} has no name;"
                " name every arm joint (Pinocchio's joints are matched by name)"
            )
        arm_names.append(name)

    # Gripper joints: the other joints below the last arm link; nothing else may move in
    # the robot's tree.
    last_arm_body = int(m.jnt_bodyid[arm_joints[-1]])
    gripper_joints: list[int] = []
    for j in range(m.njnt):
        if j in arm_joints or int(m.body_rootid[m.jnt_bodyid[j]]) != root:
            continue
        b = int(m.jnt_bodyid[j])
        while b not in (0, last_arm_body):
            b = int(m.body_parentid[b])
        if b != last_arm_body:
            raise RobotModelError(
                f"robot model file {path}: joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)!r} is in"
                f" the robot's tree but neither on the chain to site {ee_site!r} nor below the"
                " last arm link (a gripper joint)"
            )
        if int(m.jnt_type[j]) not in (
            int(mujoco.mjtJoint.mjJNT_SLIDE),
            int(mujoco.mjtJoint.mjJNT_HINGE),
        ):
            raise RobotModelError(
                f"robot model file {path}: gripper joint"
                f" {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)!r} must be a slide or hinge joint"
            )
        if not mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j):
            raise RobotModelError(f"robot model file {path}: gripper joint #{j} has no name")
        gripper_joints.append(j)

    arm_act, gear = [], []
    for j, name in zip(arm_joints, arm_names, strict=True):
        acts = _joint_actuators(m, j)
        motors = [
            a
            for a in acts
            if m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            and m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
            and m.actuator_gainprm[a, 0] == 1.0
            and m.actuator_gear[a, 0] != 0.0
        ]
        if len(motors) != 1 or len(acts) != 1:
            raise RobotModelError(
                f"robot model file {path}: arm joint {name!r} needs exactly one <motor> actuator"
                f" and no other actuator, found {len(motors)} motor(s) among {len(acts)}"
                " actuator(s)"
            )
        arm_act.append(motors[0])
        gear.append(float(m.actuator_gear[motors[0], 0]))
    gear_arr = np.array(gear)

    torque = np.full(len(arm_joints), np.inf)
    for i, (j, a) in enumerate(zip(arm_joints, arm_act, strict=True)):
        if m.actuator_ctrllimited[a]:
            lim = np.abs(m.actuator_ctrlrange[a] * gear_arr[i])
            torque[i] = min(torque[i], float(np.min(lim)))
        if m.jnt_actfrclimited[j]:
            torque[i] = min(torque[i], float(np.min(np.abs(m.jnt_actfrcrange[j]))))
    lower = np.array([m.jnt_range[j, 0] if m.jnt_limited[j] else -np.inf for j in arm_joints])
    upper = np.array([m.jnt_range[j, 1] if m.jnt_limited[j] else np.inf for j in arm_joints])

    grip_act = []
    for j in gripper_joints:
        acts = [
            a
            for a in _joint_actuators(m, j)
            if m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
        ]
        if len(acts) != 1:
            raise RobotModelError(
                f"robot model file {path}: gripper joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)!r}"
                f" needs exactly one <position> actuator, found {len(acts)}"
            )
        grip_act.append(acts[0])
    grip_qadr = np.array([m.jnt_qposadr[j] for j in gripper_joints], dtype=int)
    grip_open = np.array([m.qpos0[a] for a in grip_qadr], dtype=float)
    closed = _numeric(m, _GRIPPER_CLOSED_NUMERIC)
    if closed is None:
        far_ends = []
        for j, q_open in zip(gripper_joints, grip_open, strict=True):
            lo, hi = m.jnt_range[j]
            far_ends.append(hi if abs(hi - q_open) >= abs(lo - q_open) else lo)
        closed = np.array(far_ends, dtype=float)
    elif closed.shape != (len(gripper_joints),):
        raise RobotModelError(
            f"robot model file {path}: custom numeric {_GRIPPER_CLOSED_NUMERIC!r} has"
            f" {closed.size} value(s), expected one per gripper joint ({len(gripper_joints)})"
        )

    spec_kwargs = dict(
        path=path,
        model=m,
        ee_site=ee_site,
        ee_site_id=int(sid),
        ee_body_id=ee_body,
        arm_joint_names=tuple(arm_names),
        arm_joint_ids=_readonly(np.array(arm_joints, dtype=int)),
        arm_qpos_adr=_readonly(np.array([m.jnt_qposadr[j] for j in arm_joints], dtype=int)),
        arm_dof_adr=_readonly(np.array([m.jnt_dofadr[j] for j in arm_joints], dtype=int)),
        arm_actuator_ids=_readonly(np.array(arm_act, dtype=int)),
        arm_actuator_gear=_readonly(gear_arr),
        torque_limits_nm=_readonly(torque),
        position_lower_rad=_readonly(lower),
        position_upper_rad=_readonly(upper),
        gripper_joint_names=tuple(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in gripper_joints),
        gripper_joint_ids=_readonly(np.array(gripper_joints, dtype=int)),
        gripper_qpos_adr=_readonly(grip_qadr),
        gripper_dof_adr=_readonly(np.array([m.jnt_dofadr[j] for j in gripper_joints], dtype=int)),
        gripper_actuator_ids=_readonly(np.array(grip_act, dtype=int)),
        gripper_open=_readonly(grip_open),
        gripper_closed=_readonly(closed),
        feeder_a=_scene_point(m, FEEDER_NAME),
        container_b=_scene_point(m, CONTAINER_NAME),
    )

    home = _numeric(m, _HOME_NUMERIC)
    if home is not None:
        if home.shape != (len(arm_joints),):
            raise RobotModelError(
                f"robot model file {path}: custom numeric {_HOME_NUMERIC!r} has {home.size}"
                f" value(s), expected one per arm joint ({len(arm_joints)})"
            )
        if np.any(home < lower) or np.any(home > upper):
            raise RobotModelError(
                f"robot model file {path}: home configuration {home.tolist()} is outside the"
                " joint limits"
            )
        spec = RobotSpec(home_q=_readonly(home), **spec_kwargs)
    else:
        spec = RobotSpec(
            home_q=_readonly(_default_home(m, arm_joints=arm_joints, lower=lower, upper=upper)),
            **spec_kwargs,
        )
        if spec.feeder_a is not None and spec.container_b is not None:
            target = 0.5 * (spec.feeder_a + spec.container_b) + [0.0, 0.0, 0.25]
            res = spec.inverse_kinematics(target, tool_x=(1.0, 0.0, 0.0))
            if res.success:
                object.__setattr__(spec, "home_q", _readonly(res.q))
    _check_reach(spec)
    return spec


def _default_home(
    m: mujoco.MjModel, *, arm_joints: list[int], lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Without a custom home: qpos0, bent half-way towards a limit on every other joint."""
    q = np.array([m.qpos0[m.jnt_qposadr[j]] for j in arm_joints], dtype=float)
    q[1::2] += 0.5
    return np.clip(q, lower, upper)


def _joint_actuators(m: mujoco.MjModel, j: int) -> list[int]:
    return [
        a
        for a in range(m.nu)
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == j
    ]


def _numeric(m: mujoco.MjModel, name: str) -> np.ndarray | None:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        return None
    adr, size = int(m.numeric_adr[i]), int(m.numeric_size[i])
    return np.array(m.numeric_data[adr : adr + size], dtype=float)


def _scene_point(m: mujoco.MjModel, name: str) -> np.ndarray | None:
    """World position of a site, else a body, of the given name at qpos0 (or None)."""
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
    if sid >= 0:
        return _readonly(data.site_xpos[sid])
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid >= 0:
        return _readonly(data.xpos[bid])
    return None


def _check_reach(spec: RobotSpec) -> None:
    for label, point in ((FEEDER_NAME, spec.feeder_a), (CONTAINER_NAME, spec.container_b)):
        if point is None:
            continue
        for height in REACH_CHECK_HEIGHTS_M:
            target = point + [0.0, 0.0, height]
            for seed in _seeds_towards(spec, target):
                res = spec.inverse_kinematics(target, q_seed=seed)
                if res.success:
                    break
            if not res.success:
                raise RobotModelError(
                    f"robot model file {spec.path}: {label} at {np.round(point, 4).tolist()} m is"
                    f" not reachable: the tool point cannot reach {height} m above it with the"
                    f" tool pointing down (closest: {res.position_error_m:.4f} m,"
                    f" {math.degrees(res.angle_error_rad):.2f} deg away)"
                )


def _seeds_towards(spec: RobotSpec, target: np.ndarray) -> list[np.ndarray]:
    """IK seeds: the home configuration, then home turned by the first joint towards the target."""
    home = np.array(spec.home_q)
    m = spec.model
    data = mujoco.MjData(m)
    data.qpos[spec.arm_qpos_adr] = home
    mujoco.mj_kinematics(m, data)
    j0 = int(spec.arm_joint_ids[0])
    axis, anchor = data.xaxis[j0], data.xanchor[j0]

    def azimuth(p: np.ndarray) -> float:
        v = p - anchor
        v = v - axis * float(v @ axis)
        ref = np.cross(axis, [1.0, 0.0, 0.0])
        if np.linalg.norm(ref) < 1e-6:
            ref = np.cross(axis, [0.0, 1.0, 0.0])
        ref = ref / np.linalg.norm(ref)
        return math.atan2(float(np.cross(ref, v) @ axis), float(ref @ v))

    turned = home.copy()
    turned[0] += azimuth(np.asarray(target)) - azimuth(data.site_xpos[spec.ee_site_id])
    turned[0] = math.remainder(turned[0], 2.0 * math.pi)
    return [home, turned]
