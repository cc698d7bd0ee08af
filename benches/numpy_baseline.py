"""A plain NumPy implementation of one guided step of the progressive-automation controller:
the code an engineer would otherwise write in Python, for comparison with progauto's core.

It is written for clarity, one block per equation of the paper, with small NumPy arrays
and the usual ``np.linalg`` calls (no caching tricks, no Numba). It follows the choices
that progauto documents (DESIGN.md and the core's modules), so that it computes the same
wrench; ``tests/test_baseline.py`` checks that it does, step by step over guided sessions,
before ``benches/bench_baseline.py`` times it.

One step (``NumpyGuidedController.step``), in the core's order (controller.rs):

1. DMP reference at the current state: forcing term (appendix A, gated beyond tau_s),
   transformation systems (1)-(4), ``v_d = s [z; w_s]`` with the phase rate ``s = 1/tau``;
2. errors (9)-(11): ``p~ = p - p_d``, ``Q_e = Q * Q_d^-1`` with ``eta_e >= 0``;
3. ``xi`` of (8) with the continuous deadband (8 mm, 5 deg);
4. phase-rate update (sync.rs ``PhaseRate``, or (7) as printed), giving ``d(1/tau)/dt``;
5. the reference acceleration ``v_d-dot = s-dot [z; w_s] + s^2 [brackets]``, then ``v'_d``
   and its derivative (Sec. 2.2, impedance.rs);
6. fixture (12)-(23), stiffness K (24), damping D by double diagonalisation (+ D_0);
7. power v (34), beta_r (A6), F_tau (30);
8. tank (31) and kappa (25)-(26) by explicit Euler, projected on their ranges;
9. DMP advance: semi-implicit Euler, exponential map for Q_d, exact phase.

Quaternions are ``[w, x, y, z]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Width of the forcing-term gate beyond tau_s, in normalised time (dmp.rs GATE_WIDTH).
GATE_WIDTH = 0.05
#: Resting tail of the fit, fraction of tau_s (dmp.rs TAIL); the path table spans it.
TAIL = 0.1
#: Path table of the projection form (path.rs): one pose per 20 ms of nominal time,
#: rolled out at 1 ms; the lead searched 1 s behind and 1.5 s ahead.
TABLE_STEP_S, ROLLOUT_STEP_S, WINDOW_BACK_S, WINDOW_AHEAD_S = 0.02, 0.001, 1.0, 1.5


# ---------------------------------------------------------------- small vector helpers


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs several microseconds on 3-vectors; this is what one writes instead.
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion product a * b."""
    ea, va = a[0], a[1:]
    eb, vb = b[0], b[1:]
    return np.concatenate(([ea * eb - va @ vb], ea * vb + eb * va + cross(va, vb)))


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_positive(q: np.ndarray) -> np.ndarray:
    """The representative with a non-negative scalar part (Q and -Q are one rotation)."""
    return -q if q[0] < 0.0 else q


def quat_log(q: np.ndarray) -> np.ndarray:
    """log(Q) = (theta/2) axis, of the representative with eta >= 0."""
    q = quat_positive(q)
    n = np.linalg.norm(q[1:])
    if n < 1e-300:
        return np.zeros(3)
    return q[1:] * (math.atan2(n, q[0]) / n)


