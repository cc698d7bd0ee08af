//! `_LoopKernel`: the steps of `progauto.sim.simulate`'s closed loop run natively, for the
//! loop's default configuration (no fault injection, a noiseless, unfiltered wrist
//! sensor, the native dynamics path).
//!
//! `run` steps until the loop has something to do in Python (an event: a cue, a segment
//! end, the gripper, a fit, autonomy, the stop condition, progress). Per step k, exactly
//! what the Python loop does, with the same arithmetic in the same order:
//!
//! 0. `v = J q_dot` (numpy's own BLAS gemv, `person::NumpyGemv`, as `ndarray.dot`) and
//!    the simulated person's step (`progauto_sim::operator`, `Operator.step`), which
//!    fills the person's row k (zero from the let-go fault's time on),
//! 1. the wrist sensor `F_h = w_P + w_obj - w_tare` (`Plant.wrist_wrench`),
//! 2. `Controller.step_robot` with the dynamics terms of the current state,
//! 3. `tau = tau_ctrl + g` into MuJoCo's `ctrl`, `mj_applyFT` of the person's wrench,
//!    `mj_step2`, `mj_step1` (`Plant._step_trusted`, `cpp/mujoco_step.cpp`),
//! 4. the constraint forces on the arm mapped to the task space (`Controller.task_force`)
//!    and the unmodelled wrench (`Controller.unmodelled_wrench`),
//! 5. the log row (`Controller.record_into`), the time, pose and torques of step k,
//! 6. the dynamics terms of the new state, for the next step (`Dynamics.compute`).
//!
//! `step` is items 1-6 alone. The events' handling (gripper and feeder, cues, fits,
//! progress) stays in Python, and so does what the person plans (each segment's intended
//! path, called back through `person::PyHost` when a segment starts). No formula is
//! written here: the person is `progauto_sim::operator`, the sensor model
//! `progauto_sim::wrist` (each the Python it replaced, operation for operation),
//! everything else calls the core, the C++ dynamics or MuJoCo (tests/test_native_loop.py
//! compares whole runs of both loops bit for bit).
//!
//! On an error (a MuJoCo error, non-finite values) the step stops where it is: the
//! controller may have stepped and the plant not, and row k is partly written.
//! `simulate` raises it, as the Python loop raises its own.
//!
//! Private (`progauto._core._LoopKernel`): progauto.sim builds it from its own arrays.

use std::os::raw::{c_int, c_void};

use nalgebra::{SVector, Vector3, Vector4, Vector6};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;

use progauto_sim::wrist;

use super::native_dynamics::PyPinocchioTerms;
use super::person::{step_error, NumpyGemv, PyHost, PyOperatorCore};
use super::{check_finite_arg, pack, raise, shape_error, signal_len, JointInputs, PyController};
use progauto_sim::path::Gemv;

type StepFn = unsafe extern "C" fn(*const c_void, *mut c_void);
type ApplyFtFn = unsafe extern "C" fn(
    *const c_void,
    *mut c_void,
    *const f64,
    *const f64,
    *const f64,
    c_int,
    *mut f64,
);

#[cfg(native_dynamics)]
extern "C" {
    #[allow(clippy::too_many_arguments)]
    fn pa_mj_step(
        step1: StepFn,
        step2: StepFn,
        apply_ft: ApplyFtFn,
        set_tls_log_handler: *const c_void,
        get_global_log_handler: *const c_void,
        m: *const c_void,
        d: *mut c_void,
        wrench: *const f64,
        point: *const f64,
        body: c_int,
        qfrc_target: *mut f64,
        err: *mut std::os::raw::c_char,
        errlen: std::os::raw::c_ulong,
    ) -> c_int;
}

/// A C-contiguous float64 array of a fixed shape, kept alive by this reference.
struct Arr {
    obj: Py<PyAny>,
    len: usize,
    name: &'static str,
}

impl Arr {
    fn new(
        py: Python<'_>,
        obj: &Bound<'_, PyAny>,
        name: &'static str,
        shape: &[usize],
    ) -> PyResult<Self> {
        let ok = match shape.len() {
            1 => obj
                .cast::<PyArray1<f64>>()
                .map(|a| a.shape() == shape && a.is_c_contiguous() && a.try_readwrite().is_ok())
                .unwrap_or(false),
            _ => obj
                .cast::<PyArray2<f64>>()
                .map(|a| a.shape() == shape && a.is_c_contiguous() && a.try_readwrite().is_ok())
                .unwrap_or(false),
        };
        if !ok {
            return Err(shape_error(
                py,
                format!("_LoopKernel: `{name}` must be a writable C-contiguous float64 array of shape {shape:?}"),
            ));
        }
        Ok(Self {
            obj: obj.clone().unbind(),
            len: shape.iter().product(),
            name,
        })
    }

