//! Worst-case latency of `Controller::step` over 10^6 consecutive calls of a real taught
//! task (`cargo bench -p progauto-core --bench worst_case`).
//!
//! The two-segment task of the tests is taught on a rigid body (arm-like coupled
//! `Lambda_x`) by the simulated person (hand stiffness 250 N/m): a free first cycle, guided
//! cycles with the learned DMPs and fixtures until kappa reaches 1, then autonomous
//! segments with the gripper dwell. Each teaching session lasts `PROGAUTO_WC_SESSION_S`
//! (default 100 s = 10^5 cycles) and is followed by `reset()` and a new session, so the
//! 10^6 calls (`PROGAUTO_WC_STEPS`) cover every mode and every segment end many times.
//! `std::time::Instant` is read immediately around `step` only: the plant, the person,
//! cues, `reset()` and the fits between cycles are outside the timed region.
//!
//! The run is made twice: with the default `Params` (D recomputed every cycle) and with
//! `damping_update_period = 10`. Prints p50, p99, p99.9, p99.99 and max in microseconds,
//! overall, per mode and for the transition cycles, plus the mode mix, and writes one JSON
//! line (default run at the top level, the other under `variants`) to
//! `<target>/bench-worst-case.json` (override with `PROGAUTO_WC_JSON`).
//!
//! Two reference measurements separate the code from the machine: the same timer around
//! a fixed multiply-add chain as long as the guided step's median (the machine's own
//! tail: timer interrupts, host preemption), and a pass over the first session that reads
//! the minor page-fault counter of `/proc/self/stat` around each call (outside the timed
//! region), to see what first use of the recording buffers costs.

mod support;

use std::hint::black_box;
use std::os::unix::fs::FileExt;
use std::time::Instant;

use progauto_core::{Controller, Mode, Params};
use support::*;

const MODES: [Mode; 6] = [
    Mode::Idle,
    Mode::Free,
    Mode::Guided,
    Mode::Autonomous,
    Mode::Dwell,
    Mode::Stopped,
];

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Percentile of sorted nanoseconds, in microseconds (nearest rank).
fn pct(sorted: &[u32], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((q / 100.0) * sorted.len() as f64).ceil() as usize;
    let i = rank.clamp(1, sorted.len()) - 1;
    f64::from(sorted[i]) / 1e3
}

#[derive(Clone, Debug)]
struct Stats {
    name: String,
    n: usize,
    mean: f64,
    p50: f64,
    p99: f64,
    p999: f64,
    p9999: f64,
    max: f64,
}

fn stats(name: &str, mut v: Vec<u32>) -> Stats {
    v.sort_unstable();
    let mean = if v.is_empty() {
        f64::NAN
    } else {
        v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64 / 1e3
    };
    Stats {
        name: name.to_string(),
        n: v.len(),
        mean,
        p50: pct(&v, 50.0),
        p99: pct(&v, 99.0),
        p999: pct(&v, 99.9),
        p9999: pct(&v, 99.99),
        max: v.last().map_or(f64::NAN, |&x| f64::from(x) / 1e3),
    }
}

fn print_header() {
    println!(
        "{:<28} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8}",
        "subset", "calls", "mean", "p50", "p99", "p99.9", "p99.99", "max (us)"
    );
}

fn print_stats(s: &Stats) {
    println!(
        "{:<28} {:>8} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>8.3} {:>8.2}",
        s.name, s.n, s.mean, s.p50, s.p99, s.p999, s.p9999, s.max
    );
}

fn stats_json(s: &Stats) -> serde_json::Value {
    serde_json::json!({
        "subset": s.name, "calls": s.n, "mean_us": s.mean, "p50_us": s.p50,
        "p99_us": s.p99, "p99_9_us": s.p999, "p99_99_us": s.p9999, "max_us": s.max,
    })
}

/// Minor page faults of this process so far (field 10 of /proc/self/stat).
struct Faults {
    file: std::fs::File,
    buf: Vec<u8>,
}

impl Faults {
    fn open() -> Option<Self> {
        Some(Self {
            file: std::fs::File::open("/proc/self/stat").ok()?,
            buf: vec![0u8; 4096],
        })
    }

