//! The learned path as a table of the DMP's nominal rollout, and the lead of the robot
//! along it found by projection (the lead of [`SyncForm::Projection`]).
//!
//! ```text
//! lead = argmin_t  (x(t) - x_r)^T M (x(t) - x_r) + M_p v_ref^2 (t - t_now)^2 - t_now
//! ```
//!
//! `x(t)` is the DMP's pose at nominal time `t` (`t = -tau_s ln(x) / alpha_x` for the
//! phase `x`), `x_r` the robot's pose, the difference taken as in (9)-(11) (position, and
//! the vector part of the orientation error), `t_now` the nominal time of the current
//! phase. The search runs over a window of the table around `t_now`.
//!
//! # Why
//!
//! Every form of (8) measures the lead as `x~^T M v_d`: along the reference velocity at
//! the current phase. Where the demonstration passes a via point at rest, `v_d` vanishes
//! and with it the lead, whatever the person does. Fig. 8's task (a translation, a rest,
//! a pure rotation) shows the consequence: the DMP pauses at the rest (it was ahead and
//! waited for the person), `v_d` there points along the translation that just ended, the
//! person turns the tool by up to 60 deg, and the reference sees no lead in that
//! rotation until the next translation (measured, `benches/param_study.py
//! sync-comparison`: RMS orientation errors of 0.3-0.4 rad, no autonomy). The projection
//! looks at the path ahead, so the rotation that follows the rest counts as a lead as soon
//! as the person starts it.
//!
//! For a straight path at speed `v` the minimiser is `t_now + x~^T M v / (v^T M v + M_p
//! v_ref^2)`: the projection is the time-offset lead of [`crate::sync::xi_time_offset`],
//! extended to curved paths and rests, with the same regulariser (here a penalty on the
//! lead that also keeps the minimiser unique where the path rests).
//!
//! # The DMP path is a function of the phase alone
//!
//! With `dt' = s dt` (nominal time) the transformation systems (1)-(4) read the same for
//! any phase-rate profile `s(t)`: the reference passes the same poses at the same phase,
//! however the synchroniser speeds it up or slows it down. So one rollout at `tau = tau_s`
//! when the DMP is installed describes the path for the whole segment. The DMP of a
//! segment starts at the robot's pose, not the demonstration's; the table is rolled out
//! from the demonstration's start, and the difference (which the DMP's spring-damper
//! removes over the first part of the segment) is taken out by comparing the robot with
//! the table shifted by `reference(now) - table(t_now)`: with the robot on the reference
//! the lead is 0 exactly (up to the table's interpolation).
//!
//! # Cost
//!
//! The table holds one pose per [`PATH_TABLE_STEP_S`] of nominal time; the window spans
//! [`LEAD_WINDOW_BACK_S`] behind and [`LEAD_WINDOW_AHEAD_S`] ahead (126 entries). The
//! search runs outward from the current phase and stops in each direction at the first
//! entry whose penalty alone reaches the best cost so far: the same minimiser as a scan
//! of the whole window (tested against one), in a few entries while the robot is near
//! the path. Measured (criterion, `dmp/path_lead`, 3 mm and 0.05 rad off the path):
//! 169 ns, against 1.14 us for the whole window. The rollout runs when a DMP is installed
//! (outside the 1 kHz step), at 1 ms steps: 0.86 ms for the benchmark's 4 s segment
//! (`dmp/path_table`; the fit itself takes longer, BENCHMARKS.md).

use nalgebra::{Matrix6, Vector3, Vector6};

use crate::dmp::CartesianDmp;
use crate::quaternion::{self as quat, Quat};

/// Nominal time between two entries of the table, s.
pub const PATH_TABLE_STEP_S: f64 = 0.02;
/// Step of the rollout that fills the table, s (the demonstrations' own step).
pub const ROLLOUT_STEP_S: f64 = 0.001;
/// The table's capacity grows in blocks of this many entries (20 s of nominal time).
pub const CAPACITY_BLOCK: usize = 1000;
/// How far behind the current phase the lead is searched, s (nominal time).
pub const LEAD_WINDOW_BACK_S: f64 = 1.0;
/// How far ahead of the current phase the lead is searched, s (nominal time).
pub const LEAD_WINDOW_AHEAD_S: f64 = 1.5;

/// Limits on the reference's own acceleration for the speed cap of a [`PathTable`]
/// ([`PathTable::sigma_cap`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelLimits {
    /// Largest `sigma^2 |a_nom|` in translation, m/s^2 (infinite: no limit).
    pub lin: f64,
    /// Largest `sigma^2 |alpha_nom|` in rotation, rad/s^2 (infinite: no limit).
    pub ang: f64,
    /// `sigma_max` (the cap never exceeds it).
    pub sigma_max: f64,
    /// The rate at which the phase clock can slow down, `|d sigma / dt|`, 1/s.
    pub sigma_dot: f64,
}

