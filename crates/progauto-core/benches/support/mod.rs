//! Shared, seeded inputs of the core benches: a rigid body in task space with an arm-like
//! (coupled, non-diagonal) `Lambda_x`, the two-segment test task, a simulated person
//! holding the end-effector through an impedance, the DMP test demonstration, and random
//! SPD matrices. Copied from `tests/common/mod.rs` and `src/dmp.rs` (test module) so the
//! benches do not depend on test code.
#![allow(dead_code)]

use nalgebra::{Matrix6, SMatrix, Vector3, Vector6};
use progauto_core::quaternion::{self as quat, Quat};
use progauto_core::{Controller, Measurement, Mode, Output, Params, Skill};

/// Control period, s (1 kHz).
pub const DT: f64 = 1e-3;

/// A small seeded generator (LCG, as in the core's unit tests): uniform in [-0.5, 0.5).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }
}

/// A random symmetric positive definite `N x N` matrix `A A^T + I`.
pub fn spd<const N: usize>(rng: &mut Lcg) -> SMatrix<f64, N, N> {
    let a = SMatrix::<f64, N, N>::from_fn(|_, _| rng.next());
    a * a.transpose() + SMatrix::<f64, N, N>::identity()
}

/// An arm-like task-space inertia: `S^(1/2) (G G^T / 6 + 0.5 I) S^(1/2)` with
/// `S = diag(3, 3, 3, 0.05, 0.05, 0.05)` (kg, kg m^2), i.e. the test body's inertia with
/// dense, seeded coupling between all six directions, as `Lambda_x` of a 7-DoF arm has.
/// (A diagonal `Lambda_x` makes the double diagonalisation trivially cheap: its
/// eigenproblem is already diagonal.)
pub fn arm_lambda(seed: u64) -> Matrix6<f64> {
    let mut rng = Lcg(seed);
    let g = Matrix6::from_fn(|_, _| rng.next());
    let core = g * g.transpose() / 6.0 + Matrix6::identity() * 0.5;
    let s = Vector6::new(3.0f64, 3.0, 3.0, 0.05, 0.05, 0.05).map(f64::sqrt);
    let s = Matrix6::from_diagonal(&s);
    let l = s * core * s;
    (l + l.transpose()) * 0.5
}

/// The diagonal inertia of `tests/common`.
pub fn diag_lambda() -> Matrix6<f64> {
    Matrix6::from_diagonal(&Vector6::new(3.0, 3.0, 3.0, 0.05, 0.05, 0.05))
}

#[path = "../../tests/common/mod.rs"]
#[allow(dead_code)]
mod common;
pub use common::{hand_wrench, mj, task, Body, Seg};

/// The simulated teaching environment of `tests/common::teach`, split around the step so
/// that a caller can time `Controller::step` alone: the person (hand stiffness `k`, N/m)
/// follows the task's minimum-jerk path, cues each segment end 0.3 s after its nominal
/// end, and lets go for good once the robot is autonomous; the body integrates
/// `F_tau + F_h`; pending fits run between cycles.
pub struct Teacher {
    pub segs: [Seg; 2],
    pub body: Body,
    pub t_seg: f64,
    pub holding: bool,
    pub k: f64,
    pub cue_delay: f64,
    f_h: Vector6<f64>,
    /// Durations of the fits run between cycles, s.
    pub fit_times: Vec<f64>,
    pub cues: usize,
}

impl Teacher {
    pub fn new(lambda: Matrix6<f64>, k: f64) -> Self {
        let segs = task();
        Self {
            segs,
            body: Body::with_lambda(segs[0].p0, segs[0].q0, lambda),
            t_seg: 0.0,
            holding: true,
            k,
            cue_delay: 0.3,
            f_h: Vector6::zeros(),
            fit_times: Vec::new(),
            cues: 0,
        }
    }

