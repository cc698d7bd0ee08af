"""A short guided teaching session on a point-mass (rigid-body) plant, shared by the Python
step benchmark, the NumPy baseline's test and its benchmark.

* Plant: a rigid body with a fixed, coupled, arm-like task-space inertia ``Lambda_x`` and a
  small fixed ``C_x``: ``Lambda_x v-dot + C_x v = F_tau + F_h`` (gravity compensated),
  integrated with semi-implicit Euler at 1 kHz, the orientation by the exponential map.
* Person: a hand impedance (250 N/m, 3 N m/rad) pulling toward an intended minimum-jerk
  motion (a 0.3 m reach with a 3 cm sideways detour and a 30 deg rotation about a tilted
  axis, 2 s, then 0.3 s at rest).
* Teaching: one free demonstration (``start_teaching(1)``, ``cue()``, ``fit_pending()``)
  gives the skill. A guided session then replays it: ``reset()``, ``load_skill_json``, one
  Idle step at the start pose, ``start_teaching(1)`` (the first cycle is guided), and the
  person repeats the task with their own timing (slower or faster than taught), a path
  offset, and optionally a push that penetrates the fixture.

``record_guided`` runs that session in closed loop with the core and returns every input
of every step (and the core's outputs), so the step can be replayed exactly (open loop) by
a benchmark or by the NumPy baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import progauto

DT = 1e-3
GUIDED_STEPS = 3000

# ---------------------------------------------------------------- quaternions ([w, x, y, z])


def q_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + bw * ax + ay * bz - az * by,
            aw * by + bw * ay + az * bx - ax * bz,
            aw * bz + bw * az + ax * by - ay * bx,
        ]
    )


def q_exp(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        q = np.array([1.0, v[0], v[1], v[2]])
        return q / np.linalg.norm(q)
    return np.concatenate(([math.cos(n)], v * (math.sin(n) / n)))


def q_log(q: np.ndarray) -> np.ndarray:
    if q[0] < 0:
        q = -q
    n = float(np.linalg.norm(q[1:]))
    if n < 1e-300:
        return np.zeros(3)
    return q[1:] * (math.atan2(n, q[0]) / n)


def q_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


# ---------------------------------------------------------------- plant and person


def arm_like_lambda() -> np.ndarray:
    """A fixed, coupled SPD task-space inertia (kg, kg m, kg m^2 blocks)."""
    rng = np.random.default_rng(7)
    d = np.sqrt(np.array([3.0, 3.5, 2.5, 0.06, 0.05, 0.04]))
    s = rng.normal(size=(6, 6)) * 0.15
    s = 0.5 * (s + s.T)
    lam = d[:, None] * (np.eye(6) + s) * d[None, :]
    lam = 0.5 * (lam + lam.T)
    assert np.all(np.linalg.eigvalsh(lam) > 0)
    return lam


def small_c_x() -> np.ndarray:
    rng = np.random.default_rng(11)
    return rng.normal(size=(6, 6)) * 0.02


def min_jerk(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def min_jerk_rate(u: float) -> float:
    if u <= 0.0 or u >= 1.0:
        return 0.0
    return 30.0 * u * u * (1.0 - u) * (1.0 - u)


@dataclass
class Task:
    """The intended motion: reach with a sideways detour and a rotation."""

    p0: np.ndarray = field(default_factory=lambda: np.array([0.45, -0.15, 0.30]))
    p1: np.ndarray = field(default_factory=lambda: np.array([0.45, 0.15, 0.30]))
    detour: np.ndarray = field(default_factory=lambda: np.array([0.03, 0.0, 0.0]))
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0))
    angle: float = math.radians(30.0)
    q0: np.ndarray = field(default_factory=lambda: q_exp(np.array([math.pi / 4, 0.0, 0.0])))

    def pose(
        self, t: float, duration: float, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Intended pose and twist at time t of a motion lasting ``duration`` s."""
        u = t / duration
        s = min_jerk(u)
        sd = min_jerk_rate(u) / duration
        bump = math.sin(math.pi * s) ** 2
        bump_d = 2.0 * math.sin(math.pi * s) * math.cos(math.pi * s) * math.pi * sd
        p = self.p0 + (self.p1 - self.p0) * s + self.detour * bump + offset
        pd = (self.p1 - self.p0) * sd + self.detour * bump_d
        q = q_mul(q_exp(self.axis * (self.angle * s / 2.0)), self.q0)
        w = self.axis * (self.angle * sd)
        return p, q, np.concatenate((pd, w))