impl AccelLimits {
    /// No cap below `sigma_max`.
    pub const NONE: Self = Self {
        lin: f64::INFINITY,
        ang: f64::INFINITY,
        sigma_max: f64::INFINITY,
        sigma_dot: 1.0,
    };

    /// The limits of `p` (`ref_accel_lin`, `ref_accel_ang`, 0 meaning none;
    /// `max_speedup`, `max_phase_accel`).
    #[must_use]
    pub fn from_params(p: &crate::params::Params) -> Self {
        Self {
            lin: limit_or_none(p.ref_accel_lin),
            ang: limit_or_none(p.ref_accel_ang),
            sigma_max: p.max_speedup,
            sigma_dot: p.max_phase_accel,
        }
    }
}

/// A limit parameter: 0 (or less) means none.
fn limit_or_none(v: f64) -> f64 {
    if v > 0.0 {
        v
    } else {
        f64::INFINITY
    }
}

/// The largest phase rate at which `sigma^2 a` stays within `limit`: `sqrt(limit / a)`,
/// infinite where `a` is 0.
fn allowed_rate(limit: f64, a: f64) -> f64 {
    if a > 0.0 {
        (limit / a).sqrt()
    } else {
        f64::INFINITY
    }
}

/// The DMP's nominal rollout, one pose per [`PATH_TABLE_STEP_S`], and the speed cap along
/// it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathTable {
    /// Positions, m.
    pub p: Vec<Vector3<f64>>,
    /// Orientations (unit quaternions, continuous sign).
    pub q: Vec<Quat>,
    /// Largest relative phase rate `sigma` at each entry ([`Self::sigma_cap`]).
    pub cap: Vec<f64>,
    /// The nominal acceleration (at `tau = tau_s`) from each entry to the next: the
    /// translational and the rotational part each taken at the rollout step where its
    /// norm is largest, `[a_lin; alpha]` (m/s^2, rad/s^2). For the wrench cap
    /// ([`Self::wrench_cap`]).
    pub accel: Vec<Vector6<f64>>,
    /// `tau_s` of the DMP, s.
    pub tau_s: f64,
    /// `alpha_x` of the DMP.
    pub alpha_x: f64,
}

impl PathTable {
    /// Rolls `dmp` out from its demonstration's start at `tau = tau_s` over
    /// `tau_s (1 + TAIL)` plus the gate (where it rests on its goal) and keeps one pose per
    /// [`PATH_TABLE_STEP_S`]. Allocates; call it when a DMP is installed, not in the step.
    #[must_use]
    pub fn from_dmp(dmp: &CartesianDmp) -> Self {
        Self::from_dmp_limited(dmp, &AccelLimits::NONE)
    }

    /// As [`Self::from_dmp`], with the speed cap of `limits` ([`Self::sigma_cap`]).
    #[must_use]
    pub fn from_dmp_limited(dmp: &CartesianDmp, limits: &AccelLimits) -> Self {
        let mut t = Self::default();
        t.refill(dmp, limits);
        t
    }

    /// As [`Self::from_dmp_limited`], reusing this table's memory: the capacity grows in
    /// blocks of [`CAPACITY_BLOCK`] entries, so re-fits of similar length do not allocate.
    ///
    /// The speed cap: at `sigma` the reference's own acceleration is `sigma^2 a_nom`
    /// (`a_nom` the nominal acceleration, `brackets / tau_s^2`, the largest over the
    /// rollout steps from one entry to the next), so entry `i` allows `sigma_allow_i =
    /// min(sigma_max, sqrt(lin / |a_nom_lin,i|), sqrt(ang / |a_nom_ang,i|))`. The clock
    /// slows down at `sigma_dot` at most and passes `h` of nominal time in at least
    /// `h / sigma_max` s, so to be within the allowance on reaching every later entry it
    /// must be within `cap_i = min(sigma_allow_i, cap_{i+1} + sigma_dot h / sigma_max)`
    /// (one backward pass).
    pub fn refill(&mut self, dmp: &CartesianDmp, limits: &AccelLimits) {
        let tau_s = dmp.tau_s;
        let span = tau_s * (1.0 + crate::dmp::TAIL + crate::dmp::GATE_WIDTH);
        let every = (PATH_TABLE_STEP_S / ROLLOUT_STEP_S).round().max(1.0) as usize;
        let dt = PATH_TABLE_STEP_S / every as f64;
        let n = (span / PATH_TABLE_STEP_S).ceil().max(1.0) as usize + 1;
        let (p, q, caps, accel) = (&mut self.p, &mut self.q, &mut self.cap, &mut self.accel);
        p.clear();
        q.clear();
        caps.clear();
        accel.clear();
        let capacity = n.div_ceil(CAPACITY_BLOCK) * CAPACITY_BLOCK;
        p.reserve_exact(capacity);
        q.reserve_exact(capacity);
        caps.reserve_exact(capacity);
        accel.reserve_exact(capacity);
        let mut st = dmp.start_state(
            Vector3::from(dmp.start_p),
            quat::positive(&Quat::from(dmp.start_q)),
        );
        let s = 1.0 / tau_s;
        let allow = |a_lin: f64, a_ang: f64| {
            let b = limits
                .sigma_max
                .min(allowed_rate(limits.lin, a_lin))
                .min(allowed_rate(limits.ang, a_ang));
            if b.is_nan() {
                limits.sigma_max
            } else {
                b
            }
        };
        p.push(st.p);
        q.push(st.q);
        for _ in 1..n {
            let (mut a_lin, mut a_ang) = (0.0_f64, 0.0_f64);
            let mut a_vec = Vector6::zeros();
            for _ in 0..every {
                let r = dmp.step(&mut st, dt, s, 0.0);
                let (l, g) = (r.a.fixed_rows::<3>(0).norm(), r.a.fixed_rows::<3>(3).norm());
                if l > a_lin {
                    a_lin = l;
                    a_vec
                        .fixed_rows_mut::<3>(0)
                        .copy_from(&r.a.fixed_rows::<3>(0));
                }
                if g > a_ang {
                    a_ang = g;
                    a_vec
                        .fixed_rows_mut::<3>(3)
                        .copy_from(&r.a.fixed_rows::<3>(3));
                }
            }
            // The allowance of the entry just left (the steps from it to this one).
            caps.push(allow(a_lin, a_ang));
            accel.push(a_vec);
            p.push(st.p);
            // Keep the sign continuous (the exponential map does; this guards the table).
            let last = q[q.len() - 1];
            q.push(if st.q.dot(&last) < 0.0 { -st.q } else { st.q });
        }
        // The last entry: the path rests on its goal beyond it.
        let (r, _) = dmp.reference(&st, s, 0.0);
        caps.push(allow(
            r.a.fixed_rows::<3>(0).norm(),
            r.a.fixed_rows::<3>(3).norm(),
        ));
        accel.push(r.a);
        let slack = Self::slack(limits);
        for i in (0..caps.len().saturating_sub(1)).rev() {
            caps[i] = caps[i].min(caps[i + 1] + slack);
        }
        self.tau_s = tau_s;
        self.alpha_x = dmp.alpha_x;
    }

