//! Temporal synchronisation (7)-(9): the DMP speeds up or slows down to stay in step with
//! the person.
//!
//! ```text
//! xi = 1 + n_y x~_db^T M v_d                                          (8)
//! tau-dot = a_tau (tau_s / (xi + delta) - tau)   if xi > 0
//!           a_tau (tau_s / delta - tau)          otherwise             (7)
//! ```
//!
//! `x~_db` is the tracking error (9) passed through the continuous deadband of Sec. 3:
//! the position part shrunk by 8 mm, the orientation part `eps_e` shrunk by
//! `sin(2.5 deg)` (the deadband applies to `theta_e = 2 asin|eps_e|`).
//!
//! # Form of xi (default: the lead projected onto the learned path)
//!
//! `SyncForm::TimeOffset` ([`xi_time_offset`]) normalises the gain of (8) by the
//! reference speed, `n_y -> r_x / (v_d^T M v_d + M_p v_ref^2)`, and drops the deadband:
//! `xi - 1` is then `r_x` times the time (s) by which the robot is ahead of the reference
//! along it, plus a relative-speed term. The same inner product `x~^T M v_d` as (8), so
//! the same sign and the same cases; a bounded, proportional demand instead of one that
//! jumps to a bound beyond 8 mm (measured, see [`xi_time_offset`]).
//!
//! The default, `SyncForm::Projection` ([`xi_projection`], [`crate::path`]), keeps that
//! law and finds the lead by projecting the robot's pose onto the learned path instead
//! of along `v_d`: the same lead on a straight path, but one that does not vanish where
//! the demonstration rests at a via point (Fig. 8's rest before a pure rotation, where
//! every `v_d`-based form sees none of the person's turn). Its phase-acceleration bound
//! is relaxed where the reference moves slowly ([`phase_accel_bound`]), so a DMP that
//! waited at a rest starts as fast as the person does.
//!
//! `SyncForm::Paper` ([`xi`], [`xi_with_speed`]) is (8) as printed plus two terms that
//! are 0 on request.
//!
//! # Phase-rate law (default)
//!
//! (7) is close to a switch: whenever `xi <= 0`, `tau` heads for `1e4 tau_s` in
//! milliseconds, the reference stops within about a millisecond and the feedforward
//! `Lambda_x v_d-dot'` asks for kilonewtons; with `xi` large, `tau -> 0` and explicit
//! integration diverges. [`SyncLaw::PhaseRate`] adapts the relative phase rate
//! `sigma = tau_s / tau` instead:
//!
//! ```text
//! sigma* = clamp(max(xi, 0) + delta, delta, sigma_max)
//! sigma-dot = clamp(a_tau (sigma* - sigma), -sigma_dot_max, sigma_dot_max)
//! ```
//!
//! Same equilibrium `tau = tau_s / (xi + delta)` (up to the speed-up bound), the same
//! first-order dynamics near `tau_s` (linearising (7) in `1/tau` gives
//! `d(1/tau)/dt = a_tau (1/tau* - 1/tau)`), but a bounded rate everywhere: a pause
//! decelerates the reference at no more than `sigma_dot_max |v_nominal|`.

use nalgebra::Vector6;

use crate::params::{Params, SyncLaw};

/// Synchroniser state: the relative phase rate `sigma = tau_s / tau` and `tau_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseClock {
    /// `tau_s`, s.
    pub tau_s: f64,
    /// `tau`, s.
    pub tau: f64,
    /// `d tau / dt` of the last update.
    pub tau_dot: f64,
    /// `d(1/tau)/dt` of the last update, 1/s^2.
    pub s_dot: f64,
}

impl PhaseClock {
    /// `tau = tau_s`, at rest.
    #[must_use]
    pub fn new(tau_s: f64) -> Self {
        Self {
            tau_s,
            tau: tau_s,
            tau_dot: 0.0,
            s_dot: 0.0,
        }
    }

    /// Phase rate `s = 1/tau`, 1/s.
    #[inline]
    #[must_use]
    pub fn rate(&self) -> f64 {
        1.0 / self.tau
    }

    /// `d(1/tau)/dt` over the last update (the difference quotient of the phase rate, so
    /// that the reference acceleration is consistent with the integrated rate).
    #[inline]
    #[must_use]
    pub fn rate_dot(&self) -> f64 {
        self.s_dot
    }

    /// Relative phase rate `sigma = tau_s / tau` (1 = as demonstrated).
    #[inline]
    #[must_use]
    pub fn sigma(&self) -> f64 {
        self.tau_s / self.tau
    }

    /// Advances the clock by `dt` for the synchronisation signal `xi` of (8). Sets
    /// `tau_dot` (used for the reference acceleration of this cycle) and updates `tau`.
    /// The phase acceleration is bounded by `max_phase_accel`.
    pub fn update(&mut self, xi: f64, dt: f64, p: &Params) {
        self.update_bounded(xi, dt, p, p.max_phase_accel);
    }

    /// As [`Self::update`] with the bound on `|d sigma / dt|` given ([`phase_accel_bound`]).
    pub fn update_bounded(&mut self, xi: f64, dt: f64, p: &Params, accel_bound: f64) {
        self.update_capped(xi, dt, p, accel_bound, f64::INFINITY);
    }