    /// The data pointer, after checking that the array still has its shape (a caller can
    /// resize an array it owns in place).
    fn ptr(&self, py: Python<'_>) -> PyResult<*mut f64> {
        // Untyped: one type check whatever the dimension (the dtype was checked at
        // construction; an in-place dtype change that keeps the length keeps 8-byte items).
        let (len, contiguous, data) = match self.obj.bind(py).cast::<PyUntypedArray>() {
            // SAFETY: a live ndarray's struct; `data` is its buffer's address.
            Ok(a) => (a.len(), a.is_c_contiguous(), unsafe {
                (*a.as_array_ptr()).data as *mut f64
            }),
            Err(_) => (0, false, std::ptr::null_mut()),
        };
        if len != self.len || !contiguous {
            return Err(raise(
                py,
                "StateError",
                format!(
                    "_LoopKernel: the array `{}` was resized or replaced",
                    self.name
                ),
            ));
        }
        Ok(data)
    }
}

#[pyclass(module = "progauto._core", name = "_LoopKernel", unsendable)]
pub struct PyLoopKernel {
    ctrl: Py<PyController>,
    terms: Py<PyPinocchioTerms>,
    /// MjModel and MjData (kept alive; their addresses below).
    _mj: (Py<PyAny>, Py<PyAny>),
    m: *const c_void,
    d: *mut c_void,
    step1: StepFn,
    step2: StepFn,
    apply_ft: ApplyFtFn,
    set_tls_log_handler: usize,
    get_global_log_handler: usize,
    n: usize,
    /// The dynamics terms of the state after the last step could not be computed (a
    /// non-finite state): the next step raises it, as the Python loop's next
    /// `Dynamics.compute` would.
    terms_error: Option<PyErr>,
    /// Per-part wall time of the steps (`set_timing`), for benches/native_loop_ab.py.
    timing: Option<Timing>,
    // MuJoCo's arrays (views of MjData / MjModel).
    qpos: Arr,
    qvel: Arr,
    ctrl_arm: Arr,
    gear: Option<Vec<f64>>,
    qfrc_applied: Arr,
    qapp_arm: Arr,
    qc_arm: Arr,
    ee_xpos: Arr,
    ee_xmat: Arr,
    xipos: Arr,
    ee_body: c_int,
    gravity: [f64; 3],
    // The payload (Plant's held object and tare).
    held: Option<(usize, f64)>,
    tare_mass: f64,
    tare_com: [f64; 3],
    // The loop's result arrays, (steps + 1) rows.
    rows: usize,
    person: Arr,
    log_rows: Arr,
    log_time: Arr,
    robot_p: Arr,
    robot_q: Arr,
    robot_v: Arr,
    torques: Arr,
    ctrl_torques: Arr,
    external: Arr,
    unmodelled: Option<Arr>,
    ended_col: usize,
    /// Signals per log row (`signal_length()`).
    nsig: usize,
}

/// An integer attribute of a Python object.
fn int_attr(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    obj.getattr(name)?.extract()
}

/// The address of a function of the loaded libmujoco, by name.
fn mj_fn(lib: &Bound<'_, PyAny>, ctypes: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    let f = lib.getattr(name)?;
    let vp = ctypes.getattr("c_void_p")?;
    let addr: Option<usize> = ctypes
        .call_method1("cast", (f, vp))?
        .getattr("value")?
        .extract()?;
    addr.filter(|a| *a != 0).ok_or_else(|| {
        pyo3::exceptions::PyRuntimeError::new_err(format!("libmujoco has no function {name}"))
    })
}

