//! The controller: one [`Controller::step`] per control cycle, and the teaching
//! supervisor that turns cycles into demonstrations, segments and autonomy.
//!
//! # The teaching session (DESIGN.md, "Teaching supervisor")
//!
//! ```text
//!            start_teaching(n)                cue() (last segment of a cycle)
//!   Idle ───────────────────────► Free ──────────────────────────────► Guided
//!    ▲                              │ cue(): next segment, free         │ cue(): next segment
//!    │ reset() from any state       └──────────────                     │ kappa reaches 1
//!    │                                                                  ▼
//!    │                         kappa < autonomy_exit_kappa        Autonomous ◄──┐
//!    │                 Guided ◄──────────────────────────────────────  │        │ dwell over:
//!    │                                                    DMP at goal ▼        │ next segment
//!    │                                                               Dwell ─────┘
//!  stop(): any teaching state ──► Stopped ──► resume(): back to where it was
//! ```
//!
//! * **Free** (the first demonstration of a segment, no reference): `F_tau = -D_0 v`,
//!   kappa held, the tank untouched, the pose recorded.
//! * **Guided**: the DMP of the segment replays the previous demonstration, synchronised
//!   with the person (7)-(9), with the fixture (12)-(23), kappa (24)-(26) and the tank
//!   (31)-(35), through the law (30). A segment ends on [`Controller::cue`], which toggles
//!   the gripper.
//! * **Autonomous**: entered when kappa reaches 1, left only when it falls below
//!   `autonomy_exit_kappa` (hysteresis). A segment ends when the DMP has converged to its
//!   goal (`goal_tolerance_m`, `goal_tolerance_rad`, phase past `tau_s`); the supervisor
//!   then sets the gripper and waits `gripper_dwell_s` (**Dwell**) before the next segment.
//! * **Re-encoding**: at its end each segment is re-fitted from its latest execution,
//!   unless kappa was 1 for the whole segment. The fit does *not* run inside `step`: the
//!   segment is handed over ([`Output::fit_pending`]) and the caller runs
//!   [`Controller::fit_pending`] between cycles (or fits [`Controller::pending_demonstration`]
//!   on another thread and calls [`Controller::install_fit`]). The new DMP takes effect the
//!   next time that segment starts; a segment that starts with no DMP yet runs in Free.
//! * **Segment start**: DMP state at the robot's current pose, zero velocity,
//!   `tau = tau_s`, `x = 1`.
//! * kappa and the tank level are single states of the whole session: they carry over
//!   from segment to segment.
//!
//! Every call that returns an error leaves the state exactly as it was.

use nalgebra::{Matrix6, Vector3, Vector6};

use crate::dmp::{CartesianDmp, DmpState};
use crate::error::{check_dt, check_finite, Error, Result};
use crate::fixture;
use crate::impedance;
use crate::params::{Params, SyncForm};
use crate::path::{AccelLimits, PathTable};
use crate::quaternion::{self as quat, Quat};
use crate::skill::{Skill, SkillSegment, SKILL_FORMAT_VERSION};
use crate::stiffness;
use crate::sync::{self, PhaseClock};
use crate::tank;

/// What the robot measures in one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// End-effector position `p`, m (world).
    pub p: Vector3<f64>,
    /// End-effector orientation `Q`, unit quaternion `[w, x, y, z]` (either sign).
    pub q: Quat,
    /// Twist `v = [p-dot; omega]`, m/s and rad/s, omega in the world frame.
    pub v: Vector6<f64>,
    /// Human wrench `F_h = [F_P; F_R]` at the end-effector point, N and N m (world).
    pub f_h: Vector6<f64>,
    /// Task-space inertia `Lambda_x` (28), symmetric positive definite.
    pub lambda: Matrix6<f64>,
    /// `C_x` of (29).
    pub c_x: Matrix6<f64>,
}

/// The supervisor's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Not teaching: free guidance with damping `D_0`, nothing recorded.
    Idle,
    /// First demonstration of a segment: free guidance, recorded.
    Free,
    /// Guided by the DMP, fixture and variable stiffness; recorded.
    Guided,
    /// Autonomous execution (kappa latched at 1).
    Autonomous,
    /// Autonomous, waiting for the gripper at a segment's end.
    Dwell,
    /// Holding the pose after `stop()`.
    Stopped,
}

impl Mode {
    /// Name used in error messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Mode::Idle => "Idle",
            Mode::Free => "Free",
            Mode::Guided => "Guided",
            Mode::Autonomous => "Autonomous",
            Mode::Dwell => "Dwell",
            Mode::Stopped => "Stopped",
        }
    }

    /// Integer code used across the Python boundary.
    #[must_use]
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// Every signal of one cycle (the paper's Fig. 5 panels and more).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Commanded task-space wrench `F_tau` (30), N and N m.
    pub f_tau: Vector6<f64>,
    /// Supervisor state after this cycle.
    pub mode: Mode,
    /// Segment index in the task cycle.
    pub segment: usize,
    /// Task cycles completed since teaching started.
    pub cycle: usize,
    /// Gripper command (true = closed).
    pub gripper_closed: bool,
    /// Phase `x` of (6).
    pub phase: f64,
    /// `tau` of (7), s.
    pub tau: f64,
    /// `tau_s`, s.
    pub tau_s: f64,
    /// `xi` of (8).
    pub xi: f64,
    /// Tank level `x_t`, J.
    pub x_t: f64,
    /// `kappa`.
    pub kappa: f64,
    /// `zeta` of (12).
    pub zeta: f64,
    /// `U` of (17).
    pub u: f64,
    /// Fixture force `F_v` (23), N and N m.
    pub f_v: Vector6<f64>,
    /// `beta_r` of (A6).
    pub beta_r: f64,
    /// Tracking error `x~ = [p~; eps_e]` (9).
    pub x_err: Vector6<f64>,
    /// `eta_e >= 0`.
    pub eta_e: f64,
    /// Velocity error `v~ = v - v'_d`.
    pub v_err: Vector6<f64>,
    /// Reference position `p_d`, m.
    pub p_d: Vector3<f64>,
    /// Reference orientation `Q_d`.
    pub q_d: Quat,
    /// DMP velocity `v_d = [p_d-dot; omega_d]`.
    pub v_d: Vector6<f64>,
    /// `v'_d` of Sec. 2.2.
    pub v_pd: Vector6<f64>,
    /// `v'_d-dot`.
    pub a_pd: Vector6<f64>,
    /// Feedforward `Lambda_x v'_d-dot + C_x v'_d`, N and N m.
    pub feedforward: Vector6<f64>,
    /// Stiffness power `v` of (34), W.
    pub power: f64,
    /// Dissipated power `v~^T D v~`, W.
    pub dissipation: f64,
    /// Storage `V` of (38) at the start of this cycle, J (`k_vf U` only with fixtures on),
    /// after this cycle's [`Output::observer_debit`].
    pub storage: f64,
    /// Energy the passivity observer took from the tank in this cycle, J
    /// ([`Params::passivity_observer`]; 0 when off).
    pub observer_debit: f64,
    /// Smallest eigenvalue of the damping `D` in use.
    pub d_min_eig: f64,
    /// The human wrench after the payload tare, as used by (26).
    pub f_h: Vector6<f64>,
    /// A segment ended in this cycle (by convergence in autonomy).
    pub segment_ended: bool,
    /// Autonomy was entered in this cycle.
    pub autonomy_entered: bool,
    /// Autonomy was left in this cycle.
    pub autonomy_left: bool,
    /// A finished segment waits for [`Controller::fit_pending`].
    pub fit_pending: bool,
    /// The recording buffer is full: the segment cannot be ended by a cue until discarded.
    pub recording_full: bool,
    /// A pending fit was dropped because the caller did not run it in time.
    pub fit_dropped: bool,
}