    /// As [`Self::update_bounded`], with the target phase rate kept at or below
    /// `sigma_cap` ([`crate::path::PathTable::sigma_cap`]; [`SyncLaw::PhaseRate`] only):
    /// `sigma* = min(clamp(max(xi, 0) + delta, delta, sigma_max), max(sigma_cap, delta))`.
    pub fn update_capped(
        &mut self,
        xi: f64,
        dt: f64,
        p: &Params,
        accel_bound: f64,
        sigma_cap: f64,
    ) {
        match p.sync_law {
            SyncLaw::Printed => {
                // (7) as printed, explicit Euler on tau, kept positive.
                let target = if xi > 0.0 {
                    self.tau_s / (xi + p.delta)
                } else {
                    self.tau_s / p.delta
                };
                self.tau_dot = p.a_tau * (target - self.tau);
                let next = self.tau + dt * self.tau_dot;
                let floor = 1e-9 * self.tau_s;
                let next = if next > floor { next } else { floor };
                self.tau_dot = (next - self.tau) / dt;
                self.s_dot = (1.0 / next - 1.0 / self.tau) / dt;
                self.tau = next;
            }
            SyncLaw::PhaseRate => {
                let sigma = self.sigma();
                let target = (xi.max(0.0) + p.delta)
                    .clamp(p.delta, p.max_speedup)
                    .min(sigma_cap.max(p.delta));
                let rate = (p.a_tau * (target - sigma)).clamp(-accel_bound, accel_bound);
                // The cap is followed as closely as the bound allows (the first-order
                // approach alone would lag it by `sigma_dot / a_tau`).
                let next = (sigma + dt * rate)
                    .clamp(p.delta, p.max_speedup)
                    .min(sigma_cap.max(p.delta).max(sigma - dt * accel_bound));
                let sigma_dot = (next - sigma) / dt;
                self.tau_dot = (self.tau_s / next - self.tau) / dt;
                self.s_dot = sigma_dot / self.tau_s;
                self.tau = self.tau_s / next;
            }
        }
    }
}

/// Cap of [`phase_accel_bound`] where the reference rests, 1/s.
pub const MAX_PHASE_ACCEL_AT_REST: f64 = 20.0;

/// The share of a segment's nominal time (`u = -ln(x) / alpha_x`, 0 at the start, 1 at
/// `tau_s`) inside which the controller relaxes the phase-acceleration bound
/// ([`phase_accel_bound`]): the rests at interior via points. At the segment's start and
/// end it keeps `max_phase_accel` (relaxed there too, a soft hand (100 N/m, yield
/// 0.1-0.2 s) broke the energy and feedforward bounds in pick-and-place: up to 0.06 J
/// and 36 N on 5 of 5 runs of `progauto sweep --seeds 10 --duration 90` at commit
/// b8881ec; with the span, 1 of those 5 runs is over, at 2.3 N m).
pub const RELAXED_SPAN: (f64, f64) = (0.15, 0.85);

/// Bound on `|d sigma / dt|` for the nominal twist `v_nom` (the reference's twist at
/// `sigma = 1`): `clamp(min(a_lin / |v_nom|, a_ang / |omega_nom|), max_phase_accel,
/// MAX_PHASE_ACCEL_AT_REST)`, so that the reference acceleration a change of phase rate
/// causes, `v_nom d sigma / dt`, stays within `a_lin` and `a_ang` (or the constant bound
/// where that is looser). `a_lin = a_ang = 0` gives `max_phase_accel`.
#[must_use]
pub fn phase_accel_bound(v_nom: &Vector6<f64>, p: &Params) -> f64 {
    if p.phase_accel_lin <= 0.0 && p.phase_accel_ang <= 0.0 {
        return p.max_phase_accel;
    }
    let lin = v_nom.fixed_rows::<3>(0).norm();
    let ang = v_nom.fixed_rows::<3>(3).norm();
    let b_lin = if lin > 0.0 {
        p.phase_accel_lin / lin
    } else {
        f64::INFINITY
    };
    let b_ang = if ang > 0.0 {
        p.phase_accel_ang / ang
    } else {
        f64::INFINITY
    };
    let b = b_lin.min(b_ang);
    if b.is_nan() {
        return p.max_phase_accel;
    }
    b.clamp(
        p.max_phase_accel,
        MAX_PHASE_ACCEL_AT_REST.max(p.max_phase_accel),
    )
}

/// The wrench budget's bound on `|d sigma / dt|` (`ref_wrench_force`, `ref_wrench_torque`;
/// infinite without a budget): the largest phase acceleration whose feedforward
/// `Lambda_x v_nom sigma-dot` fits in what the reference's own acceleration at the
/// present rate, `a_now = sigma^2 a_nom`, leaves of the budget, part by part:
///
/// ```text
/// bound = min( (force  - |[Lambda_x a_now]_lin|)+ / |[Lambda_x v_nom]_lin|,
///              (torque - |[Lambda_x a_now]_ang|)+ / |[Lambda_x v_nom]_ang| )
/// ```
///
/// So the budget covers the whole acceleration of the reference, `Lambda_x (sigma^2 a_nom
/// + sigma-dot v_nom)`: the speed cap ([`crate::path::PathTable::wrench_cap`]) its first
/// term, this bound the second. The controller applies it where [`phase_accel_bound`]
/// relaxes the bound above `max_phase_accel` and never below `max_phase_accel` (the
/// deceleration the speed cap's look-ahead counts on). Measured: modification seed 2
/// over 250 s, where a relaxed speed-up of 1.9/s added 0.42 N m at once (2.003 N m
/// with 1.5 N m of budget, commit 237a666).
#[must_use]
pub fn wrench_phase_accel_bound(
    lambda: &nalgebra::Matrix6<f64>,
    v_nom: &Vector6<f64>,
    a_now: &Vector6<f64>,
    p: &Params,
) -> f64 {
    if !p.has_wrench_budget() {
        return f64::INFINITY;
    }
    let w_v = lambda * v_nom;
    let w_a = lambda * a_now;
    let part = |limit: f64, a: f64, v: f64| {
        if limit <= 0.0 || v <= 0.0 {
            f64::INFINITY
        } else {
            (limit - a).max(0.0) / v
        }
    };
    let lin = part(
        p.ref_wrench_force,
        w_a.fixed_rows::<3>(0).norm(),
        w_v.fixed_rows::<3>(0).norm(),
    );
    let ang = part(
        p.ref_wrench_torque,
        w_a.fixed_rows::<3>(3).norm(),
        w_v.fixed_rows::<3>(3).norm(),
    );
    // A NaN in either part is 0 (f64::min would pass the other part through).
    if lin.is_nan() || ang.is_nan() {
        0.0
    } else {
        lin.min(ang)
    }
}

