//! Criterion benches of the core (`cargo bench -p progauto-core`), all inputs seeded.
//!
//! * `controller_step/*`: `Controller::step` per mode, replaying the measurements of a
//!   closed-loop run (rigid body with an arm-like coupled `Lambda_x`, simulated person):
//!   - `free`: first demonstration of segment 0 (person leading, recorded), 4000 cycles;
//!   - `guided`: a loaded, learned skill (fitted from the free cycle, through the skill
//!     JSON), `start_teaching`, person holding, fixtures on, 4000 cycles of segment 0;
//!   - `guided_period10`: the same with `damping_update_period = 10`;
//!   - `guided_diag_lambda`: the same with the tests' diagonal `Lambda_x`;
//!   - `autonomous`, `autonomous_period10`: `start_autonomous`, no person, segment 0 up to
//!     and including its end by convergence.
//!
//!   Replaying recorded measurements reproduces the closed-loop controller states exactly
//!   (checked at setup). The controller is put back into its starting state with
//!   `reset()` + `load_skill` + `start_*` outside the timed region; the time per
//!   iteration is one `step` averaged over the whole replayed sequence.
//! * `dmp/step`: `CartesianDmp::step` alone over a full rollout of the learned segment.
//! * `dmp_fit_length/<s>`: fit of the 1 kHz test demonstration of 1 ... 60 s, default N.
//! * `dmp_fit_kernels/<N>`: fit of the 10 s demonstration with N = 10 ... 150.
//! * `taskspace/task_space_7`, `taskspace/joint_torque_7`: random SPD `M` etc.
//! * `damping/*`: `impedance::damping` alone, and its parts.
//! * `step_parts/*`: the other sub-parts of a guided step, at a mid-segment state.
//!
//! `PROGAUTO_PROFILE=guided|autonomous|free` runs only the replay of that scenario for
//! `PROGAUTO_PROFILE_STEPS` (default 200000) steps and exits (`PROGAUTO_PROFILE=fit10`:
//! that many fits of the 10 s demonstration): a driver for
//! `valgrind --tool=callgrind` (see benches/core_report.md).

mod support;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use nalgebra::{Matrix6, SMatrix, SVector, SymmetricEigen, Vector3, Vector6};
use progauto_core::controller::check_measurement;
use progauto_core::dmp::DmpState;
use progauto_core::quaternion::{self as quat, Quat};
use progauto_core::sync::{self, PhaseClock};
use progauto_core::{
    fixture, impedance, stiffness, tank, taskspace, CartesianDmp, Controller, Measurement, Mode,
    Output, Params, Skill,
};
use support::*;

#[derive(Clone, Copy)]
enum Start {
    Teach,
    Autonomous,
}

#[derive(Clone, Copy)]
struct Sample {
    p: Vector3<f64>,
    q: Quat,
    v: Vector6<f64>,
    f_h: Vector6<f64>,
}

/// A controller, how to put it into its starting state, and the measurements to replay.
struct Scenario {
    name: &'static str,
    ctrl: Controller,
    skill: Option<Skill>,
    start: Start,
    m0: Measurement,
    template: Measurement,
    seq: Vec<Sample>,
    outputs: Vec<Output>,
}

impl Scenario {
    fn restart(&mut self) {
        self.ctrl.reset();
        if let Some(s) = &self.skill {
            self.ctrl.load_skill(s.clone()).unwrap();
        }
        self.ctrl.step(DT, &self.m0).unwrap();
        match self.start {
            Start::Teach => self.ctrl.start_teaching(2, false).unwrap(),
            Start::Autonomous => self.ctrl.start_autonomous().unwrap(),
        }
    }

