//! Synchronisation (7)-(9) against a person replaying the demonstration at another speed,
//! pausing, moving backwards and across the path.

mod common;

use common::*;
use nalgebra::Vector6;
use progauto_core::dmp::CartesianDmp;
use progauto_core::skill::{Skill, SkillSegment, SKILL_FORMAT_VERSION};
use progauto_core::{Controller, Mode, Params};

/// The synchronisation law's own tracking, with the fast phase-acceleration bound of
/// 4/s (the default, 1/s, trades responsiveness for the stability of the closed loop
/// without fixtures: `pushed_backwards_at_the_default_bound_...` covers it).
fn fast() -> Params {
    Params {
        max_phase_accel: 4.0,
        ..Params::default()
    }
}

fn guided_controller(params: Params) -> (Controller, Seg) {
    let seg = task()[0];
    let n = (seg.duration * 1000.0) as usize + 1;
    let mut t = Vec::new();
    let mut p = Vec::new();
    let mut q = Vec::new();
    for k in 0..n {
        let tk = k as f64 * 1e-3;
        let (pk, qk) = seg.pose(tk);
        t.push(tk);
        p.push(pk);
        q.push(qk);
    }
    let dmp = CartesianDmp::fit(&params, &t, &p, &q).unwrap();
    let mut c = Controller::new(params).unwrap();
    c.load_skill(Skill {
        format_version: SKILL_FORMAT_VERSION,
        gripper_closed_at_start: false,
        segments: vec![SkillSegment {
            dmp: Some(dmp),
            gripper_closed_at_end: true,
        }],
    })
    .unwrap();
    let body = Body::new(seg.p0, seg.q0);
    c.step(1e-3, &body.measurement(Vector6::zeros())).unwrap();
    c.start_teaching(1, false).unwrap();
    assert_eq!(c.mode(), Mode::Guided);
    (c, seg)
}

/// The person moves the robot kinematically along the demonstrated path with the time
/// map `t -> s(t)`; returns (tau/tau_s, |p - p_d|) per cycle.
fn replay(
    c: &mut Controller,
    seg: &Seg,
    s_of_t: impl Fn(f64) -> f64,
    duration: f64,
) -> Vec<(f64, f64, f64)> {
    let dt = 1e-3;
    let n = (duration / dt) as usize;
    let mut out = Vec::new();
    for k in 0..n {
        let t = k as f64 * dt;
        let s = s_of_t(t);
        let ds = (s_of_t(t + 1e-6) - s_of_t(t - 1e-6)) / 2e-6;
        let mut body = Body::new(seg.pose(s).0, seg.pose(s).1);
        body.v = seg.twist(s) * ds;
        let o = *c.step(dt, &body.measurement(Vector6::zeros())).unwrap();
        out.push((o.tau / o.tau_s, (body.p - o.p_d).norm(), o.phase));
    }
    out
}

#[test]
fn tau_follows_a_slower_and_a_faster_person() {
    for factor in [1.3, 0.7] {
        let (mut c, seg) = guided_controller(fast());
        let d = seg.duration * factor;
        let log = replay(&mut c, &seg, |t| t / factor, d);
        // In the middle half of the motion tau/tau_s settles near the factor.
        let mid = &log[log.len() / 4..3 * log.len() / 4];
        let mean = mid.iter().map(|r| r.0).sum::<f64>() / mid.len() as f64;
        assert!(
            (mean - factor).abs() < 0.1 * factor,
            "factor {factor}: mean tau/tau_s {mean}"
        );
        // The DMP stays in step: inside the fixture sphere (2 cm) throughout.
        let worst = log.iter().map(|r| r.1).fold(0.0, f64::max);
        assert!(worst < 0.02, "factor {factor}: worst |p - p_d| = {worst}");
    }
}

#[test]
fn without_synchronisation_the_dmp_falls_out_of_step() {
    // The same 30 % slower replay with every synchronisation term off (n_y = 0 and the
    // two added terms): the error grows well past the fixture.
    let mut p = Params::default();
    p.n_y = 0.0;
    p.sync_speed_gain = 0.0;
    p.sync_offset_rate = 0.0;
    let (mut c, seg) = guided_controller(p);
    let log = replay(&mut c, &seg, |t| t / 1.3, seg.duration * 1.3);
    let worst = log.iter().map(|r| r.1).fold(0.0, f64::max);
    assert!(worst > 0.04, "worst {worst}");
}