    /// Puts the body back at the task's start, at rest, the person holding.
    pub fn restart(&mut self) {
        let l = self.body.lambda;
        self.body = Body::with_lambda(self.segs[0].p0, self.segs[0].q0, l);
        self.t_seg = 0.0;
        self.holding = true;
        self.f_h = Vector6::zeros();
    }

    /// The measurement of this cycle (computes the person's wrench).
    pub fn measurement(&mut self, ctrl: &Controller) -> Measurement {
        let seg = self.segs[ctrl.last_output().segment.min(1)];
        self.f_h = if self.holding {
            let (tp, tq) = seg.pose(self.t_seg);
            let tv = if self.t_seg < seg.duration {
                seg.twist(self.t_seg)
            } else {
                Vector6::zeros()
            };
            let k = self.k;
            hand_wrench(
                &self.body,
                &tp,
                &tq,
                &tv,
                k,
                2.0 * (k * 3.0f64).sqrt(),
                5.0,
                0.3,
            )
        } else {
            Vector6::zeros()
        };
        self.body.measurement(self.f_h)
    }

    /// Everything after the step: plant, pending fit, the person's reaction and cue.
    pub fn after(&mut self, ctrl: &mut Controller, out: &Output) {
        let seg = self.segs[ctrl.last_output().segment.min(1)];
        self.body.integrate(&(out.f_tau + self.f_h), DT);
        if out.fit_pending {
            let t0 = std::time::Instant::now();
            ctrl.fit_pending().expect("fit");
            self.fit_times.push(t0.elapsed().as_secs_f64());
        }
        if matches!(out.mode, Mode::Autonomous | Mode::Dwell) {
            self.holding = false;
        }
        self.t_seg += DT;
        if self.holding
            && self.t_seg >= seg.duration + self.cue_delay
            && !matches!(out.mode, Mode::Autonomous | Mode::Dwell)
        {
            ctrl.cue().expect("cue");
            self.cues += 1;
            self.t_seg = 0.0;
        }
        if out.segment_ended {
            self.t_seg = 0.0;
        }
    }

    /// One closed-loop cycle, untimed.
    pub fn cycle(&mut self, ctrl: &mut Controller) -> Output {
        let m = self.measurement(ctrl);
        let out = *ctrl.step(DT, &m).expect("step");
        self.after(ctrl, &out);
        out
    }
}

/// Teaches the first (free) cycle of the task and returns the learned skill (both
/// segments fitted with `params`).
pub fn learned_skill(params: &Params, lambda: Matrix6<f64>) -> Skill {
    let mut ctrl = Controller::new(params.clone()).unwrap();
    let mut t = Teacher::new(lambda, 250.0);
    ctrl.step(DT, &t.body.measurement(Vector6::zeros()))
        .unwrap();
    ctrl.start_teaching(2, false).unwrap();
    while t.cues < 2 {
        t.cycle(&mut ctrl);
    }
    // The second cue hands its segment over after the last step.
    ctrl.fit_pending().unwrap();
    let skill = ctrl.skill();
    assert!(
        skill.segments.iter().all(|s| s.dmp.is_some()),
        "both segments fitted"
    );
    // Through the skill file, as a loaded skill would come.
    Skill::from_json(&skill.to_json()).unwrap()
}

/// The test demonstration of `src/dmp.rs`: `duration` s at `rate` Hz, a 0.5 m reach with
/// a 10 cm detour and a 60 deg rotation about a tilted axis.
pub fn demo(duration: f64, rate: f64) -> (Vec<f64>, Vec<Vector3<f64>>, Vec<Quat>) {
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
        let s = mj(tk / duration);
        let bump = (std::f64::consts::PI * s).sin().powi(2);
        t.push(tk);
        p.push(p0 + (p1 - p0) * s + Vector3::new(0.10, 0.0, 0.0) * bump);
        let rot = quat::exp(&(axis * (60f64.to_radians() / 2.0 * s)));
        q.push(quat::mul(&rot, &q0));
    }
    (t, p, q)
}

/// Mode as a short label.
pub fn mode_name(m: Mode) -> &'static str {
    m.name()
}
