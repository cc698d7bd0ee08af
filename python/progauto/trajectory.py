"""Minimum-jerk trajectories through timed via points, for position and orientation.

This module is part of the *simulated operator* (it models how a person moves a robot's
end-effector), not of the controller: it imports numpy, the standard library and the
native per-step sample of progauto._core (crates/progauto-sim/src/path.rs).

Shape of the path
-----------------
:class:`MinJerkPath` passes through via poses ``(p_k, Q_k)`` at given times ``t_k``,
starts with a given velocity (zero by default) and ends at rest (zero velocity and
acceleration). Two variants, chosen with ``stop_at_via``:

* ``stop_at_via=False`` (default, the smoother one): the minimum-jerk spline through the
  via points (Flash & Hogan 1985, "The coordination of arm movements: an experimentally
  confirmed mathematical model", J. Neurosci. 5(7):1688-1703, via-point case with the
  via times given). It minimises the integral of the squared jerk subject to passing the
  via points at their times (in Flash and Hogan's model the times are optimised too:
  :func:`min_jerk_via_times`; :func:`min_jerk_fractions` is the cheaper rule by path
  length); the solution is a quintic polynomial per interval, joined
  with continuous velocity, acceleration, jerk and snap (C4) at interior via points. The
  hand does *not* stop at via points. Through collinear via points placed on a single
  minimum-jerk profile (see :func:`min_jerk_fractions`) it reproduces that single
  minimum-jerk segment exactly.
* ``stop_at_via=True``: one minimum-jerk segment (10-15-6 profile) per pair of via
  points, at rest at every via point; orientation moves on the geodesic (slerp) between
  consecutive via orientations with the minimum-jerk parameter.

Orientation
-----------
Quaternions are ``[w, x, y, z]``; rotation vectors are full-angle (``theta * axis``);
angular velocity ``omega`` and acceleration are in the world frame, like ``p_dot``.
With the spline, the orientation is ``Q(t) = exp(phi(t)) * Q_0``: the rotation vector
``phi`` of each via orientation relative to the first one (``Q_k = exp(phi_k) * Q_0``) is
interpolated by the same minimum-jerk spline. When all via orientations share one
rotation axis (the usual case: a yaw, a tilt), the path is exactly the geodesic with a
minimum-jerk timing along it; otherwise it is the minimum-jerk curve in the tangent space
at ``Q_0``. Every via orientation must lie within 0.9*pi rad of the first one (the chart
is ambiguous at pi). Then ``omega = J_l(phi) phi_dot`` with ``J_l`` the left Jacobian of
SO(3), and ``alpha = J_l phi_ddot + (d J_l/dt) phi_dot``.

Evaluation
----------
``pose``, ``velocity``, ``acceleration`` and ``evaluate`` are vectorised over ``t``
(numpy). :meth:`MinJerkPath.sample` evaluates one instant into plain Python floats
(one small numpy dot), for 1 kHz loops. Before ``t_0`` the path holds the start pose at rest (the
start velocity is ignored there), after ``t_n`` it holds the end pose at rest.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _blas
from ._core import _PathSampler

_blas.install()

__all__ = [
    "ROT_LENGTH_SCALE_M",
    "MinJerkPath",
    "min_jerk_profile",
    "min_jerk_fractions",
    "min_jerk_via_times",
    "quat_mul",
    "quat_conj",
    "rotvec_to_quat",
    "quat_to_rotvec",
    "quat_angle",
]

FloatArray = NDArray[np.floating[Any]]

#: Length (m) counted for one radian of rotation when via times are spread along a path
#: that both translates and rotates (a hand-held tool point about 10 cm from the wrist).
ROT_LENGTH_SCALE_M = 0.1

_MAX_CHART_ANGLE = 0.9 * math.pi


# --------------------------------------------------------------------------- quaternions


def quat_mul(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of ``[w, x, y, z]`` quaternions (broadcast over leading axes)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: ArrayLike) -> FloatArray:
    """Conjugate (the inverse of a unit quaternion)."""
    out = np.array(q, dtype=float)
    out[..., 1:] *= -1.0
    return out


def rotvec_to_quat(r: ArrayLike) -> FloatArray:
    """Exponential map: rotation vector ``theta * axis`` (rad) -> unit quaternion."""
    ra = np.asarray(r, dtype=float)
    th = np.linalg.norm(ra, axis=-1)
    small = th < 1e-6
    safe = np.where(small, 1.0, th)
    k = np.where(small, 0.5 - th * th / 48.0, np.sin(0.5 * safe) / safe)
    return np.concatenate([np.cos(0.5 * th)[..., None], k[..., None] * ra], axis=-1)


def quat_to_rotvec(q: ArrayLike) -> FloatArray:
    """Logarithmic map: quaternion -> rotation vector ``theta * axis`` with theta in [0, pi].

    ``q`` and ``-q`` give the same result (the sign with ``w >= 0`` is used).
    """
    qa = np.asarray(q, dtype=float)
    qa = qa * np.where(qa[..., :1] < 0.0, -1.0, 1.0)
    w = qa[..., 0]
    v = qa[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    small = n < 1e-9
    safe_n = np.where(small, 1.0, n)
    safe_w = np.where(small, np.maximum(w, 1e-300), 1.0)
    k = np.where(small, 2.0 / safe_w, 2.0 * np.arctan2(n, w) / safe_n)
    out: FloatArray = k[..., None] * v
    return out


def quat_angle(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Rotation angle (rad, in [0, pi]) between orientations ``a`` and ``b``."""
    out: FloatArray = np.linalg.norm(quat_to_rotvec(quat_mul(a, quat_conj(b))), axis=-1)
    return out


