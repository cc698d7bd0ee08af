//! Zero heap allocations inside `Controller::step` over 10^5 cycles of a taught task,
//! segment ends included (free, guided and autonomous segments), shown with a counting
//! global allocator. Fits run between cycles and are not counted.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::*;
use nalgebra::Vector6;
use progauto_core::{Controller, Mode, Params};

struct Counting;
// Per thread: tests run in parallel threads, and each counts only its own allocations.
thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if ON.with(Cell::get) {
        ALLOCS.with(|a| a.set(a.get() + 1));
    }
}

fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn step_never_allocates() {
    let segs = task();
    let dt = 1e-3;
    let mut ctrl = Controller::new(Params::default()).unwrap();
    let mut body = Body::new(segs[0].p0, segs[0].q0);
    ctrl.step(dt, &body.measurement(Vector6::zeros())).unwrap();
    ctrl.start_teaching(2, false).unwrap();
    let mut t_seg = 0.0;
    let mut holding = true;
    let (mut cues, mut auto_ends, mut fits) = (0, 0, 0);
    let mut modes = std::collections::HashSet::new();
    for _ in 0..100_000 {
        let seg = segs[ctrl.last_output().segment.min(1)];
        let (tp, tq) = seg.pose(t_seg);
        let tv = if t_seg < seg.duration {
            seg.twist(t_seg)
        } else {
            Vector6::zeros()
        };
        let f_h = if holding {
            hand_wrench(&body, &tp, &tq, &tv, 250.0, 55.0, 5.0, 0.3)
        } else {
            Vector6::zeros()
        };
        let m = body.measurement(f_h);
        ON.with(|c| c.set(true));
        let out = *ctrl.step(dt, &m).unwrap();
        ON.with(|c| c.set(false));
        modes.insert(out.mode.name());
        body.integrate(&(out.f_tau + f_h), dt);
        if out.fit_pending {
            ctrl.fit_pending().unwrap();
            fits += 1;
        }
        if matches!(out.mode, Mode::Autonomous | Mode::Dwell) {
            holding = false;
        }
        if out.segment_ended {
            auto_ends += 1;
            t_seg = 0.0;
        }
        t_seg += dt;
        if holding && t_seg >= seg.duration + 0.3 {
            ctrl.cue().unwrap();
            cues += 1;
            t_seg = 0.0;
        }
    }
    assert!(
        cues >= 4 && auto_ends >= 10 && fits >= 4,
        "cues {cues}, autonomous ends {auto_ends}, fits {fits}"
    );
    for m in ["Free", "Guided", "Autonomous", "Dwell"] {
        assert!(modes.contains(m), "mode {m} never visited");
    }
    assert_eq!(allocs(), 0, "allocations inside step");
}

#[test]
fn the_counter_counts() {
    // The allocator above does see allocations made while counting is on (this thread's
    // counter only, so the test above, on another thread, is not disturbed).
    let before = allocs();
    ON.with(|c| c.set(true));
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(10));
    ON.with(|c| c.set(false));
    drop(v);
    assert_eq!(allocs(), before + 1);
}
