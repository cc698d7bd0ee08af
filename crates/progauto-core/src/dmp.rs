//! Cartesian Dynamic Movement Primitive: position (1)-(2) and orientation (3)-(4)
//! transformation systems driven by one canonical system (6), forcing terms of `N`
//! Gaussian kernels (appendix A), fitted by locally weighted regression.
//!
//! With the phase rate `s = 1/tau` (see [`crate::sync`]) the systems read
//!
//! ```text
//! z-dot   = s (alpha_y (beta_y (g - p_d) - z) + f_p(x))              (1)
//! p_d-dot = s z                                                      (2)
//! w_s-dot = s (alpha_y (beta_y 2 log(Q_g * Q_d^-1) - w_s) + f_o(x))   (3)
//! Q_d-dot = s/2 J_Q(Q_d) w_s,   omega_d = s w_s                       (4)
//! x-dot   = -s alpha_x x                                             (6)
//! ```
//!
//! # Choices the paper leaves open
//!
//! * **Scaling.** The forcing terms are kept in absolute units: `D_p` and `D_o` are fixed
//!   at training (equivalently `D_p = D_o = I` with the weights in m/s^2 and rad/s^2). The
//!   printed `D_p = diag(g - p_0)` mirrors or magnifies the learned detour when the start
//!   moves a few millimetres along an axis on which start and goal nearly coincide (the
//!   normal case in pick-and-place); fixed scaling keeps the learned shape, and the test
//!   `start_offset_keeps_detour` checks a 5 mm offset on a flat axis.
//! * **Gate.** At `t = tau_s` the phase is still `exp(-alpha_x) = 0.37`. Beyond it the
//!   forcing term is multiplied by a quintic smooth step of the normalised time
//!   `u = -ln(x)/alpha_x` that falls from 1 at `u = 1` to 0 at `u = 1 + GATE_WIDTH`, so the
//!   DMP settles on its goal instead of drifting with the last kernel's weight. The gate is
//!   1 during the demonstrated motion, so it does not change the fit.
//! * **Kernel sum.** Only the kernels within a window around `x` are evaluated (the rest
//!   are below 1e-25 of the nearest); the normalised sum is guarded against `0/0`.
//! * **Integration.** Semi-implicit Euler for `(z, p_d)` and `(w_s, Q_d)`, with `Q_d`
//!   advanced by the exponential map (A1) using the updated `w_s`, and the phase integrated
//!   exactly (`x <- x exp(-alpha_x s dt)`). The fit is *discrete-consistent*: the target
//!   forcing term at each sample is the one for which this integrator, run at the
//!   demonstration's own time steps with `tau = tau_s`, reproduces the demonstration
//!   exactly; what remains is the kernel approximation. Measured on the 6 s, 1 kHz test
//!   demonstration of this module (0.5 m reach, 10 cm detour, 60 deg rotation;
//!   `cargo test -p progauto-core --release -- --ignored --nocapture error_curve`):
//!
//! ```text
//!   N    RMS pos (um)  max pos (um)  RMS rot (mrad)
//!   10        735.32       1968.78          0.2307
//!   20         17.58         53.95          0.0184
//!   30          3.57          9.33          0.0051
//!   40          1.54          3.78          0.0023
//!   50          0.87          1.98          0.0013
//!   70          0.39          0.83          0.0006
//!  100          0.18          0.36          0.0003
//!  150          0.08          0.15          0.0001
//! ```
//!
//!   (kernel overlap 0.5, four LWR passes). The error falls as about N^-3 up to N = 30 and
//!   flattens after: `N = 30` is 14x inside the 50 um / 0.5 mrad budget of the issue, at
//!   11 kernels evaluated per step (the window is in kernels, so the step's cost does not
//!   grow with N). The default is `N = 40`, from a second curve: re-learning a segment
//!   modified by a push (the issue's 5 mm between the re-fitted path and the modified
//!   execution; a 6.6 s segment whose detour starts within 0.2 s) needs the finer
//!   resolution. `python benches/param_study.py modification '{"n_kernels": N}' --seeds 5`:
//!   30 kernels 4.2-5.5 mm (2 of 5 over), 40 kernels 1.6-3.5 mm (45 kernels, with the
//!   earlier, softer finger servo of the shipped arm: 2.2-2.8 mm). One plain LWR pass (no backfitting) gave
//!   677 um at N = 50 and 75 um at N = 150 on the same demonstration; explicit Euler with
//!   continuous-time targets costs about 60 um on its own (DESIGN.md). The fit's cost is
//!   in BENCHMARKS.md.

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, Error, Result};
use crate::params::{Params, MAX_KERNELS};
use crate::quaternion::{self as quat, Quat};

/// Width of the forcing-term gate in normalised time beyond `tau_s`.
pub const GATE_WIDTH: f64 = 0.05;
/// Fewest samples a demonstration must have.
pub const MIN_SAMPLES: usize = 10;
/// Passes of locally weighted regression (the first on the targets, the others on the
/// residual of the model so far).
pub const LWR_PASSES: usize = 4;
/// Length of the resting tail added to the fit, as a fraction of `tau_s`.
pub const TAIL: f64 = 0.1;

