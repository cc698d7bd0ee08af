//! The teaching flow end to end on a rigid body: free demonstration, guided cycles,
//! autonomy, autonomous repetition; invariants over the run; the state machine's errors.

mod common;

use common::*;
use nalgebra::Vector6;
use progauto_core::quaternion as quat;
use progauto_core::{Controller, Error, Mode, Params};

#[test]
fn teaching_reaches_autonomy_and_repeats_alone() {
    let s = teach(
        Controller::new(Params::default()).unwrap(),
        250.0,
        60.0,
        true,
    );
    let cyc = s.autonomy_cycle.expect("autonomy never reached");
    // The first (free) cycle is 0; autonomy within the 2nd..5th cycle.
    assert!((1..=4).contains(&cyc), "autonomy in cycle {cyc}");
    // After autonomy: segments end by convergence, the gripper toggles, cycles go on.
    let ended: Vec<_> = s.outputs.iter().filter(|o| o.segment_ended).collect();
    assert!(
        ended.len() >= 4,
        "only {} autonomous segment ends",
        ended.len()
    );
    let last = s.outputs.last().unwrap();
    assert!(matches!(last.mode, Mode::Autonomous | Mode::Dwell));
    assert!(s.body.p.iter().all(|v| v.is_finite()));
}

#[test]
fn invariants_hold_over_the_session() {
    let s = teach(
        Controller::new(Params::default()).unwrap(),
        250.0,
        40.0,
        true,
    );
    let p = Params::default();
    for o in &s.outputs {
        assert!((0.0..=1.0).contains(&o.kappa));
        assert!(o.x_t >= 0.0 && o.x_t <= p.x_bar);
        assert!(
            (o.q_d.norm() - 1.0).abs() < 1e-12,
            "|Q_d| = {}",
            o.q_d.norm()
        );
        if o.mode != Mode::Free && o.mode != Mode::Idle {
            assert!(o.tau > 0.0 && o.tau.is_finite());
        }
        assert!(o.f_tau.iter().all(|v| v.is_finite()));
        if o.zeta >= 1.0 {
            assert_eq!(o.f_v, Vector6::zeros());
        }
    }
}

