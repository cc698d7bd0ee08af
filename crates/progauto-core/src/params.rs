//! Every parameter of the method in one type, with the values of the paper's Sec. 3 as
//! defaults. Each field's doc gives the paper's symbol and the unit. [`Params::validate`]
//! rejects values out of range and checks the conditions the passivity proof needs
//! (`x_bar > 2 delta_t`, `mu_c > 1`, `D_0` positive definite).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How the temporal scaling of (7) is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SyncLaw {
    /// Adapt the phase rate `sigma = tau_s / tau` toward `xi + delta` (the equilibrium of
    /// (7)), with the speed-up bounded by `max_speedup` and `|sigma-dot|` bounded by
    /// `max_phase_accel`. Agrees with (7) to first order near `tau = tau_s`.
    PhaseRate,
    /// Eq. (7) as printed, integrated on `tau` (explicit Euler), with no bound. Kept so that
    /// the difference can be shown.
    Printed,
}

/// The form of the synchronisation signal `xi` of (8) (see the `sync` module).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SyncForm {
    /// (8) with its gain normalised by `v_d^T M v_d`: a proportional-derivative law on
    /// the time by which the robot is ahead of the reference along it,
    /// `xi = 1 + (r_x x~^T M v_d + g_v v~^T M v_d) / (v_d^T M v_d + M_p v_ref^2)`, with
    /// `r_x` = `sync_offset_rate` (fixtures on) or `sync_offset_rate_free` (off),
    /// `g_v` = `sync_speed_gain`, and with fixtures `x~` plus `c_f F_P` (the person's
    /// force as a lead, `sync_force_compliance`). No deadband and no `n_y`. A departure
    /// from the paper, measured in `sync::xi_time_offset`; the default until the
    /// projection below (`sync_form = "time_offset"`).
    TimeOffset,
    /// As [`SyncForm::TimeOffset`], with the lead found by projecting the robot's pose
    /// onto the learned path (`path::PathTable::lead`) instead of along `v_d`:
    /// `xi = 1 + r_x lead + g_v v~^T M v_d / (v_d^T M v_d + M_p v_ref^2)`. The same lead
    /// on a straight path; it does not vanish where the path rests (Fig. 8). With
    /// fixtures the person's force and torque count as leads (`sync_force_compliance`,
    /// `sync_torque_compliance`). Default (a departure from the paper, measured in
    /// `path` and the README, Results: the same pick-and-place figures, Fig. 8's hand-over).
    Projection,
    /// (8) as printed (`n_y`, the deadband of Sec. 3), plus the relative-speed and the
    /// in-band time-offset terms of `sync::xi_with_speed`; `sync_speed_gain = 0` and
    /// `sync_offset_rate = 0` give (8) exactly.
    Paper,
}

