"""Rigid-body dynamics of the arm from Pinocchio, for the 1 kHz controller loop.

The Pinocchio model is built with ``pinocchio.buildModelFromMJCF`` from the same MJCF file
as the MuJoCo plant. Pinocchio 4.1 reads the robot (the first body under ``<worldbody>``),
its armature and its sites (as frames); it ignores free bodies after the robot and the
equality constraints. Every joint that is not an arm joint (the gripper's fingers) is
locked at its MuJoCo reference position (``qpos0``, the open gripper) with
``pinocchio.buildReducedModel``, which merges the gripper's mass into the last arm link. A
grasped object is a load this model does not know, as on a real robot.

On construction the model is checked against MuJoCo (total mass, ``M(q)``, ``g(q)`` and the
tool position at the home configuration); a disagreement raises
:class:`~progauto.robot.RobotModelError`, since it means Pinocchio parsed the file
differently.

Two paths compute the same terms from the same Pinocchio model: Pinocchio's C++ algorithms in
one call (``progauto._core.PinocchioTerms``, compiled from ``crates/progauto-py/cpp`` against
Pinocchio's headers when the package is built; the default where the build has it), or
Pinocchio's Python bindings, seven calls a step (``native=False``; the fallback where the
build has no native path or the model has a joint kind it does not rebuild). The native
object is rebuilt from the reduced Python model (joint kinds, placements, inertias,
armature, tool frame, gravity) and checked on construction against the Python path at
random states (:data:`_NATIVE_TOL`; on the shipped models the two agree bit for bit).
``Dynamics.compute`` alone takes about 10 us native against 30 us through the bindings
(``python benches/native_dynamics_ab.py``; BENCHMARKS.md, section 6).

Frames and conventions: Jacobians are ``LOCAL_WORLD_ALIGNED`` at the tool point (the
``ee`` site): the twist is ``[p_dot; omega]`` (m/s; rad/s), both in world axes, the point
velocity taken at the tool point. Quaternions are ``[w, x, y, z]`` (Pinocchio's ``[x, y, z,
w]`` never leaves this module).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

from . import _core
from .robot import RobotModelError, RobotSpec, load_robot

__all__ = ["Dynamics", "DynamicsTerms"]

#: Tolerance of the construction-time agreement check between Pinocchio and MuJoCo.
_AGREEMENT_TOL = 1e-8
#: Tolerance (relative to each term's largest entry, at least 1) of the construction-time
#: check that the native path computes what the Python bindings compute: the same
#: algorithms on the same model, so rounding only.
_NATIVE_TOL = 1e-12
#: Pinocchio joint kinds the native path rebuilds (``JointModel.shortname()``).
_NATIVE_KINDS = {
    "JointModelRX": 0,
    "JointModelRY": 1,
    "JointModelRZ": 2,
    "JointModelRevoluteUnaligned": 3,
    "JointModelPX": 4,
    "JointModelPY": 5,
    "JointModelPZ": 6,
    "JointModelPrismaticUnaligned": 7,
}


class DynamicsTerms(NamedTuple):
    """The arrays :meth:`Dynamics.compute` fills (n = number of arm joints).

    Every call may overwrite them: copy them to keep values. On the native path all seven
    are arrays of the native object, the same on every call. On the Python path ``M``,
    ``C`` and ``g`` are Pinocchio's own storage (no copy per call; ``M`` symmetrised in
    place), ``p`` and ``quat`` are arrays of the :class:`Dynamics`, both the same on every
    call; ``J`` and ``Jdot`` are new arrays from Pinocchio on every call.

    Attributes:
        M: joint-space inertia matrix incl. armature (kg m^2), (n, n), symmetric.
        C: Coriolis/centrifugal matrix (``computeCoriolisMatrix``), (n, n), such that the
            Coriolis/centrifugal torque is ``C @ qd`` and ``M_dot - 2 C`` is skew symmetric.
        g: gravity torque (Nm), (n,): the torque that holds the arm still.
        J: tool-point Jacobian, (6, n), rows ``[linear; angular]``, world-aligned axes.
        Jdot: its time derivative along ``qd``, (6, n), same frame and rows.
        p: tool-point position in the world (m), (3,).
        quat: tool orientation ``[w, x, y, z]``, (4,); the sign is chosen continuous with
            the previous call's (``q`` and ``-q`` are the same orientation).
    """

    M: np.ndarray
    C: np.ndarray
    g: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray
    p: np.ndarray
    quat: np.ndarray


class Dynamics:
    """Pinocchio model of the arm (gripper locked) with a fast, allocation-light update.

    Args:
        robot: a :class:`~progauto.robot.RobotSpec`, or an MJCF path (loaded with
            :func:`~progauto.robot.load_robot`); default: the shipped scene.
        ee_site: tool-point site name, used only when ``robot`` is a path.
        native: None (default) to compute with Pinocchio's C++ algorithms in one call where
            this build and the model allow it, else with the Python bindings; False for the
            Python bindings; True to require the native path (raises where it is missing).

    Attributes:
        spec: the robot description.
        n: number of arm joints.
        model: the reduced Pinocchio model (arm joints only, in the spec's order).
        data: its Pinocchio data (updated by :meth:`compute` on the Python path only; the
            native path has its own).
        frame_id: Pinocchio frame id of the tool point.
        terms: the :class:`DynamicsTerms` arrays that :meth:`compute` fills.
        native: whether :meth:`compute` runs the native path.
        native_unavailable: why not, where it does not (None where it does).

    Raises:
        RobotModelError: as :func:`~progauto.robot.load_robot`, or when Pinocchio's model
            lacks an arm joint or the tool frame, orders the joints differently, or disagrees
            with MuJoCo; with ``native=True``, when the native path is missing or disagrees
            with the Python bindings.

    Warns:
        RuntimeWarning: with ``native=None``, when the native path was built but disagrees
            with the Python bindings on this model (the Python path is used).
    """

    def __init__(
        self,
        robot: RobotSpec | str | Path | None = None,
        *,
        ee_site: str = "ee",
        native: bool | None = None,
    ) -> None:
        spec = robot if isinstance(robot, RobotSpec) else load_robot(robot, ee_site=ee_site)
        self.spec = spec
        path = spec.path
        try:
            full = pin.buildModelFromMJCF(str(path))
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ context
            raise RobotModelError(
                f"Pinocchio could not build robot model file {path}: {exc}"
            ) from exc

        names = list(full.names)
        missing = [n for n in spec.arm_joint_names if n not in names]
        if missing:
            raise RobotModelError(
                f"Pinocchio's model of {path} lacks arm joint(s) {missing}; it has {names[1:]}"
            )
        q_ref = pin.neutral(full)
        lock = []
        mj = spec.model
        for jid in range(1, full.njoints):
            name = names[jid]
            if name in spec.arm_joint_names:
                continue
            lock.append(jid)
            mj_j = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
            jm = full.joints[jid]
            if mj_j >= 0 and jm.nq == 1:
                q_ref[jm.idx_q] = mj.qpos0[mj.jnt_qposadr[mj_j]]
        model = pin.buildReducedModel(full, lock, q_ref) if lock else full
        if tuple(model.names[1:]) != spec.arm_joint_names:
            raise RobotModelError(
                f"Pinocchio's arm joints in {path} are {list(model.names[1:])}, MuJoCo's are"
                f" {list(spec.arm_joint_names)}"
            )
        if not model.existFrame(spec.ee_site):
            raise RobotModelError(f"Pinocchio's model of {path} has no frame {spec.ee_site!r}")
        model.gravity = pin.Motion(np.concatenate([mj.opt.gravity, np.zeros(3)]))

        self.model = model
        self.data = model.createData()
        self.frame_id = int(model.getFrameId(spec.ee_site))
        self.n = n = model.nv
        self._lower = np.tril(np.ones((n, n), dtype=bool), -1)
        # Live views of Pinocchio's own storage (allocated once in Data, written in place by
        # the algorithms): the terms hand them out without a copy.
        self._pin_M = self.data.M
        self._pin_C = self.data.C
        self._pin_g = self.data.g
        self._placement = self.data.oMf[self.frame_id]
        self._p = np.zeros(3)
        self._quat = np.array([1.0, 0.0, 0.0, 0.0])
        # (0, 0, 0, 0): no sign preference for the first call.
        self._quat_prev = (0.0, 0.0, 0.0, 0.0)
        self.terms = DynamicsTerms(
            self._pin_M, self._pin_C, self._pin_g, np.zeros((6, n)), np.zeros((6, n)),
            self._p, self._quat,
        )
        self._native: _core.PinocchioTerms | None = None
        self._check_against_mujoco()
        self._quat_prev = (0.0, 0.0, 0.0, 0.0)
        self.native = False
        self.native_unavailable: str | None = "native=False"
        if native is not False:
            nat, why = self._build_native()
            if nat is None and native:
                raise RobotModelError(f"the native dynamics path is not available for {path}: {why}")
            if nat is not None:
                why = self._check_native(nat)
                if why is not None:
                    if native:
                        raise RobotModelError(why)
                    warnings.warn(why + "; using Pinocchio's Python bindings", RuntimeWarning, stacklevel=2)
                    nat = None
            self.native_unavailable = why
            if nat is not None:
                nat.reset_sign()
                self._native = nat
                self.native = True
                self.terms = DynamicsTerms(nat.M, nat.C, nat.g, nat.J, nat.Jdot, nat.p, nat.quat)

    @property
    def mass_with_gripper(self) -> float:
        """Mass (kg) of the last arm body in the reduced model: link 7 plus the gripper.

        ``buildReducedModel`` merges the locked gripper bodies into the last arm link; this
        equals MuJoCo's subtree mass of that link (checked on construction).
        """
        return float(self.model.inertias[self.n].mass)

    @property
    def total_mass(self) -> float:
        """Mass (kg) of everything the arm moves (links 1..n and the gripper)."""
        return float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))

    def compute(self, q: np.ndarray, qd: np.ndarray) -> DynamicsTerms:
        """Update every term at the state ``(q, qd)``.

        One pass of Pinocchio calls: ``computeJointJacobiansTimeVariation`` (kinematics,
        joint Jacobians and their derivatives), ``updateFramePlacement``, ``crba``,
        ``computeCoriolisMatrix``, ``computeGeneralizedGravity``, then the frame Jacobians.

        Args:
            q: arm joint positions (rad), shape (n,), float64.
            qd: arm joint velocities (rad/s), shape (n,), float64.

        Returns:
            :attr:`terms` (see :class:`DynamicsTerms` for which arrays are reused).

        Raises:
            ValueError: on the native path, ``q`` or ``qd`` of the wrong length or not
                finite (:class:`~progauto.errors.ShapeError`,
                :class:`~progauto.errors.NonFiniteError`).
        """
        nat = self._native
        if nat is not None:
            nat.compute(q, qd)
            return self.terms
        model, data, fid = self.model, self.data, self.frame_id
        pin.computeJointJacobiansTimeVariation(model, data, q, qd)
        pin.updateFramePlacement(model, data, fid)
        pin.crba(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, qd)
        pin.computeGeneralizedGravity(model, data, q)
        m = self._pin_M
        np.copyto(m, m.T, where=self._lower)  # crba fills the upper triangle only
        # Position and quaternion in one call ([x, y, z, qx, qy, qz, qw]).
        x, y, z, qx, qy, qz, qw = pin.SE3ToXYZQUAT(self._placement).tolist()
        self._p[:] = (x, y, z)
        # The previous call's quaternion: keep the sign continuous (q and -q are the
        # same orientation).
        pw, px, py, pz = self._quat_prev
        if pw * qw + px * qx + py * qy + pz * qz < 0.0:
            qw, qx, qy, qz = -qw, -qx, -qy, -qz
        self._quat_prev = (qw, qx, qy, qz)
        self._quat[:] = self._quat_prev
        self.terms = t = DynamicsTerms(
            m,
            self._pin_C,
            self._pin_g,
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED),
            pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED),
            self._p,
            self._quat,
        )
        return t

    def _check_against_mujoco(self) -> None:
        spec, mj = self.spec, self.spec.model
        data = mujoco.MjData(mj)
        q = np.array(spec.home_q)
        data.qpos[spec.arm_qpos_adr] = q
        mujoco.mj_forward(mj, data)
        m_full = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, data, m_full)
        dofs = spec.arm_dof_adr
        m_mj = m_full[np.ix_(dofs, dofs)]
        g_mj = data.qfrc_bias[dofs]
        p_mj = data.site_xpos[spec.ee_site_id]
        t = self.compute(q, np.zeros(self.n))
        first_body = int(mj.jnt_bodyid[spec.arm_joint_ids[0]])
        last_body = int(mj.jnt_bodyid[spec.arm_joint_ids[-1]])
        checks = [
            ("moving mass (kg)", self.total_mass, float(mj.body_subtreemass[first_body])),
            (
                "last link + gripper mass (kg)",
                self.mass_with_gripper,
                float(mj.body_subtreemass[last_body]),
            ),
            ("M(q_home)", t.M, m_mj),
            ("g(q_home)", t.g, g_mj),
            ("tool position at q_home", t.p, p_mj),
        ]
        for what, pin_value, mj_value in checks:
            err = float(np.max(np.abs(np.asarray(pin_value) - np.asarray(mj_value))))
            if not err <= _AGREEMENT_TOL * max(1.0, float(np.max(np.abs(mj_value)))):
                raise RobotModelError(
                    f"Pinocchio and MuJoCo disagree on {what} for {spec.path} (max difference"
                    f" {err:.3g}): Pinocchio's MJCF parser read the file differently"
                )

    def _build_native(self) -> tuple[_core.PinocchioTerms | None, str | None]:
        """The native object for this model, or None and the reason."""
        return native_terms(self.model, self.frame_id)

    def _check_native(self, nat: _core.PinocchioTerms) -> str | None:
        """None if ``nat`` computes what the Python path computes at the home
        configuration and at 5 random states (configurations within the joint limits,
        velocities up to 2 rad/s), else what differs."""
        spec = self.spec
        rng = np.random.default_rng(0)
        lo, hi = np.array(self.model.lowerPositionLimit), np.array(self.model.upperPositionLimit)
        lo = np.where(np.isfinite(lo), lo, -np.pi)
        hi = np.where(np.isfinite(hi), hi, np.pi)
        states = [(np.array(spec.home_q), np.zeros(self.n))]
        states += [(rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, self.n)) for _ in range(5)]
        names = ("M", "C", "g", "J", "Jdot", "p", "quat")
        for q, qd in states:
            self._quat_prev = (0.0, 0.0, 0.0, 0.0)
            ref = [np.array(a, copy=True) for a in self.compute(q, qd)]
            nat.reset_sign()
            nat.compute(q, qd)
            got = (nat.M, nat.C, nat.g, nat.J, nat.Jdot, nat.p, nat.quat)
            for name, a, b in zip(names, got, ref, strict=True):
                err = float(np.max(np.abs(a - b)))
                if not err <= _NATIVE_TOL * max(1.0, float(np.max(np.abs(b)))):
                    return (
                        f"the native dynamics path disagrees with Pinocchio's Python bindings on"
                        f" {name} for {spec.path} (max difference {err:.3g} at q = {q.tolist()})"
                    )
        self._quat_prev = (0.0, 0.0, 0.0, 0.0)
        return None


def native_terms(model: pin.Model, frame_id: int) -> tuple[_core.PinocchioTerms | None, str | None]:
    """``progauto._core.PinocchioTerms`` rebuilt from a Pinocchio model of 1-DoF joints
    (its joint kinds, placements, inertias, armature, gravity) with the frame ``frame_id``
    as the tool frame; or None and the reason (no native path in this build, a joint kind
    it does not rebuild)."""
    if not getattr(_core, "NATIVE_DYNAMICS", False):
        return None, "this build of progauto._core has no native dynamics path"
    kinds: list[int] = []
    axes: list[float] = []
    placements: list[float] = []
    inertias: list[float] = []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        kind = _NATIVE_KINDS.get(joint.shortname())
        if kind is None or joint.nv != 1:
            return None, f"joint {model.names[jid]!r} is a {joint.shortname()}, not a 1-DoF kind it rebuilds"
        kinds.append(kind)
        axes.extend(np.asarray(joint.extract().axis, dtype=float) if kind in (3, 7) else (0.0, 0.0, 0.0))
        pl = model.jointPlacements[jid]
        placements.extend(np.concatenate([np.asarray(pl.rotation).ravel(), pl.translation]))
        y = model.inertias[jid]
        inertias.extend(np.concatenate([[y.mass], y.lever, np.asarray(y.inertia).ravel()]))
    frame = model.frames[frame_id]
    fpl = frame.placement
    nat = _core.PinocchioTerms(
        [int(model.parents[j]) for j in range(1, model.njoints)],
        kinds,
        np.asarray(axes, dtype=float),
        np.asarray(placements, dtype=float),
        np.asarray(inertias, dtype=float),
        np.asarray(model.armature, dtype=float),
        int(frame.parentJoint),
        np.concatenate([np.asarray(fpl.rotation).ravel(), fpl.translation]),
        np.concatenate([model.gravity.linear, model.gravity.angular]),
    )
    return nat, None