#[pymethods]
impl PyLoopKernel {
    /// Built by ``progauto.sim`` only. ``views`` is a dict of the arrays named in the code
    /// (MuJoCo's and the loop's); ``lib_path`` the libmujoco the ``mujoco`` package loaded.
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (controller, terms, model, data, lib_path, views, gear, ee_body, gravity, ended_col, track_unmodelled))]
    fn new(
        py: Python<'_>,
        controller: Py<PyController>,
        terms: Py<PyPinocchioTerms>,
        model: &Bound<'_, PyAny>,
        data: &Bound<'_, PyAny>,
        lib_path: &str,
        views: &Bound<'_, pyo3::types::PyDict>,
        gear: Option<Vec<f64>>,
        ee_body: i32,
        gravity: [f64; 3],
        ended_col: usize,
        track_unmodelled: bool,
    ) -> PyResult<Self> {
        if !super::native_dynamics::NATIVE_DYNAMICS {
            return Err(raise(
                py,
                "StateError",
                "_LoopKernel needs the native dynamics path".into(),
            ));
        }
        for (obj, class) in [(model, "MjModel"), (data, "MjData")] {
            let t = obj.get_type();
            let name = t.name()?.to_string();
            let module = t.module()?.to_string();
            if name != class || !module.starts_with("mujoco") {
                return Err(shape_error(
                    py,
                    format!("_LoopKernel: expected a mujoco {class}, got {module}.{name}"),
                ));
            }
        }
        let n = terms.borrow(py).joints();
        if n != 6 && n != 7 {
            return Err(shape_error(
                py,
                format!("_LoopKernel: arms of 6 or 7 joints, got {n}"),
            ));
        }
        let nv = int_attr(model, "nv")?;
        let nbody = int_attr(model, "nbody")?;
        let m_addr = int_attr(model, "_address")?;
        let d_addr = int_attr(data, "_address")?;
        // The library the mujoco package loaded (RTLD_NOLOAD: never a second copy).
        let ctypes = py.import("ctypes")?;
        let os = py.import("os")?;
        let mode: i64 = os.getattr("RTLD_NOLOAD")?.extract::<i64>()?
            | os.getattr("RTLD_NOW")?.extract::<i64>()?;
        let kwargs = pyo3::types::PyDict::new(py);
        kwargs.set_item("mode", mode)?;
        let lib = ctypes.getattr("CDLL")?.call((lib_path,), Some(&kwargs))?;
        let lib_version: i64 = lib.getattr("mj_version")?.call0()?.extract()?;
        let py_version: i64 = py
            .import("mujoco")?
            .getattr("mj_version")?
            .call0()?
            .extract()?;
        if lib_version != py_version {
            return Err(raise(
                py,
                "StateError",
                format!("_LoopKernel: {lib_path} is MuJoCo {lib_version}, the mujoco package {py_version}"),
            ));
        }
        let (s1, s2, ft) = (
            mj_fn(&lib, &ctypes, "mj_step1")?,
            mj_fn(&lib, &ctypes, "mj_step2")?,
            mj_fn(&lib, &ctypes, "mj_applyFT")?,
        );
        // MuJoCo's error interception (cpp/mujoco_step.cpp).
        let (tls, global) = (
            mj_fn(&lib, &ctypes, "_mjPRIVATE_setTlsLogHandler")?,
            mj_fn(&lib, &ctypes, "_mjPRIVATE_getGlobalLogHandler")?,
        );
        let view = |name: &'static str, shape: &[usize]| -> PyResult<Arr> {
            let obj = views
                .get_item(name)?
                .ok_or_else(|| shape_error(py, format!("_LoopKernel: `views` has no `{name}`")))?;
            Arr::new(py, &obj, name, shape)
        };
        let person = views
            .get_item("person")?
            .ok_or_else(|| shape_error(py, "_LoopKernel: `views` has no `person`".into()))?;
        let rows: usize = person.getattr("shape")?.get_item(0)?.extract()?;
        let nsig = signal_len();
        if ended_col >= nsig {
            return Err(shape_error(
                py,
                format!("_LoopKernel: ended_col {ended_col} >= {nsig}"),
            ));
        }
        if let Some(g) = &gear {
            if g.len() != n || g.iter().any(|v| !v.is_finite() || *v == 0.0) {
                return Err(shape_error(
                    py,
                    "_LoopKernel: `gear` must be n finite non-zero numbers".into(),
                ));
            }
        }
        if ee_body < 0 || ee_body as usize >= nbody {
            return Err(shape_error(
                py,
                format!("_LoopKernel: body {ee_body} not in 0..{nbody}"),
            ));
        }
        Ok(Self {
            ctrl: controller,
            terms,
            _mj: (model.clone().unbind(), data.clone().unbind()),
            m: m_addr as *const c_void,
            d: d_addr as *mut c_void,
            // SAFETY: the addresses of mj_step1, mj_step2 and mj_applyFT in the loaded
            // libmujoco, whose C signatures these types are (mujoco.h).
            step1: unsafe { std::mem::transmute::<usize, StepFn>(s1) },
            step2: unsafe { std::mem::transmute::<usize, StepFn>(s2) },
            apply_ft: unsafe { std::mem::transmute::<usize, ApplyFtFn>(ft) },
            set_tls_log_handler: tls,
            get_global_log_handler: global,
            n,
            terms_error: None,
            timing: None,
            qpos: view("qpos", &[n])?,
            qvel: view("qvel", &[n])?,
            ctrl_arm: view("ctrl", &[n])?,
            gear,
            qfrc_applied: view("qfrc_applied", &[nv])?,
            qapp_arm: view("qfrc_applied_arm", &[n])?,
            qc_arm: view("qfrc_constraint_arm", &[n])?,
            ee_xpos: view("ee_xpos", &[3])?,
            ee_xmat: view("ee_xmat", &[9])?,
            xipos: view("xipos", &[nbody, 3])?,
            ee_body,
            gravity,
            held: None,
            tare_mass: 0.0,
            tare_com: [0.0; 3],
            rows,
            person: view("person", &[rows, 6])?,
            log_rows: view("log_rows", &[rows, nsig])?,
            log_time: view("log_time", &[rows])?,
            robot_p: view("robot_p", &[rows, 3])?,
            robot_q: view("robot_q", &[rows, 4])?,
            robot_v: view("robot_v", &[rows, 6])?,
            torques: view("torques", &[rows, n])?,
            ctrl_torques: view("ctrl_torques", &[rows, n])?,
            external: view("external", &[rows, 6])?,
            unmodelled: if track_unmodelled {
                Some(view("unmodelled", &[rows, 6])?)
            } else {
                None
            },
            ended_col,
            nsig,
        })
    }

    /// The payload as ``Plant`` has it after ``close``/``open``/``tare``: the held body
    /// (-1 for none) and its mass (kg), the tared mass (kg) and centre of mass in the tool
    /// frame (m).
    fn set_payload(
        &mut self,
        body: i64,
        mass: f64,
        tare_mass: f64,
        tare_com: [f64; 3],
    ) -> PyResult<()> {
        let nbody = self.xipos.len / 3;
        self.held = if body < 0 {
            None
        } else if (body as usize) < nbody {
            Some((body as usize, mass))
        } else {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "_LoopKernel.set_payload: body {body} not in 0..{nbody}"
            )));
        };
        self.tare_mass = tare_mass;
        self.tare_com = tare_com;
        Ok(())
    }

    /// Step ``k`` at time ``t`` with control period ``dt``; the person's wrench is row k of
    /// ``views["person"]``. Returns flags: 1 the segment ended (the log row's
    /// ``segment_ended``), 2 the controller's gripper command is closed.
    fn step(&mut self, py: Python<'_>, k: usize, t: f64, dt: f64) -> PyResult<u32> {
        if let Some(e) = self.terms_error.take() {
            return Err(e);
        }
        if k >= self.rows {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "_LoopKernel.step: k = {k} >= {} rows",
                self.rows
            )));
        }
        match self.n {
            6 => self.step_n::<6>(py, k, t, dt),
            _ => self.step_n::<7>(py, k, t, dt),
        }
    }

    /// Starts (True, from zero) or stops timing the native steps by part (a few
    /// clock reads a step; benches/native_loop_ab.py).
    fn set_timing(&mut self, on: bool) {
        self.timing = on.then(Timing::default);
    }

    /// ``(steps, {part: mean microseconds a step})`` of the steps ``run`` timed since
    /// ``set_timing(True)``, or None when not timing. The parts: the person, the
    /// controller, MuJoCo, the bookkeeping, the dynamics terms.
    fn timing(&self) -> Option<(u64, Vec<(&'static str, f64)>)> {
        self.timing.as_ref().map(|tm| {
            let n = tm.steps.max(1) as f64;
            let parts = TIMING_PARTS
                .iter()
                .zip(tm.ns)
                .map(|(name, ns)| (*name, ns as f64 / n / 1e3))
                .collect();
            (tm.steps, parts)
        })
    }

    /// Steps ``k``, ``k + 1``, ... of the loop, each with the person first (``operator``,
    /// whose ``_OperatorCore`` is ``core``: ``v = J q_dot`` into row k of
    /// ``views["robot_v"]``, the person's wrench into row k of ``views["person"]``, zero
    /// from ``let_go_at`` on), then :meth:`step`; ``t`` advances by ``dt`` a step.
    ///
    /// Returns ``(k, t, flags, cue)`` after the first step on which the loop has something
    /// to do in Python (``k`` is then the next step's index, the step that had it
    /// ``k - 1``, with its ``flags`` as :meth:`step` returns them and the person's cue):
    /// a cue, a segment end (flag 1), the gripper command differing from ``plant_closed``
    /// (when ``track_gripper``), a pending fit, the robot autonomous (when
    /// ``watch_autonomy``), the controller's cycle reaching ``stop_cycle`` (when >= 0),
    /// ``k`` a multiple of ``progress_every`` (when > 0), ``k`` reaching ``k_end``, or
    /// teaching due to start (not ``teaching`` and ``t >= t_teach - 1e-12``). Returns
    /// ``(k, t, 0, False)`` without stepping when called with ``k >= k_end`` or with
    /// teaching due to start.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (k, k_end, t, dt, core, operator, teaching, t_teach, let_go_at, track_gripper, plant_closed, watch_autonomy, stop_cycle, progress_every))]
    fn run(
        &mut self,
        py: Python<'_>,
        mut k: usize,
        k_end: usize,
        mut t: f64,
        dt: f64,
        core: &Bound<'_, PyOperatorCore>,
        operator: &Bound<'_, PyAny>,
        teaching: bool,
        t_teach: f64,
        let_go_at: f64,
        track_gripper: bool,
        plant_closed: bool,
        watch_autonomy: bool,
        stop_cycle: i64,
        progress_every: usize,
    ) -> PyResult<(usize, f64, u32, bool)> {
        let k_end = k_end.min(self.rows);
        let mut person = core.try_borrow_mut().map_err(|_| busy(py, "operator"))?;
        let mut host = PyHost { obj: operator };
        loop {
            if k >= k_end || (!teaching && t >= t_teach - 1e-12) {
                return Ok((k, t, 0, false));
            }
            if let Some(e) = self.terms_error.take() {
                return Err(e);
            }
            let mut clock = self.timing.is_some().then(std::time::Instant::now);
            let cue = self.person_step(py, &mut person.inner, &mut host, k, t, let_go_at)?;
            lap(&mut self.timing, &mut clock, 0);
            if let Some(tm) = self.timing.as_mut() {
                tm.steps += 1;
            }
            let flags = match self.n {
                6 => self.step_n::<6>(py, k, t, dt),
                _ => self.step_n::<7>(py, k, t, dt),
            }?;
            t += dt;
            k += 1;
            if k.is_multiple_of(1000) {
                // Ctrl-C (a KeyboardInterrupt) within a simulated second of steps.
                py.check_signals()?;
            }
            let ctrl = self
                .ctrl
                .try_borrow(py)
                .map_err(|_| busy(py, "Controller"))?;
            let out = ctrl.inner.last_output();
            if cue
                || k >= k_end
                || (!teaching && t >= t_teach - 1e-12)
                || flags & 1 != 0
                || (track_gripper && (flags & 2 != 0) != plant_closed)
                || out.fit_pending
                || (watch_autonomy && ctrl.autonomous())
                || (stop_cycle >= 0 && out.cycle as i64 >= stop_cycle)
                || (progress_every > 0 && k.is_multiple_of(progress_every))
            {
                return Ok((k, t, flags, cue));
            }
        }
    }
}