# ----------------------------------------------------------------- min-jerk profile


def min_jerk_profile(s: ArrayLike) -> Tuple[FloatArray, FloatArray, FloatArray]:
    """The minimum-jerk rest-to-rest profile ``10 s^3 - 15 s^4 + 6 s^5`` on normalised time.

    Returns (value, d/ds, d2/ds2); ``s`` is clamped to [0, 1].
    """
    u = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    u2 = u * u
    x = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
    xd = u2 * (30.0 + u * (-60.0 + 30.0 * u))
    xdd = u * (60.0 + u * (-180.0 + 120.0 * u))
    return x, xd, xdd


def _min_jerk_inverse(u: FloatArray) -> FloatArray:
    """s in [0, 1] with min_jerk_profile(s) = u (monotone; bisection, 48 halvings: 4e-15)."""
    out = []
    for target in np.asarray(u, dtype=float).reshape(-1).tolist():
        lo, hi = 0.0, 1.0
        for _ in range(48):
            mid = 0.5 * (lo + hi)
            if mid * mid * mid * (10.0 + mid * (-15.0 + 6.0 * mid)) < target:
                lo = mid
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return np.array(out).reshape(np.shape(u))


def min_jerk_fractions(
    positions: ArrayLike,
    quaternions: Optional[ArrayLike] = None,
    *,
    stop_at_via: bool = False,
    rot_length_scale_m: float = ROT_LENGTH_SCALE_M,
) -> FloatArray:
    """Default via times as fractions of the segment duration (0 first, 1 last).

    The path length is measured along the via polyline as ``|dp| + rot_length_scale_m *
    |dtheta|`` per interval (each interval counts at least 1 % of the total, so repeated
    via points still get some time). For the spline, the via times are those at which a
    single minimum-jerk profile along that length would pass each via point (so the
    speed profile stays bell-shaped); with ``stop_at_via`` they are proportional to the
    length (one rest-to-rest movement per interval, same peak speed).
    """
    pos = np.asarray(positions, dtype=float)
    m = pos.shape[0]
    if m < 2:
        raise ValueError(f"positions: need at least 2 via points, got {m}")
    length = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    if quaternions is not None:
        q = np.asarray(quaternions, dtype=float)
        length = length + rot_length_scale_m * quat_angle(q[1:], q[:-1])
    total = float(length.sum())
    if total <= 0.0:
        length = np.ones(m - 1)
    else:
        length = np.maximum(length, 0.01 * total)
    u = np.concatenate([[0.0], np.cumsum(length)])
    u /= u[-1]
    if not stop_at_via:
        u = _min_jerk_inverse(u)
        u[0], u[-1] = 0.0, 1.0
    return u


# ----------------------------------------------------------------------- the path


