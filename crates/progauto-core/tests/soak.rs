//! Soak: one simulated hour at 1 kHz (3.6 million steps) of repeated autonomous task
//! cycles with a modification every few minutes (a push that hands the lead back, the
//! person guiding the rest of the segment and cueing, then letting go again), on the
//! rigid-body plant. Checks: no drift of |Q_d|, kappa and the tank inside their sets,
//! no growth of memory: the bytes live on the heap (a counting allocator) are the same
//! after warm-up and at the end. Resident memory is printed too but not asserted on: it
//! also holds what the C allocator keeps after a fit's temporary buffers are freed
//! (measured: +1.2 MiB over the hour, identical from run to run, with no live bytes
//! gained).
//!
//! `cargo test -p progauto-core --release --test soak -- --nocapture` (about 6 s in a
//! release build, so it is part of the default run; a debug build takes minutes).

mod common;

use common::*;
use nalgebra::Vector6;
use progauto_core::{Controller, Mode, Params};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};

/// Bytes currently allocated through the global allocator.
static LIVE: AtomicIsize = AtomicIsize::new(0);

struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_add(
                new_size as isize - layout.size() as isize,
                Ordering::Relaxed,
            );
        }
        p
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn rss_kib() -> usize {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|v| v.parse::<usize>().ok())
        })
        .map(|pages| pages * 4)
        .unwrap_or(0)
}

#[test]
fn one_hour_of_autonomy_with_modifications() {
    let segs = task();
    let dt = 1e-3;
    let p = Params::default();
    let mut ctrl = Controller::new(p.clone()).unwrap();
    let mut body = Body::new(segs[0].p0, segs[0].q0);
    ctrl.step(dt, &body.measurement(Vector6::zeros())).unwrap();
    ctrl.start_teaching(2, false).unwrap();
    let steps = 3_600_000usize;
    let mut t_seg = 0.0;
    let mut holding = true;
    let mut pushing = 0usize;
    let mut next_push = 0usize;
    let (mut pushes, mut ends, mut autonomy_entries) = (0, 0, 0);
    let mut worst_norm: f64 = 0.0;
    let mut rss_after_warmup = 0;
    let mut live_after_warmup = 0;
    for k in 0..steps {
        let seg = segs[ctrl.last_output().segment.min(1)];
        let (tp, tq) = seg.pose(t_seg);
        let tv = if t_seg < seg.duration {
            seg.twist(t_seg)
        } else {
            Vector6::zeros()
        };
        let mut f_h = Vector6::zeros();
        if pushing > 0 {
            // 10 N sideways for 0.5 s: kappa falls, autonomy is left.
            f_h[0] = 10.0;
            pushing -= 1;
            if pushing == 0 {
                holding = true;
            }
        } else if holding {
            f_h = hand_wrench(&body, &tp, &tq, &tv, 250.0, 55.0, 5.0, 0.3);
        }
        let out = *ctrl.step(dt, &body.measurement(f_h)).unwrap();
        body.integrate(&(out.f_tau + f_h), dt);
        assert!((0.0..=1.0).contains(&out.kappa));
        assert!(out.x_t >= 0.0 && out.x_t <= p.x_bar);
        worst_norm = worst_norm.max((out.q_d.norm() - 1.0).abs());
        if out.fit_pending {
            ctrl.fit_pending().unwrap();
        }
        if out.autonomy_entered {
            autonomy_entries += 1;
            holding = false;
            // Every ~5 minutes of autonomy, a modification.
            next_push = k + 300_000;
        }
        if matches!(out.mode, Mode::Autonomous) && k >= next_push && next_push > 0 && t_seg > 1.0 {
            pushing = 500;
            pushes += 1;
            next_push = usize::MAX;
        }
        if out.segment_ended {
            ends += 1;
            t_seg = 0.0;
        }
        t_seg += dt;
        if holding
            && pushing == 0
            && t_seg >= seg.duration + 0.3
            && !matches!(out.mode, Mode::Autonomous | Mode::Dwell)
        {
            ctrl.cue().unwrap();
            t_seg = 0.0;
        }
        if k == 600_000 {
            rss_after_warmup = rss_kib();
            live_after_warmup = LIVE.load(Ordering::Relaxed);
        }
    }
    let rss_end = rss_kib();
    let live_end = LIVE.load(Ordering::Relaxed);
    eprintln!(
        "soak: {steps} steps, {ends} autonomous segment ends, {pushes} modifications, {autonomy_entries} autonomy entries, \
         max ||Q_d| - 1| = {worst_norm:e}, heap {live_after_warmup} -> {live_end} B live, RSS {rss_after_warmup} -> {rss_end} KiB"
    );
    assert!(worst_norm < 1e-12, "|Q_d| drifted by {worst_norm}");
    assert!(
        pushes >= 5 && autonomy_entries >= pushes,
        "pushes {pushes}, autonomy entries {autonomy_entries}"
    );
    assert!(ends > 300, "{ends} autonomous segment ends");
    assert!(
        live_after_warmup > 0 && live_end <= live_after_warmup,
        "live heap grew from {live_after_warmup} to {live_end} bytes"
    );
}
