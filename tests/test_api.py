"""The Python API of the compiled core (``progauto._core``), tested against the built
extension: Params, CartesianDmp, Controller, StepRecord, TaskSpace, the functions, the
exception tree, bad input to every public call (hypothesis), and the type stubs.

The plant is a 6-DoF rigid body in task space (Lambda_x = diag(3, 3, 3, 0.05, 0.05,
0.05), C_x = 0) held by a person modelled as a spring-damper toward a minimum-jerk target,
who cues at every segment end: the idea of crates/progauto-core/tests/common/mod.rs.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import pickle
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import progauto
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from progauto import (
    MODES,
    SIGNALS,
    CartesianDmp,
    Controller,
    NonFiniteError,
    NonUnitQuaternionError,
    NotPositiveDefiniteError,
    ParameterError,
    Params,
    ProgautoError,
    ShapeError,
    SignalLog,
    SkillFileError,
    StateError,
    StepRecord,
    TaskSpace,
    errors,
    quaternion_error,
    signal_length,
    storage_rate,
    task_space,
)

REPO = Path(__file__).resolve().parents[1]
DT = 1e-3
LAMBDA = np.diag([3.0, 3.0, 3.0, 0.05, 0.05, 0.05])
C_ZERO = np.zeros((6, 6))
F64 = NDArray[np.float64]

# ------------------------------------------------------------------ quaternion helpers
# [w, x, y, z]; test-side reference arithmetic for the plant and the person only.


def qmul(a: F64, b: F64) -> F64:
    """Hamilton product; broadcasts over leading axes."""
    w1, x1, y1, z1 = np.moveaxis(np.asarray(a), -1, 0)
    w2, x2, y2, z2 = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def qconj(q: F64) -> F64:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def qexp(v: F64) -> F64:
    """exp of a pure quaternion (half-angle axis): rotation by 2|v| about v."""
    n = float(np.linalg.norm(v))
    if n < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(n)], math.sin(n) * np.asarray(v) / n])


def qlog(q: F64) -> F64:
    """log on the short way (half-angle axis)."""
    if q[0] < 0:
        q = -q
    n = float(np.linalg.norm(q[1:]))
    if n < 1e-300:
        return np.zeros(3)
    return math.atan2(n, q[0]) * q[1:] / n


def mj(u: float | F64) -> Any:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


# ------------------------------------------------------------------ demonstration


def min_jerk_demo(duration: float = 3.0, rate: float = 1000.0) -> tuple[F64, F64, F64]:
    """A minimum-jerk reach of 0.4 m with a 5 cm detour and a 40 deg rotation."""
    n = round(duration * rate) + 1
    t = np.linspace(0.0, duration, n)
    s = mj(t / duration)
    p0 = np.array([0.4, -0.2, 0.3])
    p1 = np.array([0.5, 0.15, 0.3])
    pos = p0 + np.outer(s, p1 - p0) + np.outer(np.sin(np.pi * s) ** 2, [0.0, 0.0, 0.05])
    axis = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    q0 = qexp(np.array([math.pi / 2, 0.0, 0.0]))
    half = (math.radians(40.0) / 2) * s
    turn = np.column_stack([np.cos(half), np.outer(np.sin(half), axis)])
    return t, pos, qmul(turn, q0)


# ------------------------------------------------------------------ plant and person


@dataclass
class Seg:
    p0: F64
    p1: F64
    q0: F64
    q1: F64
    bump: F64
    duration: float

    def pose(self, t: float) -> tuple[F64, F64]:
        s = float(mj(t / self.duration))
        p = self.p0 + (self.p1 - self.p0) * s + self.bump * math.sin(math.pi * s) ** 2
        rel = qlog(qmul(self.q1, qconj(self.q0)))
        return p, qmul(qexp(rel * s), self.q0)

    def twist(self, t: float) -> F64:
        h = 1e-5
        pa, qa = self.pose(t - h)
        pb, qb = self.pose(t + h)
        w = qlog(qmul(qb, qconj(qa))) * (2.0 / (2 * h))
        return np.concatenate([(pb - pa) / (2 * h), w])

    def reversed(self) -> Seg:
        return Seg(self.p1, self.p0, self.q1, self.q0, -self.bump, self.duration)


def task(duration: float = 1.5) -> list[Seg]:
    q0 = qexp(np.array([math.pi / 2, 0.0, 0.0]))
    q1 = qmul(qexp(np.array([0.0, 0.0, 0.3])), q0)
    a = Seg(
        np.array([0.5, -0.25, 0.3]),
        np.array([0.5, 0.25, 0.3]),
        q0,
        q1,
        np.array([0.08, 0.0, 0.05]),
        duration,
    )
    return [a, a.reversed()]


class Body:
    """Rigid body in task space: Lambda v-dot = F_tau + F_h (semi-implicit Euler)."""

    def __init__(self, p: F64, q: F64) -> None:
        self.p = np.array(p, dtype=float)
        self.q = np.array(q, dtype=float)
        self.v = np.zeros(6)
        self.lam_inv = np.linalg.inv(LAMBDA)

    def integrate(self, f: F64, dt: float = DT) -> None:
        self.v = self.v + self.lam_inv @ f * dt
        self.p = self.p + self.v[:3] * dt
        self.q = qmul(qexp(self.v[3:] * (dt / 2)), self.q)
        self.q = self.q / np.linalg.norm(self.q)


def hand_wrench(body: Body, tp: F64, tq: F64, tv: F64, k: float = 200.0) -> F64:
    """The person's hand: an impedance toward the target pose."""
    d = 2.0 * math.sqrt(k * 3.0)
    kr, dr = 5.0, 0.3
    ep = tp - body.p
    er = 2.0 * qlog(qmul(tq, qconj(body.q)))
    dv = tv - body.v
    return np.concatenate([k * ep + d * dv[:3], kr * er + dr * dv[3:]])


#: A follower's step: (controller, dt, p, q, v, f_h) -> F_tau it commanded.
Stepper = Callable[[Controller, float, F64, F64, F64, F64], F64]


@dataclass
class Session:
    leader: Controller
    body: Body
    records: list[StepRecord]
    inputs: list[tuple[F64, F64, F64, F64]]
    follower_forces: list[list[F64]]


def teach(
    leader: Controller,
    seconds: float,
    followers: tuple[tuple[Controller, Stepper], ...] = (),
    c_x: F64 = C_ZERO,
    duration: float = 1.5,
    dwell: float = 0.2,
) -> Session:
    """Teaches the two-segment task; every follower gets the same inputs and calls."""
    segs = task(duration)
    body = Body(segs[0].p0, segs[0].q0)
    everyone = [leader] + [c for c, _ in followers]
    for c in everyone:
        c.step(DT, body.p, body.q, body.v, np.zeros(6), LAMBDA, c_x)
        c.start_teaching(2)
    records: list[StepRecord] = []
    inputs: list[tuple[F64, F64, F64, F64]] = []
    forces: list[list[F64]] = [[] for _ in followers]
    t_seg, holding = 0.0, True
    for _ in range(round(seconds / DT)):
        seg = segs[min(leader.last_record().segment, 1)]
        tp, tq = seg.pose(t_seg)
        tv = seg.twist(t_seg) if t_seg < seg.duration else np.zeros(6)
        f_h = hand_wrench(body, tp, tq, tv) if holding else np.zeros(6)
        p, q, v = body.p.copy(), body.q.copy(), body.v.copy()
        rec = leader.step(DT, p, q, v, f_h, LAMBDA, c_x)
        for i, (c, stepper) in enumerate(followers):
            forces[i].append(stepper(c, DT, p, q, v, f_h))
        records.append(rec)
        inputs.append((p, q, v, f_h))
        body.integrate(rec.f_tau + f_h)
        if rec.fit_pending:
            for c in everyone:
                c.fit_pending()
        if rec.mode in ("Autonomous", "Dwell"):
            holding = False
        t_seg += DT
        if holding and t_seg >= seg.duration + dwell and rec.mode not in ("Autonomous", "Dwell"):
            for c in everyone:
                c.cue()
            t_seg = 0.0
        if rec.segment_ended:
            t_seg = 0.0
    return Session(leader, body, records, inputs, forces)


@pytest.fixture(scope="module")
def taught() -> Session:
    """One teaching session of 4 s: a free cycle (2 x 1.7 s), then guided."""
    return teach(Controller(), 4.0)


_SKILL: list[str] = []


def skill_text() -> str:
    """The skill learned by a 4 s session (computed once)."""
    if not _SKILL:
        _SKILL.append(teach(Controller(), 3.6).leader.skill_json())
    return _SKILL[0]


# ================================================================== Params


PAPER = {
    "n_y": 100.0,
    "a_tau": 100.0,
    "delta": 1e-4,
    "alpha_y": 10.0,
    "beta_y": 2.5,
    "alpha_x": 1.0,
    "r_bar": 0.02,
    "theta_bar": math.radians(10.0),
    "k_vf": 0.1,
    "lambda_1": 0.02,
    "lambda_2": 10.0,
    "gamma_1": 3.0,
    "gamma_2": 0.1,
    "f_r": 4.0,
    "f_min": 0.01,
    "k_r": 100.0,
    "k_t": 2000.0,
    "mu_c": 20.0,
    "x_bar": 10.0,
    "x_t0": 0.2,
    "delta_t": 0.1,
    "delta_v": 0.5,
    "deadband_position_m": 0.008,
    "deadband_orientation_rad": math.radians(5.0),
}