/// The error of a re-entrant call (a MuJoCo callback into the controller mid-step).
fn busy(py: Python<'_>, what: &str) -> PyErr {
    raise(
        py,
        "StateError",
        format!("_LoopKernel: the {what} is in use (a re-entrant call)"),
    )
}

/// Copies an (r, c) row-major block into a column-major buffer.
fn col_major(src: &[f64], rows: usize, cols: usize, dst: &mut [f64]) {
    for c in 0..cols {
        for r in 0..rows {
            dst[c * rows + r] = src[r * cols + c];
        }
    }
}

/// Wall time by part of the native steps, nanoseconds summed (`_LoopKernel.set_timing`).
#[derive(Default)]
struct Timing {
    ns: [u64; 5],
    steps: u64,
}

/// The parts `Timing` splits a step into.
const TIMING_PARTS: [&str; 5] = [
    "person (J q_dot and the simulated person's step)",
    "controller (sensor model and step_robot)",
    "MuJoCo (mj_applyFT, mj_step2, mj_step1)",
    "bookkeeping (constraint and unmodelled wrenches, log row)",
    "dynamics (Pinocchio's terms of the new state)",
];

/// Adds the time since `clock` to part `i` and restarts the clock (a no-op untimed).
fn lap(timing: &mut Option<Timing>, clock: &mut Option<std::time::Instant>, i: usize) {
    if let (Some(tm), Some(c)) = (timing.as_mut(), clock.as_mut()) {
        let now = std::time::Instant::now();
        tm.ns[i] += now.duration_since(*c).as_nanos() as u64;
        *c = now;
    }
}