    /// Builds the scenario by running the closed loop from its starting state.
    fn new(
        name: &'static str,
        params: Params,
        lambda: Matrix6<f64>,
        skill: Option<Skill>,
        start: Start,
        max_steps: usize,
    ) -> Self {
        let teacher = Teacher::new(lambda, 250.0);
        let m0 = teacher.body.measurement(Vector6::zeros());
        let mut s = Scenario {
            name,
            ctrl: Controller::new(params).unwrap(),
            skill,
            start,
            m0,
            template: m0,
            seq: Vec::with_capacity(max_steps),
            outputs: Vec::with_capacity(max_steps),
        };
        s.restart();
        let mut teacher = teacher;
        if matches!(start, Start::Autonomous) {
            teacher.holding = false;
        }
        let mode0 = s.ctrl.mode();
        for _ in 0..max_steps {
            let m = teacher.measurement(&s.ctrl);
            let out = *s.ctrl.step(DT, &m).unwrap();
            s.seq.push(Sample {
                p: m.p,
                q: m.q,
                v: m.v,
                f_h: m.f_h,
            });
            s.outputs.push(out);
            // Stay in the scenario's mode; an autonomous segment ends with its last cycle.
            if out.mode != mode0 || out.segment_ended || out.fit_pending {
                break;
            }
            teacher.body.integrate(&(out.f_tau + m.f_h), DT);
            teacher.t_seg += DT;
        }
        // Replay once and check that it reproduces the closed loop exactly.
        s.restart();
        for (k, smp) in s.seq.clone().iter().enumerate() {
            let m = s.fill(smp);
            let out = *s.ctrl.step(DT, &m).unwrap();
            assert_eq!(
                out.f_tau, s.outputs[k].f_tau,
                "{name}: replay differs at {k}"
            );
        }
        s.describe();
        s
    }

    fn fill(&mut self, smp: &Sample) -> Measurement {
        let mut m = self.template;
        m.p = smp.p;
        m.q = smp.q;
        m.v = smp.v;
        m.f_h = smp.f_h;
        m
    }

    fn describe(&self) {
        let n = self.outputs.len();
        let count = |m: Mode| self.outputs.iter().filter(|o| o.mode == m).count();
        let inside = self.outputs.iter().filter(|o| o.zeta < 1.0).count();
        // Replicates the controller's rule for recomputing G(Lambda) of D = sqrt(kappa) G + D_0.
        let p = self.ctrl.params();
        let mut age = u32::MAX;
        let mut due = 0usize;
        for o in &self.outputs {
            if o.mode != Mode::Free && age >= p.damping_update_period {
                due += 1;
                age = 0;
            }
            age = age.saturating_add(1);
        }
        let last = self.outputs.last().unwrap();
        eprintln!(
            "scenario {}: {n} cycles (Free {}, Guided {}, Autonomous {}, Dwell {}), inside \
             the fixture (zeta < 1) {:.0} %, D recomputed in {:.1} % of the cycles, kappa \
             {:.3} -> {:.3}, segment ended: {}",
            self.name,
            count(Mode::Free),
            count(Mode::Guided),
            count(Mode::Autonomous),
            count(Mode::Dwell),
            100.0 * inside as f64 / n as f64,
            100.0 * due as f64 / n as f64,
            self.outputs[0].kappa,
            last.kappa,
            last.segment_ended,
        );
    }

    /// Times `iters` steps of the replay (restarting outside the timed region).
    fn time(&mut self, iters: u64) -> Duration {
        let mut total = Duration::ZERO;
        let mut done = 0u64;
        let seq = std::mem::take(&mut self.seq);
        while done < iters {
            self.restart();
            let n = ((iters - done) as usize).min(seq.len());
            let mut m = self.template;
            let t0 = Instant::now();
            for smp in &seq[..n] {
                m.p = smp.p;
                m.q = smp.q;
                m.v = smp.v;
                m.f_h = smp.f_h;
                black_box(self.ctrl.step(DT, black_box(&m)).is_ok());
            }
            total += t0.elapsed();
            done += n as u64;
        }
        self.seq = seq;
        total
    }
}

/// The step scenarios (only the one named `only`, if given).
fn scenarios(only: Option<&str>) -> Vec<Scenario> {
    let keep = |n: &str| only.is_none_or(|o| o == n);
    let p = Params::default();
    let p10 = Params {
        damping_update_period: 10,
        ..p.clone()
    };
    let arm = arm_lambda(11);
    let skill = learned_skill(&p, arm);
    let skill_diag = learned_skill(&p, diag_lambda());
    type Case = (
        &'static str,
        Params,
        Matrix6<f64>,
        Option<Skill>,
        Start,
        usize,
    );
    let cases: Vec<Case> = vec![
        ("free", p.clone(), arm, None, Start::Teach, 4000),
        (
            "guided",
            p.clone(),
            arm,
            Some(skill.clone()),
            Start::Teach,
            4000,
        ),
        (
            "guided_period10",
            p10.clone(),
            arm,
            Some(skill.clone()),
            Start::Teach,
            4000,
        ),
        (
            "guided_diag_lambda",
            p.clone(),
            diag_lambda(),
            Some(skill_diag),
            Start::Teach,
            4000,
        ),
        (
            "autonomous",
            p.clone(),
            arm,
            Some(skill.clone()),
            Start::Autonomous,
            20_000,
        ),
        (
            "autonomous_period10",
            p10,
            arm,
            Some(skill),
            Start::Autonomous,
            20_000,
        ),
    ];
    cases
        .into_iter()
        .filter(|c| keep(c.0))
        .map(|(n, p, l, s, st, max)| Scenario::new(n, p, l, s, st, max))
        .collect()
}