def test_params_defaults_are_the_papers() -> None:
    p = Params()
    for name, value in PAPER.items():
        assert getattr(p, name) == pytest.approx(value, rel=1e-15, abs=0.0), name
    assert p.kappa_0 == 0.0
    assert p.fixtures_enabled is True
    assert p.sync_weights is None
    assert p.sync_law == "phase_rate"
    m_p, m_o = 0.02**2, 1.0 - math.cos(math.radians(10.0) / 2)
    np.testing.assert_allclose(p.m6, [2 / m_p] * 3 + [1 / (2 * m_o)] * 3, rtol=1e-14)
    assert set(Params.field_names()) == set(p.to_dict())


def test_params_keywords_repr_equality() -> None:
    p = Params(
        k_t=1500.0,
        n_kernels=40,
        sync_weights=[1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        sync_law="printed",
        fixtures_enabled=False,
        theta_bar=1 / 3,
    )
    assert (p.k_t, p.n_kernels, p.sync_law, p.fixtures_enabled) == (1500.0, 40, "printed", False)
    assert p.sync_weights == [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    back = eval(repr(p), {"Params": Params})
    assert back == p
    assert eval(repr(Params()), {"Params": Params}) == Params()
    assert repr(Params()) == "Params()"
    assert p != Params()
    assert Params(k_t=1500.0) == Params(k_t=1500.0)
    assert Params() != "Params()"
    with pytest.raises(TypeError):
        hash(p)


EXACT: dict[str, Any] = {
    "theta_bar": 0.1 + 0.2,
    "k_vf": 1.0 / 3.0,
    "r_bar": math.pi / 157.0,
    "singularity_threshold": 5e-324,  # the smallest subnormal
    "lambda_2": 1.0000000000000002,
    "sync_weights": [math.e, 1e-300, 0.0, 2.0**-40, 7.0, 1e300],
}


def test_params_serialisation_round_trips_are_exact() -> None:
    p = Params(**EXACT)
    for q in (
        Params.from_dict(p.to_dict()),
        Params.from_json(p.to_json()),
        pickle.loads(pickle.dumps(p)),
        eval(repr(p), {"Params": Params}),
    ):
        assert q == p
        for name, value in EXACT.items():
            assert getattr(q, name) == value, name
    d = p.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["singularity_threshold"] == 5e-324


def test_params_replace() -> None:
    p = Params()
    q = p.replace(k_t=1500.0, mu_c=5.0)
    assert (q.k_t, q.mu_c) == (1500.0, 5.0)
    assert p == Params()  # unchanged
    assert q.replace() == q
    assert q.replace(k_t=2000.0, mu_c=20.0) == p
    with pytest.raises(ParameterError, match="mu_c"):
        p.replace(mu_c=0.5)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"no_such_parameter": 1.0}, "no_such_parameter"),
        ({"k_t": -1.0}, "k_t"),
        ({"k_t": float("nan")}, "k_t"),
        ({"k_t": float("inf")}, "k_t"),
        ({"k_t": "2000"}, "k_t"),
        ({"k_t": None}, "k_t"),
        ({"k_t": True}, "k_t"),
        ({"k_t": 1j}, "k_t"),
        ({"k_t": 10**400}, "k_t"),
        ({"n_kernels": 2.5}, "n_kernels"),
        ({"n_kernels": -3}, "n_kernels"),
        ({"n_kernels": 1}, "n_kernels"),
        ({"sync_weights": [1.0] * 5}, "sync_weights"),
        ({"sync_weights": [float("nan")] * 6}, "sync_weights"),
        ({"sync_weights": [-1.0] * 6}, "sync_weights"),
        ({"sync_law": "fast"}, "sync_law"),
        ({"sync_form": "x"}, "sync_form"),
        ({"sync_offset_rate_free": float("nan")}, "sync_offset_rate_free"),
        ({"sync_offset_rate_free": -1.0}, "sync_offset_rate_free"),
        ({"sync_force_compliance": -1.0}, "sync_force_compliance"),
        ({"sync_force_compliance": 2.0}, "sync_force_compliance"),
        ({"sync_torque_compliance": -0.1}, "sync_torque_compliance"),
        ({"sync_torque_compliance": float("inf")}, "sync_torque_compliance"),
        ({"sync_projection_speed_ref": -0.01}, "sync_projection_speed_ref"),
        ({"sync_projection_speed_ref": float("nan")}, "sync_projection_speed_ref"),
        ({"phase_accel_lin": -1.0}, "phase_accel_lin"),
        ({"phase_accel_ang": float("nan")}, "phase_accel_ang"),
        ({"ref_accel_lin": -0.5}, "ref_accel_lin"),
        ({"ref_accel_ang": float("inf")}, "ref_accel_ang"),
        ({"ref_wrench_force": -1.0}, "ref_wrench_force"),
        ({"ref_wrench_torque": float("nan")}, "ref_wrench_torque"),
        ({"sync_form": "projected"}, "sync_form"),
        ({"fixtures_enabled": 1}, "fixtures_enabled"),
        ({"kappa_0": 1.5}, "kappa_0"),
        ({"theta_bar": math.pi}, "theta_bar"),
        ({"recording_capacity": 10**9}, "recording_capacity"),
    ],
)
def test_params_bad_values_name_the_parameter(kwargs: dict[str, Any], name: str) -> None:
    for make in (
        lambda: Params(**kwargs),
        lambda: Params().replace(**kwargs),
        lambda: Params.from_dict(kwargs),
    ):
        with pytest.raises(ParameterError, match=name) as info:
            make()
        assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"x_bar": 0.2, "x_t0": 0.1}, "x_bar"),  # x_bar = 2 delta_t
        ({"x_bar": 0.15, "x_t0": 0.1}, "x_bar"),  # x_bar < 2 delta_t
        ({"delta_t": 5.0}, "x_bar"),
        ({"mu_c": 1.0}, "mu_c"),
        ({"mu_c": 0.5}, "mu_c"),
        ({"d0_translation": 0.0}, "d0_translation"),
        ({"d0_translation": -1.0}, "d0_translation"),
        ({"d0_rotation": 0.0}, "d0_rotation"),
        ({"d0_rotation": -0.5}, "d0_rotation"),
    ],
)
def test_params_reject_what_the_proof_excludes(kwargs: dict[str, Any], name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        Params(**kwargs)
    with pytest.raises(ParameterError, match=name):
        Params.from_json(json.dumps(kwargs))


def test_params_from_json_and_from_dict_reject_garbage() -> None:
    for text in ("", "[", "null", "3", '{"k_t": NaN}', '{"k_t": 1e400}', '{"nope": 1}'):
        with pytest.raises(ParameterError):
            Params.from_json(text)
    for bad in (None, 3, [("k_t", 1.0)], "k_t"):
        with pytest.raises(ParameterError):
            Params.from_json(bad)  # type: ignore[arg-type]
        with pytest.raises(ParameterError):
            Params.from_dict(bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="names must be strings"):
        Params.from_dict({1: 2.0})  # type: ignore[dict-item]


# ================================================================== CartesianDmp


@pytest.fixture(scope="module")
def demo() -> tuple[F64, F64, F64]:
    return min_jerk_demo(3.0)


@pytest.fixture(scope="module")
def dmp(demo: tuple[F64, F64, F64]) -> CartesianDmp:
    return CartesianDmp.fit(*demo)


def test_dmp_fit_from_arrays_and_lists_agree(demo: tuple[F64, F64, F64], dmp: CartesianDmp) -> None:
    t, p, q = demo
    from_lists = CartesianDmp.fit(t.tolist(), p.tolist(), q.tolist())
    assert from_lists == dmp
    assert from_lists.to_json() == dmp.to_json()
    # Fortran-ordered and strided inputs read the same numbers.
    strided = np.zeros((len(t), 6))
    strided[:, ::2] = p
    assert CartesianDmp.fit(t, strided[:, ::2], np.asfortranarray(q)) == dmp
    assert dmp.tau_s == pytest.approx(3.0, abs=1e-12)
    assert dmp.n_kernels == Params().n_kernels
    assert dmp.weights.shape == (dmp.n_kernels, 6)
    np.testing.assert_array_equal(dmp.goal_position, p[-1])
    np.testing.assert_array_equal(dmp.start_position, p[0])
    np.testing.assert_allclose(dmp.goal_orientation, q[-1], atol=1e-15)
    np.testing.assert_allclose(dmp.start_orientation, q[0], atol=1e-15)
    assert CartesianDmp.fit(t, p, q, Params(n_kernels=12)).n_kernels == 12


def test_dmp_rollout_reproduces_the_demonstration(
    demo: tuple[F64, F64, F64], dmp: CartesianDmp
) -> None:
    t, p, q = demo
    rp, rq = dmp.rollout(p[0], q[0])
    assert rp.shape == (len(t), 3) and rq.shape == (len(t), 4)
    assert rp.dtype == np.float64 and rq.dtype == np.float64
    rms = float(np.sqrt(np.mean(np.sum((rp - p) ** 2, axis=1))))
    # Measured: 0.96 um RMS, 2.8 um max on this 3 s, 0.4 m reach (40 kernels, 1 kHz; 2.2
    # and 6.9 um with 30).
    assert rms < 10e-6, rms
    assert np.abs(rp - p).max() < 20e-6
    ang = 2.0 * np.arccos(np.clip(np.abs(np.sum(rq * q, axis=1)), 0.0, 1.0))
    assert ang.max() < 1e-4
    np.testing.assert_allclose(np.linalg.norm(rq, axis=1), 1.0, atol=1e-12)
    # Custom step and duration: t = 0, dt, ..., duration.
    rp2, rq2 = dmp.rollout(p[0], q[0], dt=0.01, duration=4.0)
    assert rp2.shape == (401, 3) and rq2.shape == (401, 4)
    # The forcing term is gated off at the end: on the goal 1 s after tau_s (Sec. 3 test).
    rp3, _ = dmp.rollout(p[0], q[0], duration=4.0)
    assert np.linalg.norm(rp3[-1] - p[-1]) < 1e-4
    assert dmp.rollout(p[0], q[0], duration=0.0)[0].shape == (1, 3)


def test_dmp_reset_step_agrees_with_rollout(demo: tuple[F64, F64, F64]) -> None:
    t, p, q = demo
    d = CartesianDmp.fit(t, p, q)
    rp, rq = d.rollout(p[0], q[0], dt=DT, duration=1.0)
    d.reset(p[0], q[0])
    assert d.phase == 1.0
    for k in range(len(rp)):
        pd, qd, vd, ad = d.step(DT)
        assert pd.shape == (3,) and qd.shape == (4,) and vd.shape == (6,) and ad.shape == (6,)
        np.testing.assert_array_equal(pd, rp[k])
        np.testing.assert_array_equal(qd, rq[k])
    assert 0.0 < d.phase < 1.0
    assert d.phase == pytest.approx(math.exp(-(d.tau_s**-1) * (len(rp)) * DT), rel=1e-9)
    # tau = tau_s is the default; tau = 2 tau_s runs at half speed.
    d.reset(p[0], q[0])
    d.step(DT, 2 * d.tau_s)
    assert d.phase == pytest.approx(math.exp(-DT / (2 * d.tau_s)), rel=1e-12)
    f = d.forcing(0.5)
    assert f.shape == (6,) and np.isfinite(f).all()
    np.testing.assert_array_equal(d.forcing(1e-9), np.zeros(6))  # gated


def test_dmp_json_round_trip_is_bit_identical(
    demo: tuple[F64, F64, F64], dmp: CartesianDmp
) -> None:
    _, p, q = demo
    back = CartesianDmp.from_json(dmp.to_json())
    assert back == dmp
    assert back.to_json() == dmp.to_json()
    a, b = dmp.rollout(p[0], q[0]), back.rollout(p[0], q[0])
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    np.testing.assert_array_equal(back.weights, dmp.weights)
    assert "CartesianDmp(tau_s=3.000" in repr(dmp)


def _ran_while(call: Callable[[], object]) -> bool:
    """True if another Python thread ran while ``call`` was running in a worker.

    With a switch interval of 60 s the interpreter never takes the GIL from a thread;
    so the main thread can run before ``call`` returns only if the call released it.
    """
    done = threading.Event()

    def worker() -> None:
        call()
        done.set()

    old = sys.getswitchinterval()
    sys.setswitchinterval(60.0)
    try:
        th = threading.Thread(target=worker)
        th.start()  # waits (GIL released) until the worker runs; returns once it yields
        ran = not done.is_set()
        th.join()
    finally:
        sys.setswitchinterval(old)
    return ran


def test_fit_and_rollout_release_the_gil() -> None:
    t, p, q = min_jerk_demo(200.0)  # 200 001 samples: a fit of ~0.1 s
    d = CartesianDmp.fit(t[:3001], p[:3001], q[:3001])
    # Three tries: each fails only if this thread is not scheduled for the whole call.
    assert any(_ran_while(lambda: CartesianDmp.fit(t, p, q)) for _ in range(3))
    assert any(_ran_while(lambda: d.rollout(p[0], q[0], DT, 1000.0)) for _ in range(3))
    # A call that holds the GIL is seen as such (the probe works).
    assert not _ran_while(lambda: sum(range(3_000_000)))


# ================================================================== Controller


RECORD_VECTORS = {
    "f_tau": 6,
    "f_v": 6,
    "x_err": 6,
    "v_err": 6,
    "p_d": 3,
    "q_d": 4,
    "v_d": 6,
    "v_pd": 6,
    "a_pd": 6,
    "feedforward": 6,
    "f_h": 6,
}
RECORD_FLOATS = (
    "phase",
    "tau",
    "tau_s",
    "xi",
    "x_t",
    "kappa",
    "zeta",
    "u",
    "beta_r",
    "eta_e",
    "power",
    "dissipation",
    "storage",
    "observer_debit",
    "d_min_eig",
)
RECORD_BOOLS = (
    "gripper_closed",
    "segment_ended",
    "autonomy_entered",
    "autonomy_left",
    "fit_pending",
    "recording_full",
    "fit_dropped",
    "singular",
)


def test_teaching_session_reaches_guided_mode(taught: Session) -> None:
    c, recs = taught.leader, taught.records
    modes = [r.mode for r in recs]
    assert modes[0] == "Free" and c.mode == "Guided"
    assert "Guided" in modes and set(modes) <= {"Free", "Guided"}
    for i in range(2):
        d = c.segment_dmp(i)
        assert isinstance(d, CartesianDmp)
        assert d.tau_s == pytest.approx(1.7, abs=2e-3)  # 1.5 s + 0.2 s dwell before the cue
    assert recs[-1].cycle == 1 and c.n_segments == 2
    # The gripper toggles at every cue.
    flips = sum(a.gripper_closed != b.gripper_closed for a, b in itertools.pairwise(recs))
    assert flips == 2
    p = c.params
    guided = [r for r in recs if r.mode == "Guided"]
    assert len(guided) > 300
    for r in recs:
        assert 0.0 <= r.kappa <= 1.0
        assert 0.0 <= r.x_t <= p.x_bar
        assert np.isfinite(r.f_tau).all()
    phases = [r.phase for r in guided]
    assert all(0.0 < x <= 1.0 for x in phases)
    assert phases[-1] < phases[0]
    assert max(r.kappa for r in guided) > 0.0


def test_step_record_carries_the_papers_signals(taught: Session) -> None:
    recs, inputs = taught.records, taught.inputs
    k = next(i for i, r in enumerate(recs) if r.mode == "Guided") + 200
    r = recs[k]
    p, q, v, f_h = inputs[k]
    assert isinstance(r, StepRecord)
    for name, n in RECORD_VECTORS.items():
        a = getattr(r, name)
        assert isinstance(a, np.ndarray) and a.shape == (n,) and a.dtype == np.float64, name
        assert np.isfinite(a).all(), name
    for name in RECORD_FLOATS:
        assert isinstance(getattr(r, name), float), name
    for name in RECORD_BOOLS:
        assert isinstance(getattr(r, name), bool), name
    assert r.mode == "Guided" and isinstance(r.segment, int) and isinstance(r.cycle, int)
    # The signals are those of this cycle's inputs.
    np.testing.assert_array_equal(r.x_err[:3], p - r.p_d)
    np.testing.assert_array_equal(r.x_err[3:], quaternion_error(q, r.q_d)[1:])
    assert r.eta_e == quaternion_error(q, r.q_d)[0] >= 0.0
    np.testing.assert_array_equal(r.v_err, v - r.v_pd)
    np.testing.assert_array_equal(r.f_h, f_h)  # no tare
    assert abs(np.linalg.norm(r.q_d) - 1.0) < 1e-12
    assert 0.0 < r.phase < 1.0 and r.tau > 0.0 and r.tau_s == pytest.approx(1.7, abs=2e-3)
    assert 0.0 <= r.beta_r <= 1.0 and 0.0 <= r.u <= 1.0 and r.zeta >= 0.0
    prm = Params()
    zeta = float(np.sum(r.x_err[:3] ** 2)) / prm.r_bar**2 + (1.0 - r.eta_e) / (
        1.0 - math.cos(prm.theta_bar / 2)
    )
    assert r.zeta == pytest.approx(zeta, rel=1e-12)
    if r.zeta >= 1.0:
        np.testing.assert_array_equal(r.f_v, np.zeros(6))
    # to_dict: every signal, the same values.
    d = r.to_dict()
    assert list(d) == [name for name, _ in SIGNALS]
    for name, value in d.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, getattr(r, name))
        else:
            assert value == getattr(r, name), name
    assert "StepRecord(mode=Guided" in repr(r)
    assert taught.leader.last_record().to_dict().keys() == d.keys()