/// Parameters of the progressive-automation controller. Defaults are the paper's (Sec. 3)
/// where it gives a value; the others are documented choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    // ---- DMP (1)-(6), appendix A ----
    /// `alpha_y` of (1), (3), 1/s-scaled gain (dimensionless with tau). Paper: 10.
    pub alpha_y: f64,
    /// `beta_y` of (1), (3). Paper: alpha_y / 4 (critically damped).
    pub beta_y: f64,
    /// `alpha_x` of the canonical system (6). Paper: 1.
    pub alpha_x: f64,
    /// `N`, number of Gaussian kernels per forcing term (not in the paper; chosen from
    /// the measured error curve in the `dmp` module docs).
    pub n_kernels: usize,
    /// Kernel width as a multiple of the spacing between neighbouring centres (sigma_i =
    /// `kernel_overlap` * (c_i - c_{i+1})), dimensionless.
    pub kernel_overlap: f64,

    // ---- synchronisation (7)-(9) ----
    /// `n_y` of (8), intensity of synchronisation. Paper: 100. Used by
    /// [`SyncForm::Paper`] only (the default form normalises the gain instead).
    pub n_y: f64,
    /// `a_tau` of (7), 1/s. Paper: 100.
    pub a_tau: f64,
    /// `delta` of (7), dimensionless. Paper: 1e-4.
    pub delta: f64,
    /// Deadband on the position error used in (8), m. Paper: 8 mm. [`SyncForm::Paper`]
    /// only, as the next one.
    pub deadband_position_m: f64,
    /// Deadband on the orientation error angle theta_e used in (8), rad. Paper: 5 deg.
    pub deadband_orientation_rad: f64,
    /// Diagonal of `M` in (8). `None` means `M_6` of (23) built from `r_bar`, `theta_bar`
    /// (the paper's choice). Position-only synchronisation: zeros in the last three.
    pub sync_weights: Option<[f64; 6]>,
    /// Integration of (7): see [`SyncLaw`].
    pub sync_law: SyncLaw,
    /// Form of `xi` in (8): see [`SyncForm`]. Parameter files load missing fields with
    /// today's defaults (`projection`, `max_speedup` 1.5, the relaxed phase-acceleration
    /// bound). To reproduce runs made before: `sync_form = "time_offset"`,
    /// `max_speedup = 2`, `phase_accel_lin = phase_accel_ang = 0` (the previous
    /// defaults); before those, `sync_form = "paper"` and `max_phase_accel = 0.5`.
    pub sync_form: SyncForm,
    /// Gain `g_v` of the relative-speed term of `xi` (see `sync::xi_time_offset` and
    /// `sync::xi_with_speed`), dimensionless. Default 1. With [`SyncForm::Paper`] and
    /// `sync_offset_rate = 0`, 0 gives the paper's (8) exactly.
    pub sync_speed_gain: f64,
    /// Rate `r_x` (1/s) of the time-offset term, with fixtures: the time by which the
    /// robot is ahead of the reference along it (`x~^T M v_d / v_d^T M v_d`, or the
    /// projected lead) is removed with time constant `1/r_x`. [`SyncForm::Projection`]
    /// and [`SyncForm::TimeOffset`]: the whole error;
    /// [`SyncForm::Paper`]: the part inside the deadband only (beyond it (8) acts), and
    /// this rate also without fixtures, weighted by kappa. 0 turns the term off. Default
    /// 10/s (0.1 s), measured (`sync::xi_time_offset`).
    pub sync_offset_rate: f64,
    /// `r_x` (1/s) without fixtures, [`SyncForm::Projection`] and
    /// [`SyncForm::TimeOffset`]. Default 5/s,
    /// measured (`sync::xi_time_offset`): without the fixture's pull the error the law
    /// sees is larger, and 10/s saturates the phase-acceleration bound.
    pub sync_offset_rate_free: f64,
    /// Compliance `c_f` (m/N) by which the person's force counts as a position lead in
    /// [`SyncForm::Projection`] and [`SyncForm::TimeOffset`], with fixtures only: the fixture holds the robot near the
    /// reference, so a person who leads along the path shows it as force rather than as
    /// position error. 1 N along `v_d` counts as 2 mm ahead. Default 0.002 m/N, measured
    /// (`sync::xi_time_offset`); 0 turns it off.
    pub sync_force_compliance: f64,
    /// The person's torque counted as an orientation lead, rad/(N m), with
    /// [`SyncForm::Projection`] and fixtures only: the robot's orientation is turned by
    /// `c_t tau_P` (a rotation vector) before it is projected onto the path. The fixture
    /// holds the tool on the reference, so a person who turns ahead shows it as torque
    /// (Fig. 8's pure rotation). Default 0.3 rad/(N m) (about the inverse of the nominal
    /// grip's 3 N m/rad). With the other defaults it makes no measured difference on
    /// Fig. 8's task: 0.1 and 0.3 both hand over on seeds 1-3 of 0-3, every bound met
    /// (nominal person, 70 s, `python benches/param_study.py sync-comparison
    /// '{"sync_torque_compliance": 0.1}' --seeds 4`). 0 turns it off.
    pub sync_torque_compliance: f64,
    /// `v_ref` of the projection's penalty on the lead, m/s ([`SyncForm::Projection`]):
    /// a lead of `t` costs as much as a position error of `v_ref t`, so where the path
    /// moves slower than `v_ref` a small pose mismatch is not read as a time offset.
    /// Default 0.06 m/s: with 0.01 (the time-offset form's `v_ref`) a person resting a
    /// few millimetres short of the learned rest point paused the DMP there. Measured on
    /// Fig. 8's task (nominal person, seeds 0-3, 70 s, `python benches/param_study.py
    /// sync-comparison '{"sync_projection_speed_ref": 0.01}' --seeds 4`): 0.01 hands over
    /// on 2 of 4 seeds and breaks the bounds on two (0.035 J, 2.6 and 2.2 N m); 0.06 on 3,
    /// every bound met.
    pub sync_projection_speed_ref: f64,
    /// Largest phase rate relative to the nominal, `sigma_max` (>= 1), dimensionless.
    /// Default 1.5: the reference's own acceleration scales with `sigma^2`, and with 2 a
    /// DMP catching up through Fig. 8's turn asked for up to 13 N m of feedforward
    /// (nominal person, seeds 0-3, 70 s, `python benches/param_study.py sync-comparison
    /// '{"max_speedup": 2}' --seeds 4`: peak 0.6-12.9 N m and 0.089 J with 2, 0.5-1.9 N m
    /// and at most 0.0053 J with 1.5; autonomy on 3 of 4 seeds either way). Was 2.
    pub max_speedup: f64,
    /// Bound on `|d sigma / dt|`, 1/s: a pause from nominal speed takes at least
    /// `1/max_phase_accel` s, so the reference decelerates at most about
    /// `max_phase_accel * |v_nominal|`. Default 1/s (0.3 m/s^2 at 0.3 m/s), measured with
    /// the default form (`sync::xi_time_offset`: fewer demonstrations than 0.5/s, and
    /// re-entry after a modification on 5 of 5 seeds instead of 1; 2/s breaks the energy
    /// bound). The paper's form needs 0.5/s (`sync::xi_with_speed`; with 4/s (8)
    /// diverges without fixtures).
    pub max_phase_accel: f64,
    /// Where the reference moves slowly, the bound on `|d sigma / dt|` is relaxed so
    /// that the reference acceleration it causes, `|v_nominal| |d sigma / dt|`, stays
    /// within this (m/s^2, translation) and [`Params::phase_accel_ang`] (rotation):
    /// `sigma_dot_max = clamp(min(a_lin / |v_nom|, a_ang / |omega_nom|), max_phase_accel,
    /// MAX_PHASE_ACCEL_AT_REST)` (`sync::phase_accel_bound`). A DMP that waited at a
    /// via point passed at rest can then start as fast as the person does. 0 (both) gives
    /// the constant bound `max_phase_accel`. Default 0.2 m/s^2 (1/s at 0.2 m/s).
    /// Measured on Fig. 8's task (nominal person, seeds 0-3, 70 s, `python
    /// benches/param_study.py sync-comparison '{"phase_accel_lin": 0, "phase_accel_ang":
    /// 0}' --seeds 4`): autonomy on 3 of 4 seeds with it, 1 without. Relaxed everywhere
    /// in the segment (before `sync::RELAXED_SPAN`) and with the time-offset form and
    /// `max_speedup` 2, it broke pick-and-place's bounds on one run of 40 (1.1 J, 14.5 N;
    /// `param_study.py pick-and-place` at commit c6831c2 plus the bound); with today's
    /// defaults every bound of the sweep's main tables holds (README, Results).
    pub phase_accel_lin: f64,
    /// The rotational part of the relaxed bound, rad/s^2 (see [`Params::phase_accel_lin`]).
    /// Default 1 rad/s^2 (1/s at 1 rad/s).
    pub phase_accel_ang: f64,
    /// Largest acceleration of the reference's own (nominal) motion, `sigma^2 |a_nom|`,
    /// m/s^2 (0: no limit): the phase rate is capped along the learned path so that a DMP
    /// catching up does not run a fast part of its path faster than this
    /// ([`crate::path::PathTable::sigma_cap`]; the clock slows down ahead of time, at
    /// `max_phase_accel`). `sigma_max` bounds only the speed-up; the acceleration grows
    /// as `sigma^2` and with the path's own acceleration, which grows when a guided
    /// repetition in which the DMP raced is learned (Fig. 8's nominal person, seed 7:
    /// 0.36 m/s^2 and 1.7 rad/s^2 in the first fit, 1.8 m/s^2 and 11.6 rad/s^2 by the
    /// fifth, peak feedforward 18 N and 4.8 N m). Default 1 m/s^2: the shipped tasks'
    /// first demonstrations reach at most 0.4 m/s^2 (2.3x that at `sigma_max` 1.5).
    pub ref_accel_lin: f64,
    /// The rotational part of [`Params::ref_accel_lin`], rad/s^2 (0: no limit). Default
    /// 3 rad/s^2 (first demonstrations: pick-and-place up to 1 rad/s^2, Fig. 8's pure
    /// rotation 1.7 rad/s^2).
    pub ref_accel_ang: f64,
    /// Wrench budget of the reference's own acceleration, force part, N (0: none): the
    /// phase rate is also capped so that `|[Lambda_x sigma^2 a_nom]_lin|` stays within it
    /// along the path ahead, with the `Lambda_x` of now
    /// ([`crate::path::PathTable::wrench_cap`], recomputed every
    /// `damping_update_period` cycles). `ref_accel_lin` bounds the acceleration; this
    /// bounds what it costs on the arm, which grows with `Lambda_x` (without it 2.28 N m
    /// after a modification, seed 2, 150 s; 1.87 N m with it, 1.82 N m with the clock's
    /// acceleration budgeted as below). Where the
    /// phase-acceleration bound is relaxed above `max_phase_accel`, the clock's own
    /// acceleration `Lambda_x sigma-dot v_nom` gets what is left of the budget
    /// ([`crate::sync::wrench_phase_accel_bound`]; before it, seed 2 reached 2.003 N m
    /// over 250 s, 1.89 N m with it). Outside the budget remain `sigma-dot` up to
    /// `max_phase_accel`, the cap's recomputation every 10 cycles and `C_x v`, so it
    /// sits below the 20 N / 2 N m (75 %).
    pub ref_wrench_force: f64,
    /// The torque part of [`Params::ref_wrench_force`], N m (0: none).
    pub ref_wrench_torque: f64,

    // ---- virtual fixture (12)-(23) ----
    /// `r_bar`, fixture radius in position, m. Paper: 0.02.
    pub r_bar: f64,
    /// `theta_bar`, fixture radius in orientation, rad. Paper: 10 deg.
    pub theta_bar: f64,
    /// `k_vf`, fixture gain of (19), J (the potential U is dimensionless). Paper: 0.1.
    pub k_vf: f64,
    /// Switch the virtual fixtures off (the paper's Fig. 7 comparison).
    pub fixtures_enabled: bool,

    // ---- variable stiffness (24)-(26) ----
    /// `lambda_1` of (26), m. Paper: 0.02.
    pub lambda_1: f64,
    /// `lambda_2` of (26), N^3. Paper: 10.
    pub lambda_2: f64,
    /// `gamma_1` of (26), 1/m (weights torques against forces). Paper: 3.
    pub gamma_1: f64,
    /// `gamma_2` of (26), m (weights eps_e against position error). Paper: 0.1.
    pub gamma_2: f64,
    /// `f_r` of (26), s. Paper: 4.
    pub f_r: f64,
    /// `f_min` of (26), 1/s. Paper: 0.01.
    pub f_min: f64,
    /// `k_T` of (24), maximum translational stiffness, N/m. Paper: 2000.
    pub k_t: f64,
    /// `k_R` of (24), maximum rotational stiffness, Nm/rad. Paper: 100.
    pub k_r: f64,
    /// `kappa(0)` of (25). Paper: 0.
    pub kappa_0: f64,

    // ---- energy tank (31)-(35), (A3)-(A6) ----
    /// `mu_c` of (31), > 1. Paper: 20.
    pub mu_c: f64,
    /// `x_bar_t`, tank capacity, J. Paper: 10.
    pub x_bar: f64,
    /// `x_t(0)`, initial tank level, J. Paper: 0.2.
    pub x_t0: f64,
    /// `delta_t` of (A4)-(A6), J. Paper: 0.1.
    pub delta_t: f64,
    /// `delta_v` of (A5)-(A6), W. Paper: 0.5.
    pub delta_v: f64,
    /// Time-domain passivity observer on the tank (not in the paper: a departure, off by
    /// default). Each cycle the residual of the discrete energy balance over the last
    /// cycle, DESIGN.md's
    /// `r = V_k - V_(k-1) - v~_(k-1)^T F_h,(k-1) dt + (1 - 1/mu_c) v~_(k-1)^T D v~_(k-1) dt`
    /// with the controller's own (tared) `F_h`, is taken from the tank when positive, as far
    /// as the tank holds (`x_t >= 0`): the energy a 1 kHz loop makes beyond (36)-(38)
    /// (the zero-order hold of the command, the first-order supply) is paid from the same
    /// finite budget as the spring, after Ryu, Kwon and Hannaford's passivity observer.
    /// Cycles after a segment start, a mode change, a new path or a reset are skipped (V
    /// jumps there by design). `Output::observer_debit` logs what it took.
    ///
    /// Not in Free or Idle: without a reference the tank is untouched (DESIGN.md). After
    /// lost cycles the interval is longer than the period the record was billed for, so
    /// the first cycle after them may be billed more than its share.
    ///
    /// Off by default (README, Known limits): it is not the paper's tank, and in the
    /// sweep it empties the tank in 7 of 113 runs, none of which then hands over (two
    /// handovers of the soft, quickly yielding hands lost). Measured on:
    /// Fig. 8 (10 seeds) the metric goes to 0 with every handover and RMS error the
    /// same; pick-and-place (10 seeds, both operators, with and without fixtures) the
    /// same handovers; after a modification (5 seeds, 250 s) 0.0056-0.019 J instead of
    /// 0.012-0.042 J, since with an object in the gripper the tared sensor sees neither
    /// the object's weight nor its inertia (nor do `Lambda_x` and the gravity model) and
    /// their work stays outside the balance it pays (`python benches/param_study.py
    /// modification '{"passivity_observer": true}' --seeds 5 --duration 250`).
    pub passivity_observer: bool,

    // ---- damping of (30) ----
    /// Damping ratio of the double-diagonalisation design for (kappa K, Lambda_x).
    pub damping_ratio: f64,
    /// Diagonal of the damping floor `D_0` added to `D` (translational part), N s/m. Also
    /// the free-guidance damping of the first demonstration, F_tau = -D_0 v.
    pub d0_translation: f64,
    /// Diagonal of `D_0`, rotational part, N m s/rad. Default 1 (was 0.5; a one-off study
    /// of the pick-and-place simulation, 10 seeds of 90 s per value (`python
    /// benches/param_study.py pick-and-place '{"d0_rotation": ...}'` reruns it), run with the paper's
    /// form of the synchronisation, then the default; the sweep's figures for today's
    /// defaults are in README Results). At kappa near 0 it is
    /// most of the wrist's damping in the person's grip; with 0.5 the wrist still swung at
    /// the cues, demonstrations began in motion and the re-fits learned the swing. Without
    /// fixtures 1 of 10 practised seeds reached autonomy with 0.5, 6 with 1, 5 with 2, none
    /// with 4 (the wrist then follows the reference's angular velocity too firmly); with
    /// fixtures, nominal operator: 10 of 10 in 6 [5, 8] demonstrations with 0.5, 10 of 10
    /// in 5 [4, 7] with 1, 8 of 10 with 2).
    pub d0_rotation: f64,
    /// Recompute the Lambda_x-dependent factor of `D` every this many cycles (1 = every
    /// cycle); kappa enters every cycle exactly (`D = sqrt(kappa) G(Lambda_x) + D_0`). `D`
    /// stays positive definite in between. Default 10: 100 Hz at a 1 kHz loop.
    pub damping_update_period: u32,

    // ---- teaching supervisor ----
    /// Segment-end test of the DMP in autonomy (Sec. 3), position, m. Paper: 1e-4.
    pub goal_tolerance_m: f64,
    /// Segment-end test in autonomy, orientation angle, rad. Paper: 1e-3.
    pub goal_tolerance_rad: f64,
    /// Autonomy is left when kappa falls below this value (hysteresis; entered at 1).
    pub autonomy_exit_kappa: f64,
    /// Time the supervisor waits for the gripper before the next autonomous segment, s.
    pub gripper_dwell_s: f64,
    /// Capacity of each demonstration buffer, samples (one per control cycle).
    pub recording_capacity: usize,
    /// Largest number of segments in a task cycle.
    pub max_segments: usize,

    // ---- task-space mapping ----
    /// Joint damping applied in the null space of a redundant arm, N m s/rad.
    pub null_space_damping: f64,
    /// Joint stiffness toward a rest posture in the null space of a redundant arm (when
    /// the caller gives one), N m/rad.
    pub null_space_stiffness: f64,
    /// Smallest eigenvalue accepted for `J M^-1 J^T` (1/kg); below it the inverse is damped
    /// and the singularity flag is raised.
    pub singularity_threshold: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            alpha_y: 10.0,
            beta_y: 2.5,
            alpha_x: 1.0,
            n_kernels: 40,
            kernel_overlap: 0.5,
            n_y: 100.0,
            a_tau: 100.0,
            delta: 1e-4,
            deadband_position_m: 0.008,
            deadband_orientation_rad: 5f64.to_radians(),
            sync_weights: None,
            sync_law: SyncLaw::PhaseRate,
            sync_form: SyncForm::Projection,
            sync_speed_gain: 1.0,
            sync_offset_rate: 10.0,
            sync_offset_rate_free: 5.0,
            sync_force_compliance: 0.002,
            sync_torque_compliance: 0.3,
            sync_projection_speed_ref: 0.06,
            max_speedup: 1.5,
            max_phase_accel: 1.0,
            phase_accel_lin: 0.2,
            phase_accel_ang: 1.0,
            ref_accel_lin: 1.0,
            ref_accel_ang: 3.0,
            ref_wrench_force: 15.0,
            ref_wrench_torque: 1.5,
            r_bar: 0.02,
            theta_bar: 10f64.to_radians(),
            k_vf: 0.1,
            fixtures_enabled: true,
            lambda_1: 0.02,
            lambda_2: 10.0,
            gamma_1: 3.0,
            gamma_2: 0.1,
            f_r: 4.0,
            f_min: 0.01,
            k_t: 2000.0,
            k_r: 100.0,
            kappa_0: 0.0,
            mu_c: 20.0,
            x_bar: 10.0,
            x_t0: 0.2,
            delta_t: 0.1,
            delta_v: 0.5,
            passivity_observer: false,
            damping_ratio: 1.0,
            d0_translation: 10.0,
            d0_rotation: 1.0,
            damping_update_period: 10,
            goal_tolerance_m: 1e-4,
            goal_tolerance_rad: 1e-3,
            autonomy_exit_kappa: 0.8,
            gripper_dwell_s: 0.5,
            recording_capacity: 60_000,
            max_segments: 16,
            null_space_damping: 2.0,
            null_space_stiffness: 10.0,
            singularity_threshold: 1e-4,
        }
    }
}