fn bench_controller(c: &mut Criterion) {
    let mut g = c.benchmark_group("controller_step");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for mut s in scenarios(None) {
        g.bench_function(s.name, |b| b.iter_custom(|iters| s.time(iters)));
    }
    g.finish();
}

fn bench_dmp(c: &mut Criterion) {
    let p = Params::default();
    let skill = learned_skill(&p, arm_lambda(11));
    let dmp = skill.segments[0].dmp.clone().unwrap();
    let segs = task();
    let s = 1.0 / dmp.tau_s;
    // A rollout to the end of the gate (the forcing term is zero beyond it).
    let len = ((dmp.tau_s * 1.05) / DT) as usize;
    let mut g = c.benchmark_group("dmp");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function("step", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            while done < iters {
                let n = ((iters - done) as usize).min(len);
                let mut st = DmpState::at_rest(segs[0].p0, segs[0].q0);
                let t0 = Instant::now();
                for _ in 0..n {
                    black_box(dmp.step(&mut st, DT, black_box(s), 0.0));
                }
                total += t0.elapsed();
                done += n as u64;
            }
            total
        })
    });
    // Forcing term alone at mid-segment.
    let mut st = DmpState::at_rest(segs[0].p0, segs[0].q0);
    for _ in 0..2000 {
        dmp.step(&mut st, DT, s, 0.0);
    }
    g.bench_function("forcing", |b| b.iter(|| dmp.forcing(black_box(st.x))));
    g.bench_function("reference", |b| {
        b.iter(|| dmp.reference(black_box(&st), black_box(s), 0.0))
    });
    let (_, br) = dmp.reference(&st, s, 0.0);
    g.bench_function("advance_with", |b| {
        b.iter(|| {
            let mut s2 = st;
            dmp.advance_with(&mut s2, DT, black_box(s), black_box(&br));
            s2
        })
    });
    // The projection form's path table (built when a DMP is installed, outside the step)
    // and its lead (in every step), at mid-segment 3 mm ahead and turned by 0.05 rad.
    g.bench_function("path_table", |b| {
        b.iter(|| progauto_core::path::PathTable::from_dmp(black_box(&dmp)))
    });
    let table = progauto_core::path::PathTable::from_dmp(&dmp);
    let m = p.sync_m();
    let robot_p = st.p + nalgebra::Vector3::new(0.003, 0.0, 0.0);
    let robot_q = progauto_core::quaternion::mul(
        &progauto_core::quaternion::exp(&nalgebra::Vector3::new(0.0, 0.0, 0.025)),
        &st.q,
    );
    g.bench_function("path_lead", |b| {
        b.iter(|| {
            table.lead(
                black_box(st.x),
                &st.p,
                &st.q,
                black_box(&robot_p),
                &robot_q,
                &m,
                18.0,
            )
        })
    });
    // The wrench budget's cap (every damping_update_period cycles in the step): the
    // longest scan, a budget no entry reaches, so it runs until the slack alone reaches
    // sigma_max (113 entries at the defaults), with a Lambda_x of an arm's size.
    let limits = progauto_core::path::AccelLimits::from_params(&p);
    let lambda = nalgebra::Matrix6::from_fn(|i, j| {
        if i == j {
            if i < 3 {
                4.0
            } else {
                0.3
            }
        } else {
            0.05
        }
    });
    g.bench_function("wrench_cap", |b| {
        b.iter(|| table.wrench_cap(black_box(st.x), black_box(&lambda), 1e9, 1e9, &limits))
    });
    g.finish();
}

fn fit_group(c: &mut Criterion, name: &str, cases: &[(f64, usize)], by_kernels: bool) {
    let mut g = c.benchmark_group(name);
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for &(dur, nk) in cases {
        let (t, p, q) = demo(dur, 1000.0);
        let prm = Params {
            n_kernels: nk,
            ..Params::default()
        };
        g.throughput(Throughput::Elements(t.len() as u64));
        let id = if by_kernels {
            BenchmarkId::from_parameter(nk)
        } else {
            BenchmarkId::from_parameter(format!("{dur}s"))
        };
        g.bench_with_input(id, &(), |b, ()| {
            b.iter(|| CartesianDmp::fit(black_box(&prm), &t, &p, &q).unwrap())
        });
    }
    g.finish();
}