def _step_into(c: Controller, dt: float, p: F64, q: F64, v: F64, f_h: F64) -> F64:
    out = np.full(6, np.nan)
    c.step_into(dt, p, q, v, f_h, LAMBDA, C_ZERO, out)
    return out


def test_step_into_writes_the_same_wrench_as_step() -> None:
    s = teach(Controller(), 4.0, followers=((Controller(), _step_into),))
    assert "Guided" in {r.mode for r in s.records}
    got = np.array(s.follower_forces[0])
    want = np.array([r.f_tau for r in s.records])
    np.testing.assert_array_equal(got, want)


def test_record_into_and_signal_log_match_the_records() -> None:
    log = SignalLog(capacity=256)  # grows by doubling past 256 rows
    buf = np.zeros(signal_length())

    def logged(c: Controller, dt: float, p: F64, q: F64, v: F64, f_h: F64) -> F64:
        out = np.zeros(6)
        c.step_into(dt, p, q, v, f_h, LAMBDA, C_ZERO, out)
        log.append(c, len(log) * dt)
        c.record_into(buf)
        return buf.copy()

    s = teach(Controller(), 3.8, followers=((Controller(), logged),))
    recs = s.records
    assert len(log) == len(recs) and signal_length() == sum(n for _, n in SIGNALS)
    for name, n in SIGNALS:
        col = log[name]
        if name == "mode":
            assert log.modes() == [r.mode for r in recs]
            np.testing.assert_array_equal(col, [MODES.index(r.mode) for r in recs])
            continue
        want = np.array([np.asarray(getattr(r, name), dtype=float) for r in recs])
        np.testing.assert_array_equal(col, want, err_msg=name)
        assert col.shape == ((len(recs),) if n == 1 else (len(recs), n))
    rows = np.array(s.follower_forces[0])
    np.testing.assert_array_equal(rows, log.rows[: len(log)])
    d = log.as_dict()
    assert set(d) == {name for name, _ in SIGNALS} | {"t"}