    /// How much the phase rate can fall from one entry to the next: the clock slows down
    /// at `sigma_dot` at most and passes an entry's `h` of nominal time in at least
    /// `h / sigma_max` s.
    fn slack(limits: &AccelLimits) -> f64 {
        if limits.sigma_max.is_finite() {
            limits.sigma_dot * PATH_TABLE_STEP_S / limits.sigma_max
        } else {
            f64::INFINITY
        }
    }

    /// The speed cap of a wrench budget at phase `x`, for the task-space inertia `lambda`
    /// of now: the largest `sigma` such that the feedforward of the reference's own
    /// acceleration, `Lambda_x sigma^2 a_nom`, stays within `force` (N) and `torque`
    /// (N m) at every entry ahead that the clock could not slow down for in time.
    ///
    /// ```text
    /// allow_j = min( sqrt(force / |[Lambda_x a_nom,j]_lin|), sqrt(torque / |[Lambda_x a_nom,j]_ang|) )
    /// cap(x)  = min_{j >= u(x)} ( allow_j + slack (j - u(x)) ),   slack = sigma_dot h / sigma_max
    /// ```
    ///
    /// `u(x)` the table index of the phase. This is the backward pass of
    /// [`Self::refill`] evaluated at run time, because `Lambda_x` is known only then
    /// (the configuration along a path is not the demonstration's when the robot is off
    /// it); `Lambda_x` of now stands in for the `Lambda_x` ahead. The scan stops where the
    /// slack alone reaches the best cap (at most `sigma_max / slack` entries: 113 at the
    /// defaults). The clock's own acceleration term `sigma-dot v_nom` is not in this cap
    /// (where the phase-acceleration bound is relaxed, the controller gives it what the
    /// reference's present acceleration leaves of the budget,
    /// [`crate::sync::wrench_phase_accel_bound`], down to `max_phase_accel`), nor the
    /// Coriolis term `C_x v`: leave them a margin. `infinity` for an empty table or no budget.
    #[must_use]
    pub fn wrench_cap(
        &self,
        x: f64,
        lambda: &Matrix6<f64>,
        force: f64,
        torque: f64,
        limits: &AccelLimits,
    ) -> f64 {
        let n = self.accel.len();
        if n == 0 || !(force.is_finite() || torque.is_finite()) {
            return f64::INFINITY;
        }
        let slack = Self::slack(limits);
        let u = (self.nominal_time(x) / PATH_TABLE_STEP_S).clamp(0.0, (n - 1) as f64);
        let mut best = limits.sigma_max;
        let mut j = u.floor() as usize;
        while j < n {
            let d = slack * (j as f64 - u).max(0.0);
            if !(d < best) {
                break;
            }
            let w = lambda * self.accel[j];
            let allow = allowed_rate(force, w.fixed_rows::<3>(0).norm())
                .min(allowed_rate(torque, w.fixed_rows::<3>(3).norm()));
            if allow + d < best {
                best = allow + d;
            }
            j += 1;
        }
        if best.is_nan() {
            limits.sigma_max
        } else {
            best
        }
    }

