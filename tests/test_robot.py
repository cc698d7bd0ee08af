"""MJCF loading and validation (progauto.robot), and MuJoCo/Pinocchio agreement (progauto.dynamics).

MuJoCo is the plant, Pinocchio the controller's model, both built from the same file: they
must describe the same robot (kinematics, inertia, gravity, Jacobians) to 1e-9.
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from progauto import _core
from progauto.dynamics import Dynamics
from progauto.robot import (
    ARM6_XML,
    LWR4PLUS_XML,
    SCENE_XML,
    RobotModelError,
    RobotSpec,
    load_robot,
)

MODELS = {"lwr4plus_scene": SCENE_XML, "lwr4plus": LWR4PLUS_XML, "arm6": ARM6_XML}
TOL = 1e-9


@pytest.fixture(scope="module", params=[(m, nat) for m in MODELS for nat in ("native", "python")], ids=lambda p: f"{p[0]}-{p[1]}")
def model_pair(request):
    """Each model with each of the two paths: Pinocchio's C++ algorithms in one call
    (native) and its Python bindings."""
    name, path = request.param
    spec = load_robot(MODELS[name])
    dyn = Dynamics(spec, native=(path == "native"))
    assert dyn.native == (path == "native")
    return spec, dyn


def rotation_of(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def random_configurations(spec: RobotSpec, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.maximum(spec.position_lower_rad, -np.pi)
    hi = np.minimum(spec.position_upper_rad, np.pi)
    return rng.uniform(lo, hi, size=(count, spec.n_arm))


class MujocoTerms:
    """MuJoCo's M, g, bias, tool pose and Jacobian for the arm joints at (q, qd)."""

    def __init__(self, spec: RobotSpec) -> None:
        self.spec = spec
        self.data = mujoco.MjData(spec.model)
        nv = spec.model.nv
        self.m_full = np.zeros((nv, nv))
        self.jacp = np.zeros((3, nv))
        self.jacr = np.zeros((3, nv))

    def at(self, q: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
        spec, m, d = self.spec, self.spec.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[spec.arm_qpos_adr] = q
        d.qvel[spec.arm_dof_adr] = qd
        mujoco.mj_forward(m, d)
        dofs = spec.arm_dof_adr
        mujoco.mj_fullM(m, d, self.m_full)
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, spec.ee_site_id)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[spec.ee_site_id])
        return {
            "M": self.m_full[np.ix_(dofs, dofs)].copy(),
            "bias": d.qfrc_bias[dofs].copy(),
            "p": d.site_xpos[spec.ee_site_id].copy(),
            "R": d.site_xmat[spec.ee_site_id].reshape(3, 3).copy(),
            "quat": quat,
            "J": np.vstack([self.jacp[:, dofs], self.jacr[:, dofs]]),
        }