def test_matrix_memory_order_strides_and_lists_give_identical_results() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6)) * 0.1
    lam = LAMBDA + a @ a.T  # SPD, not diagonal
    cx = rng.normal(size=(6, 6)) * 0.05  # not symmetric: catches a transposed read
    big = np.zeros((12, 12))
    big[::2, ::2] = cx

    def with_inputs(lam_in: Any, cx_in: Any, as_list: bool = False) -> Stepper:
        def stepper(c: Controller, dt: float, p: F64, q: F64, v: F64, f_h: F64) -> F64:
            if as_list:
                return c.step(
                    dt, p.tolist(), q.tolist(), v.tolist(), f_h.tolist(), lam_in, cx_in
                ).f_tau
            return c.step(dt, p, q, v, f_h, lam_in, cx_in).f_tau

        return stepper

    followers = (
        (Controller(), with_inputs(np.asfortranarray(lam), np.asfortranarray(cx))),
        (Controller(), with_inputs(lam.T.copy().T, big[::2, ::2])),  # F order view, strided
        (Controller(), with_inputs(lam.tolist(), cx.tolist(), as_list=True)),
    )
    # The leader steps with C-ordered arrays; the task-space plant still uses LAMBDA.
    leader = Controller()
    segs = task()
    body = Body(segs[0].p0, segs[0].q0)
    everyone = [leader] + [c for c, _ in followers]
    for c in everyone:
        c.step(DT, body.p, body.q, body.v, np.zeros(6), lam, cx)
    # Load a skill so that the run is guided (C_x and Lambda_x enter the law).
    for c in everyone:
        c.reset()
        c.load_skill_json(skill_text())
        c.start_teaching(2)
    assert leader.mode == "Guided"
    for k in range(600):
        seg = segs[0]
        tp, tq = seg.pose(k * DT)
        f_h = hand_wrench(body, tp, tq, seg.twist(k * DT))
        r = leader.step(DT, body.p, body.q, body.v, f_h, np.ascontiguousarray(lam), cx)
        for c, stepper in followers:
            np.testing.assert_array_equal(stepper(c, DT, body.p, body.q, body.v, f_h), r.f_tau)
        body.integrate(r.f_tau + f_h)
    fps = {c.state_fingerprint() for c in everyone}
    assert len(fps) == 1


def test_returned_arrays_do_not_share_memory() -> None:
    segs = task()
    p, q = segs[0].p0.copy(), segs[0].q0.copy()
    v, f_h = np.zeros(6), np.array([1.0, 0.5, 0.0, 0.0, 0.01, 0.0])
    a, b = Controller(), Controller()
    for c in (a, b):
        c.load_skill_json(skill_text())
        c.step(DT, p, q, v, f_h, LAMBDA, C_ZERO)
        c.start_teaching(2)
    ra = a.step(DT, p, q, v, f_h, LAMBDA, C_ZERO)
    rb = b.step(DT, p, q, v, f_h, LAMBDA, C_ZERO)
    kept = {name: getattr(ra, name).copy() for name in RECORD_VECTORS}
    # Two reads are two arrays.
    assert not np.shares_memory(ra.f_tau, ra.f_tau)
    for name in RECORD_VECTORS:
        arr = getattr(ra, name)
        arr[:] = 1e9  # mutate what was returned
        np.testing.assert_array_equal(getattr(ra, name), kept[name])
    tare = a.payload_tare
    tare[:] = 5.0
    np.testing.assert_array_equal(a.payload_tare, np.zeros(6))
    lr = a.last_record().q_d
    lr[:] = 0.0
    a.params.m6[:] = 0.0
    np.testing.assert_array_equal(a.params.m6, Params().m6)
    d = a.segment_dmp(0)
    assert d is not None
    d.weights[:] = 0.0
    d.goal_position[:] = 0.0
    d.reset(p, q)
    d.step(DT)  # the copy's own integrator; the controller's DMP is untouched
    # Mutate the inputs after the call, too: the controller copied them.
    p2, q2 = p.copy(), q.copy()
    a.step(DT, p2, q2, v, f_h, LAMBDA, C_ZERO)
    b.step(DT, p, q, v, f_h, LAMBDA, C_ZERO)
    p2[:] = 100.0
    q2[:] = 0.0
    out_a, out_b = np.zeros(6), np.zeros(6)
    a.step_into(DT, p, q, v, f_h, LAMBDA, C_ZERO, out_a)
    b.step_into(DT, p, q, v, f_h, LAMBDA, C_ZERO, out_b)
    out_a[:] = -7.0
    ra2 = a.step(DT, p, q, v, f_h, LAMBDA, C_ZERO)
    rb2 = b.step(DT, p, q, v, f_h, LAMBDA, C_ZERO)
    for name in RECORD_VECTORS:
        np.testing.assert_array_equal(getattr(ra2, name), getattr(rb2, name), err_msg=name)
    assert a.state_fingerprint() == b.state_fingerprint()
    np.testing.assert_array_equal(rb.f_tau, kept["f_tau"])