impl Params {
    /// Whether the wrench budget on the reference is in use (`ref_wrench_force` or
    /// `ref_wrench_torque` above 0).
    #[must_use]
    pub fn has_wrench_budget(&self) -> bool {
        self.ref_wrench_force > 0.0 || self.ref_wrench_torque > 0.0
    }
}

/// Largest accepted `max_speedup` (the fastest a DMP ever runs, as a multiple of `1/tau_s`).
pub const MAX_SPEEDUP: f64 = 100.0;

/// Upper bound on the number of kernels (fixed-size storage keeps the step allocation-free).
pub const MAX_KERNELS: usize = 256;

fn positive(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            allowed: "finite and > 0",
        })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            allowed: "finite and >= 0",
        })
    }
}

fn within(name: &'static str, value: f64, lo: f64, hi: f64, allowed: &'static str) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            allowed,
        })
    }
}

impl Params {
    /// Checks every value, and the conditions Theorem 1 and (A4)-(A6) need.
    pub fn validate(&self) -> Result<()> {
        positive("alpha_y", self.alpha_y)?;
        positive("beta_y", self.beta_y)?;
        positive("alpha_x", self.alpha_x)?;
        if self.n_kernels < 2 || self.n_kernels > MAX_KERNELS {
            return Err(Error::InvalidParameter {
                name: "n_kernels",
                value: self.n_kernels as f64,
                allowed: "an integer in [2, 256]",
            });
        }
        within(
            "kernel_overlap",
            self.kernel_overlap,
            0.1,
            5.0,
            "in [0.1, 5]",
        )?;
        non_negative("n_y", self.n_y)?;
        positive("a_tau", self.a_tau)?;
        within("delta", self.delta, 1e-12, 0.5, "in [1e-12, 0.5]")?;
        non_negative("deadband_position_m", self.deadband_position_m)?;
        within(
            "deadband_orientation_rad",
            self.deadband_orientation_rad,
            0.0,
            std::f64::consts::PI,
            "in [0, pi]",
        )?;
        if let Some(m) = &self.sync_weights {
            for &w in m {
                non_negative("sync_weights", w)?;
            }
        }
        within(
            "max_speedup",
            self.max_speedup,
            1.0,
            MAX_SPEEDUP,
            "in [1, 100]",
        )?;
        within(
            "sync_speed_gain",
            self.sync_speed_gain,
            0.0,
            100.0,
            "in [0, 100]",
        )?;
        within(
            "sync_offset_rate",
            self.sync_offset_rate,
            0.0,
            1000.0,
            "in [0, 1000] (1/s)",
        )?;
        within(
            "sync_offset_rate_free",
            self.sync_offset_rate_free,
            0.0,
            1000.0,
            "in [0, 1000] (1/s)",
        )?;
        within(
            "sync_force_compliance",
            self.sync_force_compliance,
            0.0,
            1.0,
            "in [0, 1] (m/N)",
        )?;
        positive("max_phase_accel", self.max_phase_accel)?;
        within(
            "sync_torque_compliance",
            self.sync_torque_compliance,
            0.0,
            10.0,
            "in [0, 10] (rad/(N m))",
        )?;
        within(
            "sync_projection_speed_ref",
            self.sync_projection_speed_ref,
            0.0,
            10.0,
            "in [0, 10] (m/s)",
        )?;
        within(
            "phase_accel_lin",
            self.phase_accel_lin,
            0.0,
            1e3,
            "in [0, 1e3] (m/s^2)",
        )?;
        within(
            "phase_accel_ang",
            self.phase_accel_ang,
            0.0,
            1e3,
            "in [0, 1e3] (rad/s^2)",
        )?;
        within(
            "ref_accel_lin",
            self.ref_accel_lin,
            0.0,
            1e3,
            "in [0, 1e3] (m/s^2; 0: no limit)",
        )?;
        within(
            "ref_accel_ang",
            self.ref_accel_ang,
            0.0,
            1e3,
            "in [0, 1e3] (rad/s^2; 0: no limit)",
        )?;
        within(
            "ref_wrench_force",
            self.ref_wrench_force,
            0.0,
            1e4,
            "in [0, 1e4] (N; 0: no limit)",
        )?;
        within(
            "ref_wrench_torque",
            self.ref_wrench_torque,
            0.0,
            1e4,
            "in [0, 1e4] (N m; 0: no limit)",
        )?;
        positive("r_bar", self.r_bar)?;
        if !(self.theta_bar > 0.0 && self.theta_bar < std::f64::consts::PI) {
            return Err(Error::InvalidParameter {
                name: "theta_bar",
                value: self.theta_bar,
                allowed: "in (0, pi) rad",
            });
        }
        non_negative("k_vf", self.k_vf)?;
        positive("lambda_1", self.lambda_1)?;
        positive("lambda_2", self.lambda_2)?;
        non_negative("gamma_1", self.gamma_1)?;
        non_negative("gamma_2", self.gamma_2)?;
        positive("f_r", self.f_r)?;
        positive("f_min", self.f_min)?;
        non_negative("k_t", self.k_t)?;
        non_negative("k_r", self.k_r)?;
        within("kappa_0", self.kappa_0, 0.0, 1.0, "in [0, 1]")?;
        if !(self.mu_c.is_finite() && self.mu_c > 1.0) {
            return Err(Error::InvalidParameter {
                name: "mu_c",
                value: self.mu_c,
                allowed: "finite and > 1 (Theorem 1 needs mu_c > 1)",
            });
        }
        positive("x_bar", self.x_bar)?;
        positive("delta_t", self.delta_t)?;
        positive("delta_v", self.delta_v)?;
        if !(self.x_bar > 2.0 * self.delta_t) {
            return Err(Error::InvalidParameter {
                name: "x_bar",
                value: self.x_bar,
                allowed:
                    "> 2 delta_t (otherwise (A4)-(A6) violate (35) and the tank creates energy)",
            });
        }
        within("x_t0", self.x_t0, 0.0, self.x_bar, "in [0, x_bar]")?;
        positive("damping_ratio", self.damping_ratio)?;
        if !(self.d0_translation.is_finite() && self.d0_translation > 0.0) {
            return Err(Error::InvalidParameter {
                name: "d0_translation",
                value: self.d0_translation,
                allowed: "finite and > 0 (D_0 must be positive definite)",
            });
        }
        if !(self.d0_rotation.is_finite() && self.d0_rotation > 0.0) {
            return Err(Error::InvalidParameter {
                name: "d0_rotation",
                value: self.d0_rotation,
                allowed: "finite and > 0 (D_0 must be positive definite)",
            });
        }
        if self.damping_update_period == 0 || self.damping_update_period > 1000 {
            return Err(Error::InvalidParameter {
                name: "damping_update_period",
                value: f64::from(self.damping_update_period),
                allowed: "an integer in [1, 1000] cycles",
            });
        }
        positive("goal_tolerance_m", self.goal_tolerance_m)?;
        positive("goal_tolerance_rad", self.goal_tolerance_rad)?;
        within(
            "autonomy_exit_kappa",
            self.autonomy_exit_kappa,
            0.0,
            1.0 - 1e-9,
            "in [0, 1)",
        )?;
        within(
            "gripper_dwell_s",
            self.gripper_dwell_s,
            0.0,
            60.0,
            "in [0, 60] s",
        )?;
        if self.recording_capacity < 16 || self.recording_capacity > 50_000_000 {
            return Err(Error::InvalidParameter {
                name: "recording_capacity",
                value: self.recording_capacity as f64,
                allowed: "an integer in [16, 5e7] samples",
            });
        }
        if self.max_segments == 0 || self.max_segments > 1024 {
            return Err(Error::InvalidParameter {
                name: "max_segments",
                value: self.max_segments as f64,
                allowed: "an integer in [1, 1024]",
            });
        }
        non_negative("null_space_damping", self.null_space_damping)?;
        non_negative("null_space_stiffness", self.null_space_stiffness)?;
        positive("singularity_threshold", self.singularity_threshold)?;
        Ok(())
    }