    /// [`Self::wrench_cap`] with the budget and limits of `p` (`ref_wrench_force`,
    /// `ref_wrench_torque`, 0 meaning none; `max_speedup`, `max_phase_accel`).
    #[must_use]
    pub fn wrench_budget_cap(
        &self,
        x: f64,
        lambda: &Matrix6<f64>,
        p: &crate::params::Params,
    ) -> f64 {
        self.wrench_cap(
            x,
            lambda,
            limit_or_none(p.ref_wrench_force),
            limit_or_none(p.ref_wrench_torque),
            &AccelLimits::from_params(p),
        )
    }

    /// The largest relative phase rate at phase `x` (linear interpolation of the cap,
    /// clamped to the table; infinite for an empty table): the clock's target is kept
    /// at or below it, so the reference's own acceleration `sigma^2 a_nom` stays within
    /// the limits the table was filled with, here and (slowing down in time) ahead.
    #[must_use]
    pub fn sigma_cap(&self, x: f64) -> f64 {
        let n = self.cap.len();
        if n == 0 {
            return f64::INFINITY;
        }
        let u = (self.nominal_time(x) / PATH_TABLE_STEP_S).clamp(0.0, (n - 1) as f64);
        let i = (u.floor() as usize).min(n - 1);
        let j = (i + 1).min(n - 1);
        let w = u - i as f64;
        self.cap[i] * (1.0 - w) + self.cap[j] * w
    }

    /// Nominal time of the phase `x`: `-tau_s ln(x) / alpha_x`, s.
    #[inline]
    #[must_use]
    pub fn nominal_time(&self, x: f64) -> f64 {
        -self.tau_s * x.max(1e-300).ln() / self.alpha_x
    }

    /// Table pose at nominal time `t` (linear interpolation, normalised), clamped to the
    /// table.
    #[must_use]
    pub fn pose_at(&self, t: f64) -> (Vector3<f64>, Quat) {
        let n = self.p.len();
        if n == 0 {
            return (Vector3::zeros(), quat::identity());
        }
        let u = (t / PATH_TABLE_STEP_S).clamp(0.0, (n - 1) as f64);
        let i = (u.floor() as usize).min(n - 1);
        let j = (i + 1).min(n - 1);
        let w = u - i as f64;
        let p = self.p[i] * (1.0 - w) + self.p[j] * w;
        let q = self.q[i] * (1.0 - w) + self.q[j] * w;
        let nq = q.norm();
        (p, if nq > 0.0 { q / nq } else { self.q[i] })
    }

    /// The robot's lead along the path, s of nominal time (positive: ahead), for the
    /// current phase `x`, the current reference pose `(p_ref, q_ref)` and the robot's
    /// pose `(p, q)`; `m` is the diagonal of `M`, `reg` the penalty `M_p v_ref^2` per s^2.
    /// Allocation-free; 0 for an empty table.
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn lead(
        &self,
        x: f64,
        p_ref: &Vector3<f64>,
        q_ref: &Quat,
        p: &Vector3<f64>,
        q: &Quat,
        m: &[f64; 6],
        reg: f64,
    ) -> f64 {
        let n = self.p.len();
        if n < 3 {
            return 0.0;
        }
        // Past the table's end the path rests on its goal: times beyond it are all the
        // same pose, so the lead is measured from the end (else a phase that has run past
        // it reads as the robot lagging, and a DMP waiting for the robot would never end).
        let t_end = (n - 1) as f64 * PATH_TABLE_STEP_S;
        let t_now = self.nominal_time(x).min(t_end);
        // The robot shifted by the table's offset from the reference at t_now.
        let (p_tab, q_tab) = self.pose_at(t_now);
        let p_r = p - (p_ref - p_tab);
        // q_ref = dq * q_tab  =>  the robot in the table's frame is dq^-1 * q.
        let dq = quat::mul(q_ref, &quat::conj(&q_tab));
        let q_r = quat::mul(&quat::conj(&dq), q);
        let h = PATH_TABLE_STEP_S;
        let t_clamped = t_now.max(0.0);
        let lo = ((t_clamped - LEAD_WINDOW_BACK_S) / h).floor().max(0.0) as usize;
        let hi = (((t_clamped + LEAD_WINDOW_AHEAD_S) / h).ceil() as usize).min(n - 1);
        // Equal orientation weights (M_6, or 0 for position-only): |eps|^2 of the error
        // q_r * q_i^-1 is 1 - (q_r . q_i)^2, no product needed.
        let iso = m[3] == m[4] && m[4] == m[5];
        let cost = |i: usize| -> f64 {
            let dp = p_r - self.p[i];
            let qi = &self.q[i];
            let e_o = if iso {
                let d = q_r.dot(qi);
                m[3] * (1.0 - d * d).max(0.0)
            } else {
                // Vector part of q_r * q_i^-1, the error of (10)-(11) (sign-free: squared).
                let e = quat::eps(&quat::mul(&q_r, &quat::conj(qi)));
                m[3] * e[0] * e[0] + m[4] * e[1] * e[1] + m[5] * e[2] * e[2]
            };
            let dt = i as f64 * h - t_now;
            m[0] * dp[0] * dp[0] + m[1] * dp[1] * dp[1] + m[2] * dp[2] * dp[2] + e_o + reg * dt * dt
        };
        // Outward from the current phase; an entry whose penalty alone reaches the best
        // cost so far cannot win, nor can any farther one: the same minimiser as a scan
        // of the whole window, in a few entries when the robot is near the path.
        let i_now = ((t_clamped / h).round() as usize).clamp(lo, hi);
        let mut best = (i_now, cost(i_now));
        let penalty = |i: usize| {
            let dt = i as f64 * h - t_now;
            reg * dt * dt
        };
        scan_outward((i_now + 1)..=hi, &mut best, &penalty, &cost);
        scan_outward((lo..i_now).rev(), &mut best, &penalty, &cost);
        let lead = refine(best.0, best.1, n, &cost) - t_now;
        if lead.is_finite() {
            lead
        } else {
            0.0
        }
    }
}