impl Output {
    fn idle() -> Self {
        Self {
            f_tau: Vector6::zeros(),
            mode: Mode::Idle,
            segment: 0,
            cycle: 0,
            gripper_closed: false,
            phase: 1.0,
            tau: 0.0,
            tau_s: 0.0,
            xi: 1.0,
            x_t: 0.0,
            kappa: 0.0,
            zeta: 0.0,
            u: 0.0,
            f_v: Vector6::zeros(),
            beta_r: 1.0,
            x_err: Vector6::zeros(),
            eta_e: 1.0,
            v_err: Vector6::zeros(),
            p_d: Vector3::zeros(),
            q_d: quat::identity(),
            v_d: Vector6::zeros(),
            v_pd: Vector6::zeros(),
            a_pd: Vector6::zeros(),
            feedforward: Vector6::zeros(),
            power: 0.0,
            dissipation: 0.0,
            storage: 0.0,
            observer_debit: 0.0,
            d_min_eig: 0.0,
            f_h: Vector6::zeros(),
            segment_ended: false,
            autonomy_entered: false,
            autonomy_left: false,
            fit_pending: false,
            recording_full: false,
            fit_dropped: false,
        }
    }
}

/// The last cycle's terms of the discrete energy balance, for the passivity observer
/// ([`Params::passivity_observer`]).
#[derive(Debug, Clone, Copy)]
struct Observer {
    /// The cycle ran with a reference (Guided, Autonomous, Dwell, Stopped): in Free the
    /// tank is untouched (DESIGN.md), in Idle there is no session.
    valid: bool,
    /// Mode, segment, cycle and [`Controller`]'s observer epoch at the start of that
    /// cycle: every call that moves `V` by design (a segment start, a new path, a stop or
    /// resume) advances the epoch, so a record from before it never matches.
    key: ObsKey,
    /// `V` at the start of that cycle, after its own debit, J.
    storage: f64,
    /// What that cycle may add to `V`: `(v~^T F_h - (1 - 1/mu_c) v~^T D v~) dt`, J.
    allowed: f64,
}

/// (mode code, segment, cycle, epoch).
type ObsKey = (u8, usize, usize, u64);

impl Observer {
    const NONE: Self = Self {
        valid: false,
        key: (0, 0, 0, 0),
        storage: 0.0,
        allowed: 0.0,
    };

    /// This cycle's debit: the positive residual `storage - V_prev - allowed`, at most
    /// the tank level `x_t`; 0 for an invalid record, another key, or a NaN.
    fn debit(&self, key: ObsKey, storage: f64, x_t: f64) -> f64 {
        if !self.valid || self.key != key {
            return 0.0;
        }
        let r = storage - self.storage - self.allowed;
        if r > 0.0 {
            r.min(x_t.max(0.0))
        } else {
            0.0
        }
    }
}

/// A recorded demonstration in preallocated storage.
#[derive(Debug, Clone)]
struct Recording {
    t: Vec<f64>,
    p: Vec<Vector3<f64>>,
    q: Vec<Quat>,
    clock: f64,
    full: bool,
}

impl Recording {
    fn with_capacity(n: usize) -> Self {
        Self {
            t: Vec::with_capacity(n),
            p: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
            clock: 0.0,
            full: false,
        }
    }

    fn clear(&mut self) {
        self.t.clear();
        self.p.clear();
        self.q.clear();
        self.clock = 0.0;
        self.full = false;
    }

    /// Appends a sample at the current clock; never reallocates.
    fn push(&mut self, p: &Vector3<f64>, q: &Quat) {
        if self.t.len() >= self.t.capacity() {
            self.full = true;
            return;
        }
        self.t.push(self.clock);
        self.p.push(*p);
        self.q.push(*q);
    }

    fn len(&self) -> usize {
        self.t.len()
    }
}

/// A demonstration handed over for fitting.
#[derive(Debug, Clone, Copy)]
pub struct DemonstrationView<'a> {
    /// Segment index the fit is for.
    pub segment: usize,
    /// Timestamps, s (from 0).
    pub t: &'a [f64],
    /// Positions, m.
    pub p: &'a [Vector3<f64>],
    /// Orientations.
    pub q: &'a [Quat],
}

