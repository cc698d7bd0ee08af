//! Test support: a 6-DoF rigid-body "arm" in task space (constant Lambda_x, C_x = 0), a
//! minimum-jerk demonstration, and a simulated person holding the end-effector through
//! an impedance.
#![allow(dead_code)]

use nalgebra::{Matrix6, Vector3, Vector6};
use progauto_core::quaternion::{self as quat, Quat};
use progauto_core::{Controller, Measurement, Mode, Output};

pub fn mj(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// A segment of the test task: from `p0, q0` to `p1, q1` with a sideways bump.
#[derive(Clone, Copy, Debug)]
pub struct Seg {
    pub p0: Vector3<f64>,
    pub p1: Vector3<f64>,
    pub q0: Quat,
    pub q1: Quat,
    pub bump: Vector3<f64>,
    pub duration: f64,
}

impl Seg {
    /// Pose at time `t` (clamped to the segment).
    pub fn pose(&self, t: f64) -> (Vector3<f64>, Quat) {
        let s = mj(t / self.duration);
        let b = (std::f64::consts::PI * s).sin().powi(2);
        let p = self.p0 + (self.p1 - self.p0) * s + self.bump * b;
        let rel = quat::log_shortest(&quat::mul(&self.q1, &quat::conj(&self.q0)));
        let q = quat::mul(&quat::exp(&(rel * s)), &self.q0);
        (p, q)
    }

    /// Twist at time `t` by central differences.
    pub fn twist(&self, t: f64) -> Vector6<f64> {
        let h = 1e-5;
        let (pa, qa) = self.pose(t - h);
        let (pb, qb) = self.pose(t + h);
        let v = (pb - pa) / (2.0 * h);
        let w = quat::log_shortest(&quat::mul(&qb, &quat::conj(&qa))) * (2.0 / (2.0 * h));
        Vector6::new(v[0], v[1], v[2], w[0], w[1], w[2])
    }

    pub fn reversed(&self) -> Seg {
        Seg {
            p0: self.p1,
            p1: self.p0,
            q0: self.q1,
            q1: self.q0,
            bump: -self.bump,
            duration: self.duration,
        }
    }
}

pub fn task() -> [Seg; 2] {
    let q0 = quat::exp(&Vector3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0));
    let q1 = quat::mul(&quat::exp(&(Vector3::new(0.0, 0.0, 1.0) * 0.3)), &q0);
    let a = Seg {
        p0: Vector3::new(0.5, -0.25, 0.3),
        p1: Vector3::new(0.5, 0.25, 0.3),
        q0,
        q1,
        bump: Vector3::new(0.08, 0.0, 0.05),
        duration: 4.0,
    };
    [a, a.reversed()]
}

/// Rigid body in task space: Lambda v-dot = F_tau + F_h.
pub struct Body {
    pub p: Vector3<f64>,
    pub q: Quat,
    pub v: Vector6<f64>,
    pub lambda: Matrix6<f64>,
    lambda_inv: Matrix6<f64>,
}

impl Body {
    /// Diagonal Lambda: 3 kg, 0.05 kg m^2.
    pub fn new(p: Vector3<f64>, q: Quat) -> Self {
        Self::with_lambda(
            p,
            q,
            Matrix6::from_diagonal(&Vector6::new(3.0, 3.0, 3.0, 0.05, 0.05, 0.05)),
        )
    }

    /// Any constant, invertible Lambda (the benches use an arm-like dense one).
    pub fn with_lambda(p: Vector3<f64>, q: Quat, lambda: Matrix6<f64>) -> Self {
        Self {
            p,
            q,
            v: Vector6::zeros(),
            lambda,
            lambda_inv: lambda.try_inverse().expect("Lambda invertible"),
        }
    }

    pub fn measurement(&self, f_h: Vector6<f64>) -> Measurement {
        Measurement {
            p: self.p,
            q: self.q,
            v: self.v,
            f_h,
            lambda: self.lambda,
            c_x: Matrix6::zeros(),
        }
    }