#[test]
fn illegal_calls_name_the_state_and_change_nothing() {
    let mut c = Controller::new(Params::default()).unwrap();
    match c.cue() {
        Err(Error::InvalidState {
            call: "cue",
            state: "Idle",
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        c.resume(),
        Err(Error::InvalidState { state: "Idle", .. })
    ));
    assert!(matches!(
        c.start_autonomous(),
        Err(Error::InvalidState { .. })
    ));
    assert_eq!(c.mode(), Mode::Idle);
    c.start_teaching(2, false).unwrap();
    assert!(matches!(
        c.start_teaching(2, false),
        Err(Error::InvalidState { state: "Free", .. })
    ));
    // A cue before any sample was recorded: too short, nothing changes.
    assert!(matches!(c.cue(), Err(Error::DemoTooShort { .. })));
    assert_eq!(c.mode(), Mode::Free);
    c.stop().unwrap();
    assert!(matches!(
        c.cue(),
        Err(Error::InvalidState {
            state: "Stopped",
            ..
        })
    ));
    c.resume().unwrap();
    assert_eq!(c.mode(), Mode::Free);
    c.reset();
    assert_eq!(c.mode(), Mode::Idle);
}

#[test]
fn bad_measurements_are_rejected_without_state_change() {
    let segs = task();
    let body = Body::new(segs[0].p0, segs[0].q0);
    let mut c = Controller::new(Params::default()).unwrap();
    c.step(1e-3, &body.measurement(Vector6::zeros())).unwrap();
    c.start_teaching(1, false).unwrap();
    let before = format!("{:?}", c);
    let good = body.measurement(Vector6::zeros());
    let mut m = good;
    m.p[1] = f64::NAN;
    assert!(matches!(
        c.step(1e-3, &m),
        Err(Error::NonFinite {
            argument: "p",
            index: 1,
            ..
        })
    ));
    let mut m = good;
    m.q *= 1.001;
    assert!(matches!(
        c.step(1e-3, &m),
        Err(Error::NonUnitQuaternion { argument: "q", .. })
    ));
    let mut m = good;
    m.lambda[(0, 1)] = 1.0;
    assert!(matches!(
        c.step(1e-3, &m),
        Err(Error::NotSpd {
            argument: "lambda",
            ..
        })
    ));
    let mut m = good;
    m.lambda[(2, 2)] = -1.0;
    assert!(matches!(c.step(1e-3, &m), Err(Error::NotSpd { .. })));
    let mut m = good;
    m.v[0] = 1e308; // finite, but no robot moves at that speed: rejected, not overflowed
    assert!(matches!(
        c.step(1e-3, &m),
        Err(Error::OutOfRange { argument: "v", .. })
    ));
    let mut m = good;
    m.f_h[5] = -1e7;
    assert!(matches!(
        c.step(1e-3, &m),
        Err(Error::OutOfRange {
            argument: "f_h",
            ..
        })
    ));
    assert!(matches!(c.step(0.0, &good), Err(Error::InvalidDt { .. })));
    assert!(matches!(c.step(0.2, &good), Err(Error::InvalidDt { .. })));
    assert!(matches!(
        c.step(f64::NAN, &good),
        Err(Error::InvalidDt { .. })
    ));
    assert_eq!(before, format!("{:?}", c));
}

#[test]
fn negated_quaternions_give_the_same_wrench() {
    let s = teach(
        Controller::new(Params::default()).unwrap(),
        250.0,
        12.0,
        false,
    );
    let mut a = s.ctrl.clone();
    let mut b = s.ctrl.clone();
    let mut m = s
        .body
        .measurement(Vector6::new(1.0, -2.0, 0.5, 0.1, 0.0, -0.2));
    m.p[0] += 0.005;
    let oa = *a.step(1e-3, &m).unwrap();
    m.q = -m.q;
    let ob = *b.step(1e-3, &m).unwrap();
    assert!((oa.f_tau - ob.f_tau).norm() <= 1e-12 * (1.0 + oa.f_tau.norm()));
    assert_eq!(oa.kappa, ob.kappa);
    assert!(quat::angle_between(&oa.q_d, &ob.q_d) < 1e-12);
}

#[test]
fn skill_json_roundtrip_reproduces_rollout_bit_for_bit() {
    let s = teach(
        Controller::new(Params::default()).unwrap(),
        250.0,
        12.0,
        false,
    );
    let skill = s.ctrl.skill();
    let text = skill.to_json();
    let back = progauto_core::Skill::from_json(&text).unwrap();
    assert_eq!(back, skill);
    let d0 = skill.segments[0].dmp.as_ref().unwrap();
    let d1 = back.segments[0].dmp.as_ref().unwrap();
    let segs = task();
    let (a, _) = d0.rollout(&segs[0].p0, &segs[0].q0, 1e-3, 3.0).unwrap();
    let (b, _) = d1.rollout(&segs[0].p0, &segs[0].q0, 1e-3, 3.0).unwrap();
    assert_eq!(a, b);
    // Corrupt or truncated files are named errors.
    assert!(matches!(
        progauto_core::Skill::from_json(&text[..text.len() / 2]),
        Err(Error::SkillFormat { .. })
    ));
    let wrong = text.replace("\"format_version\":1", "\"format_version\":99");
    assert!(matches!(
        progauto_core::Skill::from_json(&wrong),
        Err(Error::SkillFormat { .. })
    ));
}

#[test]
fn loaded_skill_runs_autonomously() {
    let s = teach(
        Controller::new(Params::default()).unwrap(),
        250.0,
        12.0,
        false,
    );
    let skill = s.ctrl.skill();
    let mut c = Controller::new(Params::default()).unwrap();
    c.load_skill(skill).unwrap();
    let segs = task();
    let mut body = Body::new(segs[0].p0, segs[0].q0);
    c.step(1e-3, &body.measurement(Vector6::zeros())).unwrap();
    c.start_autonomous().unwrap();
    let mut ends = 0;
    for _ in 0..12_000 {
        let out = *c.step(1e-3, &body.measurement(Vector6::zeros())).unwrap();
        body.integrate(&out.f_tau, 1e-3);
        if out.segment_ended {
            ends += 1;
            // The robot itself is at the segment's goal (it tracks with K = k_T).
            let goal = if out.segment == 0 {
                segs[0].p1
            } else {
                segs[1].p1
            };
            let err = (body.p - goal).norm();
            assert!(err < 2e-3, "robot {err} m from the goal at a segment end");
        }
    }
    assert!(ends >= 2, "{ends} segment ends");
}

/// Every integrator of the step (phase clock, DMP, tank, kappa) takes the dt it is given:
/// one 0.5 ms step moves each state as far as two 0.25 ms steps with the same measurement, to
/// first order. This is what the dropped-cycle and dt-jitter faults rely on (README,
/// "Safety"). A step that integrated any of them with a fixed 1 ms would move it half as
/// far (mutations tried: the tank and the DMP advanced with a constant 1 ms; each fails
/// here, the tank one did not fail the closed-loop jitter test, whose tank flows are tiny).
#[test]
fn integrators_take_the_dt_they_are_given() {
    // The time-offset form of xi: smooth in the state. The default projection form's lead
    // moves with the table entry the projection lands on, a second-order effect that
    // takes the tau comparison to 11 % (measured) against this test's 10 %.
    let s = teach(
        Controller::new(Params {
            sync_form: progauto_core::SyncForm::TimeOffset,
            ..Params::default()
        })
        .unwrap(),
        250.0,
        10.5, // cycle 0 is 2 x (4 s + 0.3 s dwell): 1.9 s into the first guided segment
        false,
    );
    let mut body = s.body;
    assert_eq!(s.ctrl.last_output().mode, Mode::Guided);
    // Off the reference, moving, pushed a little: every flow is non-zero.
    body.p += nalgebra::Vector3::new(0.004, -0.003, 0.002);
    body.v += Vector6::new(0.05, 0.02, -0.03, 0.1, -0.05, 0.02);
    let m = body.measurement(Vector6::new(1.0, -0.5, 0.3, 0.05, 0.0, -0.02));
    let before = *s.ctrl.last_output();
    let mut once = s.ctrl.clone();
    let mut twice = s.ctrl;
    let a = *once.step(5e-4, &m).unwrap();
    twice.step(2.5e-4, &m).unwrap();
    let b = *twice.step(2.5e-4, &m).unwrap();
    // Short steps (0.5 ms against 2 x 0.25 ms) keep the first-order differences of
    // explicit Euler (the phase rate relaxes at a_tau = 100/s) and of the moving reference
    // small: under 10 % for every state. A fixed 1 ms makes it 50 %.
    let fields: [(&str, fn(&progauto_core::Output) -> f64, f64); 4] = [
        ("phase", |o| o.phase, 0.1),
        ("tau", |o| o.tau, 0.1),
        ("x_t", |o| o.x_t, 0.1),
        ("kappa", |o| o.kappa, 0.1),
    ];
    for (name, get, tol) in fields {
        let da = get(&a) - get(&before);
        let db = get(&b) - get(&before);
        assert!(db.abs() > 1e-9, "{name} did not move ({db})");
        assert!(
            (da - db).abs() <= tol * db.abs(),
            "{name}: one 0.5 ms step moved it by {da}, two 0.25 ms steps by {db}"
        );
    }
}