/// The progressive-automation controller: all state of a teaching session.
#[derive(Debug, Clone)]
pub struct Controller {
    params: Params,
    m_sync: [f64; 6],
    mode: Mode,
    stopped_from: Mode,
    n_segments: usize,
    segment: usize,
    cycle: usize,
    skill: Vec<SkillSegment>,
    /// The learned paths of the segments, for [`SyncForm::Projection`] (empty otherwise).
    paths: Vec<PathTable>,
    gripper_closed: bool,
    gripper_at_start: bool,
    dmp_state: DmpState,
    clock: PhaseClock,
    kappa: f64,
    x_t: f64,
    /// kappa stayed at 1 during the whole current segment.
    segment_untouched: bool,
    dwell_left: f64,
    hold_p: Vector3<f64>,
    hold_q: Quat,
    recordings: [Recording; 2],
    active: usize,
    pending: Option<(usize, usize)>,
    fit_dropped: bool,
    tare: Vector6<f64>,
    damping: Matrix6<f64>,
    /// `D_dd(K_max, Lambda_x)` at the last recomputation: `D = sqrt(kappa) G + D_0`.
    damping_unit: Matrix6<f64>,
    damping_age: u32,
    damping_min_eig: f64,
    /// The speed cap of the wrench budget (`ref_wrench_force`, `ref_wrench_torque`),
    /// recomputed every `damping_update_period` cycles with the `Lambda_x` of then.
    wrench_cap: f64,
    wrench_cap_age: u32,
    /// Set by `begin_segment`: the clock has not run in this segment yet.
    clock_unstarted: bool,
    last_p: Vector3<f64>,
    last_q: Quat,
    has_measurement: bool,
    /// The passivity observer's record of the last cycle, and its epoch (advanced by every
    /// call that moves `V` by design).
    obs: Observer,
    obs_epoch: u64,
    out: Output,
}

fn check_spd(argument: &'static str, m: &Matrix6<f64>) -> Result<()> {
    let scale = m.amax().max(1e-300);
    let asym = (m - m.transpose()).amax();
    if asym > 1e-9 * scale {
        return Err(Error::NotSpd {
            argument,
            reason: format!("not symmetric (largest |A - A^T| = {asym:e})"),
        });
    }
    if m.cholesky().is_none() {
        return Err(Error::NotSpd {
            argument,
            reason: "Cholesky factorisation failed (an eigenvalue <= 0)".into(),
        });
    }
    Ok(())
}

/// Largest magnitudes accepted in a measurement: far beyond any robot (a position of
/// 1 km, a speed of 1 km/s, a wrench of 1 MN, inertia entries of 1e9), small enough that
/// no product inside the step can overflow to infinity.
pub const MEASUREMENT_LIMITS: [(&str, f64); 5] = [
    ("p", 1e3),
    ("v", 1e3),
    ("f_h", 1e6),
    ("lambda", 1e9),
    ("c_x", 1e9),
];

fn check_bounded(argument: &'static str, values: &[f64], limit: f64) -> Result<()> {
    check_finite(argument, values)?;
    for (index, &value) in values.iter().enumerate() {
        if value.abs() > limit {
            return Err(Error::OutOfRange {
                argument,
                index,
                value,
                limit,
            });
        }
    }
    Ok(())
}

/// Checks a measurement without touching any state.
pub fn check_measurement(dt: f64, m: &Measurement) -> Result<()> {
    check_dt(dt)?;
    check_bounded("p", m.p.as_slice(), MEASUREMENT_LIMITS[0].1)?;
    quat::check_unit("q", &m.q)?;
    check_bounded("v", m.v.as_slice(), MEASUREMENT_LIMITS[1].1)?;
    check_bounded("f_h", m.f_h.as_slice(), MEASUREMENT_LIMITS[2].1)?;
    check_bounded("lambda", m.lambda.as_slice(), MEASUREMENT_LIMITS[3].1)?;
    check_bounded("c_x", m.c_x.as_slice(), MEASUREMENT_LIMITS[4].1)?;
    check_spd("lambda", &m.lambda)?;
    Ok(())
}