def test_skill_save_load_round_trip_is_bit_identical(taught: Session, tmp_path: Path) -> None:
    c = taught.leader
    path = tmp_path / "skill.json"
    c.save_skill(path)
    c.save_skill(str(tmp_path / "skill2.json"))
    assert path.read_text() == c.skill_json() == (tmp_path / "skill2.json").read_text()
    other = Controller()
    other.load_skill(path)
    assert other.skill_json() == c.skill_json()
    segs = task()
    for i in range(2):
        a, b = c.segment_dmp(i), other.segment_dmp(i)
        assert a is not None and b is not None and a == b
        ra = a.rollout(segs[i].p0, segs[i].q0)
        rb = b.rollout(segs[i].p0, segs[i].q0)
        assert ra[0].tobytes() == rb[0].tobytes() and ra[1].tobytes() == rb[1].tobytes()
    # Two controllers running the loaded skill autonomously agree bit for bit.
    x, y = Controller(), Controller()
    x.load_skill(path)
    y.load_skill_json(path.read_text())
    body = Body(segs[0].p0, segs[0].q0)
    for ctl in (x, y):
        ctl.step(DT, body.p, body.q, body.v, np.zeros(6), LAMBDA, C_ZERO)
        ctl.start_autonomous()
        assert ctl.mode == "Autonomous"
    for _ in range(300):
        rx = x.step(DT, body.p, body.q, body.v, np.zeros(6), LAMBDA, C_ZERO)
        ry = y.step(DT, body.p, body.q, body.v, np.zeros(6), LAMBDA, C_ZERO)
        assert rx.f_tau.tobytes() == ry.f_tau.tobytes()
        body.integrate(rx.f_tau)
    with pytest.raises(SkillFileError):
        Controller().load_skill(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text('{"format_version": 99, "segments": []}')
    with pytest.raises(SkillFileError, match="format_version"):
        Controller().load_skill(tmp_path / "bad.json")


def _state_error(c: Controller, call: Callable[[], object], state: str) -> None:
    before = c.state_fingerprint()
    with pytest.raises(StateError, match=state) as info:
        call()
    assert not isinstance(info.value, ValueError)
    assert c.state_fingerprint() == before
    assert c.mode == state


def test_teaching_calls_in_the_wrong_state_raise_state_error() -> None:
    segs = task()
    p, q = segs[0].p0, segs[0].q0
    c = Controller()
    for call in (c.cue, c.resume, c.discard, c.stop, c.start_autonomous):
        _state_error(c, call, "Idle")
    c.step(DT, p, q, np.zeros(6), np.zeros(6), LAMBDA, C_ZERO)
    _state_error(c, c.start_autonomous, "Idle")  # no skill
    c.start_teaching(2)
    assert c.mode == "Free"
    for call in (
        lambda: c.start_teaching(2),
        c.resume,
        c.start_autonomous,
        lambda: c.load_skill_json(skill_text()),
    ):
        _state_error(c, call, "Free")
    c.stop()
    assert c.mode == "Stopped"
    for call in (c.cue, c.stop, c.discard, lambda: c.start_teaching(2)):
        _state_error(c, call, "Stopped")
    c.resume()
    assert c.mode == "Free"
    c.reset()
    assert c.mode == "Idle"
    c.load_skill_json(skill_text())
    c.start_teaching(2)
    assert c.mode == "Guided"
    for call in (c.resume, lambda: c.start_teaching(2), c.start_autonomous):
        _state_error(c, call, "Guided")


def test_task_space_matches_numpy_for_6_and_7_joints() -> None:
    rng = np.random.default_rng(28)
    for n in (6, 7):
        checked = 0
        while checked < 20:
            a = rng.normal(size=(n, n))
            m = a @ a.T + n * np.eye(n)
            c = rng.normal(size=(n, n))
            j = rng.normal(size=(6, n))
            jd = rng.normal(size=(6, n))
            qd = rng.normal(size=n)
            minv = np.linalg.inv(m)
            lam_inv = j @ minv @ j.T
            if np.linalg.eigvalsh(lam_inv).min() < 1e-2:
                continue  # near a singularity the core floors the eigenvalues
            lam = np.linalg.inv(lam_inv)  # (28)
            j_bar = minv @ j.T @ lam
            c_x = j_bar.T @ c @ j_bar - lam @ jd @ j_bar  # (29)
            coupling = (j_bar.T @ c - lam @ jd) @ (np.eye(n) - j_bar @ j) @ qd
            ts = task_space(m, c, j, jd, qd)
            assert isinstance(ts, TaskSpace) and not ts.singular
            for got, want in ((ts.lambda_x, lam), (ts.c_x, c_x), (ts.j_bar, j_bar)):
                assert got.shape == want.shape
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
            np.testing.assert_allclose(ts.v, j @ qd, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(
                ts.coupling, coupling, atol=1e-9 * max(1.0, np.abs(coupling).max())
            )
            if n == 6:
                assert np.abs(ts.coupling).max() < 1e-9
            np.testing.assert_allclose(j @ ts.j_bar, np.eye(6), atol=1e-9)
            assert ts.min_eigenvalue == pytest.approx(np.linalg.eigvalsh(lam_inv).min(), rel=1e-9)
            # Fortran order and lists give the same numbers.
            ts2 = task_space(
                np.asfortranarray(m), c.tolist(), np.asfortranarray(j), jd, qd.tolist()
            )
            np.testing.assert_array_equal(ts2.lambda_x, ts.lambda_x)
            np.testing.assert_array_equal(ts2.c_x, ts.c_x)
            checked += 1
    # A singular Jacobian is floored and flagged, not inverted.
    ts = task_space(
        np.eye(6), np.zeros((6, 6)), np.diag([1.0, 1, 1, 1, 1, 0]), np.zeros((6, 6)), np.zeros(6)
    )
    assert ts.singular and np.isfinite(ts.lambda_x).all()


def test_step_robot_matches_step_with_the_task_space_quantities() -> None:
    rng = np.random.default_rng(7)
    n = 7
    a = rng.normal(size=(n, n))
    m = a @ a.T + n * np.eye(n)
    c = rng.normal(size=(n, n)) * 0.1
    j = rng.normal(size=(6, n))
    jd = rng.normal(size=(6, n)) * 0.1
    qd = rng.normal(size=n) * 0.1
    ts = task_space(m, c, j, jd, qd)
    assert not ts.singular
    segs = task()
    x, y = Controller(), Controller()
    tau = np.zeros(n)
    for ctl in (x, y):
        ctl.load_skill_json(skill_text())
    x.step_robot(DT, segs[0].p0, segs[0].q0, np.zeros(6), m, c, j, jd, qd, tau)
    y.step(DT, segs[0].p0, segs[0].q0, ts.v, np.zeros(6), ts.lambda_x, ts.c_x)
    for ctl in (x, y):
        ctl.start_teaching(2)
    f_h = np.array([2.0, 0.0, 1.0, 0.0, 0.05, 0.0])
    x.step_robot(DT, segs[0].p0, segs[0].q0, f_h, m, c, j, jd, qd, tau)
    r = y.step(DT, segs[0].p0, segs[0].q0, ts.v, f_h, ts.lambda_x, ts.c_x)
    np.testing.assert_array_equal(x.last_record().f_tau, r.f_tau)
    # tau = J^T (F_tau + mu_N) + null-space damping that does not act in the task space.
    np.testing.assert_allclose(
        ts.j_bar.T @ tau, r.f_tau + ts.coupling, atol=1e-9 * max(1, np.abs(r.f_tau).max())
    )
    # task_force maps a joint torque with the same J_bar, returned or written into `out`.
    probe = rng.normal(size=n)
    f = x.task_force(probe)
    np.testing.assert_allclose(f, ts.j_bar.T @ probe, rtol=1e-12, atol=1e-12)
    out = np.full(6, np.nan)
    assert x.task_force(probe, out) is None
    np.testing.assert_array_equal(out, f)
    with pytest.raises(ShapeError, match="out"):
        x.task_force(probe, np.zeros(5))
    with pytest.raises(ShapeError, match="tau"):
        x.task_force(np.zeros(3))


def test_task_force_needs_a_step_robot_call_first() -> None:
    with pytest.raises(StateError, match="step_robot"):
        Controller().task_force(np.zeros(7))


def _joint_terms(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    a = rng.normal(size=(n, n))
    m = a @ a.T + n * np.eye(n)
    return m, rng.normal(size=(n, n)) * 0.1, rng.normal(size=(6, n)), rng.normal(size=(6, n)) * 0.1, rng.normal(size=n) * 0.1


@pytest.mark.parametrize("n", [6, 7])
def test_unmodelled_wrench_is_the_model_residual_mapped_to_the_tool(n: int) -> None:
    """Controller.unmodelled_wrench against NumPy: J_bar^T (M (qd+ - qd)/dt + C qd - tau
    - applied - constraint) with the M, C, qd and applied torque of the *last*
    step_robot (the first call's differ); zero for a plant that is the model."""
    rng = np.random.default_rng(n)
    segs = task()
    x = Controller()
    x.load_skill_json(skill_text())
    tau = np.zeros(n)
    with pytest.raises(StateError, match="step_robot"):
        x.unmodelled_wrench(np.zeros(n), DT)
    x.step_robot(DT, segs[0].p0, segs[0].q0, np.zeros(6), *_joint_terms(rng, n), tau)
    x.start_teaching(2)
    m, c, j, jd, qd = _joint_terms(rng, n)
    x.step_robot(DT, segs[0].p0, segs[0].q0, np.array([2.0, 0, 1, 0, 0.05, 0]), m, c, j, jd, qd, tau)
    j_bar = task_space(m, c, j, jd, qd).j_bar
    applied, constraint = rng.normal(size=n), rng.normal(size=n)
    # The model's own semi-implicit step under every known force: nothing unexplained.
    qd_next = qd + DT * np.linalg.solve(m, tau + applied + constraint - c @ qd)
    f0 = x.unmodelled_wrench(qd_next, DT, applied, constraint)
    assert np.abs(f0).max() < 1e-9
    # A torque the model lacks shows at the tool as J_bar^T of it.
    extra = rng.normal(size=n)
    qd_next = qd + DT * np.linalg.solve(m, tau + applied + extra - c @ qd)
    out = np.full(6, np.nan)
    assert x.unmodelled_wrench(qd_next, DT, applied, None, out) is None
    np.testing.assert_allclose(out, j_bar.T @ extra, atol=1e-8)
    out2 = np.full(6, np.nan)
    assert x.unmodelled_wrench(qd_next, DT, applied, out=out2) is None
    np.testing.assert_array_equal(out2, out)
    with pytest.raises(ShapeError, match="q_dot_next"):
        x.unmodelled_wrench(np.zeros(n + 1), DT)
    with pytest.raises(ShapeError, match="constraint"):
        x.unmodelled_wrench(qd_next, DT, None, np.zeros(3))
    with pytest.raises(ValueError, match="q_dot_next"):
        x.unmodelled_wrench(np.full(n, np.nan), DT)
    with pytest.raises(ValueError, match="dt"):
        x.unmodelled_wrench(qd_next, 0.0)


def test_unmodelled_wrench_uses_the_torque_after_the_limits_and_follows_the_dofs() -> None:
    """With torque limits that clip, the residual is taken against the torque applied (what
    tau_out holds), not the one commanded; a 6-DoF step after a 7-DoF one is mapped with
    the 6-DoF task space."""
    rng = np.random.default_rng(3)
    segs = task()
    x = Controller()
    x.load_skill_json(skill_text())
    x.set_torque_limits(np.full(7, 0.05), np.full(7, 1e6))
    tau = np.zeros(7)
    x.step_robot(DT, segs[0].p0, segs[0].q0, np.zeros(6), *_joint_terms(rng, 7), tau)
    x.start_teaching(2)
    m, c, j, jd, qd = _joint_terms(rng, 7)
    x.step_robot(DT, segs[0].p0, segs[0].q0, np.array([20.0, 0, 10, 0, 0.5, 0]), m, c, j, jd, qd, tau)
    assert x.torque_clipped and np.abs(tau).max() <= 0.05 + 1e-12
    qd_next = qd + DT * np.linalg.solve(m, tau - c @ qd)
    assert np.abs(x.unmodelled_wrench(qd_next, DT)).max() < 1e-9
    y = Controller()
    y.load_skill_json(skill_text())
    t7 = np.zeros(7)
    y.step_robot(DT, segs[0].p0, segs[0].q0, np.zeros(6), *_joint_terms(rng, 7), t7)
    m6, c6, j6, jd6, qd6 = _joint_terms(rng, 6)
    t6 = np.zeros(6)
    y.step_robot(DT, segs[0].p0, segs[0].q0, np.zeros(6), m6, c6, j6, jd6, qd6, t6)
    extra = rng.normal(size=6)
    qd_next = qd6 + DT * np.linalg.solve(m6, t6 + extra - c6 @ qd6)
    np.testing.assert_allclose(
        y.unmodelled_wrench(qd_next, DT), task_space(m6, c6, j6, jd6, qd6).j_bar.T @ extra, atol=1e-8
    )


def test_quaternion_error_and_storage_rate() -> None:
    q = qexp(np.array([0.1, 0.2, 0.3]))
    qd = qexp(np.array([-0.2, 0.1, 0.0]))
    e = quaternion_error(q, qd)
    np.testing.assert_allclose(e, qmul(q, qconj(qd)) * np.sign(qmul(q, qconj(qd))[0]), atol=1e-15)
    np.testing.assert_array_equal(quaternion_error(-q, qd), e)  # antipodal input
    assert e[0] >= 0.0
    x_err = np.concatenate([[0.01, -0.005, 0.002], e[1:]])
    out = storage_rate(
        lambda_x=LAMBDA,
        c_x=C_ZERO,
        x_err=x_err,
        q_e=e,
        v_err=np.full(6, 0.01),
        kappa=0.5,
        x_t=1.0,
        f_h=np.zeros(6),
        v_pd=np.zeros(6),
        a_pd=np.zeros(6),
    )
    assert set(out) == {
        "storage",
        "dv_dt",
        "bound",
        "kinetic",
        "potential",
        "tank",
        "beta_r",
        "f_tau",
    }
    assert out["dv_dt"] <= out["bound"] + 1e-12  # Theorem 1 at this state
    assert out["f_tau"].shape == (6,)


# ================================================================== exceptions


def test_exception_hierarchy() -> None:
    classes = [getattr(errors, name) for name in errors.__all__]
    assert len(classes) == 11
    for cls in classes:
        assert issubclass(cls, errors.ProgautoError), cls
        assert cls is getattr(progauto, cls.__name__)
    argument_errors = {
        errors.InvalidArgumentError,
        errors.NonFiniteError,
        errors.ShapeError,
        errors.NonUnitQuaternionError,
        errors.NotPositiveDefiniteError,
        errors.ParameterError,
        errors.DemonstrationError,
        errors.SkillFileError,
    }
    for cls in argument_errors:
        assert issubclass(cls, ValueError), cls
    for cls in (errors.InvalidArgumentError,):
        for sub in argument_errors - {errors.SkillFileError, cls}:
            assert issubclass(sub, cls), sub
    assert not issubclass(errors.StateError, ValueError)
    assert not issubclass(errors.RecordingFullError, ValueError)
    assert not issubclass(errors.ProgautoError, ValueError)


def test_bad_input_raises_the_specific_error_naming_the_argument() -> None:
    c = Controller()
    p, q, z6 = np.array([0.5, 0.0, 0.3]), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(6)
    cases: list[tuple[type[Exception], str, Callable[[], object]]] = [
        (
            NonFiniteError,
            "`v`",
            lambda: c.step(DT, p, q, [0, 0, np.nan, 0, 0, 0], z6, LAMBDA, C_ZERO),
        ),
        (ShapeError, "`p`", lambda: c.step(DT, [0.5, 0.0], q, z6, z6, LAMBDA, C_ZERO)),
        (ShapeError, "`f_h`", lambda: c.step(DT, p, q, z6, np.zeros(6, complex), LAMBDA, C_ZERO)),
        (NonUnitQuaternionError, "`q`", lambda: c.step(DT, p, q * 1.01, z6, z6, LAMBDA, C_ZERO)),
        (NotPositiveDefiniteError, "`lambda", lambda: c.step(DT, p, q, z6, z6, -LAMBDA, C_ZERO)),
        (errors.InvalidArgumentError, "`dt`", lambda: c.step(0.0, p, q, z6, z6, LAMBDA, C_ZERO)),
        (errors.InvalidArgumentError, "`dt`", lambda: c.step("1ms", p, q, z6, z6, LAMBDA, C_ZERO)),  # type: ignore[arg-type]
        (
            ShapeError,
            "`f_tau_out`",
            lambda: c.step_into(DT, p, q, z6, z6, LAMBDA, C_ZERO, np.zeros(6, np.float32)),
        ),
        (
            errors.InvalidArgumentError,
            "`f_tau_out`",
            lambda: c.step_into(DT, p, q, z6, z6, LAMBDA, C_ZERO, _readonly(6)),
        ),
        (ShapeError, "`buf`", lambda: c.record_into(np.zeros(3))),
        (errors.InvalidArgumentError, "`n_segments`", lambda: c.start_teaching(-1)),
        (errors.InvalidArgumentError, "`text`", lambda: c.load_skill_json(None)),  # type: ignore[arg-type]
        (SkillFileError, "skill", lambda: c.load_skill_json("{}")),
        (
            errors.DemonstrationError,
            "samples",
            lambda: CartesianDmp.fit([0, 1], [[0, 0, 0]] * 2, [[1, 0, 0, 0]] * 2),
        ),
        (
            errors.DemonstrationError,
            "increase",
            lambda: CartesianDmp.fit(
                np.zeros(20), np.zeros((20, 3)), np.tile([1.0, 0, 0, 0], (20, 1))
            ),
        ),
    ]
    for cls, name, call in cases:
        before = c.state_fingerprint()
        with pytest.raises(cls, match=name):
            call()
        assert c.state_fingerprint() == before


def _readonly(n: int) -> F64:
    a = np.zeros(n)
    a.flags.writeable = False
    return a


# ================================================================== garbage in (hypothesis)


@dataclass(frozen=True)
class Bad:
    """A bad argument value; ``must_raise`` is False for huge-but-finite numbers."""

    value: Any
    must_raise: bool = True

    def __repr__(self) -> str:
        return f"Bad({self.value!r}, must_raise={self.must_raise})"


NONFINITE = (math.nan, math.inf, -math.inf)
HUGE = (1e308, -1e308, 1.7976931348623157e308)


def _non_finite_arrays(valid: F64) -> st.SearchStrategy[Bad]:
    def put(i: int, x: float) -> Bad:
        a = valid.astype(float).copy()
        a.flat[i % a.size] = x
        return Bad(a)

    return st.builds(put, st.integers(0, valid.size - 1), st.sampled_from(NONFINITE))


def _huge_arrays(valid: F64) -> st.SearchStrategy[Bad]:
    def put(i: int, x: float, all_: bool) -> Bad:
        a = valid.astype(float).copy()
        if all_:
            a[...] = x
        else:
            a.flat[i % a.size] = x
        return Bad(a, must_raise=False)

    return st.builds(put, st.integers(0, valid.size - 1), st.sampled_from(HUGE), st.booleans())


def _wrong_shapes(shape: tuple[int, ...]) -> st.SearchStrategy[Bad]:
    shapes: list[tuple[int, ...]] = [(), (0,), (1,), shape + (1,), (1,) + shape]
    for i in range(len(shape)):
        for d in (-1, 1):
            s = list(shape)
            s[i] += d
            shapes.append(tuple(s))
    if len(shape) == 2 and shape[0] != shape[1]:
        shapes.append(shape[::-1])
    if len(shape) == 1:
        shapes.append((shape[0], shape[0]))
    else:
        shapes.append((int(np.prod(shape)),))
    return st.sampled_from(shapes).map(lambda s: Bad(np.zeros(s) + 0.5))


def _wrong_types(shape: tuple[int, ...]) -> st.SearchStrategy[Bad]:
    ones = np.ones(shape)
    values = [
        None,
        "abc",
        b"\x00\x01",
        {"a": 1},
        1.0,
        1j,
        object(),
        ones.astype(str),
        ones.astype(complex),
        ones.astype(bool),
        ones.astype(object),
        np.full(shape, None, dtype=object),
        np.zeros(shape, dtype="datetime64[s]"),
        np.zeros(shape, dtype="timedelta64[s]"),
    ]
    strings = np.full(shape, "1.0").tolist()
    values.append(strings)
    # A ragged list of the right length.
    if len(shape) == 2:
        values.append([[1.0] * shape[1]] * (shape[0] - 1) + [[1.0] * (shape[1] + 1)])
    return st.sampled_from(values).map(Bad)


def bad_array(valid: F64) -> st.SearchStrategy[Bad]:
    """Garbage for an argument whose valid value is ``valid``."""
    shape = valid.shape
    return st.one_of(
        _non_finite_arrays(valid),
        _wrong_shapes(shape),
        _wrong_types(shape),
        _huge_arrays(valid),
    )


def bad_quaternion(valid: F64) -> st.SearchStrategy[Bad]:
    non_unit = st.sampled_from(
        [
            np.zeros(4),
            valid * 1.01,
            valid * 0.99,
            valid * 1e308,
            np.array([0.5, 0.5, 0.5, 0.49]),
            np.array([1.0, 1e-2, 0.0, 0.0]),
            np.array([1e308, 1e308, 0.0, 0.0]),
        ]
    ).map(Bad)
    return st.one_of(non_unit, _non_finite_arrays(valid), _wrong_shapes((4,)), _wrong_types((4,)))


def bad_spd(valid: F64) -> st.SearchStrategy[Bad]:
    """Garbage for a symmetric positive definite matrix (an asymmetric one included: every
    call that takes one rejects it)."""
    n = valid.shape[0]
    not_spd = [-valid, np.zeros((n, n)), valid - 10 * np.eye(n) * np.abs(valid).max()]
    nonsym = valid.copy()
    nonsym[0, 1] += 1.0
    return st.one_of(
        st.sampled_from(not_spd).map(Bad),
        st.just(Bad(nonsym)),
        bad_array(valid),
    )


def bad_dt() -> st.SearchStrategy[Bad]:
    values = [
        0.0,
        -0.0,
        -1e-3,
        0.1 + 1e-12,
        0.2,
        1.0,
        1e308,
        -1e308,
        *NONFINITE,
        5e-324 * -1,
        "0.001",
        b"1",
        None,
        1j,
        [0.001],
        np.array([0.001]),
        np.array([[0.001]]),
        True,
        False,
        object(),
        10**400,
        np.complex128(0.001),
        np.bool_(True),
        "nan",
    ]
    return st.sampled_from(values).map(Bad)


def bad_scalar(huge_must_raise: bool = False) -> st.SearchStrategy[Bad]:
    always = [*NONFINITE, "1", None, 1j, [1.0], np.array([1.0]), True, object(), 10**400, "nan"]
    return st.one_of(
        st.sampled_from(always).map(Bad),
        st.sampled_from(HUGE).map(lambda x: Bad(x, must_raise=huge_must_raise)),
    )


def bad_out(n: int) -> st.SearchStrategy[Bad]:
    strided = np.zeros(2 * n)[::2]
    values = [
        np.zeros(n, np.float32),
        np.zeros(n, int),
        np.zeros(n + 1),
        np.zeros(max(n - 1, 0)),
        np.zeros((n, 1)),
        np.zeros((1, n)),
        _readonly(n),
        strided,
        [0.0] * n,
        None,
        "x",
        np.zeros(n, complex),
        np.zeros(n, object),
    ]
    return st.sampled_from(values).map(Bad)


def bad_text(valid: str) -> st.SearchStrategy[Bad]:
    def mutate(i: int, how: int, junk: str) -> Bad:
        i %= max(len(valid), 1)
        if how == 0:
            text = valid[:i]
        elif how == 1:
            text = valid[:i] + junk + valid[i:]
        elif how == 2:
            text = valid[:i] + valid[i + 1 :]
        else:
            text = valid.replace("1", junk, 1)
        return Bad(text, must_raise=False)

    junk = st.sampled_from(["NaN", "1e400", "-", "null", '"x"', "[]", "{", "}", ",", "-1e308", "0"])
    return st.one_of(
        st.builds(mutate, st.integers(0, 10**6), st.integers(0, 3), junk),
        st.text(max_size=40).map(lambda s: Bad(s, must_raise=False)),
        st.sampled_from([None, 3, 1.5, b"{}", ["{}"], {"format_version": 1}]).map(Bad),
    )


# --- valid arguments of every call

P0 = np.array([0.5, -0.25, 0.3])
Q0 = qexp(np.array([math.pi / 2, 0.0, 0.0]))
V0 = np.array([0.01, 0.0, -0.02, 0.0, 0.1, 0.0])
F0 = np.array([1.0, -0.5, 0.2, 0.0, 0.02, 0.0])


def _robot(n: int) -> dict[str, F64]:
    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, n))
    return {
        "m": a @ a.T + n * np.eye(n),
        "c": rng.normal(size=(n, n)) * 0.1,
        "j": np.eye(6, n) + rng.normal(size=(6, n)) * 0.1,
        "j_dot": rng.normal(size=(6, n)) * 0.01,
        "q_dot": rng.normal(size=n) * 0.1,
    }


ROBOT6 = _robot(6)
DEMO_T, DEMO_P, DEMO_Q = min_jerk_demo(0.5, 100.0)  # 51 samples


def _with_row(a: F64, i: int, row: list[float]) -> F64:
    b = a.copy()
    b[i] = row
    return b


@dataclass(frozen=True)
class Call:
    """A public call, its valid arguments, and the garbage each argument may get."""

    target: str  # "controller", "dmp" or "free"
    fn: Callable[..., Any]
    valid: Callable[[], dict[str, Any]]
    garbage: dict[str, Callable[[], st.SearchStrategy[Bad]]]
    mode: str | None = None  # controller mode the call needs to reach its checks


def _step_valid() -> dict[str, Any]:
    return {"dt": DT, "p": P0, "q": Q0, "v": V0, "f_h": F0, "lambda_x": LAMBDA, "c_x": C_ZERO}


STEP_GARBAGE: dict[str, Callable[[], st.SearchStrategy[Bad]]] = {
    "dt": bad_dt,
    "p": lambda: bad_array(P0),
    "q": lambda: bad_quaternion(Q0),
    "v": lambda: bad_array(V0),
    "f_h": lambda: bad_array(F0),
    "lambda_x": lambda: bad_spd(LAMBDA),
    "c_x": lambda: bad_array(np.full((6, 6), 0.01)),
}


def _robot_valid() -> dict[str, Any]:
    return {"dt": DT, "p": P0, "q": Q0, "f_h": F0, **ROBOT6, "tau_out": np.zeros(6)}


def _storage_valid() -> dict[str, Any]:
    e = quaternion_error(Q0, qexp(np.array([1.5, 0.01, 0.0])))
    return {
        "lambda_x": LAMBDA,
        "c_x": C_ZERO,
        "x_err": np.concatenate([[0.01, 0.0, 0.0], e[1:]]),
        "q_e": e,
        "v_err": V0,
        "kappa": 0.3,
        "x_t": 1.0,
        "f_h": F0,
        "v_pd": V0,
        "a_pd": V0,
    }


CALLS: dict[str, Call] = {
    "Controller.step": Call(
        "controller", lambda obj, /, **a: obj.step(**a), _step_valid, STEP_GARBAGE
    ),
    "Controller.step_into": Call(
        "controller",
        lambda obj, /, **a: obj.step_into(**a),
        lambda: {**_step_valid(), "f_tau_out": np.zeros(6)},
        {**STEP_GARBAGE, "f_tau_out": lambda: bad_out(6)},
    ),
    "Controller.step_robot": Call(
        "controller",
        lambda obj, /, **a: obj.step_robot(**a),
        _robot_valid,
        {
            "dt": bad_dt,
            "p": lambda: bad_array(P0),
            "q": lambda: bad_quaternion(Q0),
            "f_h": lambda: bad_array(F0),
            "m": lambda: bad_spd(ROBOT6["m"]),
            "c": lambda: bad_array(ROBOT6["c"]),
            "j": lambda: st.one_of(
                _non_finite_arrays(ROBOT6["j"]), _wrong_shapes((6, 6)), _wrong_types((6, 6))
            ),
            "j_dot": lambda: bad_array(ROBOT6["j_dot"]),
            "q_dot": lambda: bad_array(ROBOT6["q_dot"]),
            "tau_out": lambda: bad_out(6),
        },
    ),
    "Controller.record_into": Call(
        "controller",
        lambda obj, /, **a: obj.record_into(**a),
        lambda: {"buf": np.zeros(signal_length())},
        {"buf": lambda: bad_out(signal_length())},
    ),
    "Controller.set_payload_tare": Call(
        "controller",
        lambda obj, /, **a: obj.set_payload_tare(**a),
        lambda: {"tare": F0},
        {"tare": lambda: bad_array(F0)},
    ),
    "Controller.load_skill_json": Call(
        "controller",
        lambda obj, /, **a: obj.load_skill_json(**a),
        lambda: {"text": skill_text()},
        {"text": lambda: bad_text(skill_text())},
        mode="Idle",
    ),
    "Controller.start_teaching": Call(
        "controller",
        lambda obj, /, **a: obj.start_teaching(**a),
        lambda: {"n_segments": 2, "gripper_closed": False},
        {
            "n_segments": lambda: st.sampled_from(
                [-1, 0, 10**30, 2.0, "2", None, True, 1j, [2], 1025]
            ).map(Bad),
            "gripper_closed": lambda: st.sampled_from(["yes", None, 2.5, [True]]).map(Bad),
        },
        mode="Idle",
    ),
    "Controller.segment_dmp": Call(
        "controller",
        lambda obj, /, **a: obj.segment_dmp(**a),
        lambda: {"index": 0},
        {"index": lambda: st.sampled_from([-1, 2, 10**30, 0.0, "0", None, True]).map(Bad)},
    ),
    "CartesianDmp.fit": Call(
        "free",
        lambda **a: CartesianDmp.fit(**a),
        lambda: {"t": DEMO_T, "positions": DEMO_P, "quaternions": DEMO_Q, "params": None},
        {
            "t": lambda: st.one_of(
                bad_array(DEMO_T),
                st.sampled_from([DEMO_T[::-1], np.zeros_like(DEMO_T), DEMO_T[:5]]).map(Bad),
            ),
            "positions": lambda: st.one_of(bad_array(DEMO_P), st.just(Bad(DEMO_P[:-1]))),
            "quaternions": lambda: st.one_of(
                bad_array(DEMO_Q).map(lambda b: Bad(b.value)),  # huge is not unit: must raise
                st.sampled_from(
                    [
                        DEMO_Q * 1.01,
                        _with_row(DEMO_Q, 7, [1.0, 1.0, 0.0, 0.0]),
                        _with_row(DEMO_Q, 50, [0.0, 0.0, 0.0, 0.0]),
                    ]
                ).map(Bad),
            ),
            "params": lambda: st.sampled_from([3, "x", {}, Params, object()]).map(Bad),
        },
    ),
    "CartesianDmp.rollout": Call(
        "dmp",
        lambda obj, /, **a: obj.rollout(**a),
        lambda: {"p0": DEMO_P[0], "q0": DEMO_Q[0], "dt": 0.01, "duration": 0.6},
        {
            "p0": lambda: bad_array(DEMO_P[0]),
            "q0": lambda: bad_quaternion(DEMO_Q[0]),
            "dt": bad_dt,
            "duration": lambda: st.sampled_from(
                [-1.0, *NONFINITE, 1e308, 1e9, "1", 1j, [1.0], True, object()]
            ).map(Bad),
        },
    ),
    "CartesianDmp.reset": Call(
        "dmp",
        lambda obj, /, **a: obj.reset(**a),
        lambda: {"p0": DEMO_P[0], "q0": DEMO_Q[0]},
        {"p0": lambda: bad_array(DEMO_P[0]), "q0": lambda: bad_quaternion(DEMO_Q[0])},
    ),
    "CartesianDmp.step": Call(
        "dmp",
        lambda obj, /, **a: obj.step(**a),
        lambda: {"dt": DT, "tau": None},
        {
            "dt": bad_dt,
            "tau": lambda: st.one_of(
                bad_scalar().filter(lambda b: b.value is not None),  # None: the default
                st.sampled_from([0.0, -1.0, 1e-300, 1e-3]).map(Bad),
            ),
        },
    ),
    "CartesianDmp.forcing": Call(
        "dmp",
        lambda obj, /, **a: obj.forcing(**a),
        lambda: {"x": 0.5},
        {"x": lambda: st.one_of(bad_scalar(), st.just(Bad(-0.1)))},
    ),
    "CartesianDmp.from_json": Call(
        "free",
        lambda **a: CartesianDmp.from_json(**a),
        lambda: {"text": CartesianDmp.fit(DEMO_T, DEMO_P, DEMO_Q).to_json()},
        {"text": lambda: bad_text(CartesianDmp.fit(DEMO_T, DEMO_P, DEMO_Q).to_json())},
    ),
    "Params.from_json": Call(
        "free",
        lambda **a: Params.from_json(**a),
        lambda: {"text": Params(k_t=1000.0).to_json()},
        {"text": lambda: bad_text(Params(k_t=1000.0).to_json())},
    ),
    "task_space": Call(
        "free",
        lambda **a: task_space(**a),
        lambda: dict(ROBOT6),
        {
            "m": lambda: bad_spd(ROBOT6["m"]),
            "c": lambda: bad_array(ROBOT6["c"]),
            "j": lambda: bad_array(ROBOT6["j"]),
            "j_dot": lambda: bad_array(ROBOT6["j_dot"]),
            "q_dot": lambda: bad_array(ROBOT6["q_dot"]),
            "params": lambda: st.sampled_from([3, "x", {}]).map(Bad),
        },
    ),
    "storage_rate": Call(
        "free",
        lambda **a: storage_rate(**a),
        _storage_valid,
        {
            "lambda_x": lambda: bad_spd(LAMBDA),
            "c_x": lambda: bad_array(C_ZERO + 0.01),
            "x_err": lambda: bad_array(_storage_valid()["x_err"]),
            "q_e": lambda: bad_quaternion(_storage_valid()["q_e"]),
            "v_err": lambda: bad_array(V0),
            "kappa": lambda: st.one_of(
                bad_scalar(huge_must_raise=True), st.sampled_from([-0.1, 1.5]).map(Bad)
            ),
            "x_t": lambda: st.one_of(
                bad_scalar(huge_must_raise=True), st.sampled_from([-0.1, 10.5]).map(Bad)
            ),
            "f_h": lambda: bad_array(F0),
            "v_pd": lambda: bad_array(V0),
            "a_pd": lambda: bad_array(V0),
            "params": lambda: st.sampled_from([3, "x", {}]).map(Bad),
        },
    ),
    "quaternion_error": Call(
        "free",
        lambda **a: quaternion_error(**a),
        lambda: {"q": Q0, "q_d": DEMO_Q[3]},
        {"q": lambda: bad_quaternion(Q0), "q_d": lambda: bad_quaternion(DEMO_Q[3])},
    ),
}

#: Calls whose accepted huge-but-finite input may give non-finite results (none: the core
#: bounds every measurement's magnitude, see MEASUREMENT_LIMITS in controller.rs).
KNOWN_OVERFLOW: set[str] = set()


def _controller(mode: str) -> Controller:
    c = Controller(Params(recording_capacity=4000))
    if mode != "Idle-fresh":
        c.step(DT, P0, Q0, V0, F0, LAMBDA, C_ZERO)
    if mode == "Free":
        c.start_teaching(2)
        for _ in range(3):
            c.step(DT, P0, Q0, V0, F0, LAMBDA, C_ZERO)
    elif mode in ("Guided", "Stopped"):
        c.load_skill_json(skill_text())
        c.start_teaching(2)
        for _ in range(3):
            c.step(DT, P0, Q0, V0, F0, LAMBDA, C_ZERO)
        if mode == "Stopped":
            c.stop()
    return c


def _finite(x: Any) -> bool:
    """All numbers reachable from ``x`` (arrays, records, dicts, tuples) are finite."""
    if x is None or isinstance(x, (bool, str)):
        return True
    if isinstance(x, (int, float)):
        return math.isfinite(x)
    if isinstance(x, np.ndarray):
        return bool(np.isfinite(x).all())
    if isinstance(x, (tuple, list)):
        return all(_finite(v) for v in x)
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    if isinstance(x, StepRecord):
        return _finite(x.to_dict())
    if isinstance(x, TaskSpace):
        return _finite([x.lambda_x, x.c_x, x.j_bar, x.coupling, x.v, x.min_eigenvalue])
    if isinstance(x, CartesianDmp):
        return _finite([x.weights, x.goal_position, x.goal_orientation, x.tau_s])
    if isinstance(x, Params):
        return _finite(x.to_dict())
    raise AssertionError(f"unexpected result type {type(x)}")


@st.composite
def garbage_calls(draw: st.DrawFn) -> tuple[str, str, Bad, str]:
    name = draw(st.sampled_from(sorted(CALLS)))
    call = CALLS[name]
    arg = draw(st.sampled_from(sorted(call.garbage)))
    bad = draw(call.garbage[arg]())
    mode = call.mode or draw(st.sampled_from(["Idle", "Free", "Guided", "Stopped"]))
    return name, arg, bad, mode


def _run(name: str, arg: str, bad: Bad, mode: str) -> None:
    call = CALLS[name]
    args = call.valid()
    args[arg] = bad.value
    ctrl = dmp = twin = None
    if call.target == "controller":
        ctrl = _controller(mode)
        before = ctrl.state_fingerprint()
        target: tuple[Any, ...] = (ctrl,)
    elif call.target == "dmp":
        text = CartesianDmp.fit(DEMO_T, DEMO_P, DEMO_Q).to_json()
        dmp, twin = CartesianDmp.from_json(text), CartesianDmp.from_json(text)
        for d in (dmp, twin):
            d.reset(DEMO_P[0], DEMO_Q[0])
            d.step(DT)
        target = (dmp,)
    else:
        target = ()
    try:
        result = call.fn(*target, **args)
    except ProgautoError as e:
        assert str(e), "an error without a message"
        if ctrl is not None:
            assert ctrl.state_fingerprint() == before, "a rejected call changed the state"
        if dmp is not None and twin is not None:
            assert dmp.phase == twin.phase
            for a, b in zip(dmp.step(DT), twin.step(DT)):
                np.testing.assert_array_equal(a, b)
        return
    except BaseException as e:  # noqa: BLE001 - PanicException derives from BaseException
        pytest.fail(f"{name}({arg}={bad!r}) raised {type(e).__module__}.{type(e).__name__}: {e}")
    assert not bad.must_raise, f"{name} accepted {arg}={bad!r}"
    if name not in KNOWN_OVERFLOW:
        assert _finite(result), f"{name}({arg}={bad!r}) gave non-finite output {result!r}"
    if name == "Controller.set_payload_tare" and ctrl is not None:
        assert _finite(ctrl.payload_tare)
    if name == "CartesianDmp.reset" and dmp is not None:
        assert dmp.phase == 1.0


@settings(deadline=None, max_examples=600, suppress_health_check=[HealthCheck.too_slow])
@given(garbage_calls())
def test_garbage_raises_progauto_errors_and_changes_nothing(
    case: tuple[str, str, Bad, str],
) -> None:
    _run(*case)


def test_every_call_and_argument_is_fuzzed() -> None:
    names = set(CALLS)
    for required in (
        "Controller.step",
        "Controller.step_into",
        "Controller.step_robot",
        "Controller.record_into",
        "Controller.set_payload_tare",
        "Controller.load_skill_json",
        "CartesianDmp.fit",
        "CartesianDmp.rollout",
        "CartesianDmp.reset",
        "CartesianDmp.step",
        "CartesianDmp.forcing",
        "CartesianDmp.from_json",
        "Params.from_json",
        "task_space",
        "storage_rate",
        "quaternion_error",
    ):
        assert required in names
    # Every argument of every fuzzed call has garbage (except a default-only params).
    assert set(CALLS["Controller.step"].garbage) == set(_step_valid())
    assert set(CALLS["Controller.step_robot"].garbage) == set(_robot_valid())
    assert set(CALLS["storage_rate"].garbage) == set(_storage_valid()) | {"params"}


PARAM_VALUES: st.SearchStrategy[Any] = st.one_of(
    st.sampled_from(
        [
            *NONFINITE,
            -1.0,
            0.0,
            -1e308,
            1e308,
            5e-324,
            "x",
            None,
            [1, 2],
            [math.nan] * 6,
            [1.0] * 6,
            1j,
            True,
            False,
            10**400,
            -(10**30),
            {},
            (),
            "printed",
            2,
            3.5,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
)


@settings(deadline=None, max_examples=300)
@given(
    st.dictionaries(
        st.one_of(st.sampled_from(Params.field_names()), st.text(max_size=8)),
        PARAM_VALUES,
        max_size=4,
    )
)
def test_params_garbage_raises_parameter_error(kwargs: dict[str, Any]) -> None:
    unknown = set(kwargs) - set(Params.field_names())
    try:
        p = Params(**kwargs)
    except ParameterError as e:
        assert isinstance(e, ValueError)
        named = [k for k in kwargs if f"`{k}`" in str(e)]
        assert named or "must be" in str(e) or "invalid" in str(e), str(e)
        return
    except BaseException as e:  # noqa: BLE001
        pytest.fail(f"Params(**{kwargs!r}) raised {type(e).__name__}: {e}")
    assert not unknown
    assert _finite(p)
    assert Params.from_json(p.to_json()) == p


# ================================================================== formerly known core bugs (fixed)


@pytest.mark.parametrize("mode", ["Idle", "Guided"])
def test_step_with_huge_finite_input_gives_finite_output_or_raises(mode: str) -> None:
    c = _controller(mode)
    try:
        r = c.step(DT, P0, Q0, np.full(6, 1e308), F0, LAMBDA, C_ZERO)
    except ProgautoError:
        return
    assert np.isfinite(r.f_tau).all(), r.f_tau


def test_dmp_from_json_rejects_what_it_cannot_integrate() -> None:
    d = json.loads(CartesianDmp.fit(DEMO_T, DEMO_P, DEMO_Q).to_json())
    d["tau_s"] = 1e-300
    try:
        dmp = CartesianDmp.from_json(json.dumps(d))
    except ProgautoError:
        return
    rp, rq = dmp.rollout(DEMO_P[0], DEMO_Q[0], 0.01, 1.0)
    assert np.isfinite(rp).all() and np.isfinite(rq).all()


def test_task_space_rejects_a_non_symmetric_mass_matrix() -> None:
    m = ROBOT6["m"]
    upper = np.triu(m)  # what pin.crba leaves in data.M
    with pytest.raises(NotPositiveDefiniteError, match="M"):
        task_space(upper, ROBOT6["c"], ROBOT6["j"], ROBOT6["j_dot"], ROBOT6["q_dot"])


# ================================================================== type stubs


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_stubs_match_the_extension(tmp_path: Path) -> None:
    allowlist = REPO / "tests" / "stubtest_allowlist.txt"
    proc = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "progauto._core", "--allowlist", str(allowlist)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (REPO / "python" / "progauto" / "py.typed").exists()