impl PyLoopKernel {
    /// What comes before `step_n` in a step: `v = J q_dot` (numpy's gemv) into row k of
    /// robot_v, the person's step into row k of person (zero from `let_go_at` on, and no
    /// cue), as simulate's Python loop does with `ndarray.dot` and `Operator.step`.
    fn person_step(
        &mut self,
        py: Python<'_>,
        person: &mut progauto_sim::operator::Operator,
        host: &mut PyHost<'_, '_>,
        k: usize,
        t: f64,
        let_go_at: f64,
    ) -> PyResult<bool> {
        let (mut p, mut quat, mut v) = ([0.0; 3], [0.0; 4], [0.0; 6]);
        {
            let terms = self
                .terms
                .try_borrow(py)
                .map_err(|_| busy(py, "PinocchioTerms"))?;
            let a = terms.arrays(py)?;
            let n = self.n;
            let qvel = self.qvel.ptr(py)?;
            // SAFETY: as in `step_n`: qvel holds n numbers.
            let qd = unsafe { std::slice::from_raw_parts(qvel, n) };
            NumpyGemv.gemv(6, n, a.j, qd, &mut v);
            p.copy_from_slice(a.p);
            quat.copy_from_slice(a.quat);
        }
        let autonomous = self
            .ctrl
            .try_borrow(py)
            .map_err(|_| busy(py, "Controller"))?
            .autonomous();
        let mut w = [0.0; 6];
        let mut cue = person
            .step(host, t, p, quat, v, autonomous, &mut w)
            .map_err(step_error)?;
        if t >= let_go_at {
            w = [0.0; 6];
            cue = false;
        }
        // SAFETY: as in `step_n` (k < rows, checked by the caller's k_end).
        unsafe {
            std::ptr::copy_nonoverlapping(v.as_ptr(), self.robot_v.ptr(py)?.add(6 * k), 6);
            std::ptr::copy_nonoverlapping(w.as_ptr(), self.person.ptr(py)?.add(6 * k), 6);
        }
        Ok(cue)
    }

