//! The simulated person's per-step behaviour (`progauto.operator.Operator.step`): guiding,
//! releasing, watching the robot while off, the modification's grab and push, with the
//! hand's impedance ([`crate::hand`]) on the intended trajectory ([`crate::path`]).
//!
//! python/progauto/operator.py documents the model and every parameter, and keeps what
//! the person plans: each repetition's intended path (seeded via noise and timing), built
//! there and handed over through [`Host`] when a segment starts. This module is the state
//! machine that Python ran per step, operation for operation (no fused multiply-add;
//! `expm1` and `pow` (through `x ** 2`) from the same libm as CPython's `math`), so a run is the same to the last
//! bit; tests/test_operator.py and tests/test_native_loop.py check it.
//!
//! What the person sees is only what a person could: the robot's pose and twist, and
//! whether it moves by itself (`autonomous`).

use crate::hand::{self, smooth01, HandConstants, HandInput};
use crate::path::{Gemv, Path, Sample};

/// The person's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Guiding,
    Releasing,
    Off,
    Pushing,
}

impl Mode {
    /// The name operator.py uses.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Guiding => "guiding",
            Mode::Releasing => "releasing",
            Mode::Off => "off",
            Mode::Pushing => "pushing",
        }
    }
}

/// What happened on a step (`Operator.events`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    Start,
    Cue,
    SegmentEnd,
    Release,
    LetGo,
    RobotSegmentEnd,
    Grab,
    PushEnd,
    GiveUp,
}

impl EventKind {
    /// The name operator.py uses.
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Start => "start",
            EventKind::Cue => "cue",
            EventKind::SegmentEnd => "segment_end",
            EventKind::Release => "release",
            EventKind::LetGo => "let_go",
            EventKind::RobotSegmentEnd => "robot_segment_end",
            EventKind::Grab => "grab",
            EventKind::PushEnd => "push_end",
            EventKind::GiveUp => "give_up",
        }
    }
}

/// `(t, kind, cycle, segment)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub t: f64,
    pub kind: EventKind,
    pub cycle: i64,
    pub segment: usize,
}

/// The modification's per-step part (`Modification`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModificationTiming {
    pub segment: usize,
    pub from_cycle: i64,
    pub grab_after_s: f64,
}

/// The constants of the behaviour (`OperatorParams`, units in the names there).
#[derive(Clone, Debug, PartialEq)]
pub struct Constants {
    pub hand: HandConstants,
    pub yield_gain: f64,
    pub pace_time_s: f64,
    pub pace_on: bool,
    pub start_delay_s: f64,
    pub let_go_after_s: f64,
    pub release_time_s: f64,
    /// The squared thresholds (`OperatorParams.*_m_per_s ** 2` and so on, as Python
    /// computes them): rest speed and rate, move speed and rate, pull-away distance,
    /// arrival tolerance.
    pub rest_speed2: f64,
    pub rest_rate2: f64,
    pub move_speed2: f64,
    pub move_rate2: f64,
    pub pull_away2: f64,
    pub arrival_tol2: f64,
    /// `cos(arrival_tol_rad / 2)`.
    pub cos_arrival: f64,
    pub push_force_n: f64,
    pub push_rise_s: f64,
    pub push_timeout_s: f64,
    /// Each segment's end pose (position, `[w, x, y, z]`).
    pub ends_p: Vec<[f64; 3]>,
    pub ends_q: Vec<[f64; 4]>,
    pub modification: Option<ModificationTiming>,
}

/// What the person plans, from python/progauto/operator.py.
pub trait Host: Gemv {
    type Error;
    /// The intended path of `(cycle, segment)` from the robot's pose at `t_start`, into
    /// `path`; returns `(dwell_s, modified)` (`Operator._segment_path`).
    fn segment_path(
        &mut self,
        cycle: i64,
        segment: usize,
        t_start: f64,
        p: [f64; 3],
        q: [f64; 4],
        path: &mut Path,
    ) -> Result<(f64, bool), Self::Error>;
    /// After the push: from the robot's pose and twist through the new via point, into
    /// `path`; returns `dwell_s` (`Operator._modified_rest_path`).
    #[allow(clippy::too_many_arguments)]
    fn modified_rest_path(
        &mut self,
        cycle: i64,
        segment: usize,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
        path: &mut Path,
    ) -> Result<f64, Self::Error>;
    /// The grab: the distance to the new via point and the unit direction towards it.
    fn grab(
        &mut self,
        cycle: i64,
        segment: usize,
        p: [f64; 3],
    ) -> Result<(f64, [f64; 3]), Self::Error>;
}