@dataclass
class Person:
    """A hand impedance attached to the end-effector, following the task with its own
    timing; optionally a push along +x (penetrating the fixture) at ``push_at`` s."""

    task: Task
    duration: float = 2.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    k_p: float = 250.0
    d_p: float = 20.0
    k_r: float = 3.0
    d_r: float = 0.3
    push_at: float | None = None
    push_force: float = 10.0
    push_rise: float = 0.2
    push_length: float = 0.4

    def wrench(self, t: float, p: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        pi, qi, vi = self.task.pose(t, self.duration, self.offset)
        f = self.k_p * (pi - p) + self.d_p * (vi[:3] - v[:3])
        e = 2.0 * q_log(q_mul(qi, q_conj(q)))
        m = self.k_r * e + self.d_r * (vi[3:] - v[3:])
        if self.push_at is not None and self.push_at <= t < self.push_at + self.push_length:
            ramp = min((t - self.push_at) / self.push_rise, 1.0)
            f = f + np.array([self.push_force * ramp, 0.0, 0.0])
        return np.concatenate((f, m))


class Plant:
    """Rigid body in task space: ``Lambda v-dot + C v = F``."""

    def __init__(self, p: np.ndarray, q: np.ndarray, lam: np.ndarray, c_x: np.ndarray) -> None:
        self.p = np.array(p, dtype=float)
        self.q = np.array(q, dtype=float)
        self.v = np.zeros(6)
        self.lam = lam
        self.c_x = c_x
        self.lam_inv = np.linalg.inv(lam)

    def step(self, f: np.ndarray, dt: float) -> None:
        a = self.lam_inv @ (f - self.c_x @ self.v)
        self.v = self.v + dt * a
        self.p = self.p + dt * self.v[:3]
        self.q = q_mul(q_exp(self.v[3:] * (0.5 * dt)), self.q)
        self.q = self.q / np.linalg.norm(self.q)


# ---------------------------------------------------------------- teaching and replay


@dataclass
class Session:
    """Every input of a guided session, step by step, and the core's outputs."""

    params: progauto.Params
    skill_json: str
    dmp: progauto.CartesianDmp
    lam: np.ndarray
    c_x: np.ndarray
    m0: tuple[np.ndarray, np.ndarray]  # start pose (p, q) given in the Idle step
    p: list[np.ndarray]
    q: list[np.ndarray]
    v: list[np.ndarray]
    f_h: list[np.ndarray]
    records: np.ndarray  # (steps, signal_length()) from record_into, in SIGNALS order
    modes: list[str]

    def signal(self, name: str) -> np.ndarray:
        return self.records[:, progauto.signal_slices()[name]]

    def restart(self, ctrl: progauto.Controller) -> None:
        """Puts ``ctrl`` into the session's starting state (guided, segment 0, at rest)."""
        zero6 = np.zeros(6)
        ctrl.reset()
        ctrl.load_skill_json(self.skill_json)
        ctrl.step(DT, self.m0[0], self.m0[1], zero6, zero6, self.lam, self.c_x)
        ctrl.start_teaching(1)


def teach(params: progauto.Params, lam: np.ndarray, c_x: np.ndarray, task: Task) -> str:
    """One free demonstration of the task; returns the skill JSON."""
    ctrl = progauto.Controller(params)
    plant = Plant(task.p0, task.q0, lam, c_x)
    person = Person(task, duration=2.0)
    ctrl.step(DT, plant.p, plant.q, plant.v, np.zeros(6), lam, c_x)
    ctrl.start_teaching(1)
    assert ctrl.mode == "Free"
    f_tau = np.zeros(6)
    for k in range(2300):
        t = k * DT
        f_h = person.wrench(t, plant.p, plant.q, plant.v)
        ctrl.step_into(DT, plant.p, plant.q, plant.v, f_h, lam, c_x, f_tau)
        plant.step(f_tau + f_h, DT)
    ctrl.cue()
    fitted = ctrl.fit_pending()
    assert fitted == 0
    return ctrl.skill_json()


def record_guided(
    params: progauto.Params | None = None,
    *,
    duration: float = 2.3,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.004),
    push_at: float | None = 1.2,
    push_force: float = 25.0,
    steps: int = GUIDED_STEPS,
    skill_json: str | None = None,
) -> Session:
    """Teaches the task (unless ``skill_json`` is given) and runs a guided session in
    closed loop: the person takes ``duration`` s for the reach (taught: 2 s) along a path
    offset by ``offset`` m, and pushes with ``push_force`` N at ``push_at`` s. Returns every input and output."""
    params = params or progauto.Params(max_phase_accel=4.0, sync_form="paper", sync_speed_gain=0.0, sync_offset_rate=0.0)
    lam = arm_like_lambda()
    c_x = small_c_x()
    task = Task()
    if skill_json is None:
        skill_json = teach(params, lam, c_x, task)
    ctrl = progauto.Controller(params)
    plant = Plant(task.p0, task.q0, lam, c_x)
    m0 = (plant.p.copy(), plant.q.copy())
    person = Person(
        task, duration=duration, offset=np.array(offset), push_at=push_at, push_force=push_force
    )
    sess = Session(
        params=params,
        skill_json=skill_json,
        dmp=None,  # type: ignore[arg-type]
        lam=lam,
        c_x=c_x,
        m0=m0,
        p=[],
        q=[],
        v=[],
        f_h=[],
        records=np.empty((steps, progauto.signal_length())),
        modes=[],
    )
    sess.restart(ctrl)
    assert ctrl.mode == "Guided", ctrl.mode
    sess.dmp = ctrl.segment_dmp(0)
    f_tau = np.zeros(6)
    for k in range(steps):
        t = k * DT
        f_h = person.wrench(t, plant.p, plant.q, plant.v)
        sess.p.append(plant.p.copy())
        sess.q.append(plant.q.copy())
        sess.v.append(plant.v.copy())
        sess.f_h.append(f_h)
        ctrl.step_into(DT, plant.p, plant.q, plant.v, f_h, lam, c_x, f_tau)
        ctrl.record_into(sess.records[k])
        sess.modes.append(ctrl.mode)
        plant.step(f_tau + f_h, DT)
    return sess