    fn step_n<const N: usize>(
        &mut self,
        py: Python<'_>,
        k: usize,
        t: f64,
        dt: f64,
    ) -> PyResult<u32> {
        let mut clock = self.timing.is_some().then(std::time::Instant::now);
        let qpos = self.qpos.ptr(py)?;
        let qvel = self.qvel.ptr(py)?;
        let person = self.person.ptr(py)?;
        // SAFETY (every raw read and write below): the GIL is held for the whole call; each
        // pointer is the data of a live C-contiguous float64 array of the length checked
        // by `Arr::ptr`, and offsets stay inside it (k < rows, checked by `step`).
        let mut q = SVector::<f64, N>::zeros();
        let mut x = JointInputs::<N>::zeros();
        let (p, quat, g);
        unsafe {
            q.as_mut_slice()
                .copy_from_slice(std::slice::from_raw_parts(qpos, N));
            x.qd.as_mut_slice()
                .copy_from_slice(std::slice::from_raw_parts(qvel, N));
        }
        {
            let terms = self
                .terms
                .try_borrow(py)
                .map_err(|_| busy(py, "PinocchioTerms"))?;
            let a = terms.arrays(py)?;
            col_major(a.m, N, N, x.m.as_mut_slice());
            col_major(a.c, N, N, x.c.as_mut_slice());
            col_major(a.j, 6, N, x.j.as_mut_slice());
            col_major(a.jdot, 6, N, x.jd.as_mut_slice());
            p = Vector3::from_column_slice(a.p);
            quat = Vector4::from_column_slice(a.quat);
            g = SVector::<f64, N>::from_column_slice(a.g);
        }
        // SAFETY: as above.
        let w_person: [f64; 6] = unsafe {
            let mut w = [0.0; 6];
            w.copy_from_slice(std::slice::from_raw_parts(person.add(6 * k), 6));
            w
        };
        let f_h = self.wrist(py, &w_person)?;

        let mut ctrl = self
            .ctrl
            .try_borrow_mut(py)
            .map_err(|_| busy(py, "Controller"))?;
        let tau_ctrl = ctrl.robot_step_torque::<N>(py, dt, p, quat, f_h, &x, Some(&q))?;
        let tau = tau_ctrl + g;
        lap(&mut self.timing, &mut clock, 1);
        let ended;
        // SAFETY: as above.
        unsafe {
            let row = |a: &Arr, cols: usize| -> PyResult<*mut f64> { Ok(a.ptr(py)?.add(cols * k)) };
            std::ptr::copy_nonoverlapping(tau_ctrl.as_ptr(), row(&self.ctrl_torques, N)?, N);
            std::ptr::copy_nonoverlapping(tau.as_ptr(), row(&self.torques, N)?, N);
            std::ptr::copy_nonoverlapping(p.as_ptr(), row(&self.robot_p, 3)?, 3);
            std::ptr::copy_nonoverlapping(quat.as_ptr(), row(&self.robot_q, 4)?, 4);
            *self.log_time.ptr(py)?.add(k) = t;

            // The plant (Plant._step_trusted).
            let ctrl_arm = self.ctrl_arm.ptr(py)?;
            match &self.gear {
                None => std::ptr::copy_nonoverlapping(tau.as_ptr(), ctrl_arm, N),
                Some(gear) => {
                    for i in 0..N {
                        *ctrl_arm.add(i) = tau[i] / gear[i];
                    }
                }
            }
            let qfrc = self.qfrc_applied.ptr(py)?;
            std::slice::from_raw_parts_mut(qfrc, self.qfrc_applied.len).fill(0.0);
            if let Err(msg) = self.plant_step(person.add(6 * k), self.ee_xpos.ptr(py)?, qfrc) {
                return Err(raise(
                    py,
                    "StateError",
                    format!("_LoopKernel: MuJoCo: {msg}"),
                ));
            }

            lap(&mut self.timing, &mut clock, 2);
            // External wrench through the constraints: every constraint force MuJoCo
            // applied to the arm's joints over this step (zero where none acted), mapped
            // with the dynamically consistent inverse, as the Python loop does.
            let qc = SVector::<f64, N>::from_column_slice(std::slice::from_raw_parts(
                self.qc_arm.ptr(py)?,
                N,
            ));
            check_finite_arg(py, "qfrc_constraint", qc.as_slice())?;
            let f = ctrl.task_force_of::<N>(&qc);
            std::ptr::copy_nonoverlapping(f.as_ptr(), row(&self.external, 6)?, 6);
            if let Some(u) = &self.unmodelled {
                let mut qn = [0.0; 7];
                qn[..N].copy_from_slice(std::slice::from_raw_parts(qvel, N));
                check_finite_arg(py, "q_dot_next", &qn[..N])?;
                let qapp = std::slice::from_raw_parts(self.qapp_arm.ptr(py)?, N);
                check_finite_arg(py, "qfrc_applied", qapp)?;
                let mut other = [[0.0; 7]; 2];
                other[0][..N].copy_from_slice(qapp);
                other[1][..N].copy_from_slice(qc.as_slice());
                let f = ctrl.unmodelled_of(&qn, dt, &other);
                std::ptr::copy_nonoverlapping(f.as_ptr(), row(u, 6)?, 6);
            }

            // The log row (Controller.record_into), packed in place.
            let log_row =
                std::slice::from_raw_parts_mut(row(&self.log_rows, self.nsig)?, self.nsig);
            pack(ctrl.inner.last_output(), ctrl.singular, log_row);
            ended = log_row[self.ended_col] > 0.5;
        }
        let flags = u32::from(ended) | (u32::from(ctrl.inner.gripper_closed()) << 1);
        lap(&mut self.timing, &mut clock, 3);
        drop(ctrl);

        // The dynamics terms of the new state, for the next step.
        // SAFETY: as above.
        let (qn, qdn) = unsafe {
            (
                std::slice::from_raw_parts(qpos, N),
                std::slice::from_raw_parts(qvel, N),
            )
        };
        let computed = self
            .terms
            .try_borrow_mut(py)
            .map_err(|_| busy(py, "PinocchioTerms"))?
            .compute_slices(py, qn, qdn);
        if let Err(e) = computed {
            // Raised by the next step, as the Python loop's next Dynamics.compute would.
            self.terms_error = Some(e);
        }
        lap(&mut self.timing, &mut clock, 4);
        Ok(flags)
    }

