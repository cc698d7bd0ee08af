//! The simulated person's native parts, bound for progauto.operator and progauto.trajectory
//! (which document the model, validate the parameters and plan the paths); this converts
//! only:
//!
//! - `_OperatorCore`: the per-step state machine (`progauto_sim::operator`), with the
//!   Python `Operator` as its planner (`PyHost`);
//! - `_PathSampler`: `MinJerkPath.sample` (`progauto_sim::path`);
//! - `_HandImpedance`: the hand's arithmetic alone (`progauto_sim::hand`, which the state
//!   machine calls directly), for the tests that compare it with the Python it replaced;
//! - numpy's own BLAS `cblas_dgemv` for the two products the native steps need
//!   (`_set_blas_dgemv`, given by python/progauto/_blas.py), so their bits are numpy's.

use progauto_sim::hand::{self, HandConstants, HandInput};
use pyo3::prelude::*;

/// The hand's constants (OperatorParams), fixed for an operator.
#[pyclass(module = "progauto._core", name = "_HandImpedance", frozen)]
pub struct PyHandImpedance {
    c: HandConstants,
}

#[pymethods]
impl PyHandImpedance {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        k: f64,
        d: f64,
        kr: f64,
        dr: f64,
        ty: f64,
        vref2: f64,
        wref2: f64,
        rest_yield: f64,
        inv_pace_f: f64,
        pace_lo: f64,
        pace_hi: f64,
    ) -> Self {
        Self {
            c: HandConstants {
                k,
                d,
                kr,
                dr,
                ty,
                vref2,
                wref2,
                rest_yield,
                inv_pace_f,
                pace_lo,
                pace_hi,
            },
        }
    }

    /// One step (`progauto_sim::hand::wrench`): returns `(F (3), tau (3), yp (3),
    /// yr (3), r, o (3), Y (3))`.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (sample, s, rest_t1, rest_t2, g, al, alpha_p, r, adapt_pace, yp, yr, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz))]
    fn wrench(
        &self,
        sample: [f64; 13],
        s: f64,
        rest_t1: f64,
        rest_t2: f64,
        g: f64,
        al: f64,
        alpha_p: f64,
        r: f64,
        adapt_pace: bool,
        yp: [f64; 3],
        yr: [f64; 3],
        px: f64,
        py: f64,
        pz: f64,
        qw: f64,
        qx: f64,
        qy: f64,
        qz: f64,
        vx: f64,
        vy: f64,
        vz: f64,
        wx: f64,
        wy: f64,
        wz: f64,
    ) -> [f64; 19] {
        hand::wrench(
            &self.c,
            &HandInput {
                sample,
                s,
                rest_t1,
                rest_t2,
                g,
                al,
                alpha_p,
                r,
                adapt_pace,
                yp,
                yr,
                p: [px, py, pz],
                q: [qw, qx, qy, qz],
                v: [vx, vy, vz, wx, wy, wz],
            },
        )
    }
}

// ------------------------------------------------------------------------ the BLAS gemv