/// The continuous deadband: shrinks `v` toward zero by `band` (zero inside the band).
#[inline]
#[must_use]
pub fn deadband3(v: &nalgebra::Vector3<f64>, band: f64) -> nalgebra::Vector3<f64> {
    let n = v.norm();
    if n <= band {
        nalgebra::Vector3::zeros()
    } else {
        v * ((n - band) / n)
    }
}

/// `xi` of (8) with the deadband of Sec. 3 applied to the error.
#[must_use]
pub fn xi(x_err: &Vector6<f64>, v_d: &Vector6<f64>, p: &Params, m: &[f64; 6]) -> f64 {
    let ep = deadband3(
        &x_err.fixed_rows::<3>(0).into_owned(),
        p.deadband_position_m,
    );
    let band_o = (p.deadband_orientation_rad / 2.0).sin();
    let eo = deadband3(&x_err.fixed_rows::<3>(3).into_owned(), band_o);
    let mut dot = 0.0;
    for k in 0..3 {
        // (Summed as in xi_with_speed, so that its terms at 0 give this bit for bit.)
        dot += ep[k] * (m[k] * v_d[k]) + eo[k] * (m[k + 3] * v_d[k + 3]);
    }
    1.0 + p.n_y * dot
}

/// `xi` of [`SyncForm::Paper`](crate::params::SyncForm::Paper): (8) plus two terms on
/// the motion relative to the DMP (departures from the paper; `sync_speed_gain = 0` and
/// `sync_offset_rate = 0` give (8) exactly). The default form is [`xi_time_offset`]; the
/// studies below ran in this form, when it was the default:
///
/// ```text
/// xi = 1 + n_y x~_db^T M v_d
///        + (g_v v~^T M v_d + w r_x x~_in^T M v_d) / (v_d^T M v_d + M_p v_ref^2)
/// ```
///
/// with `x~_db` the deadbanded error of (8), `x~_in = x~ - x~_db` the part of the error
/// inside the deadband, and `w` the weight the caller passes (the controller:
/// `w = 1` with fixtures, `w = kappa` without).
///
/// **Relative speed** (`g_v`, `sync_speed_gain`). With kappa = 0 and no fixture, (30)
/// makes the robot follow the DMP's *velocity* (the feedforward and `D v~` act on
/// `v~ = v - v'_d`), so the position error that (8)
/// feeds back is a double integral of the person's force and hardly depends on the
/// phase rate. Beyond the 8 mm deadband the gain `n_y M_6 |v_d|` (about 1e5 per metre)
/// then drives the phase rate bang-bang between pause and full speed, the reference and
/// the robot oscillate, and the refits make it worse cycle by cycle (measured: peak
/// feedforward growing 8, 27, 79, 124, 249 N ... over the cycles of a no-fixture run).
/// The added term is the robot's speed relative to the DMP along `v_d` (dimensionless):
/// the quantity the phase rate can actually change. It vanishes when the robot moves
/// with the reference, so it does not shift the equilibrium of (7) near `tau_s`, and it
/// leaves (30), hence Theorem 1, untouched. `v_ref` = 1 cm/s keeps it bounded as the
/// DMP pauses. Measured in a one-off study of the pick-and-place simulation (90 s,
/// practised operator, seeds 0 and 1; `scenarios.run_pick_and_place(params=Params(...))`,
/// no shipped command; the defaults' figures over 10 seeds are in the README, from
/// `progauto sweep`): the paper's (8) with `max_phase_accel` 4/s diverges without fixtures (peak
/// feedforward in the MN); gain 1 with 4/s still drifts (3-11 cm RMS); gain 1 with
/// `max_phase_accel` 0.5/s was stable without fixtures on those two seeds and reached
/// autonomy in 5-6 demonstrations, 4 with fixtures (0.5/s alone, without this term, still
/// diverges). The price of 0.5/s: a pause from nominal speed takes 2 s. Over 10 seeds,
/// in this form, the loop without fixtures still drifted on some (6 of 10 practised
/// seeds reached autonomy; with [`xi_time_offset`] all 10 do, README, Results).
///
/// **Time offset** (`r_x`, `sync_offset_rate`). Inside the deadband (8) does nothing, so
/// a person whose timing differs from the last demonstration by a few percent keeps a
/// steady along-path offset of 4-6 mm from the reference (measured, nominal operator
/// with 5 % timing variation, fixtures on): the fixture (1-2 N along the path at
/// kappa near 0) and later the stiffness `kappa K` turn it into force on the person, and
/// the cubic force term of (26) holds kappa near 0.1: no autonomy in 90 s on any of 10
/// seeds. `x~_in^T M v_d / v_d^T M v_d` is that offset as a time (how far, in seconds,
/// the robot is ahead of the reference along it); the term speeds up or slows down the
/// phase to remove it in `1/r_x`. It uses only the part of the error inside the band
/// (beyond the band (8) takes over, and the term stays bounded by the band). The
/// weight `w`: without fixtures an in-band offset costs the person force only through
/// `kappa K`, and the full term there made the no-fixture loop worse, so it is scaled by
/// kappa (with today's defaults, practised operator, 10 seeds of 90 s without fixtures:
/// 6 reach autonomy with the kappa weight, none with weight 1). Measured over 8 seeds of
/// the nominal operator with fixtures (70 s), with the defaults of that time (the DMP
/// started at rest, `d0_rotation` 0.5): `r_x` = 10/s reaches autonomy on all 8 (4-7
/// demonstrations), 20/s on none of 4 seeds (against the phase-acceleration bound the
/// loop turns bang-bang), 5/s on 2 of 4; the practised operator was unchanged (4-5).
/// Like the speed term it leaves (30) untouched.
#[must_use]
pub fn xi_with_speed(
    x_err: &Vector6<f64>,
    v_err: &Vector6<f64>,
    v_d: &Vector6<f64>,
    p: &Params,
    m: &[f64; 6],
    offset_weight: f64,
) -> f64 {
    // The deadbanded error of (8) and its complement inside the band, computed once.
    let ep = x_err.fixed_rows::<3>(0).into_owned();
    let eo = x_err.fixed_rows::<3>(3).into_owned();
    let ep_db = deadband3(&ep, p.deadband_position_m);
    let eo_db = deadband3(&eo, (p.deadband_orientation_rad / 2.0).sin());
    let (ep_in, eo_in) = (ep - ep_db, eo - eo_db);
    let mut dot_db = 0.0;
    let mut num_v = 0.0;
    let mut num_x = 0.0;
    let mut den = 0.0;
    for k in 0..3 {
        let (mv_p, mv_o) = (m[k] * v_d[k], m[k + 3] * v_d[k + 3]);
        dot_db += ep_db[k] * mv_p + eo_db[k] * mv_o;
        num_v += v_err[k] * mv_p + v_err[k + 3] * mv_o;
        num_x += ep_in[k] * mv_p + eo_in[k] * mv_o;
        den += v_d[k] * mv_p + v_d[k + 3] * mv_o;
    }
    let base = 1.0 + p.n_y * dot_db; // (8), = xi(x_err, v_d, p, m)
    let r_x = p.sync_offset_rate * offset_weight;
    if p.sync_speed_gain == 0.0 && r_x == 0.0 {
        return base;
    }
    let reg = speed_regulariser(m);
    base + (p.sync_speed_gain * num_v + r_x * num_x) / (den + reg)
}