    fn minflt(&mut self) -> u64 {
        let n = self.file.read_at(&mut self.buf, 0).unwrap_or(0);
        let s = std::str::from_utf8(&self.buf[..n]).unwrap_or("");
        // Fields after the ")" of the command name: state is field 3, minflt field 10.
        let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
        rest.split_whitespace()
            .nth(7)
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    }
}

/// One timed call record.
#[derive(Clone, Copy)]
struct Call {
    ns: u32,
    mode: Mode,
    transition: bool,
    session: u32,
}

fn target_dir() -> std::path::PathBuf {
    // The bench binary lives in <target>/<profile>/deps/.
    std::env::current_exe()
        .ok()
        .and_then(|p| Some(p.parent()?.parent()?.parent()?.to_path_buf()))
        .unwrap_or_else(|| std::path::PathBuf::from("target"))
}

fn timer_overhead(n: usize) -> Stats {
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        let t0 = Instant::now();
        black_box(&t0);
        v.push(t0.elapsed().as_nanos() as u32);
    }
    stats("empty Instant pair", v)
}

/// Runs `steps` timed calls in sessions of `session` cycles. With `faults`, also returns
/// the minor faults seen across each call.
fn run(
    params: &Params,
    steps: usize,
    session: usize,
    faults: Option<&mut Faults>,
) -> (Vec<Call>, Vec<u64>, Teacher) {
    let mut ctrl = Controller::new(params.clone()).unwrap();
    let mut teacher = Teacher::new(arm_lambda(11), 250.0);
    let mut calls = Vec::with_capacity(steps);
    let mut flt = Vec::with_capacity(if faults.is_some() { steps } else { 0 });
    let mut faults = faults;
    let mut need_start = false;
    for i in 0..steps {
        if i % session == 0 {
            teacher.restart();
            ctrl.reset();
            need_start = true;
        }
        let m = teacher.measurement(&ctrl);
        let mode = ctrl.mode();
        let seg = ctrl.last_output().segment;
        let f0 = faults.as_mut().map(|f| f.minflt());
        let t0 = Instant::now();
        let out = *ctrl.step(DT, &m).expect("step");
        let el = t0.elapsed();
        if let (Some(f), Some(f0)) = (faults.as_mut(), f0) {
            flt.push(f.minflt() - f0);
        }
        let transition = out.mode != mode
            || out.segment != seg
            || out.segment_ended
            || out.autonomy_entered
            || out.autonomy_left;
        calls.push(Call {
            ns: el.as_nanos().min(u128::from(u32::MAX)) as u32,
            mode,
            transition,
            session: (i / session) as u32,
        });
        teacher.after(&mut ctrl, &out);
        if need_start {
            ctrl.start_teaching(2, false).expect("start_teaching");
            need_start = false;
        }
    }
    (calls, flt, teacher)
}

/// A fixed, data-independent piece of work (a dependent multiply-add chain) of `n` links.
#[inline(never)]
fn fixed_work(n: usize, x: f64) -> f64 {
    let mut y = x;
    for _ in 0..n {
        y = y.mul_add(0.999_999, 1e-9);
    }
    y
}