fn bench_fit(c: &mut Criterion) {
    let nk = Params::default().n_kernels;
    let lengths: Vec<(f64, usize)> = [1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0]
        .iter()
        .map(|&d| (d, nk))
        .collect();
    fit_group(c, "dmp_fit_length", &lengths, false);
    let kernels: Vec<(f64, usize)> = [10, 20, 30, 50, 70, 100, 150]
        .iter()
        .map(|&n| (10.0, n))
        .collect();
    fit_group(c, "dmp_fit_kernels", &kernels, true);
}

fn bench_taskspace(c: &mut Criterion) {
    let mut rng = Lcg(7);
    let m = spd::<7>(&mut rng);
    let cm = SMatrix::<f64, 7, 7>::from_fn(|_, _| rng.next());
    let j = SMatrix::<f64, 6, 7>::from_fn(|_, _| rng.next());
    let jd = SMatrix::<f64, 6, 7>::from_fn(|_, _| rng.next());
    let qd = SVector::<f64, 7>::from_fn(|_, _| rng.next());
    let p = Params::default();
    let ts = taskspace::task_space(&m, &cm, &j, &jd, &qd, &p).unwrap();
    let f = Vector6::from_fn(|_, _| rng.next() * 10.0);
    let mut g = c.benchmark_group("taskspace");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function("task_space_7", |b| {
        b.iter(|| {
            taskspace::task_space(
                black_box(&m),
                black_box(&cm),
                black_box(&j),
                black_box(&jd),
                black_box(&qd),
                &p,
            )
            .unwrap()
        })
    });
    g.bench_function("joint_torque_7", |b| {
        b.iter(|| taskspace::joint_torque(black_box(&ts), black_box(&j), black_box(&f), &qd, &p))
    });
    g.finish();
}

fn bench_damping(c: &mut Criterion) {
    let p = Params::default();
    let k = stiffness::stiffness_diag(0.5, &p);
    let arm = arm_lambda(11);
    let mut g = c.benchmark_group("damping");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function("damping_arm_lambda", |b| {
        b.iter(|| impedance::damping(black_box(&k), black_box(&arm), &p))
    });
    let dl = diag_lambda();
    g.bench_function("damping_diag_lambda", |b| {
        b.iter(|| impedance::damping(black_box(&k), black_box(&dl), &p))
    });
    // Its parts, as `impedance::damping` does them.
    g.bench_function("cholesky", |b| b.iter(|| black_box(&arm).cholesky()));
    let l = arm.cholesky().unwrap().l();
    g.bench_function("l_try_inverse", |b| b.iter(|| black_box(&l).try_inverse()));
    let li = l.try_inverse().unwrap();
    let km = Matrix6::from_diagonal(&Vector6::from_column_slice(&k));
    g.bench_function("a_product", |b| {
        b.iter(|| {
            let li = black_box(&li);
            let a = li * black_box(&km) * li.transpose();
            (a + a.transpose()) * 0.5
        })
    });
    let a = {
        let a = li * km * li.transpose();
        (a + a.transpose()) * 0.5
    };
    g.bench_function("symmetric_eigen", |b| {
        b.iter(|| SymmetricEigen::new(black_box(a)))
    });
    let eig = SymmetricEigen::new(a);
    g.bench_function("reconstruct", |b| {
        b.iter(|| {
            let sq = eig.eigenvalues.map(|e| e.max(0.0).sqrt() * 2.0);
            let lv = black_box(&l) * black_box(&eig.eigenvectors);
            let d = lv * Matrix6::from_diagonal(&sq) * lv.transpose();
            (d + d.transpose()) * 0.5
        })
    });
    g.finish();
}