/// `v_ref` of [`xi_with_speed`] and [`xi_time_offset`], m/s.
pub const SPEED_REF_M_PER_S: f64 = 0.01;

/// `M_p v_ref^2`, the term that keeps the normalisation by `v_d^T M v_d` bounded as the
/// DMP pauses (`M_p` the largest position weight of `M`).
#[inline]
fn speed_regulariser(m: &[f64; 6]) -> f64 {
    lead_penalty(m, SPEED_REF_M_PER_S)
}

/// `M_p v_ref^2` for a given `v_ref` (m/s), `M_p` the largest position weight of `M`: the
/// regulariser of the time-offset forms, and the projection's penalty on the lead
/// ([`crate::path::PathTable::lead`], with `sync_projection_speed_ref`).
#[inline]
#[must_use]
pub fn lead_penalty(m: &[f64; 6], v_ref: f64) -> f64 {
    m[0].max(m[1]).max(m[2]).max(1e-12) * v_ref * v_ref
}

/// `xi` of [`SyncForm::TimeOffset`](crate::params::SyncForm::TimeOffset), the default:
/// (8) with its gain normalised by the reference speed.
///
/// ```text
/// xi = 1 + (r_x x~^T M v_d + g_v v~^T M v_d) / (v_d^T M v_d + M_p v_ref^2)
/// ```
///
/// `x~^T M v_d / v_d^T M v_d` is the time (s) by which the robot is ahead of the
/// reference along it, `v~^T M v_d / v_d^T M v_d` its speed relative to the reference
/// along it; the law is proportional-derivative on that time offset, which it removes
/// with time constant `1/r_x` (`r_x` = `rate`: `sync_offset_rate` with fixtures,
/// `sync_offset_rate_free` without; `g_v` = `sync_speed_gain`). The paper's (8) is
/// `1 + n_y x~_db^T M v_d`: the same inner product, so the same sign and the same
/// situations of Sec. 2.2 (ahead, behind, normal to `v_d`, `v_d = 0`), but with a
/// constant gain. With the paper's `n_y M_6` (about 1e5 per metre) any error beyond the
/// 8 mm deadband drives the phase rate to a bound, pause or full speed, and the bounded
/// phase acceleration turns that into a limit cycle; inside the band (8) does nothing.
/// Normalised, the demand on the phase rate is the offset in seconds times `r_x`,
/// whatever the speed; no deadband is needed (a 2 mm lead at 0.3 m/s is 7 ms, a 7 %
/// speed-up at 10/s). `v_ref` = 1 cm/s bounds it as the DMP pauses; `M_p` is the largest
/// position weight of `M`. Theorem 1 does not depend on `xi` (it enters only the phase
/// rate, and (30) is untouched), so it holds.
///
/// Measured (pick-and-place, 10 seeds of 90 s each for the practised operator, timing
/// variation 0, and the nominal one, 5 %; `python benches/param_study.py pick-and-place
/// '{...}'` with the overrides of each row, and `... modification` / `... sync-comparison`
/// for the modification and Fig. 8 figures; the defaults' sweep is in the README):
///
/// | form (rates with / without fixtures) | with fixtures, practised / nominal | without fixtures, practised / nominal | without: worst energy residual, feedforward |
/// |---|---|---|---|
/// | `Paper` (10/s, kappa-weighted) | 4 [4, 5] / 5 [4, 7], all seeds | 6 [5, 8] on 6 of 10 / none of 10 | 0.046 J, 43.5 N, 11.6 N m |
/// | `TimeOffset`, 10 / 10 | the same | 5 [5, 6] on 7 / 6 [5, 6] on 4 | 0.018 J, 17.6 N, 3.2 N m |
/// | `TimeOffset`, 10 / 7 | the same | 4 [4, 8] on 8 / 5 [5, 6] on 6 | 0.020 J, 12.2 N, 1.8 N m |
/// | `TimeOffset`, 10 / 5 (default) | the same | 4 [4, 8] on 10 / 6 [5, 7] on 6 | 0.0041 J, 8.9 N, 0.97 N m |
/// | `TimeOffset`, 10 / 3 | the same | 4 [4, 6] on 10 / 6 [5, 6] on 2 | 0.0039 J, 7.8 N, 0.70 N m |
/// | `TimeOffset`, 5 / 5 | nominal on 4 of 10 only (6 [5, 8]) | as the default | as the default |
/// | `TimeOffset`, 20 / 20 | 7 [5, 10] on 7 / 8 [5, 9] on 6 | none of 10 / 1 of 10 | 0.064 J |
///
/// With fixtures the error stays inside the band, where both forms act alike (the
/// results are identical; the rows above ran without the force lead below).
///
/// **The person's force as a lead** (`force_compliance` = `c_f`, the controller passes
/// `sync_force_compliance` with fixtures and 0 without). The fixture holds the robot near
/// the reference, so a person who wants to go faster or slower than the reference shows
/// it as force along the path, which the pose error barely sees: the nominal person's
/// 5 % timing variation kept about 1 N on the hand, and the cubic force term of (26) held
/// kappa back. `x~` is replaced by `x~ + [c_f F_P; 0]` (1 N along `v_d` at
/// `c_f` = 2 mm/N counts as 2 mm ahead). Measured with fixtures, same 10 seeds, practised
/// / nominal operator: `c_f` = 0: 4 [4, 5] / 5 [4, 7]; 0.002 (default): 4 [4, 5] /
/// 4 [4, 5], energy residual at most 0.0014 J, feedforward at most 3.4 N / 0.72 N m,
/// effort to autonomy 44 / 48 N s (from 48 / 61); 0.003: 4 [4, 5] / 4 [4, 5]; 0.005:
/// one nominal seed took 8. Adding the torque as an orientation lead (0.1 rad/(N m))
/// changed nothing in pick-and-place and is left out. Without fixtures the robot is
/// compliant and the lead shows as pose error; the force term there (0.003 m/N) reached
/// autonomy on more nominal seeds (9 of 10) but broke the energy and feedforward bounds
/// on some (0.012 J, 2.8 N m), so it is off without fixtures. Fig. 8's comparison
/// (20 % timing variation) is worse with it: position + orientation gives the lower
/// orientation error on 3 of 5 seeds instead of 4 (README).
///
/// **The phase-acceleration bound** (`max_phase_accel`) with this form (10 seeds,
/// practised / nominal): 0.5/s, the bound the paper's form needed: with fixtures
/// 4 [4, 5] / 4 [4, 5], without 4 [4, 8] on 10 / 6 [5, 7] on 6, re-entry after a
/// modification on 1 of 5 seeds. **1/s (default)**: with fixtures 4 [4, 5] / 4 [4, 5]
/// (4 on 9 and 7 of 10 seeds), without 4 [4, 5] on 10 / 6 [5, 7] on 6, worst energy
/// residual 0.0012 J, feedforward 5.3 N / 0.92 N m; re-entry on 5 of 5. 2/s: energy
/// residuals up to 0.40 J with fixtures. (With 10/s as the rate without fixtures, 1-2/s
/// gave 0.012-0.033 J there.)
#[must_use]
#[allow(clippy::too_many_arguments)]
pub fn xi_time_offset(
    x_err: &Vector6<f64>,
    v_err: &Vector6<f64>,
    v_d: &Vector6<f64>,
    f_h: &Vector6<f64>,
    p: &Params,
    m: &[f64; 6],
    rate: f64,
    force_compliance: f64,
) -> f64 {
    let mut num_v = 0.0;
    let mut num_x = 0.0;
    let mut den = 0.0;
    for k in 0..6 {
        let mv = m[k] * v_d[k];
        // The person's force counts as a position lead c_f F_P (position rows only).
        let lead = if k < 3 {
            force_compliance * f_h[k]
        } else {
            0.0
        };
        num_v += v_err[k] * mv;
        num_x += (x_err[k] + lead) * mv;
        den += v_d[k] * mv;
    }
    let reg = speed_regulariser(m);
    1.0 + (p.sync_speed_gain * num_v + rate * num_x) / (den + reg)
}

