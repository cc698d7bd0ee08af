//! Joint space to task space and back, as one call on fixed-size matrices.
//!
//! ```text
//! Lambda_x = (J M^-1 J^T)^-1                                        (28)
//! J_bar    = M^-1 J^T Lambda_x      (dynamically consistent inverse)
//! C_x      = J_bar^T C J_bar - Lambda_x J-dot J_bar                  (29), C_x v for v = J q-dot
//! tau      = J^T (F_tau + mu_N) + (I - J^T J_bar^T) (-d_N q-dot)
//! mu_N     = (J_bar^T C - Lambda_x J-dot)(I - J_bar J) q-dot
//! ```
//!
//! For a redundant arm (`N > 6`) the task-space dynamics keep a coupling `mu_N` with the
//! null-space velocity: with `tau = J^T F + N^T tau_0`, `M q-dd + C q-d = tau + J^T F_h`
//! gives `Lambda_x v-dot + C_x v + mu_N = F + F_h`. progauto **compensates it in the joint
//! torque** (the `+ mu_N` above), so that (27) holds exactly and Theorem 1's energy balance
//! needs no extra term. The null-space damping `-d_N q-dot` is projected by
//! `N^T = I - J^T J_bar^T`, which does not act in the task space (`J_bar^T N^T = 0`).
//! For `N = 6`, `J_bar = J^-1` and both extra terms vanish.
//!
//! Near a singularity `J M^-1 J^T` loses rank and `Lambda_x` blows up: its eigenvalues are
//! floored at `singularity_threshold` (a damped inverse) and the flag `singular` is set,
//! so the torque stays finite.

use nalgebra::{Matrix6, SMatrix, SVector, SymmetricEigen, Vector6};

use crate::error::{check_finite, Error, Result};
use crate::params::Params;

/// The task-space quantities of one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpace<const N: usize> {
    /// `Lambda_x` of (28), kg and kg m^2 blocks.
    pub lambda: Matrix6<f64>,
    /// `C_x` of (29).
    pub c_x: Matrix6<f64>,
    /// Dynamically consistent inverse `J_bar`.
    pub j_bar: SMatrix<f64, N, 6>,
    /// Null-space coupling force `mu_N`.
    pub coupling: Vector6<f64>,
    /// Task-space velocity `v = J q-dot`.
    pub v: Vector6<f64>,
    /// Smallest eigenvalue of `J M^-1 J^T` before flooring.
    pub min_eigenvalue: f64,
    /// True when the inverse was damped (near a singularity).
    pub singular: bool,
}

/// Computes the task-space quantities from `M`, `C`, `J`, `J-dot` (LOCAL_WORLD_ALIGNED at
/// the tool point, rows `[linear; angular]`) and `q-dot`.
pub fn task_space<const N: usize>(
    m: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
    j: &SMatrix<f64, 6, N>,
    j_dot: &SMatrix<f64, 6, N>,
    q_dot: &SVector<f64, N>,
    p: &Params,
) -> Result<TaskSpace<N>> {
    check_finite("M", m.as_slice())?;
    check_finite("C", c.as_slice())?;
    check_finite("J", j.as_slice())?;
    check_finite("J_dot", j_dot.as_slice())?;
    check_finite("q_dot", q_dot.as_slice())?;
    if N < 6 {
        return Err(Error::LengthMismatch {
            argument: "q_dot (degrees of freedom)",
            got: N,
            expected: 6,
        });
    }
    let scale = m.amax().max(1e-300);
    let asym = (m - m.transpose()).amax();
    if asym > 1e-9 * scale {
        return Err(Error::NotSpd {
            argument: "M",
            reason: format!(
                "not symmetric (largest |M - M^T| = {asym:e}; Pinocchio's crba fills only the upper triangle: symmetrise it first)"
            ),
        });
    }
    let ms = (m + m.transpose()) * 0.5;
    let chol = ms.cholesky().ok_or_else(|| Error::NotSpd {
        argument: "M",
        reason: "Cholesky factorisation failed".into(),
    })?;
    // M^-1 J^T.
    let minv_jt = chol.solve(&j.transpose());
    let mut lam_inv = j * minv_jt;
    lam_inv = (lam_inv + lam_inv.transpose()) * 0.5;
    let eig = SymmetricEigen::new(lam_inv);
    let min_eigenvalue = eig.eigenvalues.min();
    let floor = p.singularity_threshold;
    let singular = min_eigenvalue < floor;
    let inv = eig.eigenvalues.map(|e| 1.0 / e.max(floor));
    let v = eig.eigenvectors;
    let mut lambda = v * Matrix6::from_diagonal(&inv) * v.transpose();
    lambda = (lambda + lambda.transpose()) * 0.5;
    let j_bar = minv_jt * lambda;
    let c_x = j_bar.transpose() * c * j_bar - lambda * j_dot * j_bar;
    let vq = j * q_dot;
    let null_qd = q_dot - j_bar * vq;
    let coupling = (j_bar.transpose() * c - lambda * j_dot) * null_qd;
    Ok(TaskSpace {
        lambda,
        c_x,
        j_bar,
        coupling,
        v: vq,
        min_eigenvalue,
        singular,
    })
}