def _hermite_matrix(h: float) -> FloatArray:
    """6x6 map [p0, v0, a0, p1, v1, a1] -> quintic coefficients c0..c5 on tau in [0, h]."""
    h2, h3, h4, h5 = h * h, h**3, h**4, h**5
    return np.array(
        [
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
            [-20.0 / (2 * h3), -12.0 / (2 * h2), -3.0 / (2 * h), 20.0 / (2 * h3), -8.0 / (2 * h2), 1.0 / (2 * h)],
            [30.0 / (2 * h4), 16.0 / (2 * h3), 3.0 / (2 * h2), -30.0 / (2 * h4), 14.0 / (2 * h3), -2.0 / (2 * h2)],
            [-12.0 / (2 * h5), -6.0 / (2 * h4), -1.0 / (2 * h3), 12.0 / (2 * h5), -6.0 / (2 * h4), 1.0 / (2 * h3)],
        ]
    )


def _spline_knot_states(times: FloatArray, values: FloatArray, v0: FloatArray) -> Tuple[FloatArray, FloatArray]:
    """Velocities and accelerations at the knots of the C4 quintic (minimum-jerk) spline.

    values: (n+1, d). Unknowns per knot (p, v, a); equations: positions, start velocity
    v0 and acceleration 0, end velocity and acceleration 0, continuity of jerk and snap
    at the n-1 interior knots.
    """
    n = len(times) - 1
    d = values.shape[1]
    size = 3 * (n + 1)
    A = np.zeros((size, size))
    b = np.zeros((size, d))
    row = 0
    for k in range(n + 1):
        A[row, 3 * k] = 1.0
        b[row] = values[k]
        row += 1
    A[row, 1] = 1.0
    b[row] = v0
    row += 1
    A[row, 2] = 1.0
    row += 1
    A[row, 3 * n + 1] = 1.0
    row += 1
    A[row, 3 * n + 2] = 1.0
    row += 1
    for k in range(1, n):
        hl = times[k] - times[k - 1]
        hr = times[k + 1] - times[k]
        Hl = _hermite_matrix(hl)
        Hr = _hermite_matrix(hr)
        jerk_l = np.array([0, 0, 0, 6.0, 24.0 * hl, 60.0 * hl * hl]) @ Hl
        jerk_r = np.array([0, 0, 0, 6.0, 0.0, 0.0]) @ Hr
        snap_l = np.array([0, 0, 0, 0, 24.0, 120.0 * hl]) @ Hl
        snap_r = np.array([0, 0, 0, 0, 24.0, 0.0]) @ Hr
        for left, right in ((jerk_l, jerk_r), (snap_l, snap_r)):
            A[row, 3 * (k - 1) : 3 * (k + 1)] += left
            A[row, 3 * k : 3 * (k + 2)] -= right
            row += 1
    assert row == size
    x = np.linalg.solve(A, b).reshape(n + 1, 3, d)
    return x[:, 1, :], x[:, 2, :]


def _via_rotvecs(quat: FloatArray) -> FloatArray:
    """The spline's rotation channels: the rotation vector of each unit via quaternion
    relative to the first, ``Q_k = exp(phi_k) Q_0`` (``quat_to_rotvec`` picks the w >= 0
    branch, so the vias' signs do not matter)."""
    out: FloatArray = quat_to_rotvec(quat_mul(quat, quat_conj(quat[0])))
    return out


def _spline_jerk_cost(times: FloatArray, values: FloatArray, v0: FloatArray, weights: FloatArray) -> float:
    """Integral of the weighted squared jerk of the C4 quintic spline through ``values``
    (n+1, d) at ``times``, starting with velocity ``v0`` (d,), ending at rest."""
    vel, acc = _spline_knot_states(times, values, v0)
    total = 0.0
    for k in range(len(times) - 1):
        h = float(times[k + 1] - times[k])
        states = np.stack([values[k], vel[k], acc[k], values[k + 1], vel[k + 1], acc[k + 1]])
        c = _hermite_matrix(h)[3:] @ states  # c3, c4, c5 per channel, (3, d)
        a, b, e = 6.0 * c[0], 24.0 * c[1], 60.0 * c[2]  # jerk = a + b tau + e tau^2
        integ = a * a * h + a * b * h**2 + (b * b + 2.0 * a * e) * h**3 / 3.0 + b * e * h**4 / 2.0 + e * e * h**5 / 5.0
        total += float(np.dot(weights, integ))
    return total