/// State of the DMP's integrators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpState {
    /// `p_d`, m.
    pub p: Vector3<f64>,
    /// `z = tau p_d-dot`, m.
    pub z: Vector3<f64>,
    /// `Q_d`, unit quaternion `[w, x, y, z]`.
    pub q: Quat,
    /// `omega_s = tau omega_d`, rad.
    pub w_s: Vector3<f64>,
    /// Phase `x` of (6), dimensionless, 1 at the start.
    pub x: f64,
}

impl DmpState {
    /// At the pose `(p, q)` moving with the twist `v = [p-dot; omega]` (world frame),
    /// for a DMP of nominal duration `tau_s`, phase 1 (`z = tau_s p-dot`,
    /// `w_s = tau_s omega`).
    #[must_use]
    pub fn moving(p: Vector3<f64>, q: Quat, v: &Vector6<f64>, tau_s: f64) -> Self {
        Self {
            p,
            z: Vector3::new(v[0], v[1], v[2]) * tau_s,
            q,
            w_s: Vector3::new(v[3], v[4], v[5]) * tau_s,
            x: 1.0,
        }
    }

    /// At rest at the pose `(p, q)`, phase 1.
    #[must_use]
    pub fn at_rest(p: Vector3<f64>, q: Quat) -> Self {
        Self {
            p,
            z: Vector3::zeros(),
            q,
            w_s: Vector3::zeros(),
            x: 1.0,
        }
    }
}

/// The reference the DMP produces at its current state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// `p_d`, m.
    pub p: Vector3<f64>,
    /// `Q_d`.
    pub q: Quat,
    /// `v_d = [p_d-dot; omega_d]`, m/s and rad/s (world frame).
    pub v: Vector6<f64>,
    /// `v_d-dot`, m/s^2 and rad/s^2, including the phase-rate term `s-dot [z; w_s]`.
    pub a: Vector6<f64>,
}

/// A fitted Cartesian DMP of one task segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartesianDmp {
    /// `alpha_y` used in (1), (3).
    pub alpha_y: f64,
    /// `beta_y`.
    pub beta_y: f64,
    /// `alpha_x` of (6).
    pub alpha_x: f64,
    /// `tau_s`: duration of the demonstration, s.
    pub tau_s: f64,
    /// Position goal `g`, m.
    pub goal_p: [f64; 3],
    /// Orientation goal `Q_g`, `[w, x, y, z]`.
    pub goal_q: [f64; 4],
    /// Start of the demonstration, m (informative; the DMP starts wherever it is reset).
    pub start_p: [f64; 3],
    /// Start orientation of the demonstration.
    pub start_q: [f64; 4],
    /// Twist `[p-dot; omega]` (m/s, rad/s, world frame) of the demonstration over its
    /// first step: the DMP starts with it ([`CartesianDmp::start_state`]). Zero in
    /// skill files written before it existed (a DMP starting at rest).
    #[serde(default)]
    pub start_v: [f64; 6],
    /// Kernel centres `c_i` in phase.
    pub centers: Vec<f64>,
    /// Inverse widths `h_i`.
    pub widths: Vec<f64>,
    /// Weights: `[w_p (m/s^2 scaled by tau^2); w_o]` per kernel.
    pub weights: Vec<[f64; 6]>,
}

#[inline]
fn smoothstep(c: f64) -> f64 {
    if c <= 0.0 {
        0.0
    } else if c >= 1.0 {
        1.0
    } else {
        c * c * c * (10.0 + c * (-15.0 + 6.0 * c))
    }
}

impl CartesianDmp {
    /// Number of kernels `N`.
    #[must_use]
    pub fn n_kernels(&self) -> usize {
        self.centers.len()
    }

    /// The state the DMP starts from at the pose `(p, q)`: phase 1, moving with the
    /// demonstration's initial twist `start_v` (at rest for a demonstration that started
    /// at rest).
    #[must_use]
    pub fn start_state(&self, p: Vector3<f64>, q: Quat) -> DmpState {
        DmpState::moving(p, q, &Vector6::from(self.start_v), self.tau_s)
    }

    /// Goal position `g`.
    #[must_use]
    pub fn goal_position(&self) -> Vector3<f64> {
        Vector3::from(self.goal_p)
    }

    /// Goal orientation `Q_g`.
    #[must_use]
    pub fn goal_orientation(&self) -> Quat {
        Quat::from(self.goal_q)
    }

    /// The window half-width, in kernels, outside of which kernels are negligible.
    fn window(overlap_hint: f64) -> usize {
        // psi at k spacings from the nearest centre is exp(-k^2 / (2 overlap^2)) relative to
        // it: below 1e-12 for k > 7.5 overlap. One more for the uneven spacing. Bounded (and
        // NaN-safe) so that a malformed DMP cannot overflow the index arithmetic.
        let w = (overlap_hint * 7.5).ceil();
        if w.is_finite() && w >= 0.0 {
            (w as usize).min(MAX_KERNELS) + 1
        } else {
            MAX_KERNELS
        }
    }