    /// Semi-implicit Euler with the exponential map.
    pub fn integrate(&mut self, f: &Vector6<f64>, dt: f64) {
        let acc = self.lambda_inv * f;
        self.v += acc * dt;
        self.p += Vector3::new(self.v[0], self.v[1], self.v[2]) * dt;
        let w = Vector3::new(self.v[3], self.v[4], self.v[5]);
        self.q = quat::mul(&quat::exp(&(w * (dt / 2.0))), &self.q);
    }
}

/// A person's hand: impedance toward a target pose.
#[allow(clippy::too_many_arguments)]
pub fn hand_wrench(
    body: &Body,
    target_p: &Vector3<f64>,
    target_q: &Quat,
    target_v: &Vector6<f64>,
    k: f64,
    d: f64,
    kr: f64,
    dr: f64,
) -> Vector6<f64> {
    let ep = target_p - body.p;
    let er = quat::log_shortest(&quat::mul(target_q, &quat::conj(&body.q))) * 2.0;
    let dv = target_v - body.v;
    Vector6::new(
        k * ep[0] + d * dv[0],
        k * ep[1] + d * dv[1],
        k * ep[2] + d * dv[2],
        kr * er[0] + dr * dv[3],
        kr * er[1] + dr * dv[4],
        kr * er[2] + dr * dv[5],
    )
}

/// Result of a simulated teaching session.
pub struct Session {
    pub outputs: Vec<Output>,
    pub autonomy_cycle: Option<usize>,
    pub body: Body,
    pub ctrl: Controller,
}

/// Teaches the two-segment task with a person of hand stiffness `k` who lets go once the
/// robot is autonomous; runs `cycles` task cycles (or until `max_time`).
pub fn teach(ctrl: Controller, k: f64, max_time: f64, keep: bool) -> Session {
    teach_at(ctrl, k, max_time, keep, 1e-3)
}

/// [`teach`] with the control period `dt` (s).
pub fn teach_at(ctrl: Controller, k: f64, max_time: f64, keep: bool, dt: f64) -> Session {
    let segs = task();
    let mut ctrl = ctrl;
    let mut body = Body::new(segs[0].p0, segs[0].q0);
    ctrl.step(dt, &body.measurement(Vector6::zeros())).unwrap();
    ctrl.start_teaching(2, false).unwrap();
    let mut t_seg = 0.0;
    let mut outputs = Vec::new();
    let mut autonomy_cycle = None;
    let mut holding = true;
    let dwell = 0.3;
    let steps = (max_time / dt) as usize;
    for _ in 0..steps {
        let seg = segs[ctrl.last_output().segment.min(1)];
        let (tp, tq) = seg.pose(t_seg);
        let tv = if t_seg < seg.duration {
            seg.twist(t_seg)
        } else {
            Vector6::zeros()
        };
        let f_h = if holding {
            hand_wrench(&body, &tp, &tq, &tv, k, 2.0 * (k * 3.0f64).sqrt(), 5.0, 0.3)
        } else {
            Vector6::zeros()
        };
        let out = *ctrl.step(dt, &body.measurement(f_h)).unwrap();
        body.integrate(&(out.f_tau + f_h), dt);
        if out.fit_pending {
            ctrl.fit_pending().unwrap();
        }
        if out.autonomy_entered && autonomy_cycle.is_none() {
            autonomy_cycle = Some(out.cycle);
        }
        if matches!(out.mode, Mode::Autonomous | Mode::Dwell) {
            holding = false;
        }
        t_seg += dt;
        if holding
            && t_seg >= seg.duration + dwell
            && !matches!(out.mode, Mode::Autonomous | Mode::Dwell)
        {
            ctrl.cue().unwrap();
            t_seg = 0.0;
        }
        if out.segment_ended {
            t_seg = 0.0;
        }
        if keep {
            outputs.push(out);
        }
    }
    Session {
        outputs,
        autonomy_cycle,
        body,
        ctrl,
    }
}