use numpy::{PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use progauto_sim::operator::{Constants, Host, ModificationTiming, Operator, StepError};
use progauto_sim::path::{Gemv, Path, PlainGemv};
use std::sync::OnceLock;

/// numpy's own `cblas_dgemv`, found by python/progauto/_blas.py in the BLAS library
/// numpy loaded (`_set_blas_dgemv`); its integer width.
#[derive(Clone, Copy)]
enum BlasGemv {
    Ilp64(GemvFn<i64>),
    Lp64(GemvFn<i32>),
}

/// `cblas_dgemv(order, trans, m, n, alpha, a, lda, x, incx, beta, y, incy)` with integers `I`.
type GemvFn<I> =
    unsafe extern "C" fn(i32, i32, I, I, f64, *const f64, I, *const f64, I, f64, *mut f64, I);

static BLAS_GEMV: OnceLock<BlasGemv> = OnceLock::new();

/// `y = M x` as numpy's `M.dot(x)` computes it for a C-contiguous `M`: numpy's BLAS
/// `cblas_dgemv(RowMajor, NoTrans, ...)` once `_set_blas_dgemv` has been given it, the
/// same values to the last bit (tests/test_operator.py); plain sums before (equal up to
/// rounding).
pub(crate) struct NumpyGemv;

impl Gemv for NumpyGemv {
    fn gemv(&self, rows: usize, cols: usize, m: &[f64], x: &[f64], y: &mut [f64]) {
        const ROW_MAJOR: i32 = 101;
        const NO_TRANS: i32 = 111;
        debug_assert!(m.len() >= rows * cols && x.len() >= cols && y.len() >= rows);
        // SAFETY: m holds rows x cols row-major, x cols and y rows numbers (the callers'
        // fixed-size buffers); cblas_dgemv reads and writes nothing else.
        match BLAS_GEMV.get() {
            Some(BlasGemv::Ilp64(f)) => unsafe {
                let (r, c) = (rows as i64, cols as i64);
                f(
                    ROW_MAJOR,
                    NO_TRANS,
                    r,
                    c,
                    1.0,
                    m.as_ptr(),
                    c,
                    x.as_ptr(),
                    1,
                    0.0,
                    y.as_mut_ptr(),
                    1,
                )
            },
            Some(BlasGemv::Lp64(f)) => unsafe {
                let (r, c) = (rows as i32, cols as i32);
                f(
                    ROW_MAJOR,
                    NO_TRANS,
                    r,
                    c,
                    1.0,
                    m.as_ptr(),
                    c,
                    x.as_ptr(),
                    1,
                    0.0,
                    y.as_mut_ptr(),
                    1,
                )
            },
            None => PlainGemv.gemv(rows, cols, m, x, y),
        }
    }
}

/// Sets the `cblas_dgemv` the person's trajectory and the native loop's `J q_dot` use:
/// its address in the BLAS numpy loaded and whether its integers are 64-bit. Once per
/// process (later calls are ignored); returns whether this call set it.
///
/// # Safety (for the Python caller)
/// `address` must be a loaded `cblas_dgemv` of that integer width.
#[pyfunction]
pub fn _set_blas_dgemv(address: usize, ilp64: bool) -> PyResult<bool> {
    if address == 0 {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "_set_blas_dgemv: null address",
        ));
    }
    // SAFETY: the caller passes the address of cblas_dgemv with this signature.
    let f = unsafe {
        if ilp64 {
            BlasGemv::Ilp64(std::mem::transmute::<usize, GemvFn<i64>>(address))
        } else {
            BlasGemv::Lp64(std::mem::transmute::<usize, GemvFn<i32>>(address))
        }
    };
    Ok(BLAS_GEMV.set(f).is_ok())
}

/// Whether `_set_blas_dgemv` has been given numpy's BLAS.
#[pyfunction]
pub fn _blas_dgemv_set() -> bool {
    BLAS_GEMV.get().is_some()
}

/// `y = M x` through the same gemv (tests compare it with numpy's `M.dot(x)`).
#[pyfunction]
pub fn _gemv<'py>(
    py: Python<'py>,
    m: numpy::PyReadonlyArray2<'py, f64>,
    x: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let (r, c) = (m.shape()[0], m.shape()[1]);
    let (Ok(ms), Ok(xs)) = (m.as_slice(), x.as_slice()) else {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "_gemv: C-contiguous arrays expected",
        ));
    };
    if xs.len() != c {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "_gemv: ({r}, {c}) matrix against a vector of {}",
            xs.len()
        )));
    }
    let mut y = vec![0.0; r];
    NumpyGemv.gemv(r, c, ms, xs, &mut y);
    Ok(numpy::PyArray1::from_vec(py, y))
}

// ----------------------------------------------------------------------- the path sample

/// `MinJerkPath.sample`'s pieces (`progauto_sim::path::Path`), private to
/// progauto.trajectory.
#[pyclass(module = "progauto._core", name = "_PathSampler")]
pub struct PyPathSampler {
    pub(crate) path: Path,
}

#[pymethods]
impl PyPathSampler {
    /// `times` (n + 1), `mats` (n, 12, 6), `bases` (n, 4), the last via position, stop_at_via.
    #[new]
    fn new(
        times: PyReadonlyArray1<'_, f64>,
        mats: PyReadonlyArrayDyn<'_, f64>,
        bases: PyReadonlyArrayDyn<'_, f64>,
        end_position: [f64; 3],
        stop_at_via: bool,
    ) -> PyResult<Self> {
        let err = |m: String| pyo3::exceptions::PyValueError::new_err(format!("_PathSampler: {m}"));
        let (Ok(t), Ok(m), Ok(b)) = (times.as_slice(), mats.as_slice(), bases.as_slice()) else {
            return Err(err("C-contiguous float64 arrays expected".into()));
        };
        Path::new(t, m, b, end_position, stop_at_via, &NumpyGemv)
            .map(|path| Self { path })
            .map_err(|e| err(e.0))
    }