/// The machine's own tail: the same timer around fixed work lasting about `target_us`.
fn calibration(target_us: f64, calls: usize) -> Stats {
    // Size the chain so that its median matches the target.
    let mut n = 1000usize;
    for _ in 0..3 {
        let mut v: Vec<u32> = (0..2000)
            .map(|_| {
                let t0 = Instant::now();
                black_box(fixed_work(n, black_box(1.0)));
                t0.elapsed().as_nanos() as u32
            })
            .collect();
        v.sort_unstable();
        let med = f64::from(v[v.len() / 2]) / 1e3;
        n = ((n as f64) * target_us / med.max(1e-3)).round().max(1.0) as usize;
    }
    let v: Vec<u32> = (0..calls)
        .map(|_| {
            let t0 = Instant::now();
            black_box(fixed_work(n, black_box(1.0)));
            t0.elapsed().as_nanos() as u32
        })
        .collect();
    stats(&format!("fixed work ~{target_us:.2} us"), v)
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// Statistics of one 10^6-call run.
struct Report {
    label: String,
    calls: usize,
    wall: f64,
    all: Stats,
    per_mode: Vec<Stats>,
    extra: Vec<Stats>,
    slowest: Vec<serde_json::Value>,
    fits: Vec<f64>,
}

fn analyse(label: &str, calls: &[Call], wall: f64, teacher: &Teacher) -> Report {
    let pick = |f: &dyn Fn(&Call) -> bool| -> Vec<u32> {
        calls.iter().filter(|c| f(c)).map(|c| c.ns).collect()
    };
    let all = stats("all", pick(&|_| true));
    let per_mode: Vec<Stats> = MODES
        .iter()
        .map(|&m| (m, pick(&|c| c.mode == m)))
        .filter(|(_, v)| !v.is_empty())
        .map(|(m, v)| stats(m.name(), v))
        .collect();
    let extra = vec![
        stats("non-transition cycles", pick(&|c| !c.transition)),
        stats("transition cycles", pick(&|c| c.transition)),
        stats("session 1 (cold buffers)", pick(&|c| c.session == 0)),
        stats("sessions 2.. (warm)", pick(&|c| c.session > 0)),
    ];
    // The sessions are identical runs (reset, same person, same plant): the minimum over
    // the warm sessions of each call's time removes interrupts and preemption, leaving
    // the code's own per-call cost.
    let session_len = calls.iter().take_while(|c| c.session == 0).count();
    let full = calls.len().checked_div(session_len).unwrap_or(0);
    let identical = full >= 3
        && (1..full)
            .all(|s| (0..session_len).all(|i| calls[s * session_len + i].mode == calls[i].mode));
    let mut extra = extra;
    if identical {
        let min_of = |i: usize| {
            (1..full)
                .map(|s| calls[s * session_len + i].ns)
                .min()
                .unwrap_or(0)
        };
        let mins: Vec<u32> = (0..session_len).map(min_of).collect();
        extra.push(stats(
            &format!("per-call min of {} sessions", full - 1),
            mins.clone(),
        ));
        for m in [Mode::Free, Mode::Guided, Mode::Autonomous, Mode::Dwell] {
            let v: Vec<u32> = (0..session_len)
                .filter(|&i| calls[i].mode == m)
                .map(|i| mins[i])
                .collect();
            if !v.is_empty() {
                extra.push(stats(&format!("  min, {}", m.name()), v));
            }
        }
    }
    let mut idx: Vec<usize> = (0..calls.len()).collect();
    idx.sort_unstable_by_key(|&i| std::cmp::Reverse(calls[i].ns));
    let slowest = idx
        .iter()
        .take(10)
        .map(|&i| {
            let c = calls[i];
            serde_json::json!({"index": i, "us": f64::from(c.ns) / 1e3,
                "mode": c.mode.name(), "transition": c.transition, "session": c.session})
        })
        .collect();
    let mut fits = teacher.fit_times.clone();
    fits.sort_by(f64::total_cmp);
    Report {
        label: label.to_string(),
        calls: calls.len(),
        wall,
        all,
        per_mode,
        extra,
        slowest,
        fits,
    }
}

impl Report {
    fn print(&self, session: usize) {
        println!();
        println!(
            "worst_case [{}]: {} consecutive Controller::step calls, {} teaching sessions of \
             {} s (2-segment task, rigid body with coupled Lambda_x, person k = 250 N/m), \
             {:.1} s wall",
            self.label,
            self.calls,
            self.calls.div_ceil(session),
            session / 1000,
            self.wall
        );
        print_header();
        print_stats(&self.all);
        for s in self.per_mode.iter().chain(&self.extra) {
            print_stats(s);
        }
        let mix: Vec<String> = self
            .per_mode
            .iter()
            .map(|s| format!("{} {:.2} %", s.name, 100.0 * s.n as f64 / self.calls as f64))
            .collect();
        println!(
            "mode mix (calls by the mode the step ran in): {}",
            mix.join(", ")
        );
        println!("slowest calls:");
        for v in &self.slowest {
            println!("  {v}");
        }
        if !self.fits.is_empty() {
            println!(
                "fits between cycles (not timed in step): {} fits, median {:.0} us, max {:.0} us",
                self.fits.len(),
                self.fits[self.fits.len() / 2] * 1e6,
                self.fits[self.fits.len() - 1] * 1e6
            );
        }
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "label": self.label,
            "steps": self.calls,
            "wall_s": self.wall,
            "all": stats_json(&self.all),
            "modes": self.per_mode.iter().map(stats_json).collect::<Vec<_>>(),
            "mode_mix": self.per_mode.iter().map(|s| serde_json::json!({
                "mode": s.name, "calls": s.n, "share": s.n as f64 / self.calls as f64
            })).collect::<Vec<_>>(),
            "subsets": self.extra.iter().map(stats_json).collect::<Vec<_>>(),
            "slowest": self.slowest,
            "fits": serde_json::json!({
                "count": self.fits.len(),
                "median_us": self.fits.get(self.fits.len() / 2).map(|v| v * 1e6),
                "max_us": self.fits.last().map(|v| v * 1e6),
            }),
        })
    }
}