def min_jerk_via_times(
    positions: ArrayLike,
    quaternions: Optional[ArrayLike] = None,
    *,
    duration_s: float = 1.0,
    v0: Optional[ArrayLike] = None,
    omega0: Optional[ArrayLike] = None,
    rot_length_scale_m: float = ROT_LENGTH_SCALE_M,
    max_evaluations: int = 400,
) -> FloatArray:
    """Via times (fractions of ``duration_s``, 0 first, 1 last) at which the minimum-jerk
    spline through the via poses has the least jerk: Flash & Hogan's via-point model
    (1985, Sec. "Via-point movements"), in which the time of passing a via point is
    itself a result of the optimisation, not given.

    .. math:: \\min_{t_1 < \\dots < t_{n-1}} \\int_0^T |\\dddot p|^2
        + \\ell^2 |\\dddot \\varphi|^2 \\, dt

    with :math:`p` the position, :math:`\\varphi` the rotation vector of the spline
    (:class:`MinJerkPath`) and :math:`\\ell` = ``rot_length_scale_m`` per radian. For
    every fixed set of times the spline is the minimum-jerk path through the vias; this
    also chooses the times. Through via points on one straight minimum-jerk movement the
    answer is :func:`min_jerk_fractions`' (that single movement has the least jerk of
    all); elsewhere it spreads the time so the path does not swing out around a via
    point placed off the line (a heuristic time by path length can make the spline
    overshoot to the other side by centimetres). Nelder-Mead on the logarithms of the
    interval lengths relative to the first, started from :func:`min_jerk_fractions`,
    every interval kept at 1 % of the duration or more (as there: repeated via points
    still get some time); about 100-150 cost evaluations, 0.05-0.1 s for 4 intervals on
    the 2-core VM of BENCHMARKS.md (the operator pays it once per plan). With zero start
    velocity the result does not depend on ``duration_s``.

    Args:
        positions: (n+1, 3) via positions (m).
        quaternions: (n+1, 4) via quaternions ``[w, x, y, z]`` or None.
        duration_s: the movement's duration (s), > 0.
        v0, omega0: start linear (m/s) and angular (rad/s) velocity, zero by default.
        rot_length_scale_m: metres counted per radian in the cost.
        max_evaluations: cap on the cost evaluations.

    Returns:
        (n+1,) strictly increasing fractions from 0 to 1.
    """
    pos = np.asarray(positions, dtype=float)
    start = min_jerk_fractions(pos, quaternions, rot_length_scale_m=rot_length_scale_m)
    n = len(start) - 1
    if n < 2:
        return start
    if not (duration_s > 0.0 and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be positive and finite, got {duration_s!r}")
    phis: FloatArray
    if quaternions is None:
        phis = np.zeros((n + 1, 3))
    else:
        q = np.array(quaternions, dtype=float)
        phis = _via_rotvecs(q / np.linalg.norm(q, axis=1, keepdims=True))
    values = np.concatenate([pos, phis], axis=1)
    vstart = np.concatenate(
        [np.zeros(3) if v0 is None else np.asarray(v0, dtype=float).reshape(3),
         np.zeros(3) if omega0 is None else np.asarray(omega0, dtype=float).reshape(3)]
    )
    weights = np.array([1.0, 1.0, 1.0] + [rot_length_scale_m**2] * 3)

    def fractions(z: FloatArray) -> FloatArray:
        lengths = np.exp(np.concatenate([[0.0], z]))
        u = np.concatenate([[0.0], np.cumsum(lengths)])
        return u / u[-1]

    floor = 0.01 * (1.0 - 1e-9)  # min_jerk_fractions' floor, with rounding room at the start

    def cost(z: FloatArray) -> float:
        if not np.all(np.abs(z) < 50.0):
            return math.inf
        u = fractions(z)
        if not float(np.min(np.diff(u))) >= floor:  # every interval >= 1 % of the duration
            return math.inf
        return _spline_jerk_cost(u * duration_s, values, vstart, weights)

    lengths0 = np.diff(start)
    x0 = np.log(lengths0[1:] / lengths0[0])
    best, _ = _nelder_mead(cost, x0, step=0.2, max_evaluations=max_evaluations)
    out = fractions(best)
    out[0], out[-1] = 0.0, 1.0
    return out


def _nelder_mead(
    f: Any, x0: FloatArray, *, step: float, max_evaluations: int, tol: float = 1e-10
) -> Tuple[FloatArray, float]:
    """Minimise ``f`` from ``x0`` (standard Nelder-Mead: reflection 1, expansion 2,
    outside and inside contraction 1/2, shrink 1/2); stops at ``max_evaluations`` or when
    the simplex's cost spread falls below ``tol`` times the best cost."""
    d = len(x0)
    simplex = [np.asarray(x0, dtype=float)] + [x0 + step * np.eye(d)[i] for i in range(d)]
    costs = [f(x) for x in simplex]
    evals = d + 1
    while evals < max_evaluations:
        order = np.argsort(costs)
        simplex = [simplex[i] for i in order]
        costs = [costs[i] for i in order]
        if costs[-1] - costs[0] <= tol * abs(costs[0]):
            break
        centroid = np.mean(simplex[:-1], axis=0)
        xr = centroid + (centroid - simplex[-1])
        fr = f(xr)
        evals += 1
        if fr < costs[0]:
            xe = centroid + 2.0 * (centroid - simplex[-1])
            fe = f(xe)
            evals += 1
            simplex[-1], costs[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < costs[-2]:
            simplex[-1], costs[-1] = xr, fr
        else:
            outside = fr < costs[-1]
            # Outside contraction toward the reflected point, else inside.
            xc = centroid + 0.5 * ((xr if outside else simplex[-1]) - centroid)
            fc = f(xc)
            evals += 1
            if fc < (fr if outside else costs[-1]):
                simplex[-1], costs[-1] = xc, fc
            else:
                simplex = [simplex[0]] + [simplex[0] + 0.5 * (x - simplex[0]) for x in simplex[1:]]
                costs = [costs[0]] + [f(x) for x in simplex[1:]]
                evals += d
    i = int(np.argmin(costs))
    return simplex[i], costs[i]


def _jl_terms(th: FloatArray) -> Tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """a = (1-cos)/th^2, b = (th-sin)/th^3 and (da/dth)/th, (db/dth)/th; series near 0."""
    small = th < 1e-2
    t = np.where(small, 1.0, th)
    t2 = th * th
    s, c = np.sin(t), np.cos(t)
    a = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - c) / t**2)
    b = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, (t - s) / t**3)
    a1 = np.where(small, -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0, (t * s - 2.0 * (1.0 - c)) / t**4)
    b1 = np.where(
        small, -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0, (1.0 - c) / t**4 - 3.0 * (t - s) / t**5
    )
    return a, b, a1, b1