/// Forward to mid-path (2 s), back to 1 s of path over `back_s`, forward again; checks
/// that the phase barely moves over the last second of the backward motion and that the
/// DMP resumes and reaches the end of its motion afterwards.
fn pushed_back(params: Params, back_s: f64, total_s: f64) {
    let (mut c, seg) = guided_controller(params);
    let s_of_t = move |t: f64| {
        if t < 2.0 {
            t
        } else if t < 2.0 + back_s {
            2.0 - (t - 2.0) / back_s
        } else {
            1.0 + (t - 2.0 - back_s)
        }
    };
    let log = replay(&mut c, &seg, s_of_t, total_s);
    let k_end = ((2.0 + back_s) * 1000.0) as usize;
    let a = log[k_end - 750].2;
    let b = log[k_end].2;
    assert!(
        (a - b).abs() < 0.01 * a,
        "phase moved from {a} to {b} while pushed back"
    );
    let end = log.last().unwrap().2;
    assert!(end < b * 0.7, "phase {end} after resuming from {b}");
    let final_err = log.last().unwrap().1;
    assert!(final_err < 0.02, "final error {final_err}");
}

#[test]
fn pushed_backwards_the_dmp_pauses_then_resumes() {
    pushed_back(fast(), 1.5, 7.0);
}

#[test]
fn pushed_backwards_at_the_default_bound_the_dmp_pauses_then_resumes() {
    // A pause from nominal speed takes 1/max_phase_accel = 2 s with the defaults.
    pushed_back(Params::default(), 3.0, 12.0);
}

#[test]
fn paused_dmp_stays_paused_across_the_path_and_resumes_along_it() {
    let (mut c, seg) = guided_controller(fast());
    let dt = 1e-3;
    // Follow the path for 1.5 s, then move perpendicular to it (z) for 1 s, then
    // continue along the path.
    let mut phases = Vec::new();
    for k in 0..6000 {
        let t = k as f64 * dt;
        let (s, dz, vz) = if t < 1.5 {
            (t, 0.0, 0.0)
        } else if t < 2.5 {
            (1.5, 0.0, 0.0)
        } else if t < 3.5 {
            (1.5, 0.05 * (t - 2.5), 0.05)
        } else {
            (1.5 + (t - 3.5), 0.05, 0.0)
        };
        let (mut p, q) = seg.pose(s);
        p[2] += dz;
        let mut body = Body::new(p, q);
        body.v = if (1.5..3.5).contains(&t) {
            Vector6::zeros()
        } else {
            seg.twist(s)
        };
        body.v[2] += vz;
        let o = *c.step(dt, &body.measurement(Vector6::zeros())).unwrap();
        phases.push(o.phase);
    }
    // Paused while the person stands still behind it and while moving across the path.
    let (p25, p35) = (phases[2600], phases[3500]);
    assert!(
        (p25 - p35).abs() < 0.01 * p25,
        "moved {p25} -> {p35} across the path"
    );
    // Resumed once the motion is along v_d again.
    assert!(
        phases[5999] < p35 * 0.8,
        "did not resume: {} vs {p35}",
        phases[5999]
    );
}

/// The force lead of the default synchronisation uses the tared wrench, as (26) does: a
/// payload's weight that the tare removes is not a person leading. A 1 kg load read by
/// the sensor and tared gives the same phase as no load; untared, the DMP runs faster
/// while the reference moves down (the weight pulls along it), which is the lead.
#[test]
fn the_force_lead_uses_the_tared_wrench() {
    let weight = Vector6::new(0.0, 0.0, -9.81, 0.0, 0.0, 0.0);
    let run = |tare: bool, load: bool| -> Vec<f64> {
        let (mut c, seg) = guided_controller(Params::default());
        if tare {
            c.set_payload_tare(&weight).unwrap();
        }
        let f = if load { weight } else { Vector6::zeros() };
        let mut taus = Vec::new();
        for k in 0..1500 {
            let s = k as f64 * 1e-3;
            let mut body = Body::new(seg.pose(s).0, seg.pose(s).1);
            body.v = seg.twist(s);
            let o = *c.step(1e-3, &body.measurement(f)).unwrap();
            taus.push(o.tau);
        }
        taus
    };
    let none = run(false, false);
    let tared = run(true, true);
    let untared = run(false, true);
    assert_eq!(none, tared, "a tared load must not change the phase");
    let differs = none
        .iter()
        .zip(&untared)
        .any(|(a, b)| (a - b).abs() > 1e-6 * a);
    assert!(
        differs,
        "the untared load is a lead (the test must see the force term)"
    );
}