fn main() {
    // `cargo bench -- <filter>` passes the filter on: run only if it matches this bench.
    let filters: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    if !filters.is_empty() && !filters.iter().any(|f| "worst_case".contains(f.as_str())) {
        return;
    }
    let steps = env_usize("PROGAUTO_WC_STEPS", 1_000_000);
    let session = env_usize("PROGAUTO_WC_SESSION_S", 100) * 1000;
    let load_before = loadavg();

    let overhead = timer_overhead(100_000);
    let mut reports = Vec::new();
    let p10 = Params {
        damping_update_period: 10,
        ..Params::default()
    };
    let variants = [
        ("default Params", Params::default()),
        ("damping_update_period = 10", p10),
    ];
    for (label, params) in &variants {
        let t_run = Instant::now();
        let (calls, _, teacher) = run(params, steps, session, None);
        let wall = t_run.elapsed().as_secs_f64();
        reports.push(analyse(label, &calls, wall, &teacher));
    }

    // Fault-attribution pass over the first session (default Params).
    let fault_pass = Faults::open().map(|mut f| {
        let n = session.min(steps);
        let (c, flt, _) = run(&Params::default(), n, session, Some(&mut f));
        let with: Vec<u32> = c
            .iter()
            .zip(&flt)
            .filter(|(_, &k)| k > 0)
            .map(|(c, _)| c.ns)
            .collect();
        let without: Vec<u32> = c
            .iter()
            .zip(&flt)
            .filter(|(_, &k)| k == 0)
            .map(|(c, _)| c.ns)
            .collect();
        let total: u64 = flt.iter().sum();
        (
            total,
            stats("calls with a page fault", with),
            stats("calls without", without),
        )
    });

    // The machine's tail for work of the guided step's median length.
    let guided_p50 = reports[0]
        .per_mode
        .iter()
        .find(|s| s.name == "Guided")
        .map_or(2.5, |s| s.p50);
    let calib = calibration(guided_p50, 300_000);
    let load_after = loadavg();

    for r in &reports {
        r.print(session);
    }
    println!();
    println!("timer and machine:");
    print_header();
    print_stats(&overhead);
    print_stats(&calib);
    println!("load average before/after: {load_before} / {load_after}");
    if let Some((total, with, without)) = &fault_pass {
        println!("page-fault pass (first session again, minflt read around each call):");
        println!("  minor faults inside step calls: {total}");
        print_header();
        print_stats(with);
        print_stats(without);
    }

    let mut json = reports[0].json();
    let obj = json.as_object_mut().expect("object");
    obj.insert("bench".into(), "worst_case".into());
    obj.insert("session_s".into(), (session / 1000).into());
    obj.insert("sessions".into(), steps.div_ceil(session).into());
    obj.insert("timer_overhead".into(), stats_json(&overhead));
    obj.insert("fixed_work_calibration".into(), stats_json(&calib));
    obj.insert(
        "loadavg".into(),
        serde_json::json!({"before": load_before, "after": load_after}),
    );
    obj.insert(
        "variants".into(),
        reports
            .iter()
            .skip(1)
            .map(Report::json)
            .collect::<Vec<_>>()
            .into(),
    );
    obj.insert(
        "page_faults".into(),
        fault_pass
            .as_ref()
            .map(|(total, with, without)| {
                serde_json::json!({
                    "faults_in_step_calls": total, "with_fault": stats_json(with),
                    "without_fault": stats_json(without),
                })
            })
            .unwrap_or(serde_json::Value::Null),
    );
    let path = std::env::var("PROGAUTO_WC_JSON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| target_dir().join("bench-worst-case.json"));
    let line = json.to_string();
    println!("{line}");
    match std::fs::write(&path, format!("{line}\n")) {
        Ok(()) => println!("wrote {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
}