    /// `Plant.wrist_wrench` without noise or filter (`progauto_sim::wrist`).
    fn wrist(&self, py: Python<'_>, w_person: &[f64; 6]) -> PyResult<Vector6<f64>> {
        if self.held.is_none() && self.tare_mass == 0.0 {
            return Ok(Vector6::from_column_slice(w_person));
        }
        let mut p = [0.0; 3];
        let mut r = [0.0; 9];
        let held = match self.held {
            None => None,
            Some((body, mass)) => {
                let mut c = [0.0; 3];
                // SAFETY: as in `step_n`; body < nbody (set_payload), xipos is (nbody, 3).
                unsafe {
                    c.copy_from_slice(std::slice::from_raw_parts(
                        self.xipos.ptr(py)?.add(3 * body),
                        3,
                    ))
                };
                Some((c, mass))
            }
        };
        // SAFETY: as in `step_n`.
        unsafe {
            p.copy_from_slice(std::slice::from_raw_parts(self.ee_xpos.ptr(py)?, 3));
            r.copy_from_slice(std::slice::from_raw_parts(self.ee_xmat.ptr(py)?, 9));
        }
        let load = wrist::Payload {
            held,
            tare_mass: self.tare_mass,
            tare_com_tool: self.tare_com,
        };
        Ok(Vector6::from(wrist::wrench(
            w_person,
            &p,
            &r,
            &self.gravity,
            &load,
        )))
    }