class MinJerkPath:
    """Minimum-jerk path through timed via poses (see the module docstring).

    Parameters
    ----------
    times : (n+1,) strictly increasing via times (s).
    positions : (n+1, 3) via positions (m).
    quaternions : (n+1, 4) unit via quaternions ``[w, x, y, z]``; None for a constant
        identity orientation. Signs need not be consistent.
    stop_at_via : one rest-to-rest minimum-jerk movement per interval instead of the
        spline (see module docstring).
    v0, omega0 : start linear (m/s) and angular (rad/s, world frame) velocity; zero by
        default. The start acceleration and the end velocity and acceleration are zero.
    """

    def __init__(
        self,
        times: ArrayLike,
        positions: ArrayLike,
        quaternions: Optional[ArrayLike] = None,
        *,
        stop_at_via: bool = False,
        v0: Optional[ArrayLike] = None,
        omega0: Optional[ArrayLike] = None,
    ) -> None:
        t = np.asarray(times, dtype=float).reshape(-1)
        pos = np.asarray(positions, dtype=float)
        n1 = t.shape[0]
        if n1 < 2:
            raise ValueError(f"times: need at least 2 via times, got {n1}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise ValueError(f"times: must be finite and strictly increasing, got {t.tolist()}")
        if pos.shape != (n1, 3) or not np.all(np.isfinite(pos)):
            raise ValueError(f"positions: expected finite ({n1}, 3), got shape {pos.shape}")
        if quaternions is None:
            quat = np.tile([1.0, 0.0, 0.0, 0.0], (n1, 1))
        else:
            quat = np.array(quaternions, dtype=float)
            if quat.shape != (n1, 4) or not np.all(np.isfinite(quat)):
                raise ValueError(f"quaternions: expected finite ({n1}, 4), got shape {quat.shape}")
            norms = np.linalg.norm(quat, axis=1)
            if np.any(np.abs(norms - 1.0) > 1e-6):
                raise ValueError(f"quaternions: not unit norm (norms {norms.tolist()})")
            quat = quat / norms[:, None]
        # Make the via sequence sign-continuous (q_k . q_(k-1) >= 0).
        for k in range(1, n1):
            if np.dot(quat[k], quat[k - 1]) < 0.0:
                quat[k] = -quat[k]
        v0a = np.zeros(3) if v0 is None else np.asarray(v0, dtype=float).reshape(3)
        w0a = np.zeros(3) if omega0 is None else np.asarray(omega0, dtype=float).reshape(3)
        if not (np.all(np.isfinite(v0a)) and np.all(np.isfinite(w0a))):
            raise ValueError("v0/omega0: must be finite")

        n = n1 - 1
        self.times: FloatArray = t
        self.positions: FloatArray = pos.copy()
        self.quaternions: FloatArray = quat
        self.stop_at_via = bool(stop_at_via)
        self.t0 = float(t[0])
        self.t1 = float(t[-1])

        # Per-interval base orientation B_k and rotation-vector knot values relative to it:
        # Q(t) = exp(phi(t)) * B_k on interval k.
        if self.stop_at_via:
            bases = quat[:-1].copy()
            rel = quat_to_rotvec(quat_mul(quat[1:], quat_conj(quat[:-1])))  # interval rotation
            phi_start = np.zeros((n, 3))
            phi_end = rel
            # The interval's rotation is on the geodesic: exp(s*rel)*Q_k; with rel from the
            # w >= 0 branch and sign-continuous vias, exp(rel)*Q_k == Q_(k+1) exactly.
        else:
            bases = np.tile(quat[0], (n, 1))
            phis = _via_rotvecs(quat)
            ang = np.linalg.norm(phis, axis=1)
            if np.any(ang > _MAX_CHART_ANGLE):
                k = int(np.argmax(ang))
                raise ValueError(
                    f"quaternions: via {k} is {math.degrees(ang[k]):.1f} deg from via 0; the "
                    f"spline needs every via within {math.degrees(_MAX_CHART_ANGLE):.0f} deg "
                    "(split the segment or use stop_at_via=True)"
                )
            # quat_to_rotvec picks the w >= 0 branch; the via may then be -Q_k (same pose).

        # Knot states for the 6 channels: position (3) and rotation vector (3).
        coefs = np.zeros((n, 6, 6))  # [interval, channel, power]
        if self.stop_at_via:
            for k in range(n):
                h = t[k + 1] - t[k]
                H = _hermite_matrix(h)
                vstart = v0a if k == 0 else np.zeros(3)
                wstart = w0a if k == 0 else np.zeros(3)
                for c in range(3):
                    coefs[k, c] = H @ np.array([pos[k, c], vstart[c], 0.0, pos[k + 1, c], 0.0, 0.0])
                    coefs[k, 3 + c] = H @ np.array([phi_start[k, c], wstart[c], 0.0, phi_end[k, c], 0.0, 0.0])
        else:
            vals = np.concatenate([pos, phis], axis=1)
            # At phi = 0 (the start, on Q_0) J_l = I, so phi_dot(0) = omega0.
            vel, acc = _spline_knot_states(t, vals, np.concatenate([v0a, w0a]))
            for k in range(n):
                H = _hermite_matrix(t[k + 1] - t[k])
                states = np.stack(
                    [vals[k], vel[k], acc[k], vals[k + 1], vel[k + 1], acc[k + 1]], axis=0
                )  # (6, channels)
                coefs[k] = (H @ states).T
        self._coefs = coefs
        self._bases = bases
        self._n = n
        self.rotation_constant = bool(np.all(np.abs(coefs[:, 3:, :]) < 1e-15))

        # For sample(): per interval, a (12, 6) matrix mapping the powers of tau to the
        # 6 channel values and their 6 first derivatives, evaluated natively
        # (progauto_sim::path, with numpy's own BLAS gemv: progauto._blas).
        mats = np.zeros((n, 12, 6))
        mats[:, :6] = coefs
        mats[:, 6:, :5] = coefs[:, :, 1:] * np.arange(1, 6, dtype=float)
        self._sampler = _PathSampler(
            np.ascontiguousarray(t), mats, np.ascontiguousarray(bases), pos[-1].tolist(), self.stop_at_via
        )
        self.sample = self._sampler.sample  # type: ignore[method-assign]

    # ------------------------------------------------------------------ vectorised

    def _channels(
        self, t: ArrayLike
    ) -> Tuple[NDArray[np.intp], FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
        """Interval index, and value / 1st / 2nd derivative of the 6 channels at t."""
        ta = np.asarray(t, dtype=float)
        tc = np.clip(ta, self.t0, self.t1)
        k = np.clip(np.searchsorted(self.times, tc, side="right") - 1, 0, self._n - 1)
        tau = tc - self.times[k]
        c = self._coefs[k]  # (..., 6, 6)
        tau = tau[..., None]
        x = c[..., 0] + tau * (c[..., 1] + tau * (c[..., 2] + tau * (c[..., 3] + tau * (c[..., 4] + tau * c[..., 5]))))
        xd = c[..., 1] + tau * (2 * c[..., 2] + tau * (3 * c[..., 3] + tau * (4 * c[..., 4] + tau * 5 * c[..., 5])))
        xdd = 2 * c[..., 2] + tau * (6 * c[..., 3] + tau * (12 * c[..., 4] + tau * 20 * c[..., 5]))
        outside = (ta < self.t0) | (ta > self.t1)
        xd = np.where(outside[..., None], 0.0, xd)
        xdd = np.where(outside[..., None], 0.0, xdd)
        return k, x, xd, xdd, outside

    def evaluate(self, t: ArrayLike) -> Tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Pose and derivatives at ``t`` (scalar or array of shape S).

        Returns ``p`` (S+(3,)), ``Q`` (S+(4,)), twist ``[p_dot; omega]`` (S+(6,)) and
        acceleration ``[p_ddot; omega_dot]`` (S+(6,)), omega in the world frame.
        """
        k, x, xd, xdd, _ = self._channels(t)
        p, phi = x[..., :3], x[..., 3:]
        pd, phid = xd[..., :3], xd[..., 3:]
        pdd, phidd = xdd[..., :3], xdd[..., 3:]
        q = quat_mul(rotvec_to_quat(phi), self._bases[k])
        th = np.linalg.norm(phi, axis=-1)
        a, b, a1, b1 = _jl_terms(th)
        a, b, a1, b1 = a[..., None], b[..., None], a1[..., None], b1[..., None]
        c1 = np.cross(phi, phid)
        c2 = np.cross(phi, c1)
        omega = phid + a * c1 + b * c2
        # d/dt (J_l) phi_dot, with d(th)/dt * (da/dth) = (phi . phid) * a1 (a1 = a'/th).
        pdot = np.sum(phi * phid, axis=-1)[..., None]
        e1 = np.cross(phi, phidd)
        alpha = phidd + a * e1 + b * np.cross(phi, e1) + pdot * (a1 * c1 + b1 * c2) + b * np.cross(phid, c1)
        twist = np.concatenate([pd, omega], axis=-1)
        acc = np.concatenate([pdd, alpha], axis=-1)
        return p, q, twist, acc

    def pose(self, t: ArrayLike) -> Tuple[FloatArray, FloatArray]:
        """Position (m) and unit quaternion ``[w, x, y, z]`` at ``t``."""
        p, q, _, _ = self.evaluate(t)
        return p, q

    def velocity(self, t: ArrayLike) -> FloatArray:
        """Twist ``[p_dot; omega]`` (m/s, rad/s, world frame) at ``t``."""
        return self.evaluate(t)[2]

    def acceleration(self, t: ArrayLike) -> FloatArray:
        """``[p_ddot; omega_dot]`` (m/s^2, rad/s^2, world frame) at ``t``."""
        return self.evaluate(t)[3]

    # ------------------------------------------------------------------ per step

    def sample(self, t: float) -> List[float]:  # type: ignore[no-redef]
        """One instant in plain floats: ``[px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz]``.

        Same values as :meth:`evaluate` (pose and twist) up to rounding, computed natively
        per call (crates/progauto-sim/src/path.rs: the quintic pieces through numpy's BLAS
        gemv, the exponential map and the left Jacobian of SO(3) as there); outside
        ``[t0, t1]`` the end poses with zero twist. (Bound per instance in ``__init__``.)
        """
        return self._sampler.sample(float(t))