/// `xi` of [`SyncForm::Projection`](crate::params::SyncForm::Projection): the law of
/// [`xi_time_offset`] with the lead (s of nominal time) found by projection onto the
/// learned path ([`crate::path::PathTable::lead`]):
///
/// ```text
/// xi = 1 + r_x lead + g_v v~^T M v_d / (v_d^T M v_d + M_p v_ref^2)
/// ```
#[must_use]
pub fn xi_projection(
    lead: f64,
    v_err: &Vector6<f64>,
    v_d: &Vector6<f64>,
    p: &Params,
    m: &[f64; 6],
    rate: f64,
) -> f64 {
    // The relative-speed term is xi_time_offset's with no position lead.
    let zero = Vector6::zeros();
    xi_time_offset(&zero, v_err, v_d, &zero, p, m, 0.0, 0.0) + rate * lead
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_rate_agrees_with_printed_law_near_tau_s() {
        // Small xi offsets: both laws give the same tau trajectory to first order.
        let tau_s = 5.0;
        let mut pr = Params::default();
        pr.sync_law = SyncLaw::PhaseRate;
        pr.max_phase_accel = 1e9;
        let mut pp = pr.clone();
        pp.sync_law = SyncLaw::Printed;
        for eps in [1e-3, -1e-3, 2e-3] {
            let mut a = PhaseClock::new(tau_s);
            let mut b = PhaseClock::new(tau_s);
            let xi = 1.0 + eps;
            for _ in 0..50 {
                a.update(xi, 1e-3, &pr);
                b.update(xi, 1e-3, &pp);
            }
            let da = a.tau - tau_s;
            let db = b.tau - tau_s;
            // Deviations agree to first order: relative difference O(eps).
            assert!(((da - db) / db).abs() < 20.0 * eps.abs(), "{da} vs {db}");
            // And both head for tau_s / (xi + delta).
            assert!(da.signum() == (-eps).signum());
        }
    }

    #[test]
    fn phase_rate_is_bounded() {
        let p = Params::default();
        let mut c = PhaseClock::new(4.0);
        for _ in 0..5000 {
            c.update(1e6, 1e-3, &p);
            assert!(c.sigma() <= p.max_speedup + 1e-12);
            assert!(c.rate_dot().abs() * c.tau_s <= p.max_phase_accel * (1.0 + 1e-9));
        }
        assert!((c.sigma() - p.max_speedup).abs() < 1e-12);
        // Flip xi negative: the clock decelerates at the bounded rate, no jump.
        let mut prev = c.sigma();
        for _ in 0..5000 {
            c.update(-1e6, 1e-3, &p);
            assert!((prev - c.sigma()) <= p.max_phase_accel * 1e-3 * (1.0 + 1e-9));
            prev = c.sigma();
            assert!(c.tau > 0.0 && c.tau.is_finite());
        }
        assert!((c.sigma() - p.delta).abs() < 1e-12, "paused");
        assert!(c.tau <= c.tau_s / p.delta * (1.0 + 1e-9));
    }

    #[test]
    fn printed_law_switches_hard() {
        // The law as printed drives tau to tau_s/delta within milliseconds when xi <= 0:
        // the phase rate falls by ~99 % in 50 ms, far beyond the bounded law.
        let mut p = Params::default();
        p.sync_law = SyncLaw::Printed;
        let mut c = PhaseClock::new(4.0);
        for _ in 0..50 {
            c.update(-1.0, 1e-3, &p);
        }
        assert!(c.sigma() < 0.01, "sigma {}", c.sigma());
    }

    #[test]
    fn deadband_is_continuous() {
        let v = nalgebra::Vector3::new(0.006, 0.0, 0.0);
        assert_eq!(deadband3(&v, 0.008), nalgebra::Vector3::zeros());
        let v = nalgebra::Vector3::new(0.0, 0.0081, 0.0);
        assert!((deadband3(&v, 0.008)[1] - 0.0001).abs() < 1e-15);
    }

    #[test]
    fn time_offset_term_removes_in_band_offsets_and_stays_bounded() {
        let mut p = Params::default();
        p.sync_speed_gain = 0.0;
        let m = p.sync_m();
        let v_d = Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0);
        let zero = Vector6::zeros();
        // 4 mm ahead along v_d at 0.2 m/s: 20 ms ahead; r_x = 10/s asks for 20 % more speed.
        let ahead = Vector6::new(0.004, 0.0, 0.0, 0.0, 0.0, 0.0);
        let x_ahead = xi_with_speed(&ahead, &zero, &v_d, &p, &m, 1.0);
        let lead_s = 0.004 * 0.2 / (0.2 * 0.2 + 0.01 * 0.01);
        assert!((x_ahead - (1.0 + 10.0 * lead_s)).abs() < 1e-12, "{x_ahead}");
        // Behind: slower; across the path: no effect; weight 0 or rate 0: (8) exactly.
        let behind = -ahead;
        assert!(xi_with_speed(&behind, &zero, &v_d, &p, &m, 1.0) < 1.0);
        let across = Vector6::new(0.0, 0.004, 0.0, 0.0, 0.0, 0.0);
        assert!((xi_with_speed(&across, &zero, &v_d, &p, &m, 1.0) - 1.0).abs() < 1e-15);
        assert_eq!(
            xi_with_speed(&ahead, &zero, &v_d, &p, &m, 0.0),
            xi(&ahead, &v_d, &p, &m)
        );
        // Beyond the band only the band's share counts (then (8) acts).
        let far = Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0);
        let at_band = Vector6::new(p.deadband_position_m, 0.0, 0.0, 0.0, 0.0, 0.0);
        let extra_far = xi_with_speed(&far, &zero, &v_d, &p, &m, 1.0) - xi(&far, &v_d, &p, &m);
        let extra_band = xi_with_speed(&at_band, &zero, &v_d, &p, &m, 1.0) - 1.0;
        assert!(
            (extra_far - extra_band).abs() < 1e-12,
            "{extra_far} vs {extra_band}"
        );
        // Orientation counts through M as in (8): a rotation ahead of the reference.
        let w_d = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.5);
        let rot_ahead = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.01);
        assert!(xi_with_speed(&rot_ahead, &zero, &w_d, &p, &m, 1.0) > 1.0);
    }

    #[test]
    fn time_offset_form_is_proportional_to_the_lead_in_seconds_whatever_the_speed() {
        let mut p = Params::default();
        p.sync_speed_gain = 0.0;
        let m = p.sync_m();
        let zero = Vector6::zeros();
        let reg = m[0] * SPEED_REF_M_PER_S * SPEED_REF_M_PER_S;
        // A lead of 20 ms along v_d asks for 1 + r_x * 0.02 at any speed (up to v_ref).
        for speed in [0.05, 0.2, 0.5] {
            let v_d = Vector6::new(0.0, speed, 0.0, 0.0, 0.0, 0.0);
            let ahead = Vector6::new(0.0, 0.02 * speed, 0.0, 0.0, 0.0, 0.0);
            let x = xi_time_offset(&ahead, &zero, &v_d, &zero, &p, &m, 10.0, 0.0);
            let expect = 1.0 + 10.0 * 0.02 * (m[1] * speed * speed) / (m[1] * speed * speed + reg);
            assert!((x - expect).abs() < 1e-12, "{x} vs {expect}");
            assert!((x - 1.2).abs() < 0.01 * 1.2, "{x}");
        }
        // Far beyond the paper's deadband the demand stays proportional: (8) would ask
        // for thousands (a bound), this asks for 1 + r_x * lead.
        let v_d = Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0);
        let far = Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0);
        let lead_s = 0.05 / 0.3;
        let x = xi_time_offset(&far, &zero, &v_d, &zero, &p, &m, 5.0, 0.0);
        assert!((x - (1.0 + 5.0 * lead_s)).abs() < 1e-3, "{x}");
        assert!(xi(&far, &v_d, &p, &m) > 1000.0);
        // Behind: slower; across the path, or no reference motion: nominal; rate 0: 1.
        assert!(xi_time_offset(&-far, &zero, &v_d, &zero, &p, &m, 5.0, 0.0) < 1.0);
        let across = Vector6::new(0.0, 0.05, 0.02, 0.0, 0.0, 0.0);
        assert!(
            (xi_time_offset(&across, &zero, &v_d, &zero, &p, &m, 5.0, 0.0) - 1.0).abs() < 1e-15
        );
        assert!((xi_time_offset(&far, &zero, &zero, &zero, &p, &m, 5.0, 0.0) - 1.0).abs() < 1e-15);
        assert_eq!(
            xi_time_offset(&far, &zero, &v_d, &zero, &p, &m, 0.0, 0.0),
            1.0
        );
        // The speed term: moving 10 % faster than the reference along it.
        p.sync_speed_gain = 1.0;
        let faster = Vector6::new(0.03, 0.0, 0.0, 0.0, 0.0, 0.0);
        let x = xi_time_offset(&zero, &faster, &v_d, &zero, &p, &m, 5.0, 0.0);
        assert!((x - 1.1).abs() < 1e-3, "{x}");
        // Orientation counts through M: a rotation ahead of a rotating reference.
        let w_d = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.5);
        let rot_ahead = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.01);
        assert!(xi_time_offset(&rot_ahead, &zero, &w_d, &zero, &p, &m, 5.0, 0.0) > 1.0);
    }

    #[test]
    fn the_persons_force_along_the_path_counts_as_a_lead() {
        let mut p = Params::default();
        p.sync_speed_gain = 0.0;
        let m = p.sync_m();
        let zero = Vector6::zeros();
        let v_d = Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0);
        let c_f = 0.002;
        // 1 N forward at 2 mm/N is exactly a 2 mm lead.
        let push = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let lead = Vector6::new(0.002, 0.0, 0.0, 0.0, 0.0, 0.0);
        let by_force = xi_time_offset(&zero, &zero, &v_d, &push, &p, &m, 10.0, c_f);
        let by_pose = xi_time_offset(&lead, &zero, &v_d, &zero, &p, &m, 10.0, 0.0);
        assert!(
            (by_force - by_pose).abs() < 1e-12 && by_force > 1.0,
            "{by_force} {by_pose}"
        );
        // Pulling back slows down; across the path, a torque, or compliance 0: nothing.
        assert!(xi_time_offset(&zero, &zero, &v_d, &-push, &p, &m, 10.0, c_f) < 1.0);
        let across = Vector6::new(0.0, 3.0, -2.0, 0.5, 0.5, 0.5);
        assert!(
            (xi_time_offset(&zero, &zero, &v_d, &across, &p, &m, 10.0, c_f) - 1.0).abs() < 1e-15
        );
        assert_eq!(
            xi_time_offset(&zero, &zero, &v_d, &push, &p, &m, 10.0, 0.0),
            1.0
        );
    }

    #[test]
    fn wrench_phase_accel_bound_keeps_the_whole_reference_acceleration_in_the_budget() {
        // The default budget, 15 N and 1.5 N m, and an arm-like coupled inertia
        // (kg, kg m, kg m^2).
        let p = Params::default();
        let mut lambda = nalgebra::Matrix6::<f64>::zeros();
        lambda
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&nalgebra::Matrix3::new(
                4.0, 0.5, 0.2, 0.5, 3.0, 0.1, 0.2, 0.1, 2.5,
            ));
        lambda
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&nalgebra::Matrix3::new(
                0.2, 0.02, 0.0, 0.02, 0.15, 0.01, 0.0, 0.01, 0.1,
            ));
        lambda[(0, 4)] = 0.1;
        lambda[(4, 0)] = 0.1;
        let v_nom = Vector6::new(0.05, 0.0, 0.02, 0.2, 1.5, 0.1);
        let a_now = Vector6::new(1.0, 0.3, 0.0, 0.5, 6.0, 0.4);
        let b = wrench_phase_accel_bound(&lambda, &v_nom, &a_now, &p);
        assert!(b.is_finite() && b > 0.0, "{b}");
        // At the bound the tighter part is exactly at its budget (the norms add), the
        // other within its own; the triangle inequality then bounds the sum.
        let (wa, wv) = (lambda * a_now, lambda * v_nom);
        let lin = wa.fixed_rows::<3>(0).norm() + b * wv.fixed_rows::<3>(0).norm();
        let ang = wa.fixed_rows::<3>(3).norm() + b * wv.fixed_rows::<3>(3).norm();
        assert!(lin <= p.ref_wrench_force + 1e-9 && ang <= p.ref_wrench_torque + 1e-9);
        assert!(
            (lin - p.ref_wrench_force).abs() < 1e-9 || (ang - p.ref_wrench_torque).abs() < 1e-9,
            "{lin} N, {ang} N m"
        );
        let total = lambda * (a_now + v_nom * b);
        assert!(total.fixed_rows::<3>(0).norm() <= p.ref_wrench_force + 1e-9);
        assert!(total.fixed_rows::<3>(3).norm() <= p.ref_wrench_torque + 1e-9);
        // Nothing left of the budget: no phase acceleration (the controller keeps
        // max_phase_accel as a floor).
        let over = a_now * 10.0;
        assert_eq!(wrench_phase_accel_bound(&lambda, &v_nom, &over, &p), 0.0);
        // Without a budget, or for a part with no nominal twist: no bound from it.
        let mut none = p.clone();
        none.ref_wrench_force = 0.0;
        none.ref_wrench_torque = 0.0;
        assert_eq!(
            wrench_phase_accel_bound(&lambda, &v_nom, &a_now, &none),
            f64::INFINITY
        );
        assert_eq!(
            wrench_phase_accel_bound(&lambda, &Vector6::zeros(), &a_now, &p),
            f64::INFINITY
        );
        // NaN in: the bound is 0, never NaN.
        let nan = Vector6::repeat(f64::NAN);
        assert_eq!(wrench_phase_accel_bound(&lambda, &nan, &a_now, &p), 0.0);
        // ... also when only one part is NaN.
        let mut half = v_nom;
        half[0] = f64::NAN;
        assert_eq!(wrench_phase_accel_bound(&lambda, &half, &a_now, &p), 0.0);
    }

    #[test]
    fn phase_accel_bound_relaxes_only_where_the_reference_moves_slowly() {
        let p = Params::default();
        // At 0.3 m/s the translational limit (0.2 m/s^2) asks for less than the constant
        // bound: the constant bound holds.
        let fast_lin = Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(phase_accel_bound(&fast_lin, &p), p.max_phase_accel);
        // At 2 cm/s: 0.2 / 0.02 = 10/s, so that v_nom * sigma_dot stays at 0.2 m/s^2.
        let slow = Vector6::new(0.0, 0.02, 0.0, 0.0, 0.0, 0.0);
        assert!((phase_accel_bound(&slow, &p) - 10.0).abs() < 1e-12);
        // The tighter of the two parts counts: turning at 0.5 rad/s allows 2/s.
        let turning = Vector6::new(0.0, 0.02, 0.0, 0.0, 0.0, 0.5);
        assert!((phase_accel_bound(&turning, &p) - 2.0).abs() < 1e-12);
        // At rest the cap; with both limits 0 the constant bound everywhere.
        assert_eq!(
            phase_accel_bound(&Vector6::zeros(), &p),
            MAX_PHASE_ACCEL_AT_REST
        );
        let mut off = p.clone();
        off.phase_accel_lin = 0.0;
        off.phase_accel_ang = 0.0;
        assert_eq!(
            phase_accel_bound(&Vector6::zeros(), &off),
            p.max_phase_accel
        );
        // The clock honours a bound passed to it.
        let mut c = PhaseClock::new(4.0);
        c.update_bounded(1e6, 1e-3, &p, 10.0);
        assert!(
            (c.rate_dot() * c.tau_s - 10.0).abs() < 1e-9,
            "{}",
            c.rate_dot() * c.tau_s
        );
    }

    #[test]
    fn projection_form_is_the_time_offset_form_with_the_lead_given() {
        let p = Params::default();
        let m = p.m6();
        let zero = Vector6::zeros();
        let v_d = Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0);
        // A lead of 20 ms at r_x = 10/s: 20 % faster; the relative-speed term as in
        // xi_time_offset.
        assert!((xi_projection(0.02, &zero, &v_d, &p, &m, 10.0) - 1.2).abs() < 1e-12);
        let v_err = Vector6::new(0.02, 0.0, 0.0, 0.0, 0.0, 0.0);
        let a = xi_projection(0.0, &v_err, &v_d, &p, &m, 10.0);
        let b = xi_time_offset(&zero, &v_err, &v_d, &zero, &p, &m, 10.0, 0.0);
        assert!((a - b).abs() < 1e-12 && a > 1.05, "{a} {b}");
        assert!(xi_projection(-0.05, &zero, &v_d, &p, &m, 10.0) < 1.0);
    }
}