def quat_exp(v: np.ndarray) -> np.ndarray:
    """exp(v) = [cos|v|, sin|v| v/|v|] (inverse of quat_log)."""
    n = np.linalg.norm(v)
    if n < 1e-8:
        q = np.concatenate(([1.0 - n * n / 2.0], v * (1.0 - n * n / 6.0)))
        return q / np.linalg.norm(q)
    return np.concatenate(([math.cos(n)], v * (math.sin(n) / n)))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q [0, v] q^-1 for a unit quaternion q."""
    e = q[1:]
    t = 2.0 * cross(e, v)
    return v + q[0] * t + cross(e, t)


def smooth_step(y: float, lo: float, hi: float) -> float:
    """(A3): 0 for y <= lo, 1 for y >= hi, quintic in between."""
    if y <= lo:
        return 0.0
    if y >= hi:
        return 1.0
    c = (y - lo) / (hi - lo)
    return c * c * c * (10.0 + c * (-15.0 + 6.0 * c))


def deadband(v: np.ndarray, band: float) -> np.ndarray:
    """Shrinks v toward zero by ``band`` (zero inside the band)."""
    n = np.linalg.norm(v)
    if n <= band:
        return np.zeros(3)
    return v * ((n - band) / n)


# ---------------------------------------------------------------- the controller


@dataclass
class StepResult:
    """The signals of one step compared with the core's."""

    f_tau: np.ndarray
    kappa: float
    x_t: float
    tau: float
    xi: float
    zeta: float
    beta_r: float
    power: float
    x_err: np.ndarray
    v_pd: np.ndarray
    a_pd: np.ndarray
    f_v: np.ndarray
    phase: float