    fn overlap(&self) -> f64 {
        // Recover the overlap from the first two kernels: sigma = overlap * spacing.
        if self.centers.len() < 2 {
            return 1.0;
        }
        let spacing = self.centers[0] - self.centers[1];
        let sigma = (0.5 / self.widths[0]).sqrt();
        sigma / spacing
    }

    /// Index of the kernel centre nearest to phase `x` (centres are `exp(-alpha_x i/(N-1))`).
    #[inline]
    fn nearest(&self, x: f64) -> usize {
        let n = self.centers.len();
        let u = -x.max(1e-300).ln() / self.alpha_x;
        let i = (u * (n - 1) as f64).round();
        if i <= 0.0 {
            0
        } else if i >= (n - 1) as f64 {
            n - 1
        } else {
            i as usize
        }
    }

    /// Gate of the forcing term at phase `x` (1 during the demonstrated duration).
    #[inline]
    #[must_use]
    pub fn gate(&self, x: f64) -> f64 {
        let u = -x.max(1e-300).ln() / self.alpha_x;
        1.0 - smoothstep((u - 1.0) / GATE_WIDTH)
    }

    /// Forcing terms `[f_p; f_o](x)` of appendix A (fixed scaling, gated).
    #[must_use]
    pub fn forcing(&self, x: f64) -> Vector6<f64> {
        let gate = self.gate(x);
        if gate <= 0.0 || !x.is_finite() {
            return Vector6::zeros();
        }
        let n = self.centers.len();
        let w = Self::window(self.overlap());
        let i0 = self.nearest(x);
        let lo = i0.saturating_sub(w);
        let hi = (i0 + w + 1).min(n);
        let mut num = [0.0f64; 6];
        let mut den = 0.0;
        for i in lo..hi {
            let d = x - self.centers[i];
            let psi = (-self.widths[i] * d * d).exp();
            den += psi;
            let wi = &self.weights[i];
            for k in 0..6 {
                num[k] += wi[k] * psi;
            }
        }
        if !(den > 1e-200) {
            return Vector6::zeros();
        }
        let scale = gate * x / den;
        Vector6::from_fn(|k, _| num[k] * scale)
    }

    /// The bracket terms of (1) and (3): `alpha_y (beta_y (g - p) - z) + f_p` and
    /// `alpha_y (beta_y 2 log(Q_g * Q_d^-1) - w_s) + f_o`. The true rates are `s` times them.
    #[must_use]
    pub fn brackets(&self, st: &DmpState) -> Vector6<f64> {
        let f = self.forcing(st.x);
        let g = self.goal_position();
        let qg = self.goal_orientation();
        let e_o = quat::log_shortest(&quat::mul(&qg, &quat::conj(&st.q))) * 2.0;
        let bp = (g - st.p) * self.beta_y - st.z;
        let bo = e_o * self.beta_y - st.w_s;
        Vector6::new(
            self.alpha_y * bp[0] + f[0],
            self.alpha_y * bp[1] + f[1],
            self.alpha_y * bp[2] + f[2],
            self.alpha_y * bo[0] + f[3],
            self.alpha_y * bo[1] + f[4],
            self.alpha_y * bo[2] + f[5],
        )
    }

    /// Reference at the current state for phase rate `s = 1/tau` and its derivative
    /// `s_dot`: `v_d = s [z; w_s]`, `v_d-dot = s_dot [z; w_s] + s^2 brackets`.
    /// Also returns the brackets for [`Self::advance_with`].
    #[must_use]
    pub fn reference(&self, st: &DmpState, s: f64, s_dot: f64) -> (Reference, Vector6<f64>) {
        let b = self.brackets(st);
        let zw = Vector6::new(st.z[0], st.z[1], st.z[2], st.w_s[0], st.w_s[1], st.w_s[2]);
        let r = Reference {
            p: st.p,
            q: st.q,
            v: zw * s,
            a: zw * s_dot + b * (s * s),
        };
        (r, b)
    }

    /// Advances the state by `dt` at phase rate `s`, with brackets `b` from
    /// [`Self::reference`] at the same state: semi-implicit Euler, (A1) for `Q_d`, exact
    /// phase.
    pub fn advance_with(&self, st: &mut DmpState, dt: f64, s: f64, b: &Vector6<f64>) {
        let h = dt * s;
        st.z += b.fixed_rows::<3>(0) * h;
        st.p += st.z * h;
        st.w_s += b.fixed_rows::<3>(3) * h;
        // (A1): Q_d(t + dt) = exp(dt/2 omega_s / tau) * Q_d(t).
        st.q = quat::mul(&quat::exp(&(st.w_s * (0.5 * h))), &st.q);
        st.x *= (-self.alpha_x * h).exp();
    }