fn bench_parts(c: &mut Criterion) {
    // A mid-segment guided state: replay 2000 cycles of the guided scenario.
    let p = Params::default();
    let arm = arm_lambda(11);
    let skill = learned_skill(&p, arm);
    let mut sc = Scenario::new(
        "guided (parts)",
        p.clone(),
        arm,
        Some(skill),
        Start::Teach,
        4000,
    );
    sc.restart();
    let seq = sc.seq.clone();
    let mut m = sc.template;
    for smp in &seq[..2000] {
        m = sc.fill(smp);
        sc.ctrl.step(DT, &m).unwrap();
    }
    let o = *sc.ctrl.last_output();
    let dmp = sc.skill.as_ref().unwrap().segments[0].dmp.clone().unwrap();
    let q_e = quat::error(&m.q, &o.q_d);
    let omega = Vector3::new(m.v[3], m.v[4], m.v[5]);
    let k = stiffness::stiffness_diag(o.kappa, &p);
    let d = impedance::damping(&k, &m.lambda, &p);
    let m_sync = p.sync_m();
    let mut g = c.benchmark_group("step_parts");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    g.bench_function("check_measurement", |b| {
        b.iter(|| check_measurement(DT, black_box(&m)).is_ok())
    });
    g.bench_function("check_measurement_cholesky", |b| {
        b.iter(|| black_box(&m.lambda).cholesky().is_some())
    });
    g.bench_function("quat_error", |b| {
        b.iter(|| quat::error(black_box(&m.q), black_box(&o.q_d)))
    });
    g.bench_function("sync_xi_and_clock", |b| {
        b.iter(|| {
            let xi = sync::xi(black_box(&o.x_err), black_box(&o.v_d), &p, &m_sync);
            let mut cl = PhaseClock::new(dmp.tau_s);
            cl.update(xi, DT, &p);
            cl
        })
    });
    g.bench_function("reference_velocity", |b| {
        b.iter(|| {
            impedance::reference_velocity(
                black_box(&o.v_d),
                black_box(&o.a_pd),
                black_box(&q_e),
                black_box(&omega),
            )
        })
    });
    g.bench_function("fixture", |b| {
        b.iter(|| fixture::evaluate(black_box(&o.x_err), black_box(o.eta_e), &p))
    });
    g.bench_function("law", |b| {
        b.iter(|| {
            impedance::law(
                black_box(&m.lambda),
                black_box(&m.c_x),
                black_box(&d),
                &k,
                black_box(&o.v_pd),
                black_box(&o.a_pd),
                black_box(&o.v_err),
                black_box(&o.x_err),
                black_box(&o.f_v),
                o.kappa,
                1.0,
            )
        })
    });
    g.bench_function("tank_kappa_storage", |b| {
        b.iter(|| {
            let v = black_box(&o.v_err);
            let storage = 0.5 * v.dot(&(black_box(&m.lambda) * v));
            let beta = tank::beta_r(black_box(o.x_t), black_box(o.power), &p);
            let xt = tank::step(o.x_t, o.dissipation, o.power, DT, &p);
            let rate = stiffness::kappa_rate(o.kappa, black_box(&o.f_h), &o.x_err, &p);
            (storage, beta, xt, stiffness::step(o.kappa, rate, DT))
        })
    });
    g.bench_function("converged_test", |b| {
        b.iter(|| {
            let q = black_box(&o.q_d);
            let past = black_box(o.phase) <= (-dmp.alpha_x).exp();
            past && (black_box(o.p_d) - dmp.goal_position()).norm() < p.goal_tolerance_m
                && quat::angle_between(q, &dmp.goal_orientation()) < p.goal_tolerance_rad
        })
    });
    g.finish();
}

/// `PROGAUTO_PROFILE=<scenario>`: only replay that scenario (a callgrind driver).
fn profile(which: &str) {
    let steps: u64 = std::env::var("PROGAUTO_PROFILE_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    if let Some(secs) = which.strip_prefix("fit") {
        // PROGAUTO_PROFILE=fit10: fit the 10 s demonstration PROGAUTO_PROFILE_STEPS times.
        let dur: f64 = secs.parse().expect("fit<seconds>");
        let (t, p, q) = demo(dur, 1000.0);
        let prm = Params::default();
        let t0 = Instant::now();
        for _ in 0..steps {
            black_box(CartesianDmp::fit(&prm, &t, &p, &q).unwrap());
        }
        println!(
            "fit {dur} s: {:.1} us per fit",
            t0.elapsed().as_secs_f64() * 1e6 / steps as f64
        );
        return;
    }
    let mut s = scenarios(Some(which))
        .pop()
        .unwrap_or_else(|| panic!("no scenario {which}"));
    let t = s.time(steps);
    println!(
        "{which}: {steps} steps, {:.3} us per step",
        t.as_secs_f64() * 1e6 / steps as f64
    );
}

criterion_group!(
    benches,
    bench_controller,
    bench_dmp,
    bench_damping,
    bench_parts,
    bench_taskspace,
    bench_fit
);

fn main() {
    if let Ok(which) = std::env::var("PROGAUTO_PROFILE") {
        profile(&which);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