    #[cfg(native_dynamics)]
    unsafe fn plant_step(
        &self,
        wrench: *const f64,
        point: *const f64,
        qfrc: *mut f64,
    ) -> Result<(), String> {
        let mut err = [0 as std::os::raw::c_char; 512];
        // SAFETY: the caller's pointers (6, 3 and nv numbers); m and d the live MjModel and
        // MjData this kernel keeps; the functions are MuJoCo's; err is writable for its
        // length and pa_mj_step NUL-terminates what it writes.
        let rc = pa_mj_step(
            self.step1,
            self.step2,
            self.apply_ft,
            self.set_tls_log_handler as *const c_void,
            self.get_global_log_handler as *const c_void,
            self.m,
            self.d,
            wrench,
            point,
            self.ee_body,
            qfrc,
            err.as_mut_ptr(),
            err.len() as std::os::raw::c_ulong,
        );
        if rc == 0 {
            Ok(())
        } else {
            Err(std::ffi::CStr::from_ptr(err.as_ptr())
                .to_string_lossy()
                .into_owned())
        }
    }

    #[cfg(not(native_dynamics))]
    unsafe fn plant_step(
        &self,
        _wrench: *const f64,
        _point: *const f64,
        _qfrc: *mut f64,
    ) -> Result<(), String> {
        Err("this build has no native loop".into())
    }
}

/// The wrist sensor's model without noise or filter (`progauto_sim::wrist::wrench`, the
/// kernel's): ``w_person + w_held - w_tare`` at the tool point ``p`` with the tool's
/// rotation ``r`` (row-major 3 x 3), ``gravity``, the held object's centre of mass and
/// mass (``held_com`` None: nothing held) and the tare. For ``Plant.wrist_wrench``, which
/// adds the noise and the filter: one formula for both loops.
#[pyfunction]
#[pyo3(name = "_wrist_wrench")]
#[allow(clippy::too_many_arguments)]
pub fn wrist_wrench(
    w_person: [f64; 6],
    p: [f64; 3],
    r: [f64; 9],
    gravity: [f64; 3],
    held_com: Option<[f64; 3]>,
    held_mass: f64,
    tare_mass: f64,
    tare_com: [f64; 3],
) -> [f64; 6] {
    let load = wrist::Payload {
        held: held_com.map(|c| (c, held_mass)),
        tare_mass,
        tare_com_tool: tare_com,
    };
    wrist::wrench(&w_person, &p, &r, &gravity, &load)
}