class NumpyGuidedController:
    """Guided mode of the controller for one learned segment, in plain NumPy.

    ``dmp`` is a fitted :class:`progauto.CartesianDmp` (its weights, ``tau_s`` and goal
    are read once); ``params`` a :class:`progauto.Params`; ``p0``, ``q0`` the pose at which
    the segment starts (the DMP starts there at rest, ``tau = tau_s``, ``x = 1``).
    """

    def __init__(self, dmp: Any, params: Any, p0: np.ndarray, q0: np.ndarray) -> None:
        P = params
        self.P = P
        # DMP parameters (appendix A): kernel centres evenly spaced in time.
        n = dmp.n_kernels
        self.alpha_y, self.beta_y, self.alpha_x = P.alpha_y, P.beta_y, P.alpha_x
        i = np.arange(n)
        self.centers = np.exp(-self.alpha_x * i / (n - 1))
        spacing = np.empty(n)
        spacing[:-1] = self.centers[:-1] - self.centers[1:]
        spacing[-1] = spacing[-2]
        self.widths = 0.5 / (P.kernel_overlap * spacing) ** 2
        self.weights = np.array(dmp.weights)  # (N, 6)
        self.tau_s = dmp.tau_s
        self.goal_p = np.array(dmp.goal_position)
        self.goal_q = np.array(dmp.goal_orientation)
        # Fixture (22)-(23) and synchronisation weights M of (8).
        self.m_p = P.r_bar**2
        self.m_o = 1.0 - math.cos(P.theta_bar / 2.0)
        self.m6 = np.array([2.0 / self.m_p] * 3 + [1.0 / (2.0 * self.m_o)] * 3)
        self.m_sync = np.array(P.sync_weights) if P.sync_weights is not None else self.m6
        self.D0 = np.diag([P.d0_translation] * 3 + [P.d0_rotation] * 3)
        # State: DMP, phase clock, kappa, tank, damping in use.
        self.p_d = np.array(p0, dtype=float)
        self.z = np.zeros(3)
        self.q_d = np.array(q0, dtype=float)
        self.w_s = np.zeros(3)
        self.x = 1.0
        self.tau = self.tau_s
        self.kappa = P.kappa_0
        self.x_t = P.x_t0
        self.D = self.D0.copy()
        self.G = np.zeros((6, 6))
        self.damping_age = 2**32 - 1
        self.table_p = np.zeros((0, 3))
        self.table_q = np.zeros((0, 4))
        self.table_cap = np.zeros(0)
        self.table_accel = np.zeros((0, 6))
        # The wrench budget's cap (path.rs wrench_cap), recomputed every
        # damping_update_period cycles; the segment's first cycle starts the clock within
        # the caps (controller.rs).
        self.wrench_cap = math.inf
        self.wrench_cap_age = 2**32 - 1
        self.clock_unstarted = True
        budget = P.ref_wrench_force > 0.0 or P.ref_wrench_torque > 0.0
        if P.sync_form == "projection" or P.ref_accel_lin > 0.0 or P.ref_accel_ang > 0.0 or budget:
            self._roll_out_table(dmp)

    def _roll_out_table(self, dmp: Any) -> None:
        """The DMP's nominal rollout from the demonstration's start (tau = tau_s), one
        pose per TABLE_STEP_S, for the projection form of xi."""
        saved = (self.p_d, self.z, self.q_d, self.w_s, self.x)
        tw = np.array(dmp.start_twist, dtype=float)
        self.p_d = np.array(dmp.start_position, dtype=float)
        self.q_d = quat_positive(np.array(dmp.start_orientation, dtype=float))
        self.z, self.w_s, self.x = tw[:3] * self.tau_s, tw[3:] * self.tau_s, 1.0
        n = int(math.ceil(self.tau_s * (1.0 + TAIL + GATE_WIDTH) / TABLE_STEP_S)) + 1
        every = int(round(TABLE_STEP_S / ROLLOUT_STEP_S))
        h = TABLE_STEP_S / every / self.tau_s
        P = self.P
        lim_lin = P.ref_accel_lin if P.ref_accel_lin > 0.0 else math.inf
        lim_ang = P.ref_accel_ang if P.ref_accel_ang > 0.0 else math.inf

        def allow(a_lin: float, a_ang: float) -> float:
            # sigma^2 |a_nom| within the limits (path.rs refill).
            b_lin = math.sqrt(lim_lin / a_lin) if a_lin > 0.0 else math.inf
            b_ang = math.sqrt(lim_ang / a_ang) if a_ang > 0.0 else math.inf
            return min(P.max_speedup, b_lin, b_ang)

        ps, qs, caps, accel = [self.p_d.copy()], [self.q_d.copy()], [], []
        for _ in range(1, n):
            a_lin = a_ang = 0.0
            a_vec = np.zeros(6)
            for _ in range(every):
                b = self.brackets()
                l, g = float(np.linalg.norm(b[:3])) / self.tau_s**2, float(np.linalg.norm(b[3:])) / self.tau_s**2
                if l > a_lin:
                    a_lin, a_vec[:3] = l, b[:3] / self.tau_s**2
                if g > a_ang:
                    a_ang, a_vec[3:] = g, b[3:] / self.tau_s**2
                self.z = self.z + h * b[:3]
                self.p_d = self.p_d + h * self.z
                self.w_s = self.w_s + h * b[3:]
                self.q_d = quat_mul(quat_exp(0.5 * h * self.w_s), self.q_d)
                self.x = self.x * math.exp(-self.alpha_x * h)
            caps.append(allow(a_lin, a_ang))
            accel.append(a_vec)
            q = self.q_d if self.q_d @ qs[-1] >= 0.0 else -self.q_d
            ps.append(self.p_d.copy())
            qs.append(q.copy())
        b = self.brackets()
        caps.append(allow(float(np.linalg.norm(b[:3])) / self.tau_s**2, float(np.linalg.norm(b[3:])) / self.tau_s**2))
        accel.append(b / self.tau_s**2)
        # Slowing down at max_phase_accel, the clock must be within every later allowance.
        slack = P.max_phase_accel * TABLE_STEP_S / P.max_speedup
        for i in range(len(caps) - 2, -1, -1):
            caps[i] = min(caps[i], caps[i + 1] + slack)
        self.table_p, self.table_q, self.table_cap = np.array(ps), np.array(qs), np.array(caps)
        self.table_accel = np.array(accel)
        self.p_d, self.z, self.q_d, self.w_s, self.x = saved

    def projected_lead(self, p: np.ndarray, q: np.ndarray, reg: float) -> float:
        """The robot's lead along the learned path (s of nominal time): the minimiser of
        (x(t) - x_r)^T M (x(t) - x_r) + reg (t - t_now)^2 over the window, with the robot
        shifted by the reference's offset from the table at t_now (path.rs)."""
        n = len(self.table_p)
        if n < 3:
            return 0.0
        # Past the table's end the path rests on its goal: the lead is measured from there.
        t_now = min(-self.tau_s * math.log(max(self.x, 1e-300)) / self.alpha_x, (n - 1) * TABLE_STEP_S)
        u = min(max(t_now / TABLE_STEP_S, 0.0), n - 1.0)
        i = min(int(math.floor(u)), n - 1)
        j = min(i + 1, n - 1)
        w = u - i
        p_tab = self.table_p[i] * (1 - w) + self.table_p[j] * w
        q_tab = self.table_q[i] * (1 - w) + self.table_q[j] * w
        q_tab = q_tab / np.linalg.norm(q_tab)
        p_r = p - (self.p_d - p_tab)
        dq = quat_mul(self.q_d, quat_conj(q_tab))
        q_r = quat_mul(quat_conj(dq), q)
        tc = max(t_now, 0.0)
        lo = max(int(math.floor((tc - WINDOW_BACK_S) / TABLE_STEP_S)), 0)
        hi = min(int(math.ceil((tc + WINDOW_AHEAD_S) / TABLE_STEP_S)), n - 1)
        idx = np.arange(lo, hi + 1)
        dp = p_r - self.table_p[idx]
        # Vector part of q_r * q_i^-1, for every entry.
        e = np.array([quat_mul(q_r, quat_conj(qi))[1:] for qi in self.table_q[idx]])
        dt = idx * TABLE_STEP_S - t_now
        cost = (dp * dp) @ self.m_sync[:3] + (e * e) @ self.m_sync[3:] + reg * dt * dt
        k = int(np.argmin(cost))
        best = int(idx[k])
        t_best = best * TABLE_STEP_S
        if 0 < best < n - 1:
            def c(m: int) -> float:
                d = p_r - self.table_p[m]
                ee = quat_mul(q_r, quat_conj(self.table_q[m]))[1:]
                tt = m * TABLE_STEP_S - t_now
                return float(d * d @ self.m_sync[:3] + ee * ee @ self.m_sync[3:] + reg * tt * tt)

            c0, c1, c2 = c(best - 1), float(cost[k]), c(best + 1)
            curv = c0 - 2 * c1 + c2
            if curv > 0.0:
                t_best += TABLE_STEP_S * min(max(0.5 * (c0 - c2) / curv, -0.5), 0.5)
        return t_best - t_now

    def set_state(
        self,
        *,
        p_d: np.ndarray,
        q_d: np.ndarray,
        z: np.ndarray,
        w_s: np.ndarray,
        x: float,
        tau: float,
        kappa: float,
        x_t: float,
    ) -> None:
        """Overwrites the integrator states (used to compare single steps from the same
        state as another implementation). The damping cache is kept."""
        self.p_d = np.array(p_d, dtype=float)
        self.q_d = np.array(q_d, dtype=float)
        self.z = np.array(z, dtype=float)
        self.w_s = np.array(w_s, dtype=float)
        self.x = float(x)
        self.tau = float(tau)
        self.kappa = float(kappa)
        self.x_t = float(x_t)

    # ---------------------------------------------------------------- DMP

    def forcing(self, x: float) -> np.ndarray:
        """[f_p; f_o](x): normalised Gaussian kernels times x, gated beyond tau_s."""
        u = -math.log(max(x, 1e-300)) / self.alpha_x
        gate = 1.0 - smooth_step((u - 1.0) / GATE_WIDTH, 0.0, 1.0)
        if gate <= 0.0:
            return np.zeros(6)
        psi = np.exp(-self.widths * (x - self.centers) ** 2)
        total = psi.sum()
        if not total > 1e-200:
            return np.zeros(6)
        return (psi @ self.weights) * (gate * x / total)

    def brackets(self) -> np.ndarray:
        """The bracket terms of (1) and (3) (the rates are s times them)."""
        f = self.forcing(self.x)
        e_o = 2.0 * quat_log(quat_mul(self.goal_q, quat_conj(self.q_d)))
        b_p = self.alpha_y * (self.beta_y * (self.goal_p - self.p_d) - self.z) + f[:3]
        b_o = self.alpha_y * (self.beta_y * e_o - self.w_s) + f[3:]
        return np.concatenate((b_p, b_o))

    # ---------------------------------------------------------------- synchronisation

    def xi(self, x_err: np.ndarray, v_d: np.ndarray) -> float:
        """(8) with the deadband on the error."""
        P = self.P
        e_p = deadband(x_err[:3], P.deadband_position_m)
        e_o = deadband(x_err[3:], math.sin(P.deadband_orientation_rad / 2.0))
        e = np.concatenate((e_p, e_o))
        return 1.0 + P.n_y * float(e @ (self.m_sync * v_d))

    def update_clock(self, xi: float, dt: float, lam: np.ndarray) -> float:
        """Advances tau; returns d(1/tau)/dt over the step (``lam``: Lambda_x, for the
        wrench budget)."""
        P = self.P
        cap = self.sigma_cap()
        if P.ref_wrench_force > 0.0 or P.ref_wrench_torque > 0.0:
            if len(self.table_accel) and self.wrench_cap_age >= P.damping_update_period:
                self.wrench_cap = self.wrench_budget_cap(lam)
                self.wrench_cap_age = 0
            if len(self.table_accel):
                self.wrench_cap_age += 1
                cap = min(cap, self.wrench_cap)
        if P.sync_law == "printed":
            target = self.tau_s / (xi + P.delta) if xi > 0.0 else self.tau_s / P.delta
            tau_next = self.tau + dt * P.a_tau * (target - self.tau)
            tau_next = max(tau_next, 1e-9 * self.tau_s)
            s_dot = (1.0 / tau_next - 1.0 / self.tau) / dt
            self.tau = tau_next
            return s_dot
        sigma = self.tau_s / self.tau
        cap = max(cap, P.delta)
        target = min(min(max(max(xi, 0.0) + P.delta, P.delta), P.max_speedup), cap)
        bound = self.accel_bound()
        rate = min(max(P.a_tau * (target - sigma), -bound), bound)
        sigma_next = min(max(sigma + dt * rate, P.delta), P.max_speedup)
        sigma_next = min(sigma_next, max(cap, sigma - dt * bound))
        self.tau = self.tau_s / sigma_next
        return (sigma_next - sigma) / dt / self.tau_s

    def wrench_budget_cap(self, lam: np.ndarray) -> float:
        """path.rs wrench_cap: min over the entries ahead of allow_j + slack (j - u)."""
        P = self.P
        force = P.ref_wrench_force if P.ref_wrench_force > 0.0 else math.inf
        torque = P.ref_wrench_torque if P.ref_wrench_torque > 0.0 else math.inf
        slack = P.max_phase_accel * TABLE_STEP_S / P.max_speedup
        n = len(self.table_accel)
        t_now = -self.tau_s * math.log(max(self.x, 1e-300)) / self.alpha_x
        u = min(max(t_now / TABLE_STEP_S, 0.0), n - 1.0)
        best = P.max_speedup
        for j in range(int(math.floor(u)), n):
            d = slack * max(j - u, 0.0)
            if not d < best:
                break
            w = lam @ self.table_accel[j]
            f, t = float(np.linalg.norm(w[:3])), float(np.linalg.norm(w[3:]))
            allow = min(math.sqrt(force / f) if f > 0.0 else math.inf, math.sqrt(torque / t) if t > 0.0 else math.inf)
            best = min(best, allow + d)
        return best

    def sigma_cap(self) -> float:
        """The speed cap of the table at the current phase (path.rs sigma_cap)."""
        n = len(self.table_cap)
        if n == 0:
            return math.inf
        t_now = -self.tau_s * math.log(max(self.x, 1e-300)) / self.alpha_x
        u = min(max(t_now / TABLE_STEP_S, 0.0), n - 1.0)
        i = min(int(math.floor(u)), n - 1)
        j = min(i + 1, n - 1)
        w = u - i
        return float(self.table_cap[i] * (1.0 - w) + self.table_cap[j] * w)

    def accel_bound(self) -> float:
        """Bound on |d sigma/dt|: relaxed where the nominal twist [z; w_s]/tau_s is slow
        (phase_accel_lin / _ang), within [max_phase_accel, 20/s]."""
        P = self.P
        if P.phase_accel_lin <= 0.0 and P.phase_accel_ang <= 0.0:
            return P.max_phase_accel
        u = -math.log(max(self.x, 1e-300)) / self.alpha_x
        if not 0.15 <= u <= 0.85:  # relaxed inside the segment only (sync.rs RELAXED_SPAN)
            return P.max_phase_accel
        lin = float(np.linalg.norm(self.z)) / self.tau_s
        ang = float(np.linalg.norm(self.w_s)) / self.tau_s
        b = min(P.phase_accel_lin / lin if lin > 0.0 else math.inf, P.phase_accel_ang / ang if ang > 0.0 else math.inf)
        return min(max(b, P.max_phase_accel), max(20.0, P.max_phase_accel))

    # ---------------------------------------------------------------- damping

    def damping(self, k: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Critical damping for (K, Lambda) by double diagonalisation, plus D_0."""
        if np.all(k <= 0.0):
            return self.D0.copy()
        L = np.linalg.cholesky(lam)
        L_inv = np.linalg.inv(L)
        A = L_inv @ np.diag(k) @ L_inv.T
        A = 0.5 * (A + A.T)
        eigval, V = np.linalg.eigh(A)
        LV = L @ V
        D = LV @ np.diag(2.0 * self.P.damping_ratio * np.sqrt(np.maximum(eigval, 0.0))) @ LV.T
        return 0.5 * (D + D.T) + self.D0

    # ---------------------------------------------------------------- tank (A3)-(A6)

    def beta_r(self, x_t: float, v: float) -> float:
        P = self.P
        a = smooth_step(v, -P.delta_v, 0.0)
        b = smooth_step(x_t, 0.0, P.delta_t)
        c = smooth_step(v, 0.0, P.delta_v)
        d = smooth_step(x_t, P.x_bar - P.delta_t, P.x_bar)
        return (1.0 - a * (1.0 - b)) * (1.0 - a * (1.0 - c) * d)

    def tank_rate(self, x_t: float, dissipation: float, v: float) -> float:
        """(31) with mu of (32) and beta of (33), (A4)-(A5)."""
        P = self.P
        mu = 0.0 if x_t >= P.x_bar else 1.0 - smooth_step(x_t, P.x_bar - P.delta_t, P.x_bar)
        if (x_t >= P.x_bar and v <= 0.0) or (x_t <= 0.0 and v >= 0.0):
            beta = 0.0
        else:
            a = smooth_step(v, -P.delta_v, 0.0)
            b = smooth_step(x_t, 0.0, P.delta_t)
            c = smooth_step(v, 0.0, P.delta_v)
            d = smooth_step(x_t, P.x_bar - P.delta_t, P.x_bar)
            beta = 1.0 - a * (1.0 - b) - (1.0 - c) * d
        return mu / P.mu_c * dissipation - beta * v

    # ---------------------------------------------------------------- one step

    def step(
        self,
        dt: float,
        p: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        f_h: np.ndarray,
        lam: np.ndarray,
        c_x: np.ndarray,
    ) -> StepResult:
        P = self.P

        # 0. The segment's first cycle starts the clock, and this cycle's reference,
        # within the caps (controller.rs guided_step).
        if self.clock_unstarted:
            self.clock_unstarted = False
            cap = self.sigma_cap()
            if (P.ref_wrench_force > 0.0 or P.ref_wrench_torque > 0.0) and len(self.table_accel):
                self.wrench_cap = self.wrench_budget_cap(lam)
                self.wrench_cap_age = 0
                cap = min(cap, self.wrench_cap)
            if cap < self.tau_s / self.tau:
                self.tau = self.tau_s / max(cap, P.delta)

        # 1. DMP reference at the current state, phase rate s = 1/tau of this cycle.
        s = 1.0 / self.tau
        b = self.brackets()
        zw = np.concatenate((self.z, self.w_s))
        v_d = s * zw

        # 2. Errors (9)-(11).
        q_e = quat_positive(quat_mul(q, quat_conj(self.q_d)))
        x_err = np.concatenate((p - self.p_d, q_e[1:]))
        eta_e = q_e[0]

        # 3.-4. Synchronisation (8), plus the relative-speed term g_v (v~ . M v_d) /
        # (v_d . M v_d + M_p v_ref^2) with v~ = v - v'_d (v'_d needs no phase
        # acceleration) and the time-offset term, and the phase rate.
        w_p0 = quat_rotate(q_e, v_d[3:])
        v_err0 = v - np.concatenate((v_d[:3], w_p0))
        mv = self.m_sync * v_d
        reg = max(self.m_sync[0], self.m_sync[1], self.m_sync[2], 1e-12) * 0.01**2
        if P.sync_form == "time_offset":
            # The default form: 1 + (r_x x~ . M v_d + g_v v~ . M v_d) / (v_d . M v_d +
            # M_p v_ref^2), r_x the rate with fixtures or the one without; with fixtures
            # the person's force counts as a position lead c_f F_P.
            r_x = P.sync_offset_rate if P.fixtures_enabled else P.sync_offset_rate_free
            c_f = P.sync_force_compliance if P.fixtures_enabled else 0.0
            x_lead = x_err + np.concatenate((c_f * f_h[:3], np.zeros(3)))
            xi = 1.0 + (P.sync_speed_gain * float(v_err0 @ mv) + r_x * float(x_lead @ mv)) / (
                float(v_d @ mv) + reg
            )
        elif P.sync_form == "projection":
            # The time-offset law with the lead projected onto the learned path; with
            # fixtures the person's force and torque count as leads (c_f F_P, c_t tau_P).
            fix = P.fixtures_enabled
            r_x = P.sync_offset_rate if fix else P.sync_offset_rate_free
            c_f = P.sync_force_compliance if fix else 0.0
            c_t = P.sync_torque_compliance if fix else 0.0
            p_lead = p + c_f * f_h[:3]
            q_lead = quat_mul(quat_exp(0.5 * c_t * f_h[3:]), q)
            m_p = max(self.m_sync[0], self.m_sync[1], self.m_sync[2])
            lead = self.projected_lead(p_lead, q_lead, m_p * P.sync_projection_speed_ref**2)
            xi = 1.0 + r_x * lead + P.sync_speed_gain * float(v_err0 @ mv) / (float(v_d @ mv) + reg)
        else:
            # (8), plus the time-offset term w r_x (x~_in . M v_d) / (same), x~_in the part
            # of the error inside the deadband, w = 1 with fixtures, kappa without.
            xi = self.xi(x_err, v_d)
            r_x = P.sync_offset_rate * (1.0 if P.fixtures_enabled else self.kappa)
            if P.sync_speed_gain != 0.0 or r_x != 0.0:
                x_in = np.concatenate(
                    (
                        x_err[:3] - deadband(x_err[:3], P.deadband_position_m),
                        x_err[3:] - deadband(x_err[3:], math.sin(P.deadband_orientation_rad / 2.0)),
                    )
                )
                xi += (P.sync_speed_gain * float(v_err0 @ mv) + r_x * float(x_in @ mv)) / (float(v_d @ mv) + reg)
        s_dot = self.update_clock(xi, dt, lam)

        # 5. Reference acceleration, v'_d and its derivative (omega'_d = Q_e omega_d Q_e^-1).
        a_d = s_dot * zw + s * s * b
        w_p = quat_rotate(q_e, v_d[3:])
        w_p_dot = quat_rotate(q_e, a_d[3:]) + cross(v[3:], w_p)
        v_pd = np.concatenate((v_d[:3], w_p))
        a_pd = np.concatenate((a_d[:3], w_p_dot))
        v_err = v - v_pd

        # 6. Fixture (12)-(23).
        zeta = (x_err[:3] @ x_err[:3]) / self.m_p + max(1.0 - eta_e, 0.0) / self.m_o
        if 0.0 <= zeta <= 1.0:
            j_u = 30.0 * (zeta * (1.0 - zeta)) ** 2
        else:
            j_u = 0.0
        if P.fixtures_enabled and j_u > 0.0:
            f_v = -P.k_vf * j_u * self.m6 * x_err
        else:
            f_v = np.zeros(6)

        # Stiffness (24) and damping: D = sqrt(kappa) G(Lambda) + D_0, with
        # G = D_dd(K_max, Lambda) recomputed every damping_update_period cycles.
        k = self.kappa * np.array([P.k_t] * 3 + [P.k_r] * 3)
        if self.damping_age >= P.damping_update_period:
            k_max = np.array([P.k_t] * 3 + [P.k_r] * 3)
            self.G = self.damping(k_max, lam) - self.D0
            self.damping_age = 0
        self.damping_age += 1
        self.D = np.sqrt(max(self.kappa, 0.0)) * self.G + self.D0

        # 7. Power (34), beta_r (A6), the law (30).
        kx = k * x_err
        power = -(v_err @ kx) - self.kappa * (v_err @ f_v)
        beta_r = self.beta_r(self.x_t, power)
        d_v = self.D @ v_err
        f_tau = lam @ a_pd + c_x @ v_pd - d_v - beta_r * kx + (1.0 - self.kappa * beta_r) * f_v
        dissipation = v_err @ d_v

        # 8. Tank (31) and kappa (25)-(26), explicit Euler, projected.
        self.x_t = min(
            max(self.x_t + dt * self.tank_rate(self.x_t, dissipation, power), 0.0), P.x_bar
        )
        force = np.linalg.norm(f_h[:3]) + P.gamma_1 * np.linalg.norm(f_h[3:])
        error = np.linalg.norm(x_err[:3]) + P.gamma_2 * np.linalg.norm(x_err[3:])
        kappa_r = (self.kappa / P.f_r + P.f_min) * (
            1.0 - force**3 / P.lambda_2 - error / P.lambda_1
        )
        if self.kappa <= 0.0:
            kappa_r = max(kappa_r, 0.0)
        elif self.kappa >= 1.0:
            kappa_r = min(kappa_r, 0.0)
        self.kappa = min(max(self.kappa + dt * kappa_r, 0.0), 1.0)

        # 9. DMP advance at the rate of this cycle.
        h = dt * s
        self.z = self.z + h * b[:3]
        self.p_d = self.p_d + h * self.z
        self.w_s = self.w_s + h * b[3:]
        self.q_d = quat_mul(quat_exp(0.5 * h * self.w_s), self.q_d)
        self.x = self.x * math.exp(-self.alpha_x * h)

        return StepResult(
            f_tau=f_tau,
            kappa=self.kappa,
            x_t=self.x_t,
            tau=self.tau,
            xi=xi,
            zeta=zeta,
            beta_r=beta_r,
            power=power,
            x_err=x_err,
            v_pd=v_pd,
            a_pd=a_pd,
            f_v=f_v,
            phase=self.x,
        )