    /// One step at phase rate `s`: reference at the current state, then advance.
    pub fn step(&self, st: &mut DmpState, dt: f64, s: f64, s_dot: f64) -> Reference {
        let (r, b) = self.reference(st, s, s_dot);
        self.advance_with(st, dt, s, &b);
        r
    }

    /// Rolls the DMP out from `(p0, q0)` (its start state) with `tau = tau_s` for `duration` seconds
    /// with step `dt`. Returns positions and orientations at `t = 0, dt, 2 dt, ...`.
    pub fn rollout(
        &self,
        p0: &Vector3<f64>,
        q0: &Quat,
        dt: f64,
        duration: f64,
    ) -> Result<(Vec<Vector3<f64>>, Vec<Quat>)> {
        crate::error::check_dt(dt)?;
        check_finite("p0", p0.as_slice())?;
        quat::check_unit("q0", q0)?;
        if !(duration.is_finite() && duration >= 0.0 && duration / dt <= 1e7) {
            return Err(Error::InvalidParameter {
                name: "duration",
                value: duration,
                allowed: "finite, >= 0 and at most 1e7 steps of dt",
            });
        }
        let steps = (duration / dt).round() as usize;
        let mut st = self.start_state(*p0, quat::positive(q0));
        let s = 1.0 / self.tau_s;
        let mut ps = Vec::with_capacity(steps + 1);
        let mut qs = Vec::with_capacity(steps + 1);
        ps.push(st.p);
        qs.push(st.q);
        for _ in 0..steps {
            self.step(&mut st, dt, s, 0.0);
            ps.push(st.p);
            qs.push(st.q);
        }
        Ok((ps, qs))
    }