/// Joint torques for the task-space force `f_tau`: `J^T (F_tau + mu_N)` plus null-space
/// damping `(I - J^T J_bar^T)(-d_N q-dot)`. Gravity compensation is the caller's.
#[must_use]
pub fn joint_torque<const N: usize>(
    ts: &TaskSpace<N>,
    j: &SMatrix<f64, 6, N>,
    f_tau: &Vector6<f64>,
    q_dot: &SVector<f64, N>,
    p: &Params,
) -> SVector<f64, N> {
    joint_torque_with_posture(ts, j, f_tau, q_dot, None, p)
}

/// As [`joint_torque`], with a null-space posture spring: `(q, q_rest)` adds
/// `-k_N (q - q_rest)` (`null_space_stiffness`) to the null-space torque. On a redundant
/// arm a person guiding the tool moves the self-motion freely (damping alone lets the
/// elbow drift over a teaching session, measured: through the stretched, singular elbow
/// within two task cycles); the spring keeps the arm near its rest posture without
/// acting in the task space.
#[must_use]
pub fn joint_torque_with_posture<const N: usize>(
    ts: &TaskSpace<N>,
    j: &SMatrix<f64, 6, N>,
    f_tau: &Vector6<f64>,
    q_dot: &SVector<f64, N>,
    posture: Option<(&SVector<f64, N>, &SVector<f64, N>)>,
    p: &Params,
) -> SVector<f64, N> {
    let mut tau0 = q_dot * (-p.null_space_damping);
    if let Some((q, q_rest)) = posture {
        tau0 -= (q - q_rest) * p.null_space_stiffness;
    }
    let proj = tau0 - j.transpose() * (ts.j_bar.transpose() * tau0);
    j.transpose() * (f_tau + ts.coupling) + proj
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rnd(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    /// A random SPD `M`, a random `C` and `q-dot` of a 7-joint arm.
    fn random_joint_terms(
        s: &mut u64,
    ) -> (SMatrix<f64, 7, 7>, SMatrix<f64, 7, 7>, SVector<f64, 7>) {
        let a = SMatrix::<f64, 7, 7>::from_fn(|_, _| rnd(s));
        let m = a * a.transpose() + SMatrix::<f64, 7, 7>::identity();
        let c = SMatrix::<f64, 7, 7>::from_fn(|_, _| rnd(s));
        let qd = SVector::<f64, 7>::from_fn(|_, _| rnd(s));
        (m, c, qd)
    }

    #[test]
    fn redundant_mapping_is_consistent() {
        let mut s = 7u64;
        let (m, c, qd) = random_joint_terms(&mut s);
        let j = SMatrix::<f64, 6, 7>::from_fn(|_, _| rnd(&mut s));
        let jd = SMatrix::<f64, 6, 7>::from_fn(|_, _| rnd(&mut s));
        let p = Params::default();
        let ts = task_space(&m, &c, &j, &jd, &qd, &p).unwrap();
        // J J_bar = I.
        assert!((j * ts.j_bar - Matrix6::identity()).norm() < 1e-9);
        // (28).
        let lam = (j * m.try_inverse().unwrap() * j.transpose())
            .try_inverse()
            .unwrap();
        assert!((lam - ts.lambda).norm() < 1e-8 * lam.norm());
        // The null-space torque does not act in the task space: J M^-1 tau_null = 0.
        let f = Vector6::zeros();
        let mut ts0 = ts;
        ts0.coupling = Vector6::zeros();
        let tau = joint_torque(&ts0, &j, &f, &qd, &p);
        let acc = j * m.try_inverse().unwrap() * tau;
        assert!(acc.norm() < 1e-9, "{acc}");
        // Task-space dynamics with the compensating torque: with F = 0 and F_h = 0,
        // J q-dd + J-dot q-dot = v-dot must satisfy Lambda v-dot + C_x v = 0.
        let tau = joint_torque(&ts, &j, &f, &qd, &p);
        let qdd = m.try_inverse().unwrap() * (tau - c * qd);
        let vdot = j * qdd + jd * qd;
        let res = ts.lambda * vdot + ts.c_x * ts.v;
        assert!(res.norm() < 1e-8 * (1.0 + ts.lambda.norm()), "{res}");
    }

    #[test]
    fn model_residual_is_the_unmodelled_torque() {
        let mut s = 11u64;
        let (m, c, qd) = random_joint_terms(&mut s);
        let tau = SVector::<f64, 7>::from_fn(|_, _| 10.0 * rnd(&mut s));
        let other = [
            SVector::<f64, 7>::from_fn(|_, _| rnd(&mut s)),
            SVector::<f64, 7>::from_fn(|_, _| rnd(&mut s)),
        ];
        let extra = SVector::<f64, 7>::from_fn(|_, _| rnd(&mut s));
        let dt = 1e-3;
        let minv = m.try_inverse().unwrap();
        // A semi-implicit step of the model itself under every known force: nothing
        // unexplained.
        let known = tau + other[0] + other[1];
        let qd_next = qd + dt * minv * (known - c * qd);
        assert!(model_residual(&m, &c, &qd, &qd_next, dt, &tau, &other).norm() < 1e-9);
        // Leaving a known force out shows it as unexplained.
        let r = model_residual(&m, &c, &qd, &qd_next, dt, &tau, &other[..1]);
        assert!((r - other[1]).norm() < 1e-9, "{r} vs {}", other[1]);
        // A plant with a torque the model lacks: the residual is that torque.
        let qd_next = qd + dt * minv * (known + extra - c * qd);
        let r = model_residual(&m, &c, &qd, &qd_next, dt, &tau, &other);
        assert!((r - extra).norm() < 1e-9, "{r} vs {extra}");
    }

    #[test]
    fn singular_jacobian_gives_finite_flagged_result() {
        let m = SMatrix::<f64, 6, 6>::identity();
        let mut j = SMatrix::<f64, 6, 6>::identity();
        j[(5, 5)] = 0.0; // lost a direction
        let z = SMatrix::<f64, 6, 6>::zeros();
        let qd = SVector::<f64, 6>::zeros();
        let ts = task_space(&m, &z, &j, &z, &qd, &Params::default()).unwrap();
        assert!(ts.singular);
        assert!(ts.lambda.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bad_inputs_are_rejected() {
        let mut m = SMatrix::<f64, 6, 6>::identity();
        let z = SMatrix::<f64, 6, 6>::zeros();
        let qd = SVector::<f64, 6>::zeros();
        m[(2, 2)] = -1.0;
        assert!(matches!(
            task_space(&m, &z, &z, &z, &qd, &Params::default()),
            Err(Error::NotSpd { argument: "M", .. })
        ));
        m[(2, 2)] = 1.0;
        m[(0, 3)] = 0.5; // upper triangle only, as Pinocchio's crba leaves it
        assert!(matches!(
            task_space(&m, &z, &z, &z, &qd, &Params::default()),
            Err(Error::NotSpd { argument: "M", .. })
        ));
        m[(0, 3)] = 0.0;
        m[(2, 2)] = f64::NAN;
        assert!(matches!(
            task_space(&m, &z, &z, &z, &qd, &Params::default()),
            Err(Error::NonFinite { argument: "M", .. })
        ));
    }
}

/// Per-joint torque and torque-rate saturation for real arms (off unless configured).
///
/// ```text
/// tau_k = clamp(clamp(tau_cmd, tau_(k-1) - r dt, tau_(k-1) + r dt), -tau_max, tau_max)
/// ```
///
/// e.g. `r` = 1000 N m/s per joint as libfranka's rate limiter. The task-space wrench that
/// clipping removed, `J_bar^T (tau_k - tau_cmd)`, is returned so that the energy account
/// can count it as a wrench the controller did not command (the tank cannot know about
/// it; it shows in the energy balance instead of being hidden).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimiter<const N: usize> {
    /// Largest |tau| per joint, N m (infinite = no limit).
    pub max_torque: SVector<f64, N>,
    /// Largest |d tau / dt| per joint, N m/s (infinite = no limit).
    pub max_rate: SVector<f64, N>,
    last: Option<SVector<f64, N>>,
}

impl<const N: usize> TorqueLimiter<N> {
    /// A limiter; every bound must be > 0 (infinity switches a bound off).
    pub fn new(max_torque: SVector<f64, N>, max_rate: SVector<f64, N>) -> Result<Self> {
        for v in max_torque.iter() {
            if !(*v > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "max_torque",
                    value: *v,
                    allowed: "> 0 N m per joint (inf for no limit)",
                });
            }
        }
        for v in max_rate.iter() {
            if !(*v > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "max_rate",
                    value: *v,
                    allowed: "> 0 N m/s per joint (inf for no limit)",
                });
            }
        }
        Ok(Self {
            max_torque,
            max_rate,
            last: None,
        })
    }

    /// Forgets the previous torque (the next call is not rate limited).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Saturates `tau` in place for a step of `dt` seconds; returns true if anything was
    /// clipped.
    pub fn apply(&mut self, tau: &mut SVector<f64, N>, dt: f64) -> bool {
        let mut clipped = false;
        for i in 0..N {
            let mut t = tau[i];
            if let Some(prev) = self.last {
                let step = self.max_rate[i] * dt;
                let lo = prev[i] - step;
                let hi = prev[i] + step;
                if t < lo {
                    t = lo;
                } else if t > hi {
                    t = hi;
                }
            }
            let m = self.max_torque[i];
            if t > m {
                t = m;
            } else if t < -m {
                t = -m;
            }
            if t != tau[i] {
                clipped = true;
            }
            tau[i] = t;
        }
        self.last = Some(*tau);
        clipped
    }
}