/// Why a step was refused.
#[derive(Debug)]
pub enum StepError<E> {
    /// Bad input (a ValueError in Python).
    Input(String),
    /// The host's error.
    Host(E),
}

impl<E> From<E> for StepError<E> {
    fn from(e: E) -> Self {
        StepError::Host(e)
    }
}

/// The person's state (operator.py's `Operator` documents each piece).
#[derive(Clone, Debug)]
pub struct Operator {
    c: Constants,
    started: bool,
    mode: Mode,
    cycle: i64,
    segment: usize,
    path: Path,
    end_p: [f64; 3],
    stop_at_via: bool,
    t_next: f64,
    t_motion_end: f64,
    t_prev: f64,
    alpha_dt: f64,
    alpha: f64,
    alpha_p: f64,
    r: f64,
    lag: f64,
    s_prev: f64,
    yp: [f64; 3],
    yr: [f64; 3],
    last: Option<(Sample, [f64; 3], [f64; 3])>,
    auto_since: Option<f64>,
    release_t0: f64,
    moved: bool,
    t_moved: f64,
    mod_pending: bool,
    push_t0: f64,
    push_dir: [f64; 3],
    blend_t0: f64,
    blend_end: f64,
    blend_f: [f64; 6],
    push_start_time: Option<f64>,
    insist: bool,
    insist_cycle: Option<i64>,
    rest_t1: f64,
    rest_t2: f64,
    events: Vec<Event>,
}

const INF: f64 = f64::INFINITY;

/// CPython's `x ** 2` for a float: libm's `pow(|x|, 2)`, which differs from `x * x` in the
/// last bit for about 1 in 1000 values (glibc's pow is not correctly rounded). Called
/// through an opaque pointer: the compiler would otherwise rewrite it as `x * x`.
fn py_sq(x: f64) -> f64 {
    extern "C" {
        fn pow(x: f64, y: f64) -> f64;
    }
    let f: unsafe extern "C" fn(f64, f64) -> f64 = pow;
    // SAFETY: libm's pow is defined for every pair of doubles.
    unsafe { std::hint::black_box(f)(x.abs(), 2.0) }
}