    /// Fits a DMP to one demonstration by locally weighted regression.
    ///
    /// `t` in s (strictly increasing), `p` in m, `q` unit quaternions `[w, x, y, z]` (the
    /// sequence is made continuous first, `q_k . q_(k-1) >= 0`). Velocities and
    /// accelerations are derived inside the fit (discrete-consistent with the integrator,
    /// see the module docs). `tau_s = t[last] - t[0]`, `g = p[last]`, `Q_g = q[last]`.
    pub fn fit(params: &Params, t: &[f64], p: &[Vector3<f64>], q: &[Quat]) -> Result<Self> {
        params.validate()?;
        let n = t.len();
        if p.len() != n {
            return Err(Error::LengthMismatch {
                argument: "positions",
                got: p.len(),
                expected: n,
            });
        }
        if q.len() != n {
            return Err(Error::LengthMismatch {
                argument: "quaternions",
                got: q.len(),
                expected: n,
            });
        }
        if n < MIN_SAMPLES {
            return Err(Error::DemoTooShort {
                samples: n,
                min: MIN_SAMPLES,
            });
        }
        check_finite("timestamps", t)?;
        for (k, pk) in p.iter().enumerate() {
            if let Err(Error::NonFinite { value, .. }) = check_finite("positions", pk.as_slice()) {
                return Err(Error::NonFinite {
                    argument: "positions",
                    index: k,
                    value,
                });
            }
        }
        for (k, qk) in q.iter().enumerate() {
            match quat::check_unit("quaternions", qk) {
                Ok(()) => {}
                Err(Error::NonFinite { value, .. }) => {
                    return Err(Error::NonFinite {
                        argument: "quaternions",
                        index: k,
                        value,
                    })
                }
                Err(e) => return Err(e),
            }
        }
        for k in 1..n {
            if !(t[k] > t[k - 1]) {
                return Err(Error::NonIncreasingTime {
                    index: k,
                    prev_index: k - 1,
                    previous: t[k - 1],
                    value: t[k],
                });
            }
        }
        let tau_s = t[n - 1] - t[0];
        let nk = params.n_kernels.min(MAX_KERNELS);
        let (alpha_y, beta_y, alpha_x) = (params.alpha_y, params.beta_y, params.alpha_x);

        // Continuous quaternion sequence, normalised exactly.
        let mut qc: Vec<Quat> = Vec::with_capacity(n);
        for (k, qk) in q.iter().enumerate() {
            let mut v = qk / qk.norm();
            if k > 0 && v.dot(&qc[k - 1]) < 0.0 {
                v = -v;
            }
            qc.push(v);
        }
        let g = p[n - 1];
        let qg = qc[n - 1];

        // Kernels: centres evenly spaced in time over [0, tau_s].
        let mut centers = Vec::with_capacity(nk);
        for i in 0..nk {
            centers.push((-alpha_x * i as f64 / (nk - 1) as f64).exp());
        }
        let mut widths = Vec::with_capacity(nk);
        for i in 0..nk {
            let spacing = if i + 1 < nk {
                centers[i] - centers[i + 1]
            } else {
                centers[i - 1] - centers[i]
            };
            let sigma = params.kernel_overlap * spacing;
            widths.push(0.5 / (sigma * sigma));
        }

        // Discrete-consistent targets, the kernel activations of each sample (a window of
        // `2 window + 1` kernels around its nearest centre), then LWR passes.
        let s = 1.0 / tau_s;
        let window = Self::window(params.kernel_overlap);
        let span = (2 * window + 1).min(nk);
        let m = n - 1;
        let mut targets: Vec<[f64; 6]> = Vec::with_capacity(m);
        let mut phases: Vec<f64> = Vec::with_capacity(m);
        let mut first: Vec<usize> = Vec::with_capacity(m);
        let mut psis: Vec<f64> = Vec::with_capacity(m * span);
        // z and w_s at sample 0: the demonstration's velocity over its first step, which
        // the DMP starts with (`start_v`, CartesianDmp::start_state). Starting the fit at
        // rest instead, a demonstration that begins in motion (the robot still swinging
        // in the person's grip at the cue, a person already moving) asks for a one-step
        // velocity jump: a spike in the target that the kernels spread over the first
        // ~50 ms as a large reference acceleration, which the next execution follows and
        // the next re-fit learns again, larger (measured: the peak feedforward torque at
        // segment starts grew 0.5, 1.4, 1.7, 2.2, 2.9 N m over the cycles of a
        // pick-and-place run). Starting the reference with the *robot's* twist instead
        // was tried and rejected: the DMP's response to an initial velocity decays in
        // about 2 tau / alpha_y (0.9 s for a 4.5 s segment), so the reference wandered
        // off with whatever the robot did at the cue (tens of mrad).
        let dt0 = t[1] - t[0];
        let mut z_k = (p[1] - p[0]) * (tau_s / dt0);
        let mut w_k =
            quat::log_shortest(&quat::mul(&qc[1], &quat::conj(&qc[0]))) * (2.0 * tau_s / dt0);
        let start_v = [
            z_k[0] / tau_s,
            z_k[1] / tau_s,
            z_k[2] / tau_s,
            w_k[0] / tau_s,
            w_k[1] / tau_s,
            w_k[2] / tau_s,
        ];
        for k in 0..m {
            let dt = t[k + 1] - t[k];
            let z_next = (p[k + 1] - p[k]) * (tau_s / dt);
            let dq = quat::mul(&qc[k + 1], &quat::conj(&qc[k]));
            let w_next = quat::log_shortest(&dq) * (2.0 * tau_s / dt);
            let e_o = quat::log_shortest(&quat::mul(&qg, &quat::conj(&qc[k]))) * 2.0;
            let fp = (z_next - z_k) / (dt * s) - ((g - p[k]) * beta_y - z_k) * alpha_y;
            let fo = (w_next - w_k) / (dt * s) - (e_o * beta_y - w_k) * alpha_y;
            let u = (t[k] - t[0]) * s;
            let x = (-alpha_x * u).exp();
            let i0 = ((u * (nk - 1) as f64).round() as usize).min(nk - 1);
            let lo = i0.saturating_sub(window).min(nk - span);
            for i in lo..lo + span {
                let d = x - centers[i];
                psis.push((-widths[i] * d * d).exp());
            }
            targets.push([fp[0], fp[1], fp[2], fo[0], fo[1], fo[2]]);
            phases.push(x);
            first.push(lo);
            z_k = z_next;
            w_k = w_next;
        }
        // A resting tail beyond tau_s (target f = 0 where the gate closes), so that the
        // last kernels are constrained on both sides and the DMP comes to rest on its goal.
        let dt_tail = tau_s / (m as f64);
        let tail = ((TAIL * tau_s) / dt_tail).ceil() as usize;
        for j in 1..=tail {
            let u = 1.0 + j as f64 * dt_tail * s;
            let x = (-alpha_x * u).exp();
            let lo = (nk - span).min(nk - 1);
            for i in lo..lo + span {
                let d = x - centers[i];
                psis.push((-widths[i] * d * d).exp());
            }
            targets.push([0.0; 6]);
            phases.push(x);
            first.push(lo);
        }
        let m = m + tail;
        // Locally weighted regression, w_i = sum psi_i x F / sum psi_i x^2, repeated on the
        // residual of the normalised-kernel model (backfitting): one LWR pass smooths f by
        // the kernel width twice (regression, then normalised interpolation), which costs
        // ~0.7 mm RMS at N = 50; each further pass removes most of that bias.
        let mut weights = vec![[0.0f64; 6]; nk];
        let mut num = vec![[0.0f64; 6]; nk];
        let mut den = vec![0.0f64; nk];
        for pass in 0..LWR_PASSES {
            num.iter_mut().for_each(|a| *a = [0.0; 6]);
            den.iter_mut().for_each(|a| *a = 0.0);
            for k in 0..m {
                let x = phases[k];
                let lo = first[k];
                let ps = &psis[k * span..(k + 1) * span];
                let mut r = targets[k];
                if pass > 0 {
                    // Residual of the current model at this sample.
                    let mut sp = 0.0;
                    let mut fx = [0.0f64; 6];
                    for (j, &psi) in ps.iter().enumerate() {
                        sp += psi;
                        let wi = &weights[lo + j];
                        for c in 0..6 {
                            fx[c] += psi * wi[c];
                        }
                    }
                    if sp > 1e-200 {
                        for c in 0..6 {
                            r[c] -= fx[c] * x / sp;
                        }
                    }
                }
                for (j, &psi) in ps.iter().enumerate() {
                    let i = lo + j;
                    let wx = psi * x;
                    den[i] += wx * x;
                    let acc = &mut num[i];
                    for c in 0..6 {
                        acc[c] += wx * r[c];
                    }
                }
            }
            for i in 0..nk {
                if den[i] > 1e-300 {
                    for c in 0..6 {
                        weights[i][c] += num[i][c] / den[i];
                    }
                }
            }
        }
        Ok(Self {
            alpha_y,
            beta_y,
            alpha_x,
            tau_s,
            goal_p: [g[0], g[1], g[2]],
            goal_q: [qg[0], qg[1], qg[2], qg[3]],
            start_p: [p[0][0], p[0][1], p[0][2]],
            start_q: [qc[0][0], qc[0][1], qc[0][2], qc[0][3]],
            start_v,
            centers,
            widths,
            weights,
        })
    }