impl<const N: usize> TaskSpace<N> {
    /// The task-space wrench equivalent to a joint torque, `J_bar^T tau` (the dynamically
    /// consistent mapping: what `tau` does to the task-space dynamics (27)).
    #[must_use]
    pub fn task_force(&self, tau: &SVector<f64, N>) -> Vector6<f64> {
        self.j_bar.transpose() * tau
    }
}

/// What the rigid-body model does not explain over one step of a plant, in joint space:
///
/// ```text
/// r = M (q-dot_+ - q-dot) / dt + C q-dot - tau - sum(tau_other)
/// ```
///
/// with `M`, `C` and `q-dot` those of the step's start, `q-dot_+` the velocity at its
/// end (the finite-difference acceleration is what a semi-implicit integrator applied),
/// `tau` the command without its gravity compensation and `tau_other` every other
/// generalised force the caller knows of (applied, constraint forces): gravity is
/// compensated with the model's own `g`, so it cancels. Zero when the plant is the model;
/// map it with [`TaskSpace::task_force`] for the wrench at the tool.
#[must_use]
pub fn model_residual<const N: usize>(
    m: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
    q_dot: &SVector<f64, N>,
    q_dot_next: &SVector<f64, N>,
    dt: f64,
    tau: &SVector<f64, N>,
    tau_other: &[SVector<f64, N>],
) -> SVector<f64, N> {
    let mut r = m * ((q_dot_next - q_dot) / dt) + c * q_dot - tau;
    for t in tau_other {
        r -= t;
    }
    r
}

#[cfg(test)]
mod limiter_tests {
    use super::*;

    #[test]
    fn limits_hold() {
        let mut l =
            TorqueLimiter::<2>::new(SVector::from([10.0, 5.0]), SVector::from([1000.0, 1000.0]))
                .unwrap();
        let mut t = SVector::from([50.0, -50.0]);
        assert!(l.apply(&mut t, 1e-3));
        assert_eq!(t, SVector::from([10.0, -5.0]));
        let mut t = SVector::from([-10.0, 5.0]);
        assert!(l.apply(&mut t, 1e-3));
        // At most 1 N m per millisecond away from the previous torque.
        assert_eq!(t, SVector::from([9.0, -4.0]));
        let mut t = SVector::from([9.5, -4.2]);
        assert!(!l.apply(&mut t, 1e-3));
        assert!(
            TorqueLimiter::<2>::new(SVector::from([0.0, 1.0]), SVector::from([1.0, 1.0])).is_err()
        );
    }
}