/// Time (s) of the minimum of the parabola through table entry `best` (cost `best_c`) and
/// its neighbours, within half a step of the entry.
#[inline]
fn refine(best: usize, best_c: f64, n: usize, cost: &impl Fn(usize) -> f64) -> f64 {
    let h = PATH_TABLE_STEP_S;
    let mut t_best = best as f64 * h;
    if best > 0 && best < n - 1 {
        let (c0, c2) = (cost(best - 1), cost(best + 1));
        let curv = c0 - 2.0 * best_c + c2;
        if curv > 0.0 {
            t_best += h * (0.5 * (c0 - c2) / curv).clamp(-0.5, 0.5);
        }
    }
    t_best
}

/// Scans `entries` in order, keeping the cheapest in `best`, and stops at the first whose
/// penalty alone reaches the best cost (the penalty grows along the scan, the cost is at
/// least the penalty: no later entry can win).
#[inline]
fn scan_outward(
    entries: impl Iterator<Item = usize>,
    best: &mut (usize, f64),
    penalty: &impl Fn(usize) -> f64,
    cost: &impl Fn(usize) -> f64,
) {
    for i in entries {
        if penalty(i) >= best.1 {
            break;
        }
        let c = cost(i);
        if c < best.1 {
            *best = (i, c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    /// 3 s straight reach at rest-to-rest minimum jerk, 0.3 m along x, then a 2 s pure
    /// rotation of 1 rad about z (the path rests in between), at 1 kHz.
    fn reach_then_turn() -> (Vec<f64>, Vec<Vector3<f64>>, Vec<Quat>) {
        let mj = |s: f64| {
            let s = s.clamp(0.0, 1.0);
            10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)
        };
        let n = 5001;
        let mut t = Vec::with_capacity(n);
        let mut p = Vec::with_capacity(n);
        let mut q = Vec::with_capacity(n);
        for k in 0..n {
            let tk = k as f64 * 1e-3;
            t.push(tk);
            p.push(Vector3::new(0.5 + 0.3 * mj(tk / 3.0), 0.0, 0.4));
            let a = 1.0 * mj((tk - 3.0) / 2.0);
            q.push(Quat::new((a / 2.0).cos(), 0.0, 0.0, (a / 2.0).sin()));
        }
        (t, p, q)
    }

    fn fitted() -> (CartesianDmp, PathTable) {
        let (t, p, q) = reach_then_turn();
        let mut prm = Params::default();
        prm.n_kernels = 50;
        let dmp = CartesianDmp::fit(&prm, &t, &p, &q).unwrap();
        let table = PathTable::from_dmp(&dmp);
        (dmp, table)
    }

    /// Drives the fitted DMP with a clock that always wants `sigma_max` (xi huge), capped
    /// by `table` (if given); returns the largest `sigma^2 |a_nom|` (the reference's own
    /// acceleration, without the phase-acceleration term), translation and rotation, and
    /// the smallest sigma once it has first reached sigma_max.
    fn drive(dmp: &CartesianDmp, table: Option<&PathTable>, p: &Params) -> (f64, f64, f64) {
        let cap = |x: f64| table.map_or(f64::INFINITY, |t| t.sigma_cap(x));
        drive_with(dmp, p, table.is_some(), cap, &Matrix6::identity())
    }

    /// Drives the fitted DMP with a clock that always wants `sigma_max`, capped by `cap`
    /// (of the phase); returns the largest force and torque parts of `weight a` (`a` the
    /// reference's own acceleration) and the smallest sigma once it has first reached
    /// sigma_max. With `stop`, it ends at `tau_s` of nominal time.
    fn drive_with(
        dmp: &CartesianDmp,
        p: &Params,
        stop: bool,
        cap: impl Fn(f64) -> f64,
        weight: &Matrix6<f64>,
    ) -> (f64, f64, f64) {
        let mut st = dmp.start_state(Vector3::from(dmp.start_p), Quat::from(dmp.start_q));
        let mut clock = crate::sync::PhaseClock::new(dmp.tau_s);
        let (mut a_lin, mut a_ang) = (0.0_f64, 0.0_f64);
        let mut slowest = f64::INFINITY;
        let mut reached = false;
        for _ in 0..20_000 {
            clock.update_capped(1e6, 1e-3, p, p.max_phase_accel, cap(st.x));
            let s = clock.rate();
            let (r, _) = dmp.reference(&st, s, 0.0);
            let w = weight * r.a;
            a_lin = a_lin.max(w.fixed_rows::<3>(0).norm());
            a_ang = a_ang.max(w.fixed_rows::<3>(3).norm());
            reached |= clock.sigma() >= p.max_speedup - 1e-9;
            if reached {
                slowest = slowest.min(clock.sigma());
            }
            let _ = dmp.step(&mut st, 1e-3, s, 0.0);
            if stop && -dmp.tau_s * st.x.ln() / dmp.alpha_x > dmp.tau_s {
                break;
            }
        }
        (a_lin, a_ang, slowest)
    }

    #[test]
    fn the_speed_cap_keeps_the_reference_acceleration_within_its_limits() {
        // A DMP catching up at sigma_max runs its path at sigma_max^2 times its own
        // acceleration; with the cap it slows down ahead of the fast parts and stays
        // within the limits (here set below that, at 60 % of the uncapped peaks).
        let (dmp, _) = fitted();
        let p = Params::default();
        let (free_lin, free_ang, _) = drive(&dmp, None, &p);
        let limits = AccelLimits {
            lin: 0.6 * free_lin,
            ang: 0.6 * free_ang,
            sigma_max: p.max_speedup,
            sigma_dot: p.max_phase_accel,
        };
        let table = PathTable::from_dmp_limited(&dmp, &limits);
        let (a_lin, a_ang, slowest) = drive(&dmp, Some(&table), &p);
        // Within the limits (1 % for the table's 20 ms blocks and the rollout step).
        assert!(
            a_lin <= 1.01 * limits.lin,
            "translation {a_lin} > {}",
            limits.lin
        );
        assert!(
            a_ang <= 1.01 * limits.ang,
            "rotation {a_ang} > {}",
            limits.ang
        );
        // The cap acted: the clock slowed down from sigma_max on the way.
        assert!(slowest < 0.95 * p.max_speedup, "slowest sigma {slowest}");
        // Limits above the path's own peaks leave sigma_max everywhere.
        let loose = AccelLimits {
            lin: 2.0 * free_lin,
            ang: 2.0 * free_ang,
            ..limits
        };
        let table = PathTable::from_dmp_limited(&dmp, &loose);
        assert!(table.cap.iter().all(|&c| c == p.max_speedup));
        // No limits: no cap.
        assert!(PathTable::from_dmp(&dmp).sigma_cap(0.5).is_infinite());
    }

    /// [`drive_with`] capped by the wrench budget of `table` for `lambda` (recomputed every
    /// step); the force and torque parts of `Lambda sigma^2 a_nom`.
    fn drive_wrench(
        dmp: &CartesianDmp,
        table: &PathTable,
        lambda: &Matrix6<f64>,
        budget: (f64, f64),
        p: &Params,
    ) -> (f64, f64, f64) {
        let limits = AccelLimits::from_params(p);
        let cap = |x: f64| table.wrench_cap(x, lambda, budget.0, budget.1, &limits);
        drive_with(dmp, p, true, cap, lambda)
    }

    /// A task-space inertia with the coupling of a real arm's: SPD, off-diagonal blocks.
    fn coupled_lambda() -> Matrix6<f64> {
        let a = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 - 0.2);
        a * a.transpose() + Matrix6::from_diagonal(&Vector6::new(3.0, 3.0, 3.0, 0.3, 0.3, 0.3))
    }

    #[test]
    fn the_wrench_cap_keeps_the_feedforward_within_its_budget() {
        // The reference's own acceleration times Lambda_x stays within the budget (set
        // at 60 % of the uncapped peaks) with a coupled Lambda_x; the cap acts; a budget
        // above the peaks leaves sigma_max.
        let (dmp, table) = fitted();
        let p = Params::default();
        let lambda = coupled_lambda();
        let (free_f, free_t, _) =
            drive_wrench(&dmp, &table, &lambda, (f64::INFINITY, f64::INFINITY), &p);
        assert!(free_f > 0.0 && free_t > 0.0);
        let budget = (0.6 * free_f, 0.6 * free_t);
        let (f, t, slowest) = drive_wrench(&dmp, &table, &lambda, budget, &p);
        // Within the budget (2 % for the table's 20 ms blocks: each entry keeps the
        // largest acceleration of its block per part, not of their combination).
        assert!(f <= 1.02 * budget.0, "force {f} > {}", budget.0);
        assert!(t <= 1.02 * budget.1, "torque {t} > {}", budget.1);
        assert!(slowest < 0.95 * p.max_speedup, "slowest sigma {slowest}");
        // A heavier arm (4 Lambda) halves the cap where it binds: same budget, same wrench.
        let (f4, t4, _) = drive_wrench(&dmp, &table, &(lambda * 4.0), budget, &p);
        assert!(f4 <= 1.02 * budget.0 && t4 <= 1.02 * budget.1, "{f4} {t4}");
        let x = (-dmp.alpha_x * 0.3).exp();
        let limits = AccelLimits::from_params(&p);
        let c1 = table.wrench_cap(x, &lambda, budget.0 * 1e-6, budget.1 * 1e-6, &limits);
        let c4 = table.wrench_cap(
            x,
            &(lambda * 4.0),
            budget.0 * 1e-6,
            budget.1 * 1e-6,
            &limits,
        );
        assert!((c4 - 0.5 * c1).abs() <= 1e-12 * c1, "{c1} {c4}");
        // A budget above the peaks at sigma_max leaves sigma_max.
        let loose = (10.0 * free_f, 10.0 * free_t);
        for k in 0..50 {
            let x = (-dmp.alpha_x * k as f64 / 50.0).exp();
            assert_eq!(
                table.wrench_cap(x, &lambda, loose.0, loose.1, &limits),
                p.max_speedup
            );
        }
        // No table: no cap.
        let empty = PathTable::default();
        assert!(empty
            .wrench_cap(0.5, &lambda, 1.0, 1.0, &limits)
            .is_infinite());
    }

    #[test]
    fn with_unit_inertia_the_wrench_cap_is_the_acceleration_cap() {
        // Lambda = I: the run-time pass equals the install-time pass of refill with the
        // same limits (force = lin, torque = ang), at every phase.
        let (dmp, _) = fitted();
        let p = Params::default();
        let limits = AccelLimits {
            lin: 0.05,
            ang: 0.2,
            sigma_max: p.max_speedup,
            sigma_dot: p.max_phase_accel,
        };
        let table = PathTable::from_dmp_limited(&dmp, &limits);
        let eye = Matrix6::identity();
        // Just past each entry (at an entry itself the rounding of ln decides which of
        // two neighbouring intervals the phase is in).
        let mut bound = 0;
        for i in 0..table.cap.len() - 1 {
            let u = i as f64 + 1e-7;
            let x = (-dmp.alpha_x * u * PATH_TABLE_STEP_S / dmp.tau_s).exp();
            let run_time = table.wrench_cap(x, &eye, limits.lin, limits.ang, &limits);
            let install = table.sigma_cap(x);
            assert!(
                (run_time - install).abs() <= 1e-6,
                "entry {i}: {run_time} vs {install}"
            );
            bound += usize::from(install < p.max_speedup);
        }
        // The limits bind on part of the path.
        assert!(bound > 10, "{bound} entries capped");
    }

    #[test]
    fn table_follows_the_dmp_at_any_phase_rate() {
        // The reference driven at a varying phase rate passes the table's poses at the
        // same phase (the path is a function of the phase alone).
        let (dmp, table) = fitted();
        let mut st = dmp.start_state(Vector3::from(dmp.start_p), Quat::from(dmp.start_q));
        let mut worst_p: f64 = 0.0;
        let mut worst_q: f64 = 0.0;
        for k in 0..8000 {
            let sigma = 1.0 + 0.5 * (k as f64 * 1e-3 * 2.0).sin();
            let _ = dmp.step(&mut st, 1e-3, sigma / dmp.tau_s, 0.0);
            let (pt, qt) = table.pose_at(table.nominal_time(st.x));
            worst_p = worst_p.max((pt - st.p).norm());
            worst_q = worst_q.max(quat::angle_between(&qt, &st.q));
        }
        assert!(worst_p < 2e-4, "position {worst_p}");
        assert!(worst_q < 2e-3, "orientation {worst_q}");
    }

    #[test]
    fn lead_is_zero_on_the_reference_and_matches_the_linear_form_along_a_straight_path() {
        let (_, table) = fitted();
        let m = Params::default().m6();
        let reg = m[0] * 1e-4;
        // Mid-reach (1.5 s): speed 1.875 * 0.3 / 3 = 0.1875 m/s along x.
        let x = (-1.5 / table.tau_s * table.alpha_x).exp();
        let (pr, qr) = table.pose_at(1.5);
        let on = table.lead(x, &pr, &qr, &pr, &qr, &m, reg);
        assert!(on.abs() < 1e-4, "{on}");
        // 3 mm ahead: 16 ms by the linear form.
        let v = 0.1875;
        let ahead = pr + Vector3::new(0.003, 0.0, 0.0);
        let lin = 0.003 * m[0] * v / (m[0] * v * v + reg);
        let got = table.lead(x, &pr, &qr, &ahead, &qr, &m, reg);
        assert!((got - lin).abs() < 0.1 * lin, "{got} vs {lin}");
        let behind = pr - Vector3::new(0.003, 0.0, 0.0);
        assert!(table.lead(x, &pr, &qr, &behind, &qr, &m, reg) < -0.5 * lin);
        // Across the path: no lead.
        let across = pr + Vector3::new(0.0, 0.01, 0.0);
        assert!(table.lead(x, &pr, &qr, &across, &qr, &m, reg).abs() < 1e-3);
        // An offset of the reference from the table (the DMP started elsewhere) cancels.
        let off = Vector3::new(0.0, 0.004, -0.002);
        let on_off = table.lead(x, &(pr + off), &qr, &(pr + off), &qr, &m, reg);
        assert!(on_off.abs() < 1e-4, "{on_off}");
    }

    #[test]
    fn the_pruned_search_finds_the_minimiser_of_the_whole_window() {
        // Brute force over the window (same cost, no pruning) against lead(), at robot
        // poses from on the path to 5 cm and 0.5 rad off it, all along the segment.
        let (_, table) = fitted();
        let m = Params::default().m6();
        let reg = m[0] * 0.06 * 0.06;
        let h = PATH_TABLE_STEP_S;
        let n = table.p.len();
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for k in 0..400 {
            let t_now = 5.5 * (k as f64) / 400.0;
            let x = (-t_now / table.tau_s * table.alpha_x).exp();
            let (pr, qr) = table.pose_at(t_now);
            let scale = [0.0, 0.002, 0.01, 0.05][k % 4];
            let p = pr + Vector3::new(rnd(), rnd(), rnd()) * scale;
            let turn = Vector3::new(rnd(), rnd(), rnd()) * (scale * 10.0);
            let q = quat::mul(&quat::exp(&turn), &qr);
            let got = table.lead(x, &pr, &qr, &p, &q, &m, reg);
            // Brute force: every entry of the window (the reference is on the table here).
            let lo = ((t_now - LEAD_WINDOW_BACK_S) / h).floor().max(0.0) as usize;
            let hi = (((t_now + LEAD_WINDOW_AHEAD_S) / h).ceil() as usize).min(n - 1);
            let cost = |i: usize| {
                let d = p - table.p[i];
                let e = quat::eps(&quat::mul(&q, &quat::conj(&table.q[i])));
                let dt = i as f64 * h - t_now;
                m[0] * d.norm_squared() + m[3] * e.norm_squared() + reg * dt * dt
            };
            let best = (lo..=hi)
                .min_by(|&a, &b| cost(a).partial_cmp(&cost(b)).unwrap())
                .unwrap();
            // The same parabola as lead() (what is under test is the search).
            let want = refine(best, cost(best), n, &cost) - t_now;
            assert!(
                (got - want).abs() < 1e-9,
                "t {t_now}, scale {scale}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn past_the_tables_end_the_robot_on_the_goal_does_not_lag() {
        // The phase runs on past tau_s (1 + TAIL + GATE_WIDTH): the robot at the reference
        // (the goal) has lead 0, so the synchroniser does not pause the DMP there.
        let (_, table) = fitted();
        let m = Params::default().m6();
        let end = (table.p.len() - 1) as f64 * PATH_TABLE_STEP_S;
        for over in [0.0, 0.1, 1.0, 10.0] {
            let x = (-(end + over) / table.tau_s * table.alpha_x).exp();
            let (pg, qg) = table.pose_at(end + over);
            let lead = table.lead(x, &pg, &qg, &pg, &qg, &m, m[0] * 0.0036);
            assert!(lead.abs() < 1e-3, "{over} s past the end: lead {lead}");
        }
    }

    #[test]
    fn a_rotation_after_a_rest_counts_as_a_lead() {
        // The reference rests at the end of the reach (3 s); the person has started the
        // turn (0.2 rad). The linear form sees nothing: v_d is 0 there. The projection
        // finds the turn ahead.
        let (_, table) = fitted();
        let m = Params::default().m6();
        let reg = m[0] * 1e-4;
        let x = (-3.0 / table.tau_s * table.alpha_x).exp();
        let (pr, qr) = table.pose_at(3.0);
        let turned = quat::mul(&Quat::new(0.1f64.cos(), 0.0, 0.0, 0.1f64.sin()), &qr);
        let lead = table.lead(x, &pr, &qr, &pr, &turned, &m, reg);
        // 0.2 rad of the minimum-jerk turn of 1 rad in 2 s is reached after about 0.6 s.
        assert!(lead > 0.4 && lead < 0.9, "{lead}");
        // Turned the other way: not ahead.
        let back = quat::mul(&Quat::new(0.1f64.cos(), 0.0, 0.0, -0.1f64.sin()), &qr);
        assert!(table.lead(x, &pr, &qr, &pr, &back, &m, reg) < 0.05);
        // With the orientation weights at 0 (position-only synchronisation) it is not seen.
        let m_pos = [m[0], m[1], m[2], 0.0, 0.0, 0.0];
        assert!(table.lead(x, &pr, &qr, &pr, &turned, &m_pos, reg).abs() < 0.05);
    }
}