/// Fig. 8's situation, kinematically: a reach that ends at rest, then a pure rotation of
/// 1 rad. The person arrives later (3.6 s instead of 3) and rests 5 mm short of the
/// learned rest point, waits 0.5 s, then turns the tool over 2 s. Returns the largest
/// orientation error (rad) over the turn and 1 s after it.
fn rest_then_turn(params: Params) -> f64 {
    use progauto_core::quaternion::{self as quat, Quat};
    let turn = |u: f64| {
        let a = 1.0 * mj(u);
        Quat::new((a / 2.0).cos(), 0.0, 0.0, (a / 2.0).sin())
    };
    let p0 = nalgebra::Vector3::new(0.5, 0.0, 0.4);
    let (mut t, mut p, mut q) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=5000 {
        let tk = k as f64 * 1e-3;
        t.push(tk);
        p.push(p0 + nalgebra::Vector3::new(0.3 * mj(tk / 3.0), 0.0, 0.0));
        q.push(turn((tk - 3.0) / 2.0));
    }
    let dmp = CartesianDmp::fit(&params, &t, &p, &q).unwrap();
    let mut c = Controller::new(params).unwrap();
    c.load_skill(Skill {
        format_version: SKILL_FORMAT_VERSION,
        gripper_closed_at_start: false,
        segments: vec![SkillSegment {
            dmp: Some(dmp),
            gripper_closed_at_end: false,
        }],
    })
    .unwrap();
    let pose = |t: f64| {
        let reach = 0.295 * mj(t / 3.6);
        (
            p0 + nalgebra::Vector3::new(reach, 0.0, 0.0),
            turn((t - 4.1) / 2.0),
        )
    };
    let body = Body::new(pose(0.0).0, pose(0.0).1);
    c.step(1e-3, &body.measurement(Vector6::zeros())).unwrap();
    c.start_teaching(1, false).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..7100 {
        let tk = k as f64 * 1e-3;
        let (pk, qk) = pose(tk);
        let (pb, qb) = pose(tk + 1e-3);
        let mut body = Body::new(pk, qk);
        let w = quat::log_shortest(&quat::mul(&qb, &quat::conj(&qk))) * (2.0 / 1e-3);
        let v = (pb - pk) / 1e-3;
        body.v = Vector6::new(v[0], v[1], v[2], w[0], w[1], w[2]);
        let o = *c.step(1e-3, &body.measurement(Vector6::zeros())).unwrap();
        if tk >= 4.1 {
            worst = worst.max(quat::angle_between(&qk, &o.q_d));
        }
    }
    worst
}

#[test]
fn after_a_rest_the_projected_lead_follows_a_pure_rotation() {
    // Along v_d (the time-offset form) the DMP, paused at the end of the reach where v_d
    // points along the reach, sees none of the turn: it stays behind by most of 1 rad.
    // Projected onto the learned path the turn is a lead and the DMP follows it.
    let time_offset = rest_then_turn(Params {
        sync_form: progauto_core::SyncForm::TimeOffset,
        ..Params::default()
    });
    let projection = rest_then_turn(Params::default());
    // Measured: 0.75 rad of the 1 rad turn along v_d, 0.03 rad projected. Along v_d the
    // lag depends on what is left of v_d at the learned rest: 0.91 rad with 30 kernels,
    // 0.75 rad with the default 40 (the bound was 0.8, set at 30 when it was 0.90).
    assert!(time_offset > 0.6, "time offset form: {time_offset} rad");
    assert!(
        projection < 0.5 * time_offset,
        "projection: {projection} rad"
    );
}