impl Operator {
    pub fn new(c: Constants) -> Self {
        let mod_pending = c.modification.is_some();
        Self {
            c,
            started: false,
            mode: Mode::Guiding,
            cycle: 0,
            segment: 0,
            path: Path::default(),
            end_p: [0.0; 3],
            stop_at_via: false,
            t_next: INF,
            t_motion_end: INF,
            t_prev: -INF,
            alpha_dt: -1.0,
            alpha: 0.0,
            alpha_p: 0.0,
            r: 1.0,
            lag: 0.0,
            s_prev: -INF,
            yp: [0.0; 3],
            yr: [0.0; 3],
            last: None,
            auto_since: None,
            release_t0: 0.0,
            moved: false,
            t_moved: 0.0,
            mod_pending,
            push_t0: 0.0,
            push_dir: [0.0; 3],
            blend_t0: -INF,
            blend_end: -INF,
            blend_f: [0.0; 6],
            push_start_time: None,
            insist: false,
            insist_cycle: None,
            rest_t1: -INF,
            rest_t2: -INF,
            events: Vec::new(),
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn cycle(&self) -> i64 {
        self.cycle
    }
    pub fn segment(&self) -> usize {
        self.segment
    }
    /// The pace `r` for the next step.
    pub fn pace(&self) -> f64 {
        self.r
    }
    /// The path time of the last step that applied the impedance (-inf before).
    pub fn path_time(&self) -> f64 {
        self.s_prev
    }
    /// Path time minus wall-clock time (s).
    pub fn lag(&self) -> f64 {
        self.lag
    }
    pub fn insisting(&self) -> bool {
        self.insist
    }
    pub fn push_start_time(&self) -> Option<f64> {
        self.push_start_time
    }
    /// The intended sample and the hand target's offsets (position, rotation vector) of
    /// the last step that applied the impedance.
    pub fn last(&self) -> Option<&(Sample, [f64; 3], [f64; 3])> {
        self.last.as_ref()
    }
    pub fn events(&self) -> &[Event] {
        &self.events
    }
    /// Sets the cycle and segment (tests start the person mid-task).
    pub fn set_cycle_segment(&mut self, cycle: i64, segment: usize) {
        self.cycle = cycle;
        self.segment = segment % self.c.ends_p.len().max(1);
    }

    fn event(&mut self, t: f64, kind: EventKind) {
        self.events.push(Event {
            t,
            kind,
            cycle: self.cycle,
            segment: self.segment,
        });
    }

    /// Advance the person to time `t` with the robot's pose `p`, `q = [w, x, y, z]` and
    /// twist `v = [p_dot; omega]`; writes the wrench on the robot `[F; tau]` into `out`
    /// and returns whether a cue is given on this step.
    #[allow(clippy::too_many_arguments)]
    pub fn step<H: Host>(
        &mut self,
        host: &mut H,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
        autonomous: bool,
        out: &mut [f64; 6],
    ) -> Result<bool, StepError<H::Error>> {
        let [px, py, pz] = p;
        let [qw, qx, qy, qz] = q;
        let [vx, vy, vz, wx, wy, wz] = v;
        let chk = px + py + pz + qw + qx + qy + qz + vx + vy + vz + wx + wy + wz + t;
        let n2 = qw * qw + qx * qx + qy * qy + qz * qz;
        if !chk.is_finite() {
            return Err(StepError::Input(format!(
                "step: non-finite input (t={t:?}, p={p:?}, Q={q:?}, v={v:?})"
            )));
        }
        if (n2 - 1.0).abs() > 1e-3 {
            return Err(StepError::Input(format!(
                "step: Q must be a unit quaternion, got norm {:?}",
                n2.sqrt()
            )));
        }
        if t < self.t_prev {
            return Err(StepError::Input(format!(
                "step: t = {t:?} is earlier than the previous step's t = {:?}",
                self.t_prev
            )));
        }
        let dt = if self.t_prev == -INF {
            0.0
        } else {
            t - self.t_prev
        };
        self.t_prev = t;
        if !self.started {
            // (Started once the first path is planned: a planner's error is raised again
            // on the next step, not left behind as a person without a path.)
            self.start_segment(host, t + self.c.start_delay_s, p, q)?;
            self.started = true;
            self.events.push(Event {
                t,
                kind: EventKind::Start,
                cycle: 0,
                segment: 0,
            });
        }

        let mut cue = false;
        let mut mode = self.mode;
        let mut w: Option<[f64; 6]> = None;
        if mode == Mode::Off {
            self.observe(host, t, p, q, v, autonomous)?;
            mode = self.mode;
        }
        if mode == Mode::Pushing {
            let el = t - self.push_t0;
            let [ux, uy, uz] = self.push_dir;
            if !autonomous {
                // The robot gave way: blend the push out while the impedance takes over.
                let f = self.c.push_force_n * smooth01(el / self.c.push_rise_s);
                self.blend_f = [f * ux, f * uy, f * uz, 0.0, 0.0, 0.0];
                self.blend_t0 = t;
                self.blend_end = t + self.c.push_rise_s;
                self.start_modified_rest(host, t, p, q, v)?;
                self.mode = Mode::Guiding;
                mode = Mode::Guiding;
                self.auto_since = None;
                self.event(t, EventKind::PushEnd);
            } else if el >= self.c.push_timeout_s {
                self.mode = Mode::Off;
                mode = Mode::Off;
                self.enter_off(t, p, q, v);
                self.event(t, EventKind::GiveUp);
            } else {
                let f = self.c.push_force_n * smooth01(el / self.c.push_rise_s);
                w = Some([f * ux, f * uy, f * uz, 0.0, 0.0, 0.0]);
            }
        }
        if mode == Mode::Guiding || mode == Mode::Releasing {
            // Path time: advanced at the pace r over the last step while the intended
            // motion was not yet complete (the dwell runs in wall-clock time).
            let r = self.r;
            if r != 1.0 && self.s_prev < self.t_motion_end {
                self.lag += (r - 1.0) * dt;
            }
            let mut s_now = t + self.lag;
            if autonomous {
                let since = *self.auto_since.get_or_insert(t);
                if mode == Mode::Guiding
                    && (t - since >= self.c.let_go_after_s
                        || (s_now >= self.t_motion_end && self.pulled_away(p, v)))
                {
                    self.mode = Mode::Releasing;
                    mode = Mode::Releasing;
                    self.release_t0 = t;
                    self.event(t, EventKind::Release);
                }
            } else {
                self.auto_since = None;
            }
            if s_now >= self.t_next {
                if mode == Mode::Guiding && !autonomous {
                    cue = true;
                    self.event(t, EventKind::Cue);
                } else {
                    self.event(t, EventKind::SegmentEnd);
                }
                self.next_segment();
                self.start_segment(host, t, p, q)?;
                s_now = t;
            }
            let mut wi = self.impedance(host, s_now, dt, mode == Mode::Guiding, p, q, v);
            if t < self.blend_end {
                let b = 1.0 - smooth01((t - self.blend_t0) / (self.blend_end - self.blend_t0));
                for (wk, bk) in wi.iter_mut().zip(self.blend_f) {
                    *wk += b * bk;
                }
            }
            w = Some(wi);
            if mode == Mode::Releasing {
                let rt = self.c.release_time_s;
                let s = if rt <= 0.0 {
                    0.0
                } else {
                    1.0 - (t - self.release_t0) / rt
                };
                if s <= 0.0 {
                    self.mode = Mode::Off;
                    self.enter_off(t, p, q, v);
                    self.event(t, EventKind::LetGo);
                    w = None;
                } else {
                    for wk in wi.iter_mut() {
                        *wk *= s;
                    }
                    w = Some(wi);
                }
            }
        }
        *out = w.unwrap_or([0.0; 6]);
        Ok(cue)
    }

    /// The hand's wrench at path time `s` (the Python `Operator._impedance` it replaced,
    /// tests/_operator_oracle.py).
    #[allow(clippy::too_many_arguments)]
    fn impedance<G: Gemv>(
        &mut self,
        gemv: &G,
        s: f64,
        dt: f64,
        adapt: bool,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
    ) -> [f64; 6] {
        let sample = self.path.sample(s, gemv);
        self.s_prev = s;
        if dt != self.alpha_dt {
            self.alpha_dt = dt;
            self.alpha = -(-dt / self.c.hand.ty).exp_m1();
            self.alpha_p = -(-dt / self.c.pace_time_s).exp_m1();
        }
        let o = hand::wrench(
            &self.c.hand,
            &HandInput {
                sample,
                s,
                rest_t1: self.rest_t1,
                rest_t2: self.rest_t2,
                g: if self.insist { 0.0 } else { self.c.yield_gain },
                al: self.alpha,
                alpha_p: self.alpha_p,
                r: self.r,
                adapt_pace: adapt && self.c.pace_on,
                yp: self.yp,
                yr: self.yr,
                p,
                q,
                v,
            },
        );
        self.yp = [o[6], o[7], o[8]];
        self.yr = [o[9], o[10], o[11]];
        self.r = o[12];
        self.last = Some((sample, [o[13], o[14], o[15]], [o[16], o[17], o[18]]));
        [o[0], o[1], o[2], o[3], o[4], o[5]]
    }

    fn set_path(&mut self) {
        self.r = 1.0;
        self.lag = 0.0;
        self.s_prev = -INF;
        self.t_motion_end = self.path.t1();
        let times = self.path.times();
        if self.stop_at_via && times.len() > 2 && self.c.hand.rest_yield > 0.0 {
            self.rest_t1 = times[times.len() - 2];
            self.rest_t2 = times[times.len() - 1];
        } else {
            self.rest_t1 = -INF;
            self.rest_t2 = -INF;
        }
    }

    fn start_segment<H: Host>(
        &mut self,
        host: &mut H,
        t_start: f64,
        p: [f64; 3],
        q: [f64; 4],
    ) -> Result<(), H::Error> {
        let (dwell, modified) =
            host.segment_path(self.cycle, self.segment, t_start, p, q, &mut self.path)?;
        self.after_new_path();
        self.t_next = self.path.t1() + dwell;
        // A person imposing a modification insists on the new path (no yielding) the first
        // time they execute it; in later cycles the robot has re-learned it.
        if modified && self.insist_cycle.is_none() {
            self.insist_cycle = Some(self.cycle);
        }
        self.insist = modified && self.insist_cycle == Some(self.cycle);
        if modified {
            self.mod_pending = false;
        }
        Ok(())
    }

    /// After the push: from the robot's pose and twist through the new via point and the
    /// rest of the modified segment (without yielding: the person insists).
    pub fn start_modified_rest<H: Host>(
        &mut self,
        host: &mut H,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
    ) -> Result<(), H::Error> {
        self.insist = true;
        self.insist_cycle = Some(self.cycle);
        let dwell =
            host.modified_rest_path(self.cycle, self.segment, t, p, q, v, &mut self.path)?;
        self.after_new_path();
        self.t_next = self.path.t1() + dwell;
        self.mod_pending = false;
        Ok(())
    }

    fn after_new_path(&mut self) {
        self.end_p = self.path.end_position();
        self.stop_at_via = self.path.stop_at_via();
        self.set_path();
    }

    fn next_segment(&mut self) {
        self.segment += 1;
        if self.segment >= self.c.ends_p.len() {
            self.segment = 0;
            self.cycle += 1;
        }
    }

    /// In the dwell: the robot moves (faster than move_speed) away from the held end
    /// point and is more than pull_away_m from it.
    fn pulled_away(&self, p: [f64; 3], v: [f64; 6]) -> bool {
        let (ex, ey, ez) = (
            p[0] - self.end_p[0],
            p[1] - self.end_p[1],
            p[2] - self.end_p[2],
        );
        let [vx, vy, vz, ..] = v;
        ex * vx + ey * vy + ez * vz > 0.0
            && vx * vx + vy * vy + vz * vz > self.c.move_speed2
            && ex * ex + ey * ey + ez * ez > self.c.pull_away2
    }

    fn moving(&self, v: [f64; 6]) -> bool {
        let [vx, vy, vz, wx, wy, wz] = v;
        vx * vx + vy * vy + vz * vz > self.c.move_speed2
            || wx * wx + wy * wy + wz * wz > self.c.move_rate2
    }

    fn at_rest(&self, v: [f64; 6]) -> bool {
        let [vx, vy, vz, wx, wy, wz] = v;
        vx * vx + vy * vy + vz * vz < self.c.rest_speed2
            && wx * wx + wy * wy + wz * wz < self.c.rest_rate2
    }

    /// The robot is at segment `j`'s end pose.
    fn at_end(&self, j: usize, p: [f64; 3], q: [f64; 4]) -> bool {
        let tol2 = self.c.arrival_tol2;
        let [ex, ey, ez] = self.c.ends_p[j];
        let [ew, ea, eb, ec] = self.c.ends_q[j];
        py_sq(p[0] - ex) + py_sq(p[1] - ey) + py_sq(p[2] - ez) < tol2
            && (q[0] * ew + q[1] * ea + q[2] * eb + q[3] * ec).abs() > self.c.cos_arrival
    }

    /// Number of segments the robot has completed as seen now (0, 1 or 2).
    fn arrived(&self, p: [f64; 3], q: [f64; 4]) -> usize {
        let n = self.c.ends_p.len();
        for steps in [1, 2] {
            if self.at_end((self.segment + steps - 1) % n, p, q) {
                return steps;
            }
        }
        0
    }

    fn advance_seen(&mut self, t: f64, steps: usize) {
        for _ in 0..steps {
            self.event(t, EventKind::RobotSegmentEnd);
            self.next_segment();
        }
    }

    fn enter_off(&mut self, t: f64, p: [f64; 3], q: [f64; 4], v: [f64; 6]) {
        self.last = None;
        self.auto_since = None;
        self.moved = false;
        self.yp = [0.0; 3];
        self.yr = [0.0; 3];
        // The robot may be resting at the end of the person's current segment already.
        if self.at_rest(v) && self.at_end(self.segment, p, q) {
            self.advance_seen(t, 1);
        }
    }

    fn observe<H: Host>(
        &mut self,
        host: &mut H,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
        autonomous: bool,
    ) -> Result<(), H::Error> {
        if !self.moved {
            if self.moving(v) {
                self.moved = true;
                self.t_moved = t;
            }
        } else if self.at_rest(v) {
            let steps = self.arrived(p, q);
            if steps > 0 {
                self.advance_seen(t, steps);
                self.moved = false;
            }
        }
        if let Some(m) = self.c.modification {
            if self.mod_pending
                && self.moved
                && self.segment == m.segment
                && self.cycle >= m.from_cycle
                && t - self.t_moved >= m.grab_after_s
            {
                self.grab(host, t, p, q, v, autonomous)?;
            }
        }
        Ok(())
    }

    fn grab<H: Host>(
        &mut self,
        host: &mut H,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
        autonomous: bool,
    ) -> Result<(), H::Error> {
        self.mod_pending = false;
        self.event(t, EventKind::Grab);
        self.yp = [0.0; 3];
        self.yr = [0.0; 3];
        self.auto_since = None;
        let (nd, dir) = host.grab(self.cycle, self.segment, p)?;
        if autonomous && nd > 1e-3 {
            self.mode = Mode::Pushing;
            self.push_t0 = t;
            self.push_start_time = Some(t);
            self.push_dir = dir;
        } else {
            self.mode = Mode::Guiding;
            self.start_modified_rest(host, t, p, q, v)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::PlainGemv;

    const A: [f64; 3] = [0.5, -0.2, 0.3];
    const B: [f64; 3] = [0.5, 0.2, 0.3];
    const Q: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

    /// Plans a 1 s rest-to-rest line from the robot's position to the segment's end, with
    /// a 0.5 s dwell; counts the plans.
    struct LineHost {
        plans: usize,
        fail: bool,
    }

    impl Gemv for LineHost {
        fn gemv(&self, rows: usize, cols: usize, m: &[f64], x: &[f64], y: &mut [f64]) {
            PlainGemv.gemv(rows, cols, m, x, y)
        }
    }

    fn line(t0: f64, from: [f64; 3], to: [f64; 3]) -> Path {
        let mut m = [0.0; 72];
        for c in 0..3 {
            let d = to[c] - from[c];
            let row = [from[c], 0.0, 0.0, 10.0 * d, -15.0 * d, 6.0 * d];
            m[6 * c..6 * c + 6].copy_from_slice(&row);
            for j in 0..5 {
                m[6 * (6 + c) + j] = (j + 1) as f64 * row[j + 1];
            }
        }
        Path::new(&[t0, t0 + 1.0], &m, &Q, to, false, &PlainGemv).expect("a valid line")
    }

    impl Host for LineHost {
        type Error = String;
        fn segment_path(
            &mut self,
            _cycle: i64,
            segment: usize,
            t_start: f64,
            p: [f64; 3],
            _q: [f64; 4],
            path: &mut Path,
        ) -> Result<(f64, bool), String> {
            if self.fail {
                return Err("no plan".into());
            }
            self.plans += 1;
            *path = line(t_start, p, if segment == 0 { B } else { A });
            Ok((0.5, false))
        }
        fn modified_rest_path(
            &mut self,
            _: i64,
            _: usize,
            _: f64,
            _: [f64; 3],
            _: [f64; 4],
            _: [f64; 6],
            _: &mut Path,
        ) -> Result<f64, String> {
            Err("no modification here".into())
        }
        fn grab(&mut self, _: i64, _: usize, _: [f64; 3]) -> Result<(f64, [f64; 3]), String> {
            Err("no modification here".into())
        }
    }

    fn person() -> Operator {
        let hand = HandConstants {
            k: 200.0,
            d: 25.0,
            kr: 3.0,
            dr: 0.2,
            ty: 0.2,
            vref2: 0.02 * 0.02,
            wref2: 0.1 * 0.1,
            rest_yield: 1.0,
            inv_pace_f: 0.0,
            pace_lo: 0.5,
            pace_hi: 1.5,
        };
        Operator::new(Constants {
            hand,
            yield_gain: 1.0,
            pace_time_s: 1.0,
            pace_on: false,
            start_delay_s: 0.5,
            let_go_after_s: 0.5,
            release_time_s: 0.1,
            rest_speed2: 0.005 * 0.005,
            rest_rate2: 0.05 * 0.05,
            move_speed2: 0.03 * 0.03,
            move_rate2: 0.2 * 0.2,
            pull_away2: 0.01 * 0.01,
            arrival_tol2: 0.03 * 0.03,
            cos_arrival: (0.1f64).cos(),
            push_force_n: 10.0,
            push_rise_s: 0.2,
            push_timeout_s: 2.0,
            ends_p: vec![B, A],
            ends_q: vec![Q, Q],
            modification: None,
        })
    }

    fn kinds(op: &Operator) -> Vec<&'static str> {
        op.events().iter().map(|e| e.kind.name()).collect()
    }

    #[test]
    fn guides_along_the_path_cues_at_its_end_and_lets_go_once_autonomous() {
        let mut op = person();
        let mut host = LineHost {
            plans: 0,
            fail: false,
        };
        let mut w = [0.0; 6];
        // Held still until the start delay, then pulled along +y (the robot stays at A).
        assert!(!op
            .step(&mut host, 0.0, A, Q, [0.0; 6], false, &mut w)
            .expect("step"));
        assert_eq!(kinds(&op), ["start"]);
        assert!(w.iter().all(|x| x.abs() < 1e-12), "{w:?}");
        op.step(&mut host, 1.0, A, Q, [0.0; 6], false, &mut w)
            .expect("step");
        assert!(
            w[1] > 10.0 && w[0].abs() < 1e-9 && w[2].abs() < 1e-9,
            "{w:?}"
        );
        // The cue comes when the path (0.5 + 1 s) and the dwell (0.5 s) are over.
        let mut cue_at = None;
        for k in 1001..2100 {
            let t = k as f64 * 1e-3;
            if op
                .step(&mut host, t, B, Q, [0.0; 6], false, &mut w)
                .expect("step")
            {
                cue_at.get_or_insert(t);
            }
        }
        let cue_at = cue_at.expect("a cue");
        assert!((cue_at - 2.0).abs() < 1.5e-3, "{cue_at}");
        assert_eq!((op.cycle(), op.segment(), host.plans), (0, 1, 2));
        // Autonomous for let_go_after_s: release, then off after release_time_s.
        let mut t = 2.1;
        while op.mode() != Mode::Off && t < 4.0 {
            op.step(&mut host, t, B, Q, [0.0; 6], true, &mut w)
                .expect("step");
            t += 1e-3;
        }
        assert_eq!(kinds(&op), ["start", "cue", "release", "let_go"]);
        assert!(w.iter().all(|&x| x == 0.0));
        assert!((t - 2.7).abs() < 3e-3, "{t}");
    }

    #[test]
    fn bad_inputs_and_a_planner_error_are_errors() {
        let mut op = person();
        let mut host = LineHost {
            plans: 0,
            fail: true,
        };
        let mut w = [0.0; 6];
        for t in [0.0, 0.001] {
            assert!(matches!(
                op.step(&mut host, t, A, Q, [0.0; 6], false, &mut w),
                Err(StepError::Host(_))
            ));
        }
        assert!(op.events().is_empty());
        host.fail = false;
        op.step(&mut host, 0.002, A, Q, [0.0; 6], false, &mut w)
            .expect("planned now");
        let input = |r: Result<bool, StepError<String>>| matches!(r, Err(StepError::Input(_)));
        assert!(input(
            op.step(&mut host, 0.001, A, Q, [0.0; 6], false, &mut w)
        ));
        assert!(input(op.step(
            &mut host,
            0.003,
            [f64::NAN, 0.0, 0.0],
            Q,
            [0.0; 6],
            false,
            &mut w
        )));
        assert!(input(op.step(
            &mut host,
            0.003,
            A,
            [1.1, 0.0, 0.0, 0.0],
            [0.0; 6],
            false,
            &mut w
        )));
    }

    #[test]
    fn python_square_is_libm_pow_not_the_product() {
        // Within an ulp of x * x, exact where the square is, even in x.
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut differ = 0;
        for _ in 0..100_000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let x = (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let (a, b) = (py_sq(x), x * x);
            assert!((a - b).abs() <= f64::EPSILON * b, "{x}");
            assert_eq!(py_sq(-x), a);
            differ += usize::from(a != b);
        }
        for x in [0.0, -3.0, 0.5, 7.25] {
            assert_eq!(py_sq(x), x * x);
        }
        // glibc's pow is not correctly rounded: about 1 in 1000 squares differ in the last
        // bit (as CPython's x ** 2 does); a compiler that turned the call into x * x
        // would give none.
        if cfg!(all(target_os = "linux", target_env = "gnu")) {
            assert!(differ > 10, "{differ}");
        }
    }
}