impl Controller {
    /// A controller in state Idle. Validates the parameters.
    pub fn new(params: Params) -> Result<Self> {
        params.validate()?;
        let cap = params.recording_capacity;
        let mut skill = Vec::with_capacity(params.max_segments);
        skill.clear();
        let damping = impedance::d0(&params);
        let d_min = params.d0_translation.min(params.d0_rotation);
        Ok(Self {
            m_sync: params.sync_m(),
            mode: Mode::Idle,
            stopped_from: Mode::Idle,
            n_segments: 0,
            segment: 0,
            cycle: 0,
            skill,
            paths: vec![PathTable::default(); params.max_segments],
            gripper_closed: false,
            gripper_at_start: false,
            dmp_state: DmpState::at_rest(Vector3::zeros(), quat::identity()),
            clock: PhaseClock::new(1.0),
            kappa: params.kappa_0,
            x_t: params.x_t0,
            segment_untouched: true,
            dwell_left: 0.0,
            hold_p: Vector3::zeros(),
            hold_q: quat::identity(),
            recordings: [Recording::with_capacity(cap), Recording::with_capacity(cap)],
            active: 0,
            pending: None,
            fit_dropped: false,
            tare: Vector6::zeros(),
            damping,
            damping_unit: Matrix6::zeros(),
            damping_age: u32::MAX,
            damping_min_eig: d_min,
            wrench_cap: f64::INFINITY,
            wrench_cap_age: u32::MAX,
            clock_unstarted: false,
            last_p: Vector3::zeros(),
            last_q: quat::identity(),
            has_measurement: false,
            obs: Observer::NONE,
            obs_epoch: 0,
            out: Output::idle(),
            params,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Current supervisor state.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// `kappa`.
    #[must_use]
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// Tank level `x_t`, J.
    #[must_use]
    pub fn tank_level(&self) -> f64 {
        self.x_t
    }

    /// The output of the last step.
    #[must_use]
    pub fn last_output(&self) -> &Output {
        &self.out
    }

    /// Number of segments of the task cycle (0 before teaching starts).
    #[must_use]
    pub fn n_segments(&self) -> usize {
        self.n_segments
    }

    /// Gripper command (true = closed).
    #[must_use]
    pub fn gripper_closed(&self) -> bool {
        self.gripper_closed
    }

    /// Sets the payload tare: a wrench subtracted from every measured `F_h` (e.g. a grasped
    /// load's weight, set at grasp as a real robot's payload setting would).
    pub fn set_payload_tare(&mut self, tare: &Vector6<f64>) -> Result<()> {
        check_bounded("tare", tare.as_slice(), MEASUREMENT_LIMITS[2].1)?;
        self.tare = *tare;
        Ok(())
    }

    /// The payload tare in use.
    #[must_use]
    pub fn payload_tare(&self) -> Vector6<f64> {
        self.tare
    }

    fn invalid(&self, call: &'static str, hint: &'static str) -> Error {
        Error::InvalidState {
            call,
            state: self.mode.name(),
            hint,
        }
    }

    /// Starts teaching a task cycle of `n_segments` segments; the gripper starts
    /// `gripper_closed`. The first demonstration of each segment is free guidance. With a
    /// loaded skill of the same number of segments, the first cycle is already guided.
    pub fn start_teaching(&mut self, n_segments: usize, gripper_closed: bool) -> Result<()> {
        if self.mode != Mode::Idle {
            return Err(self.invalid("start_teaching", "call reset() first"));
        }
        if n_segments == 0 || n_segments > self.params.max_segments {
            return Err(Error::InvalidParameter {
                name: "n_segments",
                value: n_segments as f64,
                allowed: "an integer in [1, max_segments]",
            });
        }
        if !self.skill.is_empty() && self.skill.len() != n_segments {
            return Err(Error::InvalidParameter {
                name: "n_segments",
                value: n_segments as f64,
                allowed: "equal to the loaded skill's number of segments",
            });
        }
        if self.skill.is_empty() {
            for _ in 0..n_segments {
                self.skill.push(SkillSegment {
                    dmp: None,
                    gripper_closed_at_end: false,
                });
            }
            self.gripper_at_start = gripper_closed;
        }
        self.n_segments = n_segments;
        self.gripper_closed = self.gripper_at_start;
        self.segment = 0;
        self.cycle = 0;
        self.kappa = self.params.kappa_0;
        self.x_t = self.params.x_t0;
        self.begin_segment(false);
        Ok(())
    }

    /// Starts autonomous execution of a loaded skill (kappa = 1), from segment 0.
    pub fn start_autonomous(&mut self) -> Result<()> {
        if self.mode != Mode::Idle {
            return Err(self.invalid("start_autonomous", "call reset() first"));
        }
        if self.skill.is_empty() || self.skill.iter().any(|s| s.dmp.is_none()) {
            return Err(self.invalid(
                "start_autonomous",
                "load a skill whose segments all have a DMP first",
            ));
        }
        if !self.has_measurement {
            return Err(self.invalid(
                "start_autonomous",
                "call step() once first so that the robot's pose is known",
            ));
        }
        self.n_segments = self.skill.len();
        self.gripper_closed = self.gripper_at_start;
        self.segment = 0;
        self.cycle = 0;
        self.kappa = 1.0;
        self.x_t = self.params.x_t0;
        self.begin_segment(true);
        Ok(())
    }

    /// Sets up the current segment at the robot's last pose.
    fn begin_segment(&mut self, autonomous: bool) {
        let p = self.last_p;
        // The measured orientation is accepted within 1e-6 of unit norm; the DMP state
        // starts exactly on the unit sphere (the exponential map keeps it there).
        let q = self.last_q / self.last_q.norm();
        self.recordings[self.active].clear();
        self.segment_untouched = true;
        // The DMP reset moves x~ and v~: V jumps, by design.
        self.obs_epoch = self.obs_epoch.wrapping_add(1);
        // A new path: the wrench cap is recomputed in the segment's first cycle.
        self.wrench_cap_age = u32::MAX;
        self.clock_unstarted = true;
        match self.skill.get(self.segment).and_then(|s| s.dmp.as_ref()) {
            Some(dmp) => {
                // From the robot's pose, with the demonstration's initial twist (see
                // CartesianDmp::fit).
                self.dmp_state = dmp.start_state(p, q);
                self.clock = PhaseClock::new(dmp.tau_s);
                self.mode = if autonomous {
                    Mode::Autonomous
                } else {
                    Mode::Guided
                };
            }
            None => {
                self.dmp_state = DmpState::at_rest(p, q);
                self.clock = PhaseClock::new(1.0);
                self.mode = Mode::Free;
            }
        }
    }

    /// Hands the active recording over for fitting and switches buffers.
    fn hand_over(&mut self) {
        if self.pending.is_some() {
            self.fit_dropped = true;
        }
        self.pending = Some((self.segment, self.active));
        self.active = 1 - self.active;
    }

    /// Advances to the next segment (wrapping to a new cycle).
    fn next_segment(&mut self) {
        self.segment += 1;
        if self.segment >= self.n_segments {
            self.segment = 0;
            self.cycle += 1;
        }
    }

    /// The person's cue: ends the current segment (toggling the gripper) while kappa < 1.
    pub fn cue(&mut self) -> Result<()> {
        match self.mode {
            Mode::Free | Mode::Guided => {}
            Mode::Autonomous | Mode::Dwell => {
                return Err(self.invalid(
                    "cue",
                    "in autonomy the supervisor ends segments itself when the DMP reaches its goal",
                ))
            }
            _ => return Err(self.invalid("cue", "start_teaching() first, or resume()")),
        }
        let rec = &self.recordings[self.active];
        if rec.full {
            return Err(Error::RecordingFull {
                capacity: self.params.recording_capacity,
            });
        }
        if rec.len() < crate::dmp::MIN_SAMPLES {
            return Err(Error::DemoTooShort {
                samples: rec.len(),
                min: crate::dmp::MIN_SAMPLES,
            });
        }
        self.gripper_closed = !self.gripper_closed;
        self.skill[self.segment].gripper_closed_at_end = self.gripper_closed;
        self.hand_over();
        self.next_segment();
        self.begin_segment(false);
        self.out.mode = self.mode;
        self.out.segment = self.segment;
        self.out.cycle = self.cycle;
        self.out.gripper_closed = self.gripper_closed;
        self.out.fit_pending = self.pending.is_some();
        Ok(())
    }

    /// Throws away the demonstration in progress: the segment restarts at the current pose.
    pub fn discard(&mut self) -> Result<()> {
        match self.mode {
            Mode::Free | Mode::Guided => {
                self.begin_segment(false);
                Ok(())
            }
            _ => Err(self.invalid(
                "discard",
                "only a demonstration in progress (Free or Guided) can be discarded",
            )),
        }
    }

    /// Holds the current reference pose (static), freezing the DMP and kappa.
    pub fn stop(&mut self) -> Result<()> {
        match self.mode {
            Mode::Free | Mode::Guided | Mode::Autonomous | Mode::Dwell => {
                self.stopped_from = self.mode;
                if self.mode == Mode::Free {
                    self.hold_p = self.last_p;
                    self.hold_q = self.last_q;
                } else {
                    self.hold_p = self.dmp_state.p;
                    self.hold_q = self.dmp_state.q;
                }
                self.mode = Mode::Stopped;
                self.out.mode = self.mode;
                // The reference is now the held pose.
                self.obs_epoch = self.obs_epoch.wrapping_add(1);
                Ok(())
            }
            _ => Err(self.invalid("stop", "nothing to stop")),
        }
    }

    /// Continues from where `stop()` held.
    pub fn resume(&mut self) -> Result<()> {
        if self.mode != Mode::Stopped {
            return Err(self.invalid("resume", "only a stopped session can be resumed"));
        }
        self.mode = self.stopped_from;
        self.out.mode = self.mode;
        self.obs_epoch = self.obs_epoch.wrapping_add(1);
        Ok(())
    }

    /// Back to Idle: forgets the skill, kappa, the tank and every recording.
    pub fn reset(&mut self) {
        let fresh = Controller::new(self.params.clone());
        if let Ok(mut fresh) = fresh {
            // Keep the allocations: swap the buffers back in.
            std::mem::swap(&mut fresh.recordings, &mut self.recordings);
            for r in &mut fresh.recordings {
                r.clear();
            }
            fresh.last_p = self.last_p;
            fresh.last_q = self.last_q;
            fresh.has_measurement = self.has_measurement;
            *self = fresh;
        }
    }

    /// The demonstration waiting to be fitted, if any.
    #[must_use]
    pub fn pending_demonstration(&self) -> Option<DemonstrationView<'_>> {
        self.pending.map(|(segment, buf)| {
            let r = &self.recordings[buf];
            DemonstrationView {
                segment,
                t: &r.t,
                p: &r.p,
                q: &r.q,
            }
        })
    }

    /// Installs a DMP fitted elsewhere for `segment` (takes effect when it next starts) and
    /// clears the pending demonstration of that segment.
    pub fn install_fit(&mut self, segment: usize, dmp: CartesianDmp) -> Result<()> {
        if segment >= self.skill.len() {
            return Err(Error::SegmentOutOfRange {
                index: segment,
                count: self.skill.len(),
            });
        }
        dmp.check()?;
        self.set_path(segment, &dmp);
        self.skill[segment].dmp = Some(dmp);
        if matches!(self.pending, Some((s, _)) if s == segment) {
            self.pending = None;
        }
        self.out.fit_pending = self.pending.is_some();
        Ok(())
    }

    /// Fits the pending demonstration (call between cycles, never inside the 1 kHz step).
    /// Returns the segment that was fitted, or `None` when nothing was pending. A
    /// demonstration that cannot be fitted is dropped and the error says why.
    pub fn fit_pending(&mut self) -> Result<Option<usize>> {
        let Some((segment, buf)) = self.pending else {
            return Ok(None);
        };
        let r = &self.recordings[buf];
        let fitted = CartesianDmp::fit(&self.params, &r.t, &r.p, &r.q);
        self.pending = None;
        self.out.fit_pending = false;
        let dmp = fitted?;
        self.set_path(segment, &dmp);
        self.skill[segment].dmp = Some(dmp);
        Ok(Some(segment))
    }

    /// Rolls out the path table of `segment` (outside the step): for the projection's
    /// lead ([`SyncForm::Projection`]) and for the speed caps of `ref_accel_lin` /
    /// `ref_accel_ang` and `ref_wrench_force` / `ref_wrench_torque` (any form; no table
    /// when none is in use).
    fn set_path(&mut self, segment: usize, dmp: &CartesianDmp) {
        self.obs_epoch = self.obs_epoch.wrapping_add(1);
        let p = &self.params;
        let capped = p.ref_accel_lin > 0.0 || p.ref_accel_ang > 0.0 || p.has_wrench_budget();
        if (p.sync_form == SyncForm::Projection || capped) && segment < self.paths.len() {
            let limits = AccelLimits::from_params(p);
            self.paths[segment].refill(dmp, &limits);
        }
    }

    /// The learned skill.
    #[must_use]
    pub fn skill(&self) -> Skill {
        Skill {
            format_version: SKILL_FORMAT_VERSION,
            gripper_closed_at_start: self.gripper_at_start,
            segments: self.skill.clone(),
        }
    }

    /// Loads a skill (only in Idle).
    pub fn load_skill(&mut self, skill: Skill) -> Result<()> {
        if self.mode != Mode::Idle {
            return Err(self.invalid("load_skill", "call reset() first"));
        }
        if skill.segments.is_empty() || skill.segments.len() > self.params.max_segments {
            return Err(Error::SkillFormat {
                reason: format!(
                    "{} segments; between 1 and max_segments = {} are allowed",
                    skill.segments.len(),
                    self.params.max_segments
                ),
            });
        }
        for s in &skill.segments {
            if let Some(d) = &s.dmp {
                d.check()?;
            }
        }
        self.skill = skill.segments;
        for k in 0..self.skill.len() {
            if let Some(d) = self.skill[k].dmp.take() {
                self.set_path(k, &d);
                self.skill[k].dmp = Some(d);
            }
        }
        self.gripper_at_start = skill.gripper_closed_at_start;
        Ok(())
    }

    /// One control cycle of `dt` seconds. Returns every signal of the cycle; `F_tau` is the
    /// wrench to command. Allocation-free. On error nothing changes.
    pub fn step(&mut self, dt: f64, m: &Measurement) -> Result<&Output> {
        check_measurement(dt, m)?;
        self.step_checked(dt, m);
        Ok(&self.out)
    }

    fn free_output(&mut self, m: &Measurement, f_h: &Vector6<f64>) {
        let d0 = impedance::d0(&self.params);
        let o = &mut self.out;
        o.f_tau = -(d0 * m.v);
        o.x_err = Vector6::zeros();
        o.eta_e = 1.0;
        o.v_err = m.v;
        o.p_d = m.p;
        o.q_d = m.q;
        o.v_d = Vector6::zeros();
        o.v_pd = Vector6::zeros();
        o.a_pd = Vector6::zeros();
        o.feedforward = Vector6::zeros();
        o.f_v = Vector6::zeros();
        o.zeta = 0.0;
        o.u = 0.0;
        o.xi = 1.0;
        o.beta_r = tank::beta_r(self.x_t, 0.0, &self.params);
        o.power = 0.0;
        o.dissipation = m.v.dot(&(d0 * m.v));
        o.storage = 0.5 * m.v.dot(&(m.lambda * m.v)) + self.x_t;
        // The tank is untouched without a reference (DESIGN.md): no observer here either.
        o.observer_debit = 0.0;
        o.d_min_eig = self.params.d0_translation.min(self.params.d0_rotation);
        o.f_h = *f_h;
        o.phase = 1.0;
        o.tau = 0.0;
        o.tau_s = 0.0;
    }

    /// The labels under which a cycle runs (mode, segment, cycle, epoch), for the observer.
    fn obs_key(&self) -> ObsKey {
        (self.mode.code(), self.segment, self.cycle, self.obs_epoch)
    }

    fn step_checked(&mut self, dt: f64, m: &Measurement) {
        let key = self.obs_key();
        let referenced = !matches!(self.mode, Mode::Idle | Mode::Free);
        self.last_p = m.p;
        self.last_q = m.q;
        self.has_measurement = true;
        let f_h = m.f_h - self.tare;
        let o = &mut self.out;
        o.segment_ended = false;
        o.autonomy_entered = false;
        o.autonomy_left = false;

        match self.mode {
            Mode::Idle => {
                self.free_output(m, &f_h);
            }
            Mode::Free => {
                self.free_output(m, &f_h);
                let rec = &mut self.recordings[self.active];
                rec.push(&m.p, &m.q);
                rec.clock += dt;
            }
            Mode::Guided | Mode::Autonomous | Mode::Dwell | Mode::Stopped => {
                self.guided_step(dt, m, &f_h);
            }
        }
        // This cycle's terms for the observer's next check (what (36)-(38) let V gain).
        // Only when the observer is on: nothing extra on the 1 kHz path otherwise.
        if self.params.passivity_observer {
            let o = &self.out;
            self.obs = Observer {
                valid: referenced,
                key,
                storage: o.storage,
                allowed: (o.v_err.dot(&o.f_h) - (1.0 - 1.0 / self.params.mu_c) * o.dissipation)
                    * dt,
            };
        }
        let o = &mut self.out;
        o.mode = self.mode;
        o.segment = self.segment;
        o.cycle = self.cycle;
        o.gripper_closed = self.gripper_closed;
        o.kappa = self.kappa;
        o.x_t = self.x_t;
        o.fit_pending = self.pending.is_some();
        o.fit_dropped = self.fit_dropped;
        o.recording_full = self.recordings[self.active].full;
    }

    fn guided_step(&mut self, dt: f64, m: &Measurement, f_h: &Vector6<f64>) {
        let p = &self.params;
        let stopped = self.mode == Mode::Stopped;
        let dmp = match self.skill.get(self.segment).and_then(|s| s.dmp.as_ref()) {
            Some(d) => d,
            None => {
                // Stopped during Free: hold the pose with the fixture only.
                self.free_output(m, f_h);
                return;
            }
        };

        if !stopped && self.clock_unstarted {
            // The segment's first cycle. The caps look ahead so that the clock can slow
            // down in time, but a segment starts at sigma = 1 with the demonstration's
            // initial acceleration (large where the person's cue came mid-motion: 21 N
            // and 2.5 N m in one step, modification seed 2, in a build that clamped the
            // clock after this cycle's reference): start the clock, and this cycle's
            // reference, within the caps instead.
            self.clock_unstarted = false;
            if let Some(t) = self.paths.get(self.segment) {
                let mut cap = t.sigma_cap(self.dmp_state.x);
                if p.has_wrench_budget() {
                    self.wrench_cap = t.wrench_budget_cap(self.dmp_state.x, &m.lambda, p);
                    self.wrench_cap_age = 0;
                    cap = cap.min(self.wrench_cap);
                }
                if cap < self.clock.sigma() {
                    self.clock.tau = self.clock.tau_s / cap.max(p.delta);
                }
            }
        }

        // Reference at the current state (s = 1/tau of this cycle).
        let s = self.clock.rate();
        let (reference, brackets) = if stopped {
            let r = crate::dmp::Reference {
                p: self.hold_p,
                q: self.hold_q,
                v: Vector6::zeros(),
                a: Vector6::zeros(),
            };
            (r, Vector6::zeros())
        } else {
            dmp.reference(&self.dmp_state, s, 0.0)
        };

        // Errors (9)-(11).
        let q_e = quat::error(&m.q, &reference.q);
        let p_err = m.p - reference.p;
        let x_err = Vector6::new(p_err[0], p_err[1], p_err[2], q_e[1], q_e[2], q_e[3]);
        let eta_e = q_e[0];

        // Synchronisation (7)-(8): xi from the error and v_d, in the form of
        // p.sync_form (sync::xi_time_offset, or (8) with its deadband plus terms,
        // sync::xi_with_speed). v'_d does not depend on the phase acceleration, so v~ is
        // known before the clock is updated.
        let omega = Vector3::new(m.v[3], m.v[4], m.v[5]);
        let (v_pd, _) = impedance::reference_velocity(&reference.v, &reference.a, &q_e, &omega);
        let v_err = m.v - v_pd;
        let xi = match p.sync_form {
            SyncForm::TimeOffset => {
                let rate = if p.fixtures_enabled {
                    p.sync_offset_rate
                } else {
                    p.sync_offset_rate_free
                };
                let c_f = if p.fixtures_enabled {
                    p.sync_force_compliance
                } else {
                    0.0
                };
                sync::xi_time_offset(
                    &x_err,
                    &v_err,
                    &reference.v,
                    f_h,
                    p,
                    &self.m_sync,
                    rate,
                    c_f,
                )
            }
            SyncForm::Projection => {
                let (rate, c_f, c_t) = if p.fixtures_enabled {
                    (
                        p.sync_offset_rate,
                        p.sync_force_compliance,
                        p.sync_torque_compliance,
                    )
                } else {
                    (p.sync_offset_rate_free, 0.0, 0.0)
                };
                // The person's force counts as a position lead c_f F_P, as in TimeOffset,
                // and their torque as an orientation lead c_t tau_P.
                let p_lead = m.p + f_h.fixed_rows::<3>(0) * c_f;
                let q_lead = quat::mul(
                    &quat::exp(&(f_h.fixed_rows::<3>(3) * (0.5 * c_t)).into_owned()),
                    &m.q,
                );
                let penalty = sync::lead_penalty(&self.m_sync, p.sync_projection_speed_ref);
                let lead = self.paths.get(self.segment).map_or(0.0, |t| {
                    t.lead(
                        self.dmp_state.x,
                        &reference.p,
                        &reference.q,
                        &p_lead,
                        &q_lead,
                        &self.m_sync,
                        penalty,
                    )
                });
                sync::xi_projection(lead, &v_err, &reference.v, p, &self.m_sync, rate)
            }
            SyncForm::Paper => {
                // The in-band offset term's weight: 1 with fixtures, kappa without.
                let w_offset = if p.fixtures_enabled { 1.0 } else { self.kappa };
                sync::xi_with_speed(&x_err, &v_err, &reference.v, p, &self.m_sync, w_offset)
            }
        };
        let mut a_d = reference.a;
        if !stopped {
            let zw = Vector6::new(
                self.dmp_state.z[0],
                self.dmp_state.z[1],
                self.dmp_state.z[2],
                self.dmp_state.w_s[0],
                self.dmp_state.w_s[1],
                self.dmp_state.w_s[2],
            );
            // The nominal twist [z; w_s] / tau_s sets the bound on the phase acceleration,
            // relaxed only inside the segment (interior rests), not at its start or end.
            let u = -self.dmp_state.x.max(1e-300).ln() / p.alpha_x;
            // There the wrench budget bounds it too, down to max_phase_accel at most
            // (sync::wrench_phase_accel_bound).
            let bound = if (sync::RELAXED_SPAN.0..=sync::RELAXED_SPAN.1).contains(&u) {
                let v_nom = zw / self.clock.tau_s;
                let relaxed = sync::phase_accel_bound(&v_nom, p);
                if relaxed > p.max_phase_accel && p.has_wrench_budget() {
                    let a_now = brackets * (s * s);
                    relaxed
                        .min(sync::wrench_phase_accel_bound(&m.lambda, &v_nom, &a_now, p))
                        .max(p.max_phase_accel)
                } else {
                    relaxed
                }
            } else {
                p.max_phase_accel
            };
            let (mut cap, mut wrench_cap) = (f64::INFINITY, self.wrench_cap);
            if let Some(t) = self.paths.get(self.segment) {
                cap = t.sigma_cap(self.dmp_state.x);
                if p.has_wrench_budget() && self.wrench_cap_age >= p.damping_update_period {
                    wrench_cap = t.wrench_budget_cap(self.dmp_state.x, &m.lambda, p);
                    self.wrench_cap = wrench_cap;
                    self.wrench_cap_age = 0;
                }
                self.wrench_cap_age = self.wrench_cap_age.saturating_add(1);
            }
            if p.has_wrench_budget() {
                cap = cap.min(wrench_cap);
            }
            self.clock.update_capped(xi, dt, p, bound, cap);
            let s_dot = self.clock.rate_dot();
            a_d = zw * s_dot + brackets * (s * s);
        }
        let (_, a_pd) = impedance::reference_velocity(&reference.v, &a_d, &q_e, &omega);

        // Fixture (12)-(23), stiffness (24), tank signals.
        let fx = fixture::evaluate(&x_err, eta_e, p);
        let k_diag = stiffness::stiffness_diag(self.kappa, p);
        let kvf_u = if p.fixtures_enabled {
            p.k_vf * fx.u
        } else {
            0.0
        };
        let storage = 0.5 * v_err.dot(&(m.lambda * v_err)) + kvf_u + self.x_t;
        // The passivity observer (Params::passivity_observer): what the last cycle added
        // to V beyond (36)-(38) is taken from the tank, before the tank's own step.
        let debit = if p.passivity_observer {
            self.obs.debit(self.obs_key(), storage, self.x_t)
        } else {
            0.0
        };
        self.x_t -= debit;
        let storage = storage - debit;
        // D recomputed every `damping_update_period` cycles or when kappa moved.
        // D of the double diagonalisation scales exactly with sqrt(kappa) (K = kappa K_max:
        // the generalised eigenvalues scale by kappa, the eigenvectors do not change), so
        // D = sqrt(kappa) G(Lambda_x) + D_0 with G = D_dd(K_max, Lambda_x). kappa enters
        // every cycle exactly; G is recomputed every `damping_update_period` cycles (the
        // eigen-decomposition is 70 % of a step); D stays positive definite in between.
        if self.damping_age >= p.damping_update_period {
            let k_max = stiffness::stiffness_diag(1.0, p);
            self.damping_unit = impedance::damping(&k_max, &m.lambda, p) - impedance::d0(p);
            self.damping_age = 0;
            // D = sqrt(kappa) G + D_0 with G positive semi-definite: lambda_min(D) >= lambda_min(D_0).
            self.damping_min_eig = p.d0_translation.min(p.d0_rotation);
        }
        self.damping = self.damping_unit * self.kappa.max(0.0).sqrt() + impedance::d0(p);
        self.damping_age = self.damping_age.saturating_add(1);
        // v of (34) does not depend on beta_r: evaluate the law once with beta_r = 1 for it.
        let mut kx = Vector6::zeros();
        for i in 0..6 {
            kx[i] = k_diag[i] * x_err[i];
        }
        let power = -v_err.dot(&kx) - self.kappa * v_err.dot(&fx.f_v);
        let beta_r = tank::beta_r(self.x_t, power, p);
        let terms = impedance::law(
            &m.lambda,
            &m.c_x,
            &self.damping,
            &k_diag,
            &v_pd,
            &a_pd,
            &v_err,
            &x_err,
            &fx.f_v,
            self.kappa,
            beta_r,
        );

        // Integrate the tank (31) and kappa (25)-(26).
        self.x_t = tank::step(self.x_t, terms.dissipation, power, dt, p);
        if !stopped {
            let rate = stiffness::kappa_rate(self.kappa, f_h, &x_err, p);
            self.kappa = stiffness::step(self.kappa, rate, dt);
            if self.kappa < 1.0 {
                self.segment_untouched = false;
            }
            // Advance the DMP with the rate of this cycle.
            dmp.advance_with(&mut self.dmp_state, dt, s, &brackets);
        }

        let o = &mut self.out;
        o.f_tau = terms.f_tau;
        o.feedforward = terms.feedforward;
        o.power = power;
        o.dissipation = terms.dissipation;
        o.storage = storage;
        o.observer_debit = debit;
        o.d_min_eig = self.damping_min_eig;
        o.x_err = x_err;
        o.eta_e = eta_e;
        o.v_err = v_err;
        o.p_d = reference.p;
        o.q_d = reference.q;
        o.v_d = reference.v;
        o.v_pd = v_pd;
        o.a_pd = a_pd;
        o.f_v = fx.f_v;
        o.zeta = fx.zeta;
        o.u = fx.u;
        o.xi = xi;
        o.beta_r = beta_r;
        o.f_h = *f_h;
        o.phase = self.dmp_state.x;
        o.tau = self.clock.tau;
        o.tau_s = self.clock.tau_s;

        if stopped {
            return;
        }

        // Recording (every execution that may be re-fitted).
        let rec = &mut self.recordings[self.active];
        rec.push(&m.p, &m.q);
        rec.clock += dt;

        // Supervisor transitions.
        match self.mode {
            Mode::Guided => {
                if self.kappa >= 1.0 {
                    self.mode = Mode::Autonomous;
                    self.out.autonomy_entered = true;
                }
            }
            Mode::Autonomous => {
                if self.kappa < self.params.autonomy_exit_kappa {
                    self.mode = Mode::Guided;
                    self.out.autonomy_left = true;
                } else if self.converged() {
                    self.end_autonomous_segment();
                }
            }
            Mode::Dwell => {
                if self.kappa < self.params.autonomy_exit_kappa {
                    // Touched while waiting: the person leads the next segment.
                    self.mode = Mode::Guided;
                    self.out.autonomy_left = true;
                    self.next_segment();
                    self.begin_segment(false);
                } else {
                    self.dwell_left -= dt;
                    if self.dwell_left <= 0.0 {
                        self.next_segment();
                        self.begin_segment(true);
                    }
                }
            }
            _ => {}
        }
    }

    /// The DMP's goal test of Sec. 3 (phase past `tau_s`).
    fn converged(&self) -> bool {
        let Some(dmp) = self.skill.get(self.segment).and_then(|s| s.dmp.as_ref()) else {
            return false;
        };
        let past_end = self.dmp_state.x <= (-dmp.alpha_x).exp();
        past_end
            && (self.dmp_state.p - dmp.goal_position()).norm() < self.params.goal_tolerance_m
            && quat::angle_between(&self.dmp_state.q, &dmp.goal_orientation())
                < self.params.goal_tolerance_rad
    }

    fn end_autonomous_segment(&mut self) {
        let seg = self.segment;
        self.gripper_closed = self.skill[seg].gripper_closed_at_end;
        if !self.segment_untouched {
            self.hand_over();
        } else {
            self.recordings[self.active].clear();
        }
        self.mode = Mode::Dwell;
        self.dwell_left = self.params.gripper_dwell_s;
        self.out.segment_ended = true;
    }
}

#[cfg(test)]
mod tests {
    use super::Observer;

    #[test]
    fn the_observer_debits_only_a_positive_residual_of_the_same_labels_within_the_tank() {
        let key = (2, 1, 3, 7);
        let rec = Observer {
            valid: true,
            key,
            storage: 1.0,
            allowed: 0.25,
        };
        // r = 1.3 - 1.0 - 0.25 = 0.05 J.
        assert!((rec.debit(key, 1.3, 0.2) - 0.05).abs() < 1e-15);
        // No more than the tank holds, and nothing from an empty one.
        assert_eq!(rec.debit(key, 1.3, 0.01), 0.01);
        assert_eq!(rec.debit(key, 1.3, 0.0), 0.0);
        // A residual at or below 0: nothing.
        assert_eq!(rec.debit(key, 1.25, 0.2), 0.0);
        assert_eq!(rec.debit(key, 1.1, 0.2), 0.0);
        // Another mode, segment, cycle or epoch, or a record without a reference: nothing.
        assert_eq!(rec.debit((2, 1, 3, 8), 1.3, 0.2), 0.0);
        assert_eq!(rec.debit((3, 1, 3, 7), 1.3, 0.2), 0.0);
        assert_eq!(rec.debit((2, 0, 3, 7), 1.3, 0.2), 0.0);
        assert_eq!(rec.debit((2, 1, 4, 7), 1.3, 0.2), 0.0);
        let invalid = Observer {
            valid: false,
            ..rec
        };
        assert_eq!(invalid.debit(key, 1.3, 0.2), 0.0);
        // NaN anywhere: nothing, never NaN.
        assert_eq!(rec.debit(key, f64::NAN, 0.2), 0.0);
        assert_eq!(rec.debit(key, 1.3, f64::NAN), 0.0);
    }
}