    /// `m_p = r_bar^2` of (22).
    #[must_use]
    pub fn m_p(&self) -> f64 {
        self.r_bar * self.r_bar
    }

    /// `m_o = 1 - cos(theta_bar / 2)` of (22).
    #[must_use]
    pub fn m_o(&self) -> f64 {
        1.0 - (self.theta_bar / 2.0).cos()
    }

    /// Diagonal of `M_6 = diag(2/m_p I_3, 1/(2 m_o) I_3)` of (23).
    #[must_use]
    pub fn m6(&self) -> [f64; 6] {
        let a = 2.0 / self.m_p();
        let b = 1.0 / (2.0 * self.m_o());
        [a, a, a, b, b, b]
    }

    /// Diagonal of `M` used in (8).
    #[must_use]
    pub fn sync_m(&self) -> [f64; 6] {
        self.sync_weights.unwrap_or_else(|| self.m6())
    }

    /// JSON text of the parameters.
    pub fn to_json(&self) -> String {
        // Serialising plain numbers and options cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parses and validates parameters from JSON (missing fields take their default).
    pub fn from_json(text: &str) -> Result<Self> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::SkillFormat {
            reason: format!("parameters JSON: {e}"),
        })?;
        if !v.is_object() {
            return Err(Error::SkillFormat {
                reason: "parameters JSON must be an object of named fields".into(),
            });
        }
        let p: Params = serde_json::from_value(v).map_err(|e| Error::SkillFormat {
            reason: format!("parameters JSON: {e}"),
        })?;
        p.validate()?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_and_valid() {
        let p = Params::default();
        p.validate().unwrap();
        assert_eq!(p.n_y, 100.0);
        assert_eq!(p.k_t, 2000.0);
        assert_eq!(p.mu_c, 20.0);
        assert!((p.m6()[0] - 5000.0).abs() < 1e-9);
    }

    #[test]
    fn proof_conditions_are_checked() {
        let mut p = Params::default();
        p.x_bar = 0.15; // < 2 delta_t
        p.x_t0 = 0.1;
        assert!(matches!(
            p.validate(),
            Err(Error::InvalidParameter { name: "x_bar", .. })
        ));
        let mut p = Params::default();
        p.mu_c = 1.0;
        assert!(matches!(
            p.validate(),
            Err(Error::InvalidParameter { name: "mu_c", .. })
        ));
        let mut p = Params::default();
        p.d0_rotation = 0.0;
        assert!(matches!(
            p.validate(),
            Err(Error::InvalidParameter {
                name: "d0_rotation",
                ..
            })
        ));
        let mut p = Params::default();
        p.k_vf = f64::NAN;
        assert!(p.validate().is_err());
    }

    #[test]
    fn json_must_be_an_object() {
        assert!(matches!(
            Params::from_json("[11.0, 3.0]"),
            Err(Error::SkillFormat { .. })
        ));
    }

    #[test]
    fn json_roundtrip_is_exact() {
        let mut p = Params::default();
        p.theta_bar = 0.1234567890123456789;
        let back = Params::from_json(&p.to_json()).unwrap();
        assert_eq!(back, p);
    }
}
