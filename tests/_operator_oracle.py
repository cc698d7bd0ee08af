"""The simulated person's per-step behaviour as the Python it was (commit faee495,
python/progauto/operator.py, verbatim but for the renames noted below), an oracle for
the native state machine that replaced it (crates/progauto-sim/src/operator.rs):
tests/test_operator.py drives both with the same robot and compares every wrench,
cue and event bit for bit. Not part of the package.

Renames: ``push_start_time`` and ``events`` are properties of the new class, so the
oracle keeps ``_old_push_start_time`` and ``_old_events``. ``_smooth01`` (the push's
10-15-6 profile) is here too: the package has it only natively now (hand.rs).
"""
# ruff: noqa
# fmt: off
from __future__ import annotations

import math
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from progauto._core import _HandImpedance
from progauto.operator import (
    quat_mul, rotvec_to_quat, GUIDING, OFF, PUSHING, RELEASING, Modification, MinJerkPath, Operator, OperatorParams, Task,
    _path_length, min_jerk_fractions, min_jerk_via_times,
)

_INF = math.inf
FloatArray = Any


def _smooth01(x: float) -> float:
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


class OldOperator(Operator):
    """The faee495 Operator's per-step Python, planning through the new class."""

    def __init__(self, task: Task, params: Optional[OperatorParams] = None, seed: int = 0,
                 modification: Optional[Modification] = None) -> None:
        super().__init__(task, params, seed, modification)
        P = self.params
        self._K = P.hand_stiffness_N_per_m
        self._D = P.hand_damping_Ns_per_m
        self._Kr = P.hand_rot_stiffness_Nm_per_rad
        self._Dr = P.hand_rot_damping_Nms_per_rad
        self._Ty = P.yield_time_s
        self._gy = P.yield_gain
        self._insist = False
        # The cycle in which the person first executes the modified segment (they insist
        # then, and only then: afterwards the robot has re-learned the modified path).
        self._insist_cycle: Optional[int] = None
        self._vref2 = P.yield_speed_ref_m_per_s**2
        self._wref2 = P.yield_rate_ref_rad_per_s**2
        self._rest_yield = P.rest_yield
        # Interior rests of the current path: full yield up to _rest_t1, fading to 0 at
        # _rest_t2 (rest_yield); _rest_t1 = -inf: none.
        self._rest_t1 = -_INF
        self._rest_t2 = -_INF
        pf = P.pace_force_N
        self._pace_on = pf is not None and pf != _INF
        self._inv_pace_F = 1.0 / pf if pf is not None and pf != _INF else 0.0
        self._Tp = P.pace_time_s
        self._pace_lo, self._pace_hi = P.pace_min, P.pace_max
        self._hand_wrench = _HandImpedance(
            self._K, self._D, self._Kr, self._Dr, self._Ty, self._vref2, self._wref2,
            self._rest_yield, self._inv_pace_F, self._pace_lo, self._pace_hi,
        ).wrench  # fmt: skip
        self._ends_p = [s.positions[-1].tolist() for s in task.segments]
        self._ends_q = [s.quaternions[-1].tolist() for s in task.segments]
        self._cos_arr = math.cos(0.5 * P.arrival_tol_rad)

        self._n_seg = len(task.segments)
        self._started = False
        self._mode = GUIDING
        self._cycle = 0
        self._segment = 0
        self.path: Optional[MinJerkPath] = None
        self._sample: Any = None
        self._t_next = _INF  # time of the segment end (after the dwell)
        self._t_motion_end = _INF  # end of the intended motion (start of the dwell)
        self._end_p: List[float] = [0.0, 0.0, 0.0]
        self._t_prev = -_INF
        self._alpha_dt = -1.0
        self._alpha = 0.0
        self._alpha_p = 0.0
        self._r = 1.0  # pace: ds/dt
        self._lag = 0.0  # path time s minus wall-clock time t (s)
        self._s_prev = -_INF  # path time of the previous step
        self._yp = (0.0, 0.0, 0.0)
        self._yr = (0.0, 0.0, 0.0)
        self._last: Optional[Tuple[Any, ...]] = None
        self._auto_since: Optional[float] = None
        self._release_t0 = 0.0
        self._moved = False
        self._t_moved = 0.0
        self._mod_pending = modification is not None
        self._push_t0 = 0.0
        self._push_dir = (0.0, 0.0, 0.0)
        self._blend_t0 = -_INF
        self._blend_end = -_INF
        self._blend_F = (0.0,) * 6
        self._old_push_start_time: Optional[float] = None
        self._old_events: List[Tuple[float, str, int, int]] = []

    @property
    def cycle(self) -> int:
        return self._cycle

    @property
    def segment(self) -> int:
        return self._segment

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def holding(self) -> bool:
        return self._mode != OFF

    @property
    def pace(self) -> float:
        """The person's current pace ``r`` (-): the rate of their progress along the intended
        trajectory relative to their own timing (1 without pace adaptation); the next step
        advances the path time at this rate."""
        return self._r

    @property
    def path_time(self) -> float:
        """The path time ``s`` (s, in the current path's time coordinates, as ``path.t0`` and
        ``path.t1``) at which the intended trajectory was evaluated on the last step that
        applied the impedance; equal to that step's ``t`` without pace adaptation. -inf
        before it."""
        return self._s_prev

    def intended_pose(self, t: float) -> Optional[Tuple[FloatArray, FloatArray]]:
        """The intended pose (p, Q) of the current intended trajectory at wall-clock time
        ``t``, i.e. at path time ``t`` plus the current offset of the path time (0 without
        pace adaptation; held at the path's ends outside its time span), without the yield
        offset; None before the first step."""
        if self.path is None:
            return None
        return self.path.pose(float(t) + self._lag)

    @property
    def hand_target(self) -> Optional[Tuple[FloatArray, FloatArray]]:
        """The hand target (p_h, Q_h) of the last step that applied the impedance, or None."""
        if self._last is None:
            return None
        S, ox, oy, oz, Yx, Yy, Yz = self._last
        p_h = np.array([S[0] + ox, S[1] + oy, S[2] + oz])
        Q_h = quat_mul(rotvec_to_quat([Yx, Yy, Yz]), np.array(S[3:7]))
        return p_h, Q_h

    @property
    def push_start_time(self) -> Optional[float]:
        return self._old_push_start_time

    @property
    def events(self) -> List[Tuple[float, str, int, int]]:
        return self._old_events

    def _start_segment(self, t_start: float, p: Sequence[float], q: Sequence[float]) -> None:
        """Intended trajectory of (cycle, segment) from the robot's pose at t_start."""
        plan = self.plan(self._cycle, self._segment)
        pos = plan.positions.copy()
        quat = plan.quaternions.copy()
        pos[0] = p
        quat[0] = q
        self._set_path(MinJerkPath(t_start + plan.fractions * plan.duration_s, pos, quat, stop_at_via=plan.stop_at_via))
        self._t_next = self.path.t1 + plan.dwell_s  # type: ignore[union-attr]
        # A person imposing a modification insists on the new path (no yielding) the first
        # time they execute it; in later cycles the robot has re-learned it.
        if plan.modified and self._insist_cycle is None:
            self._insist_cycle = self._cycle
        self._insist = bool(plan.modified) and self._insist_cycle == self._cycle
        if plan.modified:
            self._mod_pending = False

    def _start_modified_rest(self, t: float, p: Sequence[float], q: Sequence[float], v: Sequence[float]) -> None:
        """After the push: from the robot's pose and velocity through the new via point
        and the rest of the modified segment (without yielding: the person insists)."""
        self._insist = True
        self._insist_cycle = self._cycle
        plan = self.plan(self._cycle, self._segment)
        ins = plan.insert_at
        assert ins is not None
        pos = np.vstack([np.asarray(p, dtype=float)[None, :], plan.positions[ins:]])
        quat = np.vstack([np.asarray(q, dtype=float)[None, :], plan.quaternions[ins:]])
        share = _path_length(pos, quat) / max(_path_length(plan.positions, plan.quaternions), 1e-9)
        duration = max(plan.duration_s * min(share, 1.0), 0.3)
        if self.params.least_jerk_via_times and not plan.stop_at_via:
            fr = min_jerk_via_times(pos, quat, duration_s=duration, v0=v[:3], omega0=v[3:])
        else:
            fr = min_jerk_fractions(pos, quat, stop_at_via=plan.stop_at_via)
        self._set_path(
            MinJerkPath(t + fr * duration, pos, quat, stop_at_via=plan.stop_at_via, v0=v[:3], omega0=v[3:])
        )
        self._t_next = self.path.t1 + plan.dwell_s  # type: ignore[union-attr]
        self._mod_pending = False

    def _set_path(self, path: MinJerkPath) -> None:
        """A new intended trajectory starting now: path time = wall-clock time, pace 1."""
        self.path = path
        self._r = 1.0
        self._lag = 0.0
        self._s_prev = -_INF
        self._sample = path.sample
        self._t_motion_end = path.t1
        self._end_p = path.positions[-1].tolist()
        if path.stop_at_via and len(path.times) > 2 and self._rest_yield > 0.0:
            self._rest_t1 = float(path.times[-2])
            self._rest_t2 = float(path.times[-1])
        else:
            self._rest_t1 = self._rest_t2 = -_INF

    def _next_segment(self) -> None:
        self._segment += 1
        if self._segment >= self._n_seg:
            self._segment = 0
            self._cycle += 1


    def step(
        self,
        t: float,
        p: ArrayLike,
        Q: ArrayLike,
        v: ArrayLike,
        autonomous: bool = False,
        out: Optional[FloatArray] = None,
    ) -> Tuple[FloatArray, bool]:
        """Advance the person to time ``t`` and return ``(wrench, cue)``.

        t: time (s), non-decreasing between calls. p: end-effector position (3,), m.
        Q: end-effector unit quaternion [w, x, y, z] (4,). v: twist [p_dot; omega] (6,),
        m/s and rad/s, world frame. autonomous: the robot shows it moves by itself.
        out: optional float64 array (6,) to write the wrench into (returned).
        Returns the wrench [F; tau] (N, N m; world frame, at the end-effector point) the
        person applies on the robot, and whether a cue is given on this step.
        """
        try:
            pa: Any = p.tolist() if type(p) is np.ndarray else p
            qa: Any = Q.tolist() if type(Q) is np.ndarray else Q
            va: Any = v.tolist() if type(v) is np.ndarray else v
            px, py, pz = pa
            qw, qx, qy, qz = qa
            vx, vy, vz, wx, wy, wz = va
            t = float(t)
            chk = float(px + py + pz + qw + qx + qy + qz + vx + vy + vz + wx + wy + wz + t)
            n2 = float(qw * qw + qx * qx + qy * qy + qz * qz)
        except (TypeError, ValueError) as e:
            raise ValueError(
                f"step: expected t (scalar), p (3,), Q (4,), v (6,) numbers ({e})"
            ) from None
        if not math.isfinite(chk):
            raise ValueError(f"step: non-finite input (t={t!r}, p={p!r}, Q={Q!r}, v={v!r})")
        if abs(n2 - 1.0) > 1e-3:
            raise ValueError(f"step: Q must be a unit quaternion, got norm {math.sqrt(n2)!r}")
        if t < self._t_prev:
            raise ValueError(f"step: t = {t!r} is earlier than the previous step's t = {self._t_prev!r}")
        dt = 0.0 if self._t_prev == -_INF else t - self._t_prev
        self._t_prev = t
        if not self._started:
            self._started = True
            self._start_segment(t + self.params.start_delay_s, (px, py, pz), (qw, qx, qy, qz))
            self._old_events.append((t, "start", 0, 0))

        cue = False
        mode = self._mode
        W: Optional[Tuple[float, ...]] = None
        if mode == OFF:
            self._observe(t, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz, autonomous)
            mode = self._mode
        if mode == PUSHING:
            el = t - self._push_t0
            if not autonomous:
                # The robot gave way: blend the push out while the impedance takes over.
                f = self.params.push_force_N * _smooth01(el / self.params.push_rise_s)
                ux, uy, uz = self._push_dir
                self._blend_F = (f * ux, f * uy, f * uz, 0.0, 0.0, 0.0)
                self._blend_t0 = t
                self._blend_end = t + self.params.push_rise_s
                self._start_modified_rest(t, (px, py, pz), (qw, qx, qy, qz), (vx, vy, vz, wx, wy, wz))
                self._mode = mode = GUIDING
                self._auto_since = None
                self._old_events.append((t, "push_end", self._cycle, self._segment))
            elif el >= self.params.push_timeout_s:
                self._mode = mode = OFF
                self._enter_off(t, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz)
                self._old_events.append((t, "give_up", self._cycle, self._segment))
            else:
                f = self.params.push_force_N * _smooth01(el / self.params.push_rise_s)
                ux, uy, uz = self._push_dir
                W = (f * ux, f * uy, f * uz, 0.0, 0.0, 0.0)
        if mode == GUIDING or mode == RELEASING:
            # Path time: advanced at the pace r over the last step while the intended
            # motion was not yet complete (the dwell runs in wall-clock time).
            r = self._r
            if r != 1.0 and self._s_prev < self._t_motion_end:
                self._lag += (r - 1.0) * dt
            s_now = t + self._lag
            if autonomous:
                if self._auto_since is None:
                    self._auto_since = t
                if mode == GUIDING and (
                    t - self._auto_since >= self.params.let_go_after_s
                    or (s_now >= self._t_motion_end and self._pulled_away(px, py, pz, vx, vy, vz))
                ):
                    self._mode = mode = RELEASING
                    self._release_t0 = t
                    self._old_events.append((t, "release", self._cycle, self._segment))
            else:
                self._auto_since = None
            if s_now >= self._t_next:
                if mode == GUIDING and not autonomous:
                    cue = True
                    self._old_events.append((t, "cue", self._cycle, self._segment))
                else:
                    self._old_events.append((t, "segment_end", self._cycle, self._segment))
                self._next_segment()
                self._start_segment(t, (px, py, pz), (qw, qx, qy, qz))
                s_now = t
            W = self._impedance(
                s_now, dt, mode == GUIDING, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz
            )
            if t < self._blend_end:
                b = 1.0 - _smooth01((t - self._blend_t0) / (self._blend_end - self._blend_t0))
                bF = self._blend_F
                W = tuple(W[i] + b * bF[i] for i in range(6))
            if mode == RELEASING:
                rt = self.params.release_time_s
                s = 0.0 if rt <= 0.0 else 1.0 - (t - self._release_t0) / rt
                if s <= 0.0:
                    self._mode = OFF
                    self._enter_off(t, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz)
                    self._old_events.append((t, "let_go", self._cycle, self._segment))
                    W = None
                else:
                    W = tuple(s * w for w in W)
        if out is None:
            return (np.zeros(6) if W is None else np.array(W)), cue
        if W is None:
            out.fill(0.0)
        else:
            out[:] = W
        return out, cue

    def _impedance(
        self, s: float, dt: float, adapt: bool,
        px: float, py: float, pz: float, qw: float, qx: float, qy: float, qz: float,
        vx: float, vy: float, vz: float, wx: float, wy: float, wz: float,
    ) -> Tuple[float, ...]:  # fmt: skip
        """Hand impedance wrench with the intended trajectory at path time ``s``; with
        ``adapt`` (guiding), the pace relaxes toward its target for the next step.

        Translation: the yield target ``y`` follows ``g P (p - p_i)`` with the time
        constant ``yield_time_s`` (``P = (s2e I - v_i v_i^T) / (|v_i|^2 + v_ref^2)``,
        ``s2e = |v_i|^2 + h_c v_ref^2``, ``h_c`` the rest yield), the hand target is
        ``p_h = p_i + P y`` and ``F = K (p_h - p) + D (r v_i + P y' - p')``. Rotation: the
        same with the rotation vector of ``Q_i Q^-1`` and ``Q_h = exp(P_w y_r) Q_i``.
        The pace ``r`` relaxes toward ``1 - F.v_i / (|v_i| pace_force_N)`` (clamped to
        ``[pace_min, pace_max]``) with ``pace_time_s``. The arithmetic runs natively
        (``progauto._core._HandImpedance``, crates/progauto-py/src/person.rs, the same
        operations in the same order as the Python it replaced); the state stays here."""
        S = self._sample(s)
        self._s_prev = s
        if dt != self._alpha_dt:
            self._alpha_dt = dt
            self._alpha = -math.expm1(-dt / self._Ty)
            self._alpha_p = -math.expm1(-dt / self._Tp)
        Fx, Fy, Fz, Tx, Ty_, Tz, a0, a1, a2, b0, b1, b2, self._r, ox, oy, oz, Yx, Yy, Yz = self._hand_wrench(
            S, s, self._rest_t1, self._rest_t2, 0.0 if self._insist else self._gy, self._alpha,
            self._alpha_p, self._r, adapt and self._pace_on, self._yp, self._yr,
            px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz,
        )  # fmt: skip
        self._yp = (a0, a1, a2)
        self._yr = (b0, b1, b2)
        self._last = (S, ox, oy, oz, Yx, Yy, Yz)
        return (Fx, Fy, Fz, Tx, Ty_, Tz)

    # ----------------------------------------------------------------- while off

    def _pulled_away(self, px: float, py: float, pz: float, vx: float, vy: float, vz: float) -> bool:
        """In the dwell: the robot moves (faster than move_speed) away from the held end
        point and is more than pull_away_m from it."""
        ex, ey, ez = px - self._end_p[0], py - self._end_p[1], pz - self._end_p[2]
        P = self.params
        return (
            ex * vx + ey * vy + ez * vz > 0.0
            and vx * vx + vy * vy + vz * vz > P.move_speed_m_per_s**2
            and ex * ex + ey * ey + ez * ez > P.pull_away_m**2
        )

    def _moving(self, vx: float, vy: float, vz: float, wx: float, wy: float, wz: float) -> bool:
        P = self.params
        return (
            vx * vx + vy * vy + vz * vz > P.move_speed_m_per_s**2
            or wx * wx + wy * wy + wz * wz > P.move_rate_rad_per_s**2
        )

    def _at_rest(self, vx: float, vy: float, vz: float, wx: float, wy: float, wz: float) -> bool:
        P = self.params
        return (
            vx * vx + vy * vy + vz * vz < P.rest_speed_m_per_s**2
            and wx * wx + wy * wy + wz * wz < P.rest_rate_rad_per_s**2
        )

    def _arrived(self, px: float, py: float, pz: float, qw: float, qx: float, qy: float, qz: float) -> int:
        """Number of segments the robot has completed as seen now (0, 1 or 2)."""
        tol2 = self.params.arrival_tol_m**2
        for steps in (1, 2):
            j = (self._segment + steps - 1) % self._n_seg
            ex, ey, ez = self._ends_p[j]
            ew, ea, eb, ec = self._ends_q[j]
            if (px - ex) ** 2 + (py - ey) ** 2 + (pz - ez) ** 2 < tol2 and abs(
                qw * ew + qx * ea + qy * eb + qz * ec
            ) > self._cos_arr:
                return steps
        return 0

    def _advance_seen(self, t: float, steps: int) -> None:
        for _ in range(steps):
            self._old_events.append((t, "robot_segment_end", self._cycle, self._segment))
            self._next_segment()

    def _enter_off(self, t: float, px: float, py: float, pz: float, qw: float, qx: float, qy: float,
                   qz: float, vx: float, vy: float, vz: float, wx: float, wy: float, wz: float) -> None:  # fmt: skip
        self._last = None
        self._auto_since = None
        self._moved = False
        self._yp = (0.0, 0.0, 0.0)
        self._yr = (0.0, 0.0, 0.0)
        # The robot may be resting at the end of the person's current segment already.
        if self._at_rest(vx, vy, vz, wx, wy, wz):
            tol2 = self.params.arrival_tol_m**2
            ex, ey, ez = self._ends_p[self._segment]
            ew, ea, eb, ec = self._ends_q[self._segment]
            if (px - ex) ** 2 + (py - ey) ** 2 + (pz - ez) ** 2 < tol2 and abs(
                qw * ew + qx * ea + qy * eb + qz * ec
            ) > self._cos_arr:
                self._advance_seen(t, 1)

    def _observe(self, t: float, px: float, py: float, pz: float, qw: float, qx: float, qy: float,
                 qz: float, vx: float, vy: float, vz: float, wx: float, wy: float, wz: float,
                 autonomous: bool) -> None:  # fmt: skip
        if not self._moved:
            if self._moving(vx, vy, vz, wx, wy, wz):
                self._moved = True
                self._t_moved = t
        elif self._at_rest(vx, vy, vz, wx, wy, wz):
            steps = self._arrived(px, py, pz, qw, qx, qy, qz)
            if steps:
                self._advance_seen(t, steps)
                self._moved = False
        mod = self.modification
        if (
            self._mod_pending
            and self._moved
            and mod is not None
            and self._segment == mod.segment
            and self._cycle >= mod.from_cycle
            and t - self._t_moved >= mod.grab_after_s
        ):
            self._grab(t, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz, autonomous)

    def _grab(self, t: float, px: float, py: float, pz: float, qw: float, qx: float, qy: float,
              qz: float, vx: float, vy: float, vz: float, wx: float, wy: float, wz: float,
              autonomous: bool) -> None:  # fmt: skip
        self._mod_pending = False
        self._old_events.append((t, "grab", self._cycle, self._segment))
        self._yp = (0.0, 0.0, 0.0)
        self._yr = (0.0, 0.0, 0.0)
        self._auto_since = None
        plan = self.plan(self._cycle, self._segment)
        assert plan.insert_at is not None
        target = plan.positions[plan.insert_at]
        d = np.array([target[0] - px, target[1] - py, target[2] - pz])
        nd = float(np.linalg.norm(d))
        if autonomous and nd > 1e-3:
            self._mode = PUSHING
            self._push_t0 = t
            self._old_push_start_time = t
            self._push_dir = ((target[0] - px) / nd, (target[1] - py) / nd, (target[2] - pz) / nd)
        else:
            self._mode = GUIDING
            self._start_modified_rest(t, (px, py, pz), (qw, qx, qy, qz), (vx, vy, vz, wx, wy, wz))