    /// Checks a DMP read from outside (a skill file): consistent lengths, finite numbers.
    pub fn check(&self) -> Result<()> {
        let n = self.centers.len();
        if n < 2 || n > MAX_KERNELS {
            return Err(Error::SkillFormat {
                reason: format!("a DMP has {n} kernels, expected 2..=256"),
            });
        }
        if self.widths.len() != n || self.weights.len() != n {
            return Err(Error::SkillFormat {
                reason: format!(
                    "a DMP has {n} centres but {} widths and {} weights",
                    self.widths.len(),
                    self.weights.len()
                ),
            });
        }
        let ranges = [
            ("alpha_y", self.alpha_y, 1e-6, 1e4),
            ("beta_y", self.beta_y, 1e-6, 1e4),
            ("alpha_x", self.alpha_x, 1e-6, 1e3),
            ("tau_s", self.tau_s, 1e-3, 1e5),
        ];
        for (name, v, lo, hi) in ranges {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(Error::SkillFormat {
                    reason: format!("a DMP's {name} = {v} is outside [{lo:e}, {hi:e}]"),
                });
            }
        }
        if self
            .start_v
            .iter()
            .any(|v| !(v.is_finite() && v.abs() < 1e3))
        {
            return Err(Error::SkillFormat {
                reason: "a DMP's start twist must be finite and below 1e3".into(),
            });
        }
        if self
            .widths
            .iter()
            .any(|w| !(w.is_finite() && *w > 0.0 && *w < 1e12))
        {
            return Err(Error::SkillFormat {
                reason: "a DMP's kernel widths must be finite, > 0 and < 1e12".into(),
            });
        }
        if self.centers.windows(2).any(|c| !(c[0] > c[1]))
            || self.centers.iter().any(|c| !(*c > 0.0 && *c <= 1.0))
        {
            return Err(Error::SkillFormat {
                reason: "a DMP's kernel centres must decrease strictly within (0, 1]".into(),
            });
        }
        if self.weights.iter().flatten().any(|w| w.abs() > 1e9) {
            return Err(Error::SkillFormat {
                reason: "a DMP's weights exceed 1e9 in magnitude".into(),
            });
        }
        let all = self
            .goal_p
            .iter()
            .chain(self.goal_q.iter())
            .chain(self.start_p.iter())
            .chain(self.start_q.iter())
            .chain(self.centers.iter())
            .chain(self.widths.iter())
            .chain(self.weights.iter().flatten());
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(Error::SkillFormat {
                reason: "a DMP holds a non-finite number".into(),
            });
        }
        if (Quat::from(self.goal_q).norm() - 1.0).abs() > 1e-6
            || (Quat::from(self.start_q).norm() - 1.0).abs() > 1e-6
        {
            return Err(Error::SkillFormat {
                reason: "a DMP's goal or start orientation is not a unit quaternion".into(),
            });
        }
        if self
            .goal_p
            .iter()
            .chain(self.start_p.iter())
            .any(|v| v.abs() > 1e3)
        {
            return Err(Error::SkillFormat {
                reason: "a DMP's goal or start position is beyond 1 km".into(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::time::Instant;

    /// Minimum-jerk profile s(u) on [0, 1].
    fn mj(u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    }

    /// The test demonstration of the issue: 6 s at 1 kHz, a 0.5 m reach with a 10 cm
    /// sideways detour and a 60 deg rotation about a tilted axis, start and goal at the
    /// same height (z flat).
    pub(crate) fn demo(duration: f64, rate: f64) -> (Vec<f64>, Vec<Vector3<f64>>, Vec<Quat>) {
        let n = (duration * rate).round() as usize + 1;
        let p0 = Vector3::new(0.4, -0.25, 0.3);
        let p1 = Vector3::new(0.4, 0.25, 0.3);
        let axis = Vector3::new(1.0, 1.0, 1.0).normalize();
        let q0 = quat::exp(&(Vector3::new(1.0, 0.0, 0.0) * (std::f64::consts::PI / 2.0)));
        let mut t = Vec::with_capacity(n);
        let mut p = Vec::with_capacity(n);
        let mut q = Vec::with_capacity(n);
        for k in 0..n {
            let tk = k as f64 / rate;
            let u = tk / duration;
            let s = mj(u);
            let bump = (std::f64::consts::PI * s).sin().powi(2);
            t.push(tk);
            p.push(p0 + (p1 - p0) * s + Vector3::new(0.10, 0.0, 0.0) * bump);
            let rot = quat::exp(&(axis * (60f64.to_radians() / 2.0 * s)));
            q.push(quat::mul(&rot, &q0));
        }
        (t, p, q)
    }

    pub(crate) fn errors(
        dmp: &CartesianDmp,
        t: &[f64],
        p: &[Vector3<f64>],
        q: &[Quat],
    ) -> (f64, f64, f64) {
        let (rp, rq) = dmp
            .rollout(&p[0], &q[0], 1e-3, t[t.len() - 1] - t[0])
            .unwrap();
        let mut se = 0.0;
        let mut mx: f64 = 0.0;
        let mut so = 0.0;
        for k in 0..p.len() {
            let e = (rp[k] - p[k]).norm();
            se += e * e;
            mx = mx.max(e);
            let a = quat::angle_between(&rq[k], &q[k]);
            so += a * a;
        }
        let n = p.len() as f64;
        ((se / n).sqrt(), mx, (so / n).sqrt())
    }

    #[test]
    fn accuracy_on_the_test_demonstration() {
        let (t, p, q) = demo(6.0, 1000.0);
        let dmp = CartesianDmp::fit(&Params::default(), &t, &p, &q).unwrap();
        let (rms_p, _max_p, rms_o) = errors(&dmp, &t, &p, &q);
        assert!(rms_p <= 50e-6, "RMS position error {rms_p} m");
        assert!(rms_o <= 0.5e-3, "RMS orientation error {rms_o} rad");
    }

    /// A demonstration that begins in motion (the test demonstration with its first
    /// 1.5 s cut off: moving at 0.09 m/s at the first sample). The DMP starts with
    /// that twist (`start_v`), reproduces the demonstration as closely as one that starts
    /// at rest, and its reference acceleration at the start is the demonstration's own,
    /// not a spike. Fitting and starting from rest instead (the earlier version, z = 0 at
    /// sample 0) gives 1.8 m/s^2 in the first 50 ms against the demonstration's 0.11, and
    /// 0.86 mm RMS (measured).
    #[test]
    fn a_demonstration_that_starts_in_motion_is_reproduced_without_a_spike() {
        let (t, p, q) = demo(6.0, 1000.0);
        let cut = 1500;
        let (t, p, q) = (&t[cut..], &p[cut..], &q[cut..]);
        let dmp = CartesianDmp::fit(&Params::default(), t, p, q).unwrap();
        let v0 = (p[1] - p[0]) / (t[1] - t[0]);
        assert!(v0.norm() > 0.05);
        for k in 0..3 {
            assert!((dmp.start_v[k] - v0[k]).abs() < 1e-12);
        }
        let (rms_p, _, rms_o) = errors(&dmp, t, p, q);
        assert!(rms_p <= 50e-6, "RMS position error {rms_p} m");
        assert!(rms_o <= 0.5e-3, "RMS orientation error {rms_o} rad");
        // Reference acceleration over the first 50 ms against the demonstration's.
        let mut st = dmp.start_state(p[0], q[0]);
        let s = 1.0 / dmp.tau_s;
        let mut a_max: f64 = 0.0;
        for _ in 0..50 {
            let r = dmp.step(&mut st, 1e-3, s, 0.0);
            a_max = a_max.max(Vector3::new(r.a[0], r.a[1], r.a[2]).norm());
        }
        let mut a_demo: f64 = 0.0;
        for k in 1..60 {
            let a = (p[k + 1] - p[k] * 2.0 + p[k - 1]) / 1e-6;
            a_demo = a_demo.max(a.norm());
        }
        assert!(
            a_max < 1.5 * a_demo + 0.05,
            "reference acceleration {a_max} m/s^2 at the start, demonstration {a_demo}"
        );
    }

    #[test]
    fn converges_to_goal_and_stays() {
        let (t, p, q) = demo(6.0, 1000.0);
        let dmp = CartesianDmp::fit(&Params::default(), &t, &p, &q).unwrap();
        let (rp, rq) = dmp.rollout(&p[0], &q[0], 1e-3, 6.0 + 20.0).unwrap();
        let g = dmp.goal_position();
        let qg = dmp.goal_orientation();
        // From tau_s + 0.5 s on, within 1e-4 m and 1e-3 rad, and staying.
        for k in 6500..rp.len() {
            let ep = (rp[k] - g).norm();
            let eo = quat::angle_between(&rq[k], &qg);
            assert!(ep < 1e-4, "k = {k}: position error {ep}");
            assert!(eo < 1e-3, "k = {k}: orientation error {eo}");
        }
        // Long after the end the kernel sum has underflowed: still finite, still at goal.
        let last = rp.len() - 1;
        assert!((rp[last] - g).norm() < 1e-6);
        let f = dmp.forcing(1e-300);
        assert_eq!(f, Vector6::zeros());
    }

    #[test]
    fn start_offset_keeps_detour() {
        // Start and goal share z; offset the start by 5 mm along z (and, separately, -5 mm).
        let (t, p, q) = demo(6.0, 1000.0);
        let dmp = CartesianDmp::fit(&Params::default(), &t, &p, &q).unwrap();
        for dz in [0.005, -0.005] {
            let p0 = p[0] + Vector3::new(0.0, 0.0, dz);
            let (rp, _) = dmp.rollout(&p0, &q[0], 1e-3, 6.0).unwrap();
            // The detour is along +x, peak 0.10 m at mid-path.
            let peak_demo = p.iter().map(|v| v[0] - p[0][0]).fold(f64::MIN, f64::max);
            let peak_dmp = rp.iter().map(|v| v[0] - p0[0]).fold(f64::MIN, f64::max);
            assert!(peak_dmp > 0.0, "detour mirrored");
            assert!(
                ((peak_dmp - peak_demo) / peak_demo).abs() < 0.10,
                "{peak_dmp} vs {peak_demo}"
            );
            // z does not blow up: stays within the offset.
            let zmax = rp
                .iter()
                .map(|v| (v[2] - p[0][2]).abs())
                .fold(0.0, f64::max);
            assert!(zmax <= dz.abs() + 1e-4, "z excursion {zmax}");
        }
    }

    #[test]
    fn bad_demonstrations_are_rejected() {
        let (t, p, q) = demo(1.0, 100.0);
        let prm = Params::default();
        assert!(matches!(
            CartesianDmp::fit(&prm, &t[..5], &p[..5], &q[..5]),
            Err(Error::DemoTooShort { samples: 5, .. })
        ));
        let mut t2 = t.clone();
        t2[10] = t2[9];
        assert!(matches!(
            CartesianDmp::fit(&prm, &t2, &p, &q),
            Err(Error::NonIncreasingTime { index: 10, .. })
        ));
        let mut q2 = q.clone();
        q2[3] *= 1.01;
        assert!(matches!(
            CartesianDmp::fit(&prm, &t, &p, &q2),
            Err(Error::NonUnitQuaternion { .. })
        ));
        let mut p2 = p.clone();
        p2[7][1] = f64::NAN;
        assert!(matches!(
            CartesianDmp::fit(&prm, &t, &p2, &q),
            Err(Error::NonFinite {
                argument: "positions",
                index: 7,
                ..
            })
        ));
        assert!(matches!(
            CartesianDmp::fit(&prm, &t, &p[..50], &q),
            Err(Error::LengthMismatch { .. })
        ));
    }

    #[test]
    fn antipodal_samples_give_the_same_dmp() {
        let (t, p, q) = demo(2.0, 500.0);
        let flipped: Vec<Quat> = q
            .iter()
            .enumerate()
            .map(|(k, v)| if k % 3 == 0 { -v } else { *v })
            .collect();
        let a = CartesianDmp::fit(&Params::default(), &t, &p, &q).unwrap();
        let b = CartesianDmp::fit(&Params::default(), &t, &p, &flipped).unwrap();
        for (wa, wb) in a.weights.iter().zip(&b.weights) {
            for k in 0..6 {
                assert!((wa[k] - wb[k]).abs() < 1e-9 * (1.0 + wa[k].abs()));
            }
        }
    }

    /// Prints the error-against-N table quoted in the module docs.
    #[test]
    #[ignore]
    fn error_curve() {
        let (t, p, q) = demo(6.0, 1000.0);
        let ov: f64 = std::env::var("OVERLAP")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(Params::default().kernel_overlap);
        for n in [10, 20, 30, 40, 50, 70, 100, 150] {
            let mut prm = Params::default();
            prm.n_kernels = n;
            prm.kernel_overlap = ov;
            let t0 = Instant::now();
            let dmp = CartesianDmp::fit(&prm, &t, &p, &q).unwrap();
            let fit_us = t0.elapsed().as_secs_f64() * 1e6;
            let (rms_p, max_p, rms_o) = errors(&dmp, &t, &p, &q);
            println!(
                "//! {n:4} {:13.2} {:13.2} {:15.4} {:13.0}",
                rms_p * 1e6,
                max_p * 1e6,
                rms_o * 1e3,
                fit_us
            );
        }
    }
}