    /// `(px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz)` at time `t`.
    fn sample(&mut self, t: f64) -> PyResult<[f64; 13]> {
        if t.is_nan() {
            return Err(pyo3::exceptions::PyValueError::new_err("sample: t is NaN"));
        }
        Ok(self.path.sample(t, &NumpyGemv))
    }
}

// --------------------------------------------------------------------- the person's step

/// The Python `Operator` as the person's planner (`progauto_sim::operator::Host`).
pub(crate) struct PyHost<'a, 'py> {
    pub(crate) obj: &'a Bound<'py, PyAny>,
}

impl PyHost<'_, '_> {
    fn take_path(path_obj: &Bound<'_, PyAny>, into: &mut Path) -> PyResult<()> {
        let sampler = path_obj.getattr("_sampler")?;
        let s = sampler.cast::<PyPathSampler>()?.try_borrow()?;
        into.clone_from(&s.path);
        Ok(())
    }
}

impl Gemv for PyHost<'_, '_> {
    fn gemv(&self, rows: usize, cols: usize, m: &[f64], x: &[f64], y: &mut [f64]) {
        NumpyGemv.gemv(rows, cols, m, x, y)
    }
}

impl Host for PyHost<'_, '_> {
    type Error = PyErr;

    fn segment_path(
        &mut self,
        cycle: i64,
        segment: usize,
        t_start: f64,
        p: [f64; 3],
        q: [f64; 4],
        path: &mut Path,
    ) -> PyResult<(f64, bool)> {
        let r = self
            .obj
            .call_method1("_segment_path", (cycle, segment, t_start, p, q))?;
        let (po, dwell, modified): (Bound<'_, PyAny>, f64, bool) = r.extract()?;
        Self::take_path(&po, path)?;
        Ok((dwell, modified))
    }

    fn modified_rest_path(
        &mut self,
        cycle: i64,
        segment: usize,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
        path: &mut Path,
    ) -> PyResult<f64> {
        let r = self
            .obj
            .call_method1("_modified_rest_path", (cycle, segment, t, p, q, v))?;
        let (po, dwell): (Bound<'_, PyAny>, f64) = r.extract()?;
        Self::take_path(&po, path)?;
        Ok(dwell)
    }

    fn grab(&mut self, cycle: i64, segment: usize, p: [f64; 3]) -> PyResult<(f64, [f64; 3])> {
        self.obj
            .call_method1("_grab_target", (cycle, segment, p))?
            .extract()
    }
}

pub(crate) fn step_error(e: StepError<PyErr>) -> PyErr {
    match e {
        StepError::Input(m) => pyo3::exceptions::PyValueError::new_err(m),
        StepError::Host(e) => e,
    }
}

/// The simulated person's per-step state machine (`progauto_sim::operator`), private to
/// progauto.operator.Operator, which documents the behaviour and plans the paths.
#[pyclass(module = "progauto._core", name = "_OperatorCore")]
pub struct PyOperatorCore {
    pub(crate) inner: Operator,
}

#[pymethods]
impl PyOperatorCore {
    /// `hand`: the 11 constants of `_HandImpedance`; `behaviour`: yield_gain, pace_time_s,
    /// pace_on (0/1), start_delay_s, let_go_after_s, release_time_s, rest_speed2,
    /// rest_rate2, move_speed2, move_rate2, pull_away2, arrival_tol2, cos_arrival,
    /// push_force_n, push_rise_s, push_timeout_s; `ends_p` (n, 3), `ends_q` (n, 4);
    /// `modification`: None or (segment, from_cycle, grab_after_s).
    #[new]
    fn new(
        hand: [f64; 11],
        behaviour: [f64; 16],
        ends_p: Vec<[f64; 3]>,
        ends_q: Vec<[f64; 4]>,
        modification: Option<(usize, i64, f64)>,
    ) -> PyResult<Self> {
        if ends_p.is_empty() || ends_p.len() != ends_q.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "_OperatorCore: one end pose per segment expected",
            ));
        }
        let [k, d, kr, dr, ty, vref2, wref2, rest_yield, inv_pace_f, pace_lo, pace_hi] = hand;
        let [yield_gain, pace_time_s, pace_on, start_delay_s, let_go_after_s, release_time_s, rest_speed2, rest_rate2, move_speed2, move_rate2, pull_away2, arrival_tol2, cos_arrival, push_force_n, push_rise_s, push_timeout_s] =
            behaviour;
        Ok(Self {
            inner: Operator::new(Constants {
                hand: HandConstants {
                    k,
                    d,
                    kr,
                    dr,
                    ty,
                    vref2,
                    wref2,
                    rest_yield,
                    inv_pace_f,
                    pace_lo,
                    pace_hi,
                },
                yield_gain,
                pace_time_s,
                pace_on: pace_on != 0.0,
                start_delay_s,
                let_go_after_s,
                release_time_s,
                rest_speed2,
                rest_rate2,
                move_speed2,
                move_rate2,
                pull_away2,
                arrival_tol2,
                cos_arrival,
                push_force_n,
                push_rise_s,
                push_timeout_s,
                ends_p,
                ends_q,
                modification: modification.map(|(segment, from_cycle, grab_after_s)| {
                    ModificationTiming {
                        segment,
                        from_cycle,
                        grab_after_s,
                    }
                }),
            }),
        })
    }

    /// One step (`Operator.step`): writes the wrench into `out` (float64 (6,)); returns
    /// the cue. `host` is the Operator (its planning methods).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (host, t, px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz, autonomous, out))]
    fn step(
        &mut self,
        host: &Bound<'_, PyAny>,
        t: f64,
        px: f64,
        py: f64,
        pz: f64,
        qw: f64,
        qx: f64,
        qy: f64,
        qz: f64,
        vx: f64,
        vy: f64,
        vz: f64,
        wx: f64,
        wy: f64,
        wz: f64,
        autonomous: bool,
        out: &Bound<'_, numpy::PyArray1<f64>>,
    ) -> PyResult<bool> {
        let mut w = [0.0; 6];
        let cue = self
            .inner
            .step(
                &mut PyHost { obj: host },
                t,
                [px, py, pz],
                [qw, qx, qy, qz],
                [vx, vy, vz, wx, wy, wz],
                autonomous,
                &mut w,
            )
            .map_err(step_error)?;
        let mut o = out.try_readwrite()?;
        let s = o.as_slice_mut()?;
        if s.len() != 6 {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "step: out must have 6 entries",
            ));
        }
        s.copy_from_slice(&w);
        Ok(cue)
    }

    /// The modified rest of the current segment starts now (`Operator._start_modified_rest`;
    /// tests start the person mid-task).
    fn start_modified_rest(
        &mut self,
        host: &Bound<'_, PyAny>,
        t: f64,
        p: [f64; 3],
        q: [f64; 4],
        v: [f64; 6],
    ) -> PyResult<()> {
        self.inner
            .start_modified_rest(&mut PyHost { obj: host }, t, p, q, v)
    }

    fn set_cycle_segment(&mut self, cycle: i64, segment: usize) {
        self.inner.set_cycle_segment(cycle, segment)
    }

    /// The events from index `start` on, as `(t, kind, cycle, segment)`.
    fn events_since(&self, start: usize) -> Vec<(f64, &'static str, i64, usize)> {
        self.inner
            .events()
            .iter()
            .skip(start)
            .map(|e| (e.t, e.kind.name(), e.cycle, e.segment))
            .collect()
    }

    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.mode().name()
    }
    #[getter]
    fn cycle(&self) -> i64 {
        self.inner.cycle()
    }
    #[getter]
    fn segment(&self) -> usize {
        self.inner.segment()
    }
    #[getter]
    fn pace(&self) -> f64 {
        self.inner.pace()
    }
    #[getter]
    fn path_time(&self) -> f64 {
        self.inner.path_time()
    }
    #[getter]
    fn lag(&self) -> f64 {
        self.inner.lag()
    }
    #[getter]
    fn insisting(&self) -> bool {
        self.inner.insisting()
    }
    #[getter]
    fn push_start_time(&self) -> Option<f64> {
        self.inner.push_start_time()
    }
    /// `(sample (13), offset (3), rotation offset (3))` of the last impedance step, or None.
    #[getter]
    fn last(&self) -> Option<([f64; 13], [f64; 3], [f64; 3])> {
        self.inner.last().copied()
    }
}