def quat_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between unit quaternions up to sign (q and -q are the same orientation)."""
    return float(min(np.linalg.norm(a - b), np.linalg.norm(a + b)))


# ------------------------------------------------------------------ agreement


def test_pinocchio_and_mujoco_agree_on_fk_inertia_gravity_jacobian(model_pair):
    spec, dyn = model_pair
    mj = MujocoTerms(spec)
    zero = np.zeros(spec.n_arm)
    for q in random_configurations(spec, 20, seed=1):
        t = dyn.compute(q, zero)
        ref = mj.at(q, zero)
        np.testing.assert_allclose(t.p, ref["p"], rtol=0, atol=TOL)
        np.testing.assert_allclose(rotation_of(t.quat), ref["R"], rtol=0, atol=TOL)
        assert quat_distance(t.quat, ref["quat"]) < TOL
        assert abs(np.linalg.norm(t.quat) - 1.0) < 1e-12
        np.testing.assert_allclose(t.M, ref["M"], rtol=0, atol=TOL)
        np.testing.assert_allclose(t.g, ref["bias"], rtol=0, atol=TOL)  # qd = 0: bias = gravity
        np.testing.assert_allclose(t.J, ref["J"], rtol=0, atol=TOL)


def test_coriolis_matrix_matches_mujoco_bias_and_mdot_minus_2c_is_skew(model_pair):
    spec, dyn = model_pair
    mj = MujocoTerms(spec)
    rng = np.random.default_rng(2)
    h = 1e-6
    for q in random_configurations(spec, 20, seed=3):
        qd = rng.uniform(-1.5, 1.5, spec.n_arm)
        t = dyn.compute(q, qd)
        c_qd = t.C @ qd
        g = t.g.copy()
        ref = mj.at(q, qd)
        # MuJoCo's qfrc_bias is C(q, qd) qd + g(q).
        np.testing.assert_allclose(c_qd + g, ref["bias"], rtol=0, atol=TOL)
        c = t.C.copy()
        m_plus = dyn.compute(q + h * qd, qd).M.copy()
        m_minus = dyn.compute(q - h * qd, qd).M.copy()
        m_dot = (m_plus - m_minus) / (2 * h)
        n = m_dot - 2.0 * c
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-6)


def test_jdot_matches_finite_differences_of_j(model_pair):
    spec, dyn = model_pair
    rng = np.random.default_rng(4)
    h = 1e-6
    for q in random_configurations(spec, 20, seed=5):
        qd = rng.uniform(-1.5, 1.5, spec.n_arm)
        jdot = dyn.compute(q, qd).Jdot.copy()
        j_plus = dyn.compute(q + h * qd, qd).J.copy()
        j_minus = dyn.compute(q - h * qd, qd).J.copy()
        np.testing.assert_allclose(jdot, (j_plus - j_minus) / (2 * h), rtol=0, atol=1e-8)


def test_compute_reuses_its_arrays_and_symmetrises_m(model_pair):
    """M, C, g, p and quat are the same arrays on every call, overwritten in place (on the
    Python path M, C, g are Pinocchio's own storage and J, J_dot its fresh arrays; on the
    native path all seven are the native object's). M is symmetric (crba fills its upper
    triangle only; mirrored in place)."""
    spec, dyn = model_pair
    q = np.array(spec.home_q)
    first = dyn.compute(q, np.zeros(spec.n_arm))
    kept = [first.M, first.C, first.g, first.p, first.quat]
    before = [a.copy() for a in kept]
    j_before = first.J.copy()
    second = dyn.compute(q + 0.1, np.ones(spec.n_arm))
    for a, b in zip(kept, [second.M, second.C, second.g, second.p, second.quat], strict=True):
        assert a is b
    if not dyn.native:
        assert second.M is dyn.data.M or np.shares_memory(second.M, dyn.data.M)
        assert second.J is not first.J and second.Jdot is not first.Jdot
    else:
        assert second.J is first.J and second.Jdot is first.Jdot
    # Overwritten in place: the first call's arrays now hold the second call's values.
    for a, b in zip(kept, before, strict=True):
        assert not np.array_equal(a, b)
    assert not np.array_equal(second.J, j_before)
    np.testing.assert_array_equal(second.M, second.M.T)
    assert np.all(np.linalg.eigvalsh(second.M) > 0)


# ------------------------------------------------------------------ the native path


def test_this_build_has_the_native_dynamics_path():
    """The package's build requirements bring Pinocchio's and Eigen's headers, so a build
    by `pip install .` has the native path; without them build.rs leaves it out with a
    warning and this fails (the loop would run about 30 us a step slower)."""
    assert _core.NATIVE_DYNAMICS, "progauto._core was built without the native dynamics path"
    assert Dynamics().native


@pytest.mark.parametrize("name", list(MODELS))
def test_native_and_python_paths_agree_bit_for_bit(name):
    """The same Pinocchio algorithms on the same model, the same operations: every term
    equal to the last bit at 100 random states, the quaternion's sign chosen alike along
    them (on the shipped models; another model may differ by rounding, which the
    construction check allows, `_NATIVE_TOL`)."""
    spec = load_robot(MODELS[name])
    nat, py = Dynamics(spec, native=True), Dynamics(spec, native=False)
    rng = np.random.default_rng(11)
    for q in random_configurations(spec, 100, seed=12):
        qd = rng.uniform(-2.0, 2.0, spec.n_arm)
        a, b = nat.compute(q, qd), py.compute(q, qd)
        for field in a._fields:
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_native_terms_of_every_joint_kind_match_pinocchio():
    """A model with each of the eight joint kinds the native path rebuilds (RX, RY, RZ,
    RevoluteUnaligned, PX, PY, PZ, PrismaticUnaligned), random placements and inertias,
    built with Pinocchio's Python API: the native terms equal Pinocchio's Python calls to
    rounding at random states."""
    from progauto.dynamics import native_terms

    rng = np.random.default_rng(21)
    model = pin.Model()
    kinds = [
        pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ(),
        pin.JointModelRevoluteUnaligned(*(rng.normal(size=3) / np.sqrt(3))),
        pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ(),
        pin.JointModelPrismaticUnaligned(*(rng.normal(size=3) / np.sqrt(3))),
    ]  # fmt: skip
    parent = 0
    for i, kind in enumerate(kinds):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.2, size=3))
        parent = model.addJoint(parent, kind, placement, f"j{i}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    model.armature = rng.uniform(0.0, 0.2, model.nv)
    fid = model.addFrame(pin.Frame("tool", parent, pin.SE3.Random(), pin.FrameType.OP_FRAME), False)
    data = model.createData()
    nat, why = native_terms(model, fid)
    assert nat is not None, why
    for _ in range(20):
        q, qd = rng.uniform(-1.0, 1.0, model.nq), rng.uniform(-2.0, 2.0, model.nv)
        pin.computeJointJacobiansTimeVariation(model, data, q, qd)
        pin.updateFramePlacement(model, data, fid)
        m = pin.crba(model, data, q).copy()
        ref = {
            "M": np.triu(m) + np.triu(m, 1).T,
            "C": pin.computeCoriolisMatrix(model, data, q, qd).copy(),
            "g": pin.computeGeneralizedGravity(model, data, q).copy(),
            "J": pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED),
            "Jdot": pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED),
            "p": data.oMf[fid].translation.copy(),
        }
        nat.compute(q, qd)
        for name, value in ref.items():
            np.testing.assert_allclose(getattr(nat, name), value, rtol=0, atol=1e-12, err_msg=name)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, nat.quat)
        np.testing.assert_allclose(rot.reshape(3, 3), data.oMf[fid].rotation, rtol=0, atol=1e-12)


def test_the_native_path_reproduces_a_closed_loop_run_bit_for_bit(monkeypatch):
    """On the shipped scene the two paths give the same numbers to the last bit, so a
    closed-loop run is the same with either (every result in the README holds for both)."""
    from progauto import sim
    from progauto.scenarios import run_pick_and_place

    logs = {}
    built = []
    for native in (True, False):

        class Pinned(Dynamics):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, native=native, **kwargs)
                built.append(self.native)

        monkeypatch.setattr(sim, "Dynamics", Pinned)
        _, res = run_pick_and_place(seed=1, duration_s=3.0)
        logs[native] = (res.log.rows[: len(res.log)].copy(), res.joint_torque.copy())
    assert built == [True, False]
    np.testing.assert_array_equal(logs[True][0], logs[False][0])
    np.testing.assert_array_equal(logs[True][1], logs[False][1])


def test_native_path_missing_falls_back_or_raises(monkeypatch):
    monkeypatch.setattr(_core, "NATIVE_DYNAMICS", False)
    dyn = Dynamics()
    assert not dyn.native and "no native dynamics path" in dyn.native_unavailable
    with pytest.raises(RobotModelError, match="native dynamics path is not available"):
        Dynamics(native=True)


def test_native_path_that_disagrees_warns_and_falls_back(monkeypatch):
    """A native model that is not the Python model (armature doubled) is caught by the
    construction check: a warning and the Python path, or an error with native=True."""
    original = Dynamics._build_native

    def wrong(self):
        saved = self.model.armature.copy()
        self.model.armature = 2.0 * saved
        try:
            return original(self)
        finally:
            self.model.armature = saved

    monkeypatch.setattr(Dynamics, "_build_native", wrong)
    with pytest.warns(RuntimeWarning, match="disagrees with Pinocchio's Python bindings on M"):
        dyn = Dynamics()
    assert not dyn.native
    with pytest.raises(RobotModelError, match="disagrees"):
        Dynamics(native=True)


def test_native_terms_reject_bad_input():
    from progauto.errors import InvalidArgumentError, NonFiniteError, ShapeError, StateError

    dyn = Dynamics(native=True)
    n = dyn.n
    with pytest.raises(ShapeError, match="`q` must have shape"):
        dyn.compute(np.zeros(n + 1), np.zeros(n))
    with pytest.raises(NonFiniteError, match="finite"):
        dyn.compute(np.full(n, np.nan), np.zeros(n))
    args = dict(
        parents=[0], kinds=[9], axes=np.zeros(3), placements=np.r_[np.eye(3).ravel(), 0, 0, 0],
        inertias=np.r_[1.0, 0, 0, 0, np.eye(3).ravel()], armature=[0.0], frame_joint=1,
        frame_placement=np.r_[np.eye(3).ravel(), 0, 0, 0], gravity=np.zeros(6),
    )
    with pytest.raises(InvalidArgumentError, match="unsupported kind 9"):
        _core.PinocchioTerms(**args)
    with pytest.raises(InvalidArgumentError, match="parent 1, not an earlier joint"):
        _core.PinocchioTerms(**{**args, "kinds": [2], "parents": [1]})
    with pytest.raises(ShapeError, match="`inertias` must have shape \\(13,\\)"):
        _core.PinocchioTerms(**{**args, "kinds": [2], "inertias": np.zeros(10)})
    # A valid one-joint model: 1 kg with unit rotational inertia at the axis of an RZ
    # joint, no gravity: M = I_zz = 1, g = 0, the tool (at the joint) only turns about z.
    one = _core.PinocchioTerms(**{**args, "kinds": [2]})
    one.compute([0.3], [0.0])
    np.testing.assert_array_equal(one.M, [[1.0]])
    np.testing.assert_array_equal(one.g, [0.0])
    np.testing.assert_array_equal(one.J[:, 0], [0, 0, 0, 0, 0, 1.0])
    np.testing.assert_array_equal(one.p, np.zeros(3))
    np.testing.assert_allclose(one.quat, [np.cos(0.15), 0, 0, np.sin(0.15)], rtol=0, atol=1e-15)
    # An output array resized in place is caught before anything is written.
    one.M.resize((2, 2), refcheck=False)
    with pytest.raises(StateError, match="resized"):
        one.compute([0.3], [0.0])


def test_quaternion_sign_is_continuous_along_a_path(model_pair):
    spec, dyn = model_pair
    q0 = np.array(spec.home_q)
    previous = None
    for s in np.linspace(0.0, 2.0 * np.pi, 400):
        q = q0.copy()
        q[-1] += s
        quat = dyn.compute(q, np.zeros(spec.n_arm)).quat.copy()
        if previous is not None:
            assert float(quat @ previous) > 0.0
        previous = quat


def test_gripper_mass_is_part_of_the_last_link_after_locking():
    spec = load_robot(SCENE_XML)
    dyn = Dynamics(spec)
    m = spec.model
    link7 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "lwr_link_7")
    gripper_mass = sum(
        m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b)]
        for b in ("gripper", "finger_left", "finger_right")
    )
    assert 1.0 <= gripper_mass <= 1.2
    assert dyn.mass_with_gripper == pytest.approx(m.body_mass[link7] + gripper_mass, abs=1e-12)
    assert dyn.mass_with_gripper == pytest.approx(m.body_subtreemass[link7], abs=1e-12)
    # Pinocchio's model holds the arm only: no free objects, no finger joints.
    assert dyn.model.nq == 7 and dyn.model.nv == 7
    first_link = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "lwr_link_1")
    assert dyn.total_mass == pytest.approx(m.body_subtreemass[first_link], abs=1e-12)
    np.testing.assert_allclose(dyn.model.armature, 0.1)


# --------------------------------------------------------------------- models


def test_every_body_inertia_is_physically_valid():
    for path in MODELS.values():
        m = load_robot(path).model
        for b in range(1, m.nbody):
            if m.body_mass[b] == 0.0:
                continue
            i1, i2, i3 = np.sort(m.body_inertia[b])
            assert m.body_mass[b] > 0 and i1 > 0, (path, b)
            assert i1 + i2 >= i3 * (1 - 1e-12), (path, b)


def test_lwr4plus_masses_and_kinematics_follow_the_documented_sources():
    spec = load_robot(LWR4PLUS_XML)
    m = spec.model
    links = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"lwr_link_{i}") for i in range(1, 8)]
    masses = m.body_mass[links]
    gaz = np.array([4.19, 4.30, 3.66, 2.38, 1.70, 0.40, 0.65])
    assert masses.sum() == pytest.approx(16.5, abs=0.01)
    np.testing.assert_allclose(masses / masses.sum(), gaz / gaz.sum(), atol=1e-4)
    offsets = [m.body_pos[b][2] for b in links]
    np.testing.assert_allclose(offsets, [0.102, 0.2085, 0.1915, 0.2085, 0.1915, 0.1985, 0.078])
    axes = np.array([m.jnt_axis[j] for j in spec.arm_joint_ids])
    np.testing.assert_allclose(
        axes, [[0, 0, 1], [0, -1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, 1]]
    )
    np.testing.assert_allclose(spec.torque_limits_nm, [176, 176, 100, 100, 100, 38, 38])
    np.testing.assert_allclose(
        np.degrees(spec.position_upper_rad), [170, 120, 170, 120, 170, 120, 170], atol=1e-4
    )
    np.testing.assert_allclose(m.dof_armature[spec.arm_dof_adr], 0.1)
    np.testing.assert_allclose(m.dof_damping[spec.arm_dof_adr], 0.0)
    assert m.opt.timestep == 0.001
    # Straight up at q = 0: flange 1.1785 m above the base, tool point 0.12 m beyond.
    p, _ = spec.ee_pose(np.zeros(7))
    np.testing.assert_allclose(p, [0, 0, 1.1785 + 0.12], atol=1e-12)


def test_scene_robot_is_a_verbatim_copy_of_lwr4plus():
    """scene.xml copies the robot of lwr4plus.xml (Pinocchio ignores <include>)."""
    scene, alone = load_robot(SCENE_XML), load_robot(LWR4PLUS_XML)

    def block(path: Path, tag: str) -> str:
        text = path.read_text()
        return re.search(rf"<!-- BEGIN LWR4\+ {tag}.*?<!-- END LWR4\+ {tag} -->", text, re.S).group(
            0
        )

    for tag in ("robot", "actuators"):
        assert block(SCENE_XML, tag) == block(LWR4PLUS_XML, tag)
    ms, ma = scene.model, alone.model
    robot_bodies = [b for b in range(1, ma.nbody)]
    for field in ("body_mass", "body_ipos", "body_iquat", "body_inertia", "body_pos", "body_quat"):
        np.testing.assert_array_equal(
            getattr(ms, field)[robot_bodies], getattr(ma, field)[robot_bodies]
        )
    np.testing.assert_array_equal(scene.home_q, alone.home_q)
    np.testing.assert_array_equal(scene.gripper_closed, alone.gripper_closed)
    assert ms.opt.timestep == ma.opt.timestep
    np.testing.assert_array_equal(ms.opt.gravity, ma.opt.gravity)


def test_spec_of_the_shipped_scene():
    spec = load_robot()
    assert spec.path == SCENE_XML
    assert spec.arm_joint_names == tuple(f"lwr_joint_{i}" for i in range(1, 8))
    np.testing.assert_array_equal(spec.arm_qpos_adr, np.arange(7))
    np.testing.assert_array_equal(spec.arm_dof_adr, np.arange(7))
    np.testing.assert_array_equal(spec.arm_actuator_ids, np.arange(7))
    assert spec.gripper_joint_names == ("finger_left_joint", "finger_right_joint")
    np.testing.assert_array_equal(spec.gripper_open, [0.0, 0.0])
    # Feeder A and container B: 0.5 m apart at the same height.
    np.testing.assert_allclose(spec.feeder_a, [0.55, -0.25, 0.10])
    np.testing.assert_allclose(spec.container_b, [0.55, 0.25, 0.10])
    assert np.linalg.norm(spec.feeder_a - spec.container_b) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        spec.home_q[0] = 1.0  # read-only


@pytest.mark.parametrize("name", list(MODELS))
def test_home_is_elbow_up_with_the_tool_pointing_down(name):
    spec = load_robot(MODELS[name])
    data = mujoco.MjData(spec.model)
    data.qpos[spec.arm_qpos_adr] = spec.home_q
    mujoco.mj_kinematics(spec.model, data)
    tool_z = data.site_xmat[spec.ee_site_id].reshape(3, 3)[:, 2]
    assert tool_z @ [0, 0, -1] > np.cos(np.radians(0.1))
    # Elbow up: the elbow is above the line from the shoulder to the wrist.
    j = spec.arm_joint_ids
    shoulder, elbow, wrist = (
        data.xanchor[j[1]],
        data.xanchor[j[2 if spec.n_arm == 6 else 3]],
        data.xanchor[j[-2]],
    )
    s = (
        (elbow - shoulder)[[0, 1]]
        @ (wrist - shoulder)[[0, 1]]
        / np.linalg.norm((wrist - shoulder)[[0, 1]]) ** 2
    )
    assert elbow[2] > shoulder[2] + s * (wrist - shoulder)[2]
    if spec.feeder_a is not None:
        p = data.site_xpos[spec.ee_site_id]
        np.testing.assert_allclose(
            p, 0.5 * (spec.feeder_a + spec.container_b) + [0, 0, 0.25], atol=1e-4
        )


def test_inverse_kinematics_reaches_the_feeder_with_the_tool_down():
    spec = load_robot()
    target = spec.feeder_a + [0, 0, 0.02]
    res = spec.inverse_kinematics(target, tool_x=(-1, 0, 0))
    assert res.success
    p, quat = spec.ee_pose(res.q)
    np.testing.assert_allclose(p, target, atol=1e-4)
    assert quat_distance(quat, np.array([0.0, 0.0, 1.0, 0.0])) < 2e-3  # pi about y
    assert np.all(res.q >= spec.position_lower_rad) and np.all(res.q <= spec.position_upper_rad)
    far = spec.inverse_kinematics([3.0, 0.0, 0.1])
    assert not far.success and far.position_error_m > 1.0


# ------------------------------------------------------------------ bad input


def _write(tmp_path: Path, text: str, name: str = "robot.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _arm6_variant(tmp_path: Path, old: str, new: str, name: str = "variant.xml") -> Path:
    text = ARM6_XML.read_text()
    assert old in text
    return _write(tmp_path, text.replace(old, new), name)


def test_missing_file_raises_with_the_path(tmp_path):
    path = tmp_path / "nope.xml"
    with pytest.raises(RobotModelError, match=r"nope\.xml does not exist"):
        load_robot(path)
    with pytest.raises(RobotModelError, match="does not exist"):
        Dynamics(path)


def test_malformed_xml_raises_with_the_path_and_position(tmp_path):
    path = _write(tmp_path, "<mujoco><worldbody><body></worldbody></mujoco>", "broken.xml")
    with pytest.raises(RobotModelError, match=r"broken\.xml is not well-formed XML.*line 1"):
        load_robot(path)


def test_mujoco_rejection_raises_robot_model_error(tmp_path):
    path = _write(
        tmp_path, '<mujoco><worldbody><geom type="nonsense"/></worldbody></mujoco>', "bad.xml"
    )
    with pytest.raises(RobotModelError, match=r"MuJoCo could not load robot model file .*bad\.xml"):
        load_robot(path)


def test_missing_site_raises_and_lists_the_sites():
    with pytest.raises(RobotModelError, match=r"arm6\.xml has no site named 'tool'.*'flange'"):
        load_robot(ARM6_XML, ee_site="tool")
    with pytest.raises(RobotModelError, match="no site named 'tool'"):
        Dynamics(ARM6_XML, ee_site="tool")


def test_error_is_a_value_error():
    assert issubclass(RobotModelError, ValueError)


def test_fewer_than_six_arm_joints_raises(tmp_path):
    # Drop wrist_3's joint and motor: 5 hinges remain on the chain.
    text = ARM6_XML.read_text()
    text = re.sub(r'<joint name="wrist_3"[^>]*/>', "", text)
    text = re.sub(r'<motor name="wrist_3_motor"[^>]*/>', "", text)
    path = _write(tmp_path, text, "five.xml")
    with pytest.raises(RobotModelError, match=r"five\.xml: found 5 hinge joint\(s\).*at least 6"):
        load_robot(path)


def test_unreachable_feeder_raises(tmp_path):
    path = _arm6_variant(
        tmp_path,
        "  </worldbody>",
        '    <site name="feeder_A" pos="2.5 0 0.1"/>\n  </worldbody>',
        "far.xml",
    )
    with pytest.raises(
        RobotModelError, match=r"far\.xml: feeder_A at \[2\.5, 0\.0, 0\.1\] m is not reachable"
    ):
        load_robot(path)


def test_robot_not_wrapped_in_an_identity_body_raises(tmp_path):
    path = _arm6_variant(
        tmp_path,
        '<body name="arm6_mount">',
        '<body name="arm6_mount" pos="0 0 0.5">',
        "unwrapped.xml",
    )
    with pytest.raises(RobotModelError, match=r"unwrapped\.xml.*Pinocchio ignores that pose"):
        load_robot(path)


def test_robot_not_first_body_raises(tmp_path):
    path = _arm6_variant(
        tmp_path,
        "  <worldbody>\n",
        '  <worldbody>\n    <body name="box"><freejoint/><geom size="0.1"/></body>\n',
        "second.xml",
    )
    with pytest.raises(RobotModelError, match=r"second\.xml.*must be the first body"):
        load_robot(path)


def test_include_raises(tmp_path):
    _write(tmp_path, ARM6_XML.read_text(), "arm.xml")
    path = _write(tmp_path, '<mujoco><include file="arm.xml"/></mujoco>', "with_include.xml")
    with pytest.raises(RobotModelError, match=r"with_include\.xml uses <include>"):
        load_robot(path)


def test_arm_joint_without_motor_raises(tmp_path):
    text = re.sub(r'<motor name="elbow_motor"[^>]*/>', "", ARM6_XML.read_text())
    path = _write(tmp_path, text, "nomotor.xml")
    with pytest.raises(
        RobotModelError, match=r"nomotor\.xml: arm joint 'elbow' needs exactly one <motor>"
    ):
        load_robot(path)


def test_wrong_home_size_raises(tmp_path):
    path = _arm6_variant(
        tmp_path,
        'data="-0.46334 -1.5607 1.70913 -1.71922 -1.57079 1.10744"',
        'data="0 0 0"',
        "home.xml",
    )
    with pytest.raises(
        RobotModelError, match=r"home\.xml: custom numeric 'progauto_home' has 3 value"
    ):
        load_robot(path)
