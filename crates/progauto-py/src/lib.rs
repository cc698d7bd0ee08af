//! Thin PyO3 + numpy bindings of progauto-core: converts, validates shapes and dtypes,
//! maps errors onto `progauto.errors`, releases the GIL in long calls. No formulas here.

use nalgebra::{Matrix6, SMatrix, SVector, Vector3, Vector4, Vector6};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyTuple, PyType};

mod loop_kernel;
mod native_dynamics;
mod person;

use progauto_core as core;
use progauto_core::quaternion::Quat;
use progauto_core::{CartesianDmp, Controller, Measurement, Mode, Output, Params};

// ---------------------------------------------------------------- errors

static ERRORS: PyOnceLock<Py<PyModule>> = PyOnceLock::new();
static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn raise(py: Python<'_>, class: &str, msg: String) -> PyErr {
    let module =
        match ERRORS.get_or_try_init(py, || py.import("progauto.errors").map(Bound::unbind)) {
            Ok(m) => m.bind(py),
            Err(e) => return e,
        };
    match module
        .getattr(class)
        .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from))
    {
        Ok(cls) => PyErr::from_type(cls, msg),
        Err(e) => e,
    }
}

/// The one exhaustive mapping of core errors onto the Python exception tree.
fn to_py(py: Python<'_>, e: core::Error) -> PyErr {
    use core::Error as E;
    let class = match &e {
        E::NonFinite { .. } => "NonFiniteError",
        E::OutOfRange { .. } => "InvalidArgumentError",
        E::InvalidDt { .. } => "InvalidArgumentError",
        E::NonUnitQuaternion { .. } => "NonUnitQuaternionError",
        E::NotSpd { .. } => "NotPositiveDefiniteError",
        E::InvalidParameter { .. } => "ParameterError",
        E::DemoTooShort { .. } | E::NonIncreasingTime { .. } => "DemonstrationError",
        E::LengthMismatch { .. } => "ShapeError",
        E::InvalidState { .. } => "StateError",
        E::RecordingFull { .. } => "RecordingFullError",
        E::SegmentOutOfRange { .. } => "InvalidArgumentError",
        E::SkillFormat { .. } => "SkillFileError",
    };
    raise(py, class, e.to_string())
}

fn shape_error(py: Python<'_>, msg: String) -> PyErr {
    raise(py, "ShapeError", msg)
}

// ---------------------------------------------------------------- arrays in

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Any array-like of real numbers as a float64 numpy array (the slow path for lists,
/// integer arrays and so on). Booleans, complex, strings and objects are rejected.
fn as_float_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let np = NUMPY
        .get_or_try_init(py, || py.import("numpy").map(Bound::unbind))?
        .bind(py);
    let arr = np.call_method1("asarray", (obj,)).map_err(|_| {
        shape_error(
            py,
            format!(
                "`{name}` must be an array of real numbers, got {}",
                type_name(obj)
            ),
        )
    })?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        let dtype = arr.getattr("dtype")?.str()?.to_string();
        return Err(shape_error(
            py,
            format!(
                "`{name}` must hold real numbers (int or float), got dtype {dtype} from {}",
                type_name(obj)
            ),
        ));
    }
    arr.call_method1("astype", ("float64",))
}

/// Copies a 1-D array of length `n` into `dst`.
fn read_vec(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, dst: &mut [f64]) -> PyResult<()> {
    let n = dst.len();
    let fast;
    let arr = match obj.cast::<PyArray1<f64>>() {
        Ok(a) => a,
        Err(_) => {
            fast = as_float_array(py, obj, name)?;
            match fast.cast::<PyArray1<f64>>() {
                Ok(a) => a,
                Err(_) => {
                    let shape: Vec<usize> = fast.getattr("shape")?.extract()?;
                    return Err(shape_error(
                        py,
                        format!("`{name}` must have shape ({n},), got {shape:?}"),
                    ));
                }
            }
        }
    };
    if arr.len() != n {
        return Err(shape_error(
            py,
            format!("`{name}` must have shape ({n},), got ({},)", arr.len()),
        ));
    }
    // SAFETY: the GIL is held, and the data is copied out before anything in this
    // extension writes to any array (outputs are written only after all inputs are read).
    let view = unsafe { arr.as_array() };
    for (d, s) in dst.iter_mut().zip(view.iter()) {
        *d = *s;
    }
    Ok(())
}

fn vec3(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector3<f64>> {
    let mut v = [0.0; 3];
    read_vec(py, obj, name, &mut v)?;
    Ok(Vector3::from(v))
}

fn vec4(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector4<f64>> {
    let mut v = [0.0; 4];
    read_vec(py, obj, name, &mut v)?;
    Ok(Vector4::from(v))
}

fn vec6(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector6<f64>> {
    let mut v = [0.0; 6];
    read_vec(py, obj, name, &mut v)?;
    Ok(Vector6::from(v))
}

/// Copies an (r, c) matrix in either memory order into a column-major nalgebra buffer.
fn read_mat(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: usize,
    cols: usize,
    dst: &mut [f64],
) -> PyResult<()> {
    let slow;
    let arr = match obj.cast::<PyArray2<f64>>() {
        Ok(a) => a,
        Err(_) => {
            slow = as_float_array(py, obj, name)?;
            match slow.cast::<PyArray2<f64>>() {
                Ok(a) => a,
                Err(_) => {
                    let shape: Vec<usize> = slow.getattr("shape")?.extract()?;
                    return Err(shape_error(
                        py,
                        format!("`{name}` must have shape ({rows}, {cols}), got {shape:?}"),
                    ));
                }
            }
        }
    };
    let shape = arr.shape();
    if shape != [rows, cols] {
        return Err(shape_error(
            py,
            format!("`{name}` must have shape ({rows}, {cols}), got {shape:?}"),
        ));
    }
    // SAFETY: as in `read_vec`.
    let view = unsafe { arr.as_array() };
    for c in 0..cols {
        for r in 0..rows {
            dst[c * rows + r] = view[[r, c]];
        }
    }
    Ok(())
}

fn mat6(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix6<f64>> {
    let mut m = Matrix6::zeros();
    read_mat(py, obj, name, 6, 6, m.as_mut_slice())?;
    Ok(m)
}

/// The type and a short repr of `obj`, for error messages.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    let mut r = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    if r.chars().count() > 60 {
        r = r.chars().take(57).collect::<String>() + "...";
    }
    format!("{} {r}", type_name(obj))
}

/// A real number: a Python float or int, or a numpy real scalar or 0-d array. Booleans,
/// strings, complex numbers, None and arrays with dimensions are rejected.
fn f64_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    // Fast path (also numpy.float64, a float subclass): the step's dt arrives here.
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(f.value());
    }
    let bad = || {
        raise(
            py,
            "InvalidArgumentError",
            format!("`{name}` must be a real number, got {}", describe(obj)),
        )
    };
    if obj.is_instance_of::<PyBool>() {
        return Err(bad());
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<f64>().map_err(|_| bad());
    }
    let kind = obj
        .getattr("dtype")
        .and_then(|d| d.getattr("kind"))
        .and_then(|k| k.extract::<String>());
    let ndim = obj.getattr("ndim").and_then(|n| n.extract::<usize>());
    match (kind, ndim) {
        (Ok(k), Ok(0)) if matches!(k.as_str(), "i" | "u" | "f") => {
            obj.extract::<f64>().map_err(|_| bad())
        }
        _ => Err(bad()),
    }
}

/// A non-negative integer (Python int or numpy integer; not a bool, not a float).
fn usize_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    let bad = || {
        raise(
            py,
            "InvalidArgumentError",
            format!(
                "`{name}` must be a non-negative integer, got {}",
                describe(obj)
            ),
        )
    };
    if obj.is_instance_of::<PyBool>() || obj.is_instance_of::<PyFloat>() {
        return Err(bad());
    }
    obj.extract::<usize>().map_err(|_| bad())
}

// Argument converters for `#[pyo3(from_py_with = ...)]`: every bad value raises a
// progauto error naming the argument, never PyO3's TypeError or OverflowError.

fn dt_from_py(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    f64_arg(obj.py(), obj, "dt")
}

fn x_from_py(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    f64_arg(obj.py(), obj, "x")
}

fn n_segments_from_py(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    usize_arg(obj.py(), obj, "n_segments")
}

fn index_from_py(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    usize_arg(obj.py(), obj, "index")
}

fn gripper_from_py(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    obj.extract::<bool>().map_err(|_| {
        raise(
            obj.py(),
            "InvalidArgumentError",
            format!("`gripper_closed` must be a bool, got {}", describe(obj)),
        )
    })
}

fn str_arg(obj: &Bound<'_, PyAny>, class: &str) -> PyResult<String> {
    obj.extract::<String>().map_err(|_| {
        raise(
            obj.py(),
            class,
            format!("`text` must be a str, got {}", describe(obj)),
        )
    })
}

fn text_from_py(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    str_arg(obj, "InvalidArgumentError")
}

fn params_text_from_py(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    str_arg(obj, "ParameterError")
}

fn path_from_py(obj: &Bound<'_, PyAny>) -> PyResult<std::path::PathBuf> {
    obj.extract::<std::path::PathBuf>().map_err(|_| {
        raise(
            obj.py(),
            "InvalidArgumentError",
            format!("`path` must be a str or os.PathLike, got {}", describe(obj)),
        )
    })
}

/// An optional real number (None means the default).
fn opt_f64_arg(
    py: Python<'_>,
    obj: Option<&Bound<'_, PyAny>>,
    name: &str,
) -> PyResult<Option<f64>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => f64_arg(py, o, name).map(Some),
    }
}

/// The error for a call whose result overflowed although every input was finite.
fn overflow(py: Python<'_>, call: &str, inputs: &str) -> PyErr {
    raise(
        py,
        "NonFiniteError",
        format!(
            "`{call}` overflowed: its result is not finite (the inputs, {inputs}, are finite \
             but too large)"
        ),
    )
}

/// True if every number in `parts` is finite.
fn all_finite(parts: &[&[f64]]) -> bool {
    parts.iter().all(|s| s.iter().all(|v| v.is_finite()))
}

/// Checks that every value of `values` is finite (the error names `argument`).
fn check_finite_arg(py: Python<'_>, argument: &'static str, values: &[f64]) -> PyResult<()> {
    core::error::check_finite(argument, values).map_err(|e| to_py(py, e))
}

// ---------------------------------------------------------------- arrays out

fn arr1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

fn arr2<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    col_major: &[f64],
) -> Bound<'py, PyArray2<f64>> {
    let mut rows_v = Vec::with_capacity(rows);
    for r in 0..rows {
        let row: Vec<f64> = (0..cols).map(|c| col_major[c * rows + r]).collect();
        rows_v.push(row);
    }
    // Shapes are consistent by construction.
    PyArray2::from_vec2(py, &rows_v).expect("rectangular rows")
}

/// Borrows a caller-owned output array for writing: a writable, contiguous float64 1-D
/// array of length `n`. Checked before any state changes, so that a bad output array
/// leaves the controller as it was.
fn out_array<'py>(
    py: Python<'py>,
    out: &Bound<'py, PyAny>,
    name: &str,
    n: usize,
) -> PyResult<numpy::PyReadwriteArray1<'py, f64>> {
    let arr = out.cast::<PyArray1<f64>>().map_err(|_| {
        shape_error(
            py,
            format!(
                "`{name}` must be a writable float64 numpy array of shape ({n},), got {}",
                type_name(out)
            ),
        )
    })?;
    let mut rw = arr.try_readwrite().map_err(|_| {
        raise(
            py,
            "InvalidArgumentError",
            format!("`{name}` is not writable (read-only or borrowed)"),
        )
    })?;
    let len = rw
        .as_slice_mut()
        .map_err(|_| shape_error(py, format!("`{name}` must be contiguous")))?
        .len();
    if len != n {
        return Err(shape_error(
            py,
            format!("`{name}` must have shape ({n},), got ({len},)"),
        ));
    }
    Ok(rw)
}

/// Copies `v` into an array checked by [`out_array`].
fn fill(rw: &mut numpy::PyReadwriteArray1<'_, f64>, v: &[f64]) {
    if let Ok(slice) = rw.as_slice_mut() {
        slice.copy_from_slice(v);
    }
}

/// Writes `v` into a caller-owned float64 1-D array of the same length.
fn write_out(py: Python<'_>, out: &Bound<'_, PyAny>, name: &str, v: &[f64]) -> PyResult<()> {
    let mut rw = out_array(py, out, name, v.len())?;
    fill(&mut rw, v);
    Ok(())
}

// ---------------------------------------------------------------- Params

/// Parameters of the progressive-automation controller. Keyword arguments; the defaults
/// are the paper's (Sec. 3). Immutable: ``p.replace(k_t=1500.0)`` returns a new set.
/// Every value is validated, including the conditions Theorem 1 needs
/// (``x_bar > 2 delta_t``, ``mu_c > 1``, ``D_0`` positive definite).
#[pyclass(module = "progauto._core", name = "Params", frozen, eq)]
#[derive(Clone, PartialEq)]
struct PyParams {
    inner: Params,
}

fn params_from_json_value(py: Python<'_>, value: serde_json::Value) -> PyResult<Params> {
    let p: Params = serde_json::from_value(value)
        .map_err(|e| raise(py, "ParameterError", format!("invalid parameters: {e}")))?;
    p.validate().map_err(|e| to_py(py, e))?;
    Ok(p)
}

/// A Python value as JSON (`Err` holds the reason, for a message naming the parameter).
fn py_to_json(py: Python<'_>, obj: &Bound<'_, PyAny>) -> Result<serde_json::Value, String> {
    let kwargs = PyDict::new(py);
    let text: String = py
        .import("json")
        .and_then(|json| {
            kwargs.set_item("allow_nan", false)?;
            json.call_method("dumps", (obj,), Some(&kwargs))
        })
        .and_then(|t| t.extract())
        .map_err(|e| {
            format!(
                "must be a finite number, a bool, a string or a list of numbers ({})",
                e.value(py)
            )
        })?;
    serde_json::from_str(&text).map_err(|e| e.to_string())
}

fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

impl PyParams {
    fn with_updates(
        py: Python<'_>,
        base: &Params,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Params> {
        let base_value =
            serde_json::to_value(base).map_err(|e| raise(py, "ParameterError", e.to_string()))?;
        let mut value = base_value.clone();
        if let Some(kw) = kwargs {
            let map = value
                .as_object_mut()
                .expect("Params serialises to an object");
            for (k, v) in kw.iter() {
                let key: String = k.extract().map_err(|_| {
                    raise(
                        py,
                        "ParameterError",
                        format!("parameter names must be strings, got {}", describe(&k)),
                    )
                })?;
                if !map.contains_key(&key) {
                    let mut known: Vec<&String> = map.keys().collect();
                    known.sort();
                    return Err(raise(
                        py,
                        "ParameterError",
                        format!(
                            "unknown parameter `{key}`; known parameters: {}",
                            known
                                .iter()
                                .map(|s| s.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
                let bad = |why: &str| {
                    raise(
                        py,
                        "ParameterError",
                        format!("parameter `{key}` = {} is invalid: {why}", describe(&v)),
                    )
                };
                if v.is_instance_of::<PyBool>() && map[&key].is_number() {
                    return Err(bad("must be a number, not a bool"));
                }
                if let Ok(f) = v.cast::<PyFloat>() {
                    if !f.value().is_finite() {
                        return Err(bad("must be finite"));
                    }
                }
                let jv = py_to_json(py, &v).map_err(|why| bad(&why))?;
                // Type-check this field alone, so that the error names it.
                let mut probe = base_value.clone();
                probe[key.as_str()] = jv.clone();
                if let Err(e) = serde_json::from_value::<Params>(probe) {
                    return Err(bad(&e.to_string()));
                }
                map.insert(key, jv);
            }
        }
        params_from_json_value(py, value)
    }
}

macro_rules! params_getters {
    ($( $name:ident : $ty:ty ),* $(,)?) => {
        #[pymethods]
        impl PyParams {
            $(
                #[getter]
                fn $name(&self) -> $ty {
                    self.inner.$name.clone()
                }
            )*
        }
    };
}

params_getters!(
    alpha_y: f64, beta_y: f64, alpha_x: f64, n_kernels: usize, kernel_overlap: f64,
    n_y: f64, a_tau: f64, delta: f64, deadband_position_m: f64, deadband_orientation_rad: f64,
    sync_weights: Option<[f64; 6]>, max_speedup: f64, max_phase_accel: f64, phase_accel_lin: f64, phase_accel_ang: f64, ref_accel_lin: f64, ref_accel_ang: f64, ref_wrench_force: f64, ref_wrench_torque: f64, sync_speed_gain: f64,
    sync_offset_rate: f64, sync_offset_rate_free: f64, sync_force_compliance: f64, sync_torque_compliance: f64, sync_projection_speed_ref: f64,
    r_bar: f64, theta_bar: f64, k_vf: f64, fixtures_enabled: bool,
    lambda_1: f64, lambda_2: f64, gamma_1: f64, gamma_2: f64, f_r: f64, f_min: f64,
    k_t: f64, k_r: f64, kappa_0: f64,
    mu_c: f64, x_bar: f64, x_t0: f64, delta_t: f64, delta_v: f64, passivity_observer: bool,
    damping_ratio: f64, d0_translation: f64, d0_rotation: f64,
    damping_update_period: u32,
    goal_tolerance_m: f64, goal_tolerance_rad: f64, autonomy_exit_kappa: f64, gripper_dwell_s: f64,
    recording_capacity: usize, max_segments: usize,
    null_space_damping: f64, null_space_stiffness: f64, singularity_threshold: f64,
);

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self {
            inner: Self::with_updates(py, &Params::default(), kwargs)?,
        })
    }

    /// ``"phase_rate"`` (bounded phase-rate adaptation, default) or ``"printed"`` (Eq. 7).
    #[getter]
    fn sync_law(&self) -> &'static str {
        match self.inner.sync_law {
            core::SyncLaw::PhaseRate => "phase_rate",
            core::SyncLaw::Printed => "printed",
        }
    }

    /// ``"projection"`` (xi of (8) normalised by the reference speed, with the lead found by
    /// projection onto the learned path; default), ``"time_offset"`` (the same with the lead
    /// along v_d) or ``"paper"`` ((8) as printed with its deadband, plus the speed and in-band terms).
    #[getter]
    fn sync_form(&self) -> &'static str {
        match self.inner.sync_form {
            core::SyncForm::TimeOffset => "time_offset",
            core::SyncForm::Projection => "projection",
            core::SyncForm::Paper => "paper",
        }
    }

    /// Diagonal of ``M_6`` of (23): ``[2/m_p]*3 + [1/(2 m_o)]*3``.
    #[getter]
    fn m6<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, &self.inner.m6())
    }

    /// A copy with the given fields changed (validated).
    #[pyo3(signature = (**kwargs))]
    fn replace(&self, py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self {
            inner: Self::with_updates(py, &self.inner, kwargs)?,
        })
    }

    /// All fields as a dict (JSON-compatible values).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.inner.to_json())
    }

    /// From a dict of fields (missing ones take their defaults).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let d = d.cast::<PyDict>().map_err(|_| {
            raise(
                py,
                "ParameterError",
                format!("from_dict needs a dict, got {}", type_name(d)),
            )
        })?;
        Ok(Self {
            inner: Self::with_updates(py, &Params::default(), Some(d))?,
        })
    }

    /// JSON text (floats round-trip exactly).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Parses and validates JSON text.
    #[staticmethod]
    fn from_json(
        py: Python<'_>,
        #[pyo3(from_py_with = params_text_from_py)] text: String,
    ) -> PyResult<Self> {
        Params::from_json(&text)
            .map(|inner| Self { inner })
            .map_err(|e| match e {
                core::Error::SkillFormat { reason } => raise(py, "ParameterError", reason),
                other => to_py(py, other),
            })
    }

    /// The names of all fields.
    #[staticmethod]
    fn field_names(py: Python<'_>) -> PyResult<Vec<String>> {
        let v = serde_json::to_value(Params::default())
            .map_err(|e| raise(py, "ParameterError", e.to_string()))?;
        Ok(v.as_object()
            .map(|m| m.keys().cloned().collect())
            .unwrap_or_default())
    }

    fn __repr__(&self) -> String {
        let cur = serde_json::to_value(&self.inner).unwrap_or_default();
        let def = serde_json::to_value(Params::default()).unwrap_or_default();
        let mut parts = Vec::new();
        if let (Some(c), Some(d)) = (cur.as_object(), def.as_object()) {
            for (k, v) in c {
                if d.get(k) != Some(v) {
                    let shown = match v {
                        serde_json::Value::Bool(true) => "True".to_string(),
                        serde_json::Value::Bool(false) => "False".to_string(),
                        serde_json::Value::Null => "None".to_string(),
                        other => other.to_string(),
                    };
                    parts.push(format!("{k}={shown}"));
                }
            }
        }
        format!("Params({})", parts.join(", "))
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let cls = py.get_type::<PyParams>().getattr("from_json")?;
        Ok((cls, PyTuple::new(py, [slf.get().inner.to_json()])?))
    }
}

fn params_or_default(p: Option<&Bound<'_, PyAny>>, py: Python<'_>) -> PyResult<Params> {
    match p {
        None => Ok(Params::default()),
        Some(obj) if obj.is_none() => Ok(Params::default()),
        Some(obj) => obj
            .cast::<PyParams>()
            .map(|b| b.get().inner.clone())
            .map_err(|_| {
                raise(
                    py,
                    "InvalidArgumentError",
                    format!("`params` must be a progauto.Params, got {}", type_name(obj)),
                )
            }),
    }
}

// ---------------------------------------------------------------- DMP

/// A Cartesian DMP of one task segment: position (1)-(2) and orientation (3)-(4) with one
/// canonical system (6), forcing terms of N Gaussian kernels fitted by locally weighted
/// regression (appendix A). Also an integrator: ``reset(p0, q0)`` then ``step(dt, tau)``.
#[pyclass(module = "progauto._core", name = "CartesianDmp")]
struct PyDmp {
    dmp: CartesianDmp,
    state: core::dmp::DmpState,
}

fn read_demo(
    py: Python<'_>,
    t: &Bound<'_, PyAny>,
    p: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
) -> PyResult<(Vec<f64>, Vec<Vector3<f64>>, Vec<Quat>)> {
    let ta = as_float_array(py, t, "t")?;
    let tarr = ta
        .cast::<PyArray1<f64>>()
        .map_err(|_| shape_error(py, "`t` must be 1-D (n,)".into()))?;
    let n = tarr.len();
    let tv: Vec<f64> = tarr
        .to_vec()
        .map_err(|_| shape_error(py, "`t` must be contiguous".into()))?;
    let mut pm = vec![0.0; 3 * n];
    read_mat_rows(py, p, "positions", n, 3, &mut pm)?;
    let mut qm = vec![0.0; 4 * n];
    read_mat_rows(py, q, "quaternions", n, 4, &mut qm)?;
    let ps = (0..n)
        .map(|k| Vector3::new(pm[3 * k], pm[3 * k + 1], pm[3 * k + 2]))
        .collect();
    let qs = (0..n)
        .map(|k| Vector4::new(qm[4 * k], qm[4 * k + 1], qm[4 * k + 2], qm[4 * k + 3]))
        .collect();
    Ok((tv, ps, qs))
}

/// Reads an (n, c) array into a row-major buffer.
fn read_mat_rows(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
    n: usize,
    c: usize,
    dst: &mut [f64],
) -> PyResult<()> {
    let a = as_float_array(py, obj, name)?;
    let arr = a
        .cast::<PyArray2<f64>>()
        .map_err(|_| shape_error(py, format!("`{name}` must have shape ({n}, {c})")))?;
    if arr.shape() != [n, c] {
        return Err(shape_error(
            py,
            format!("`{name}` must have shape ({n}, {c}), got {:?}", arr.shape()),
        ));
    }
    // SAFETY: as in `read_vec`.
    let view = unsafe { arr.as_array() };
    for r in 0..n {
        for k in 0..c {
            dst[r * c + k] = view[[r, k]];
        }
    }
    Ok(())
}

#[pymethods]
impl PyDmp {
    /// Fits a DMP to one demonstration: ``t`` (n,) s strictly increasing, ``positions``
    /// (n, 3) m, ``quaternions`` (n, 4) ``[w, x, y, z]``. Releases the GIL.
    #[staticmethod]
    #[pyo3(signature = (t, positions, quaternions, params=None))]
    fn fit(
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        quaternions: &Bound<'_, PyAny>,
        params: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let prm = params_or_default(params, py)?;
        let (tv, ps, qs) = read_demo(py, t, positions, quaternions)?;
        let dmp = py
            .detach(|| CartesianDmp::fit(&prm, &tv, &ps, &qs))
            .map_err(|e| to_py(py, e))?;
        if !dmp.weights.iter().flatten().all(|v| v.is_finite()) {
            return Err(overflow(py, "fit", "t, positions"));
        }
        let state = dmp.start_state(Vector3::from(dmp.start_p), Vector4::from(dmp.start_q));
        Ok(Self { dmp, state })
    }

    /// Rolls the DMP out from ``(p0, q0)`` at rest with ``tau = tau_s`` for ``duration`` s.
    /// Returns ``(positions (n, 3), quaternions (n, 4))``. Releases the GIL.
    #[pyo3(signature = (p0, q0, dt=0.001, duration=None))]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        p0: &Bound<'py, PyAny>,
        q0: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = dt_from_py)] dt: f64,
        duration: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
        let p0 = vec3(py, p0, "p0")?;
        let q0 = vec4(py, q0, "q0")?;
        let dur = opt_f64_arg(py, duration, "duration")?.unwrap_or(self.dmp.tau_s);
        let dmp = &self.dmp;
        let (ps, qs) = py
            .detach(|| dmp.rollout(&p0, &q0, dt, dur))
            .map_err(|e| to_py(py, e))?;
        let finite = ps.iter().all(|v| v.iter().all(|x| x.is_finite()))
            && qs.iter().all(|v| v.iter().all(|x| x.is_finite()));
        if !finite {
            return Err(overflow(py, "rollout", "p0"));
        }
        let n = ps.len();
        let mut pflat = Vec::with_capacity(3 * n);
        let mut qflat = Vec::with_capacity(4 * n);
        for k in 0..n {
            pflat.extend_from_slice(ps[k].as_slice());
            qflat.extend_from_slice(qs[k].as_slice());
        }
        let pa = PyArray1::from_vec(py, pflat).reshape([n, 3])?;
        let qa = PyArray1::from_vec(py, qflat).reshape([n, 4])?;
        Ok((pa, qa))
    }

    /// Sets the integrator state at the pose ``(p0, q0)``, phase 1, moving with the
    /// demonstration's initial twist ``start_twist`` (at rest for a demonstration that
    /// started at rest).
    fn reset(
        &mut self,
        py: Python<'_>,
        p0: &Bound<'_, PyAny>,
        q0: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let p = vec3(py, p0, "p0")?;
        let q = vec4(py, q0, "q0")?;
        check_pose(py, &p, &q)?;
        self.state = self.dmp.start_state(p, q);
        Ok(())
    }

    /// One integration step of ``dt`` s at temporal scaling ``tau`` (default ``tau_s``).
    /// Returns ``(p_d (3,), q_d (4,), v_d (6,), a_d (6,))`` at the state *before* the step.
    #[pyo3(signature = (dt, tau=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = dt_from_py)] dt: f64,
        tau: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        core_check_dt(py, dt)?;
        let tau = opt_f64_arg(py, tau, "tau")?.unwrap_or(self.dmp.tau_s);
        // The controller never runs a DMP faster than `max_speedup` (<= 100) times tau_s.
        let tau_min = self.dmp.tau_s / MAX_SPEEDUP;
        if !(tau.is_finite() && tau >= tau_min) {
            return Err(raise(
                py,
                "InvalidArgumentError",
                format!("`tau` must be finite and >= tau_s / {MAX_SPEEDUP} = {tau_min}, got {tau}"),
            ));
        }
        let before = self.state;
        let r = self.dmp.step(&mut self.state, dt, 1.0 / tau, 0.0);
        let st = &self.state;
        let out = [
            r.p.as_slice(),
            r.q.as_slice(),
            r.v.as_slice(),
            r.a.as_slice(),
        ];
        let new = [
            st.p.as_slice(),
            st.z.as_slice(),
            st.q.as_slice(),
            st.w_s.as_slice(),
        ];
        if !(all_finite(&out) && all_finite(&new)) {
            self.state = before;
            return Err(overflow(py, "step", "the state set by reset(), tau"));
        }
        Ok((
            arr1(py, r.p.as_slice()),
            arr1(py, r.q.as_slice()),
            arr1(py, r.v.as_slice()),
            arr1(py, r.a.as_slice()),
        ))
    }

    /// Forcing terms ``[f_p; f_o](x)`` (6,) at phase ``x`` (gated, fixed scaling).
    fn forcing<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = x_from_py)] x: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !(x.is_finite() && x >= 0.0) {
            return Err(raise(
                py,
                "InvalidArgumentError",
                format!("`x` must be finite and >= 0, got {x}"),
            ));
        }
        let f = self.dmp.forcing(x);
        if !f.iter().all(|v| v.is_finite()) {
            return Err(overflow(py, "forcing", "the DMP's weights"));
        }
        Ok(arr1(py, f.as_slice()))
    }

    /// Phase ``x`` of the integrator state.
    #[getter]
    fn phase(&self) -> f64 {
        self.state.x
    }

    /// ``tau_s``: duration of the demonstration, s.
    #[getter]
    fn tau_s(&self) -> f64 {
        self.dmp.tau_s
    }

    /// Number of kernels ``N``.
    #[getter]
    fn n_kernels(&self) -> usize {
        self.dmp.n_kernels()
    }

    /// Position goal ``g`` (3,), m.
    #[getter]
    fn goal_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, &self.dmp.goal_p)
    }

    /// Orientation goal ``Q_g`` (4,).
    #[getter]
    fn goal_orientation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, &self.dmp.goal_q)
    }

    /// Start of the demonstration (3,), m.
    #[getter]
    fn start_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, &self.dmp.start_p)
    }

    /// Start orientation of the demonstration (4,).
    #[getter]
    fn start_orientation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, &self.dmp.start_q)
    }

    /// Twist ``[p_dot; omega]`` (6,) of the demonstration over its first step, m/s and
    /// rad/s: the DMP starts with it.
    #[getter]
    fn start_twist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, &self.dmp.start_v)
    }

    /// Kernel weights (N, 6): ``[w_p; w_o]`` per kernel.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.dmp.n_kernels();
        let flat: Vec<f64> = self.dmp.weights.iter().flatten().copied().collect();
        Ok(PyArray1::from_vec(py, flat).reshape([n, 6])?)
    }

    /// JSON text of the DMP (floats round-trip exactly).
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        serde_json::to_string(&self.dmp).map_err(|e| raise(py, "SkillFileError", e.to_string()))
    }

    /// A DMP from JSON text.
    #[staticmethod]
    fn from_json(
        py: Python<'_>,
        #[pyo3(from_py_with = text_from_py)] text: String,
    ) -> PyResult<Self> {
        let dmp: CartesianDmp = serde_json::from_str(&text)
            .map_err(|e| raise(py, "SkillFileError", format!("skill file is invalid: {e}")))?;
        dmp.check().map_err(|e| to_py(py, e))?;
        let state = dmp.start_state(Vector3::from(dmp.start_p), Vector4::from(dmp.start_q));
        Ok(Self { dmp, state })
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.dmp == other.dmp
    }

    fn __repr__(&self) -> String {
        format!(
            "CartesianDmp(tau_s={:.3}, n_kernels={}, goal_position=[{:.4}, {:.4}, {:.4}])",
            self.dmp.tau_s,
            self.dmp.n_kernels(),
            self.dmp.goal_p[0],
            self.dmp.goal_p[1],
            self.dmp.goal_p[2]
        )
    }
}

/// `ts` as a `TaskSpace<M>`, for `N == M` (a const-generic identity: the fields are
/// copied, `J_bar` element by element).
fn with_dofs<const N: usize, const M: usize>(
    ts: &core::taskspace::TaskSpace<N>,
) -> core::taskspace::TaskSpace<M> {
    debug_assert_eq!(N, M);
    core::taskspace::TaskSpace {
        lambda: ts.lambda,
        c_x: ts.c_x,
        j_bar: SMatrix::<f64, M, 6>::from_column_slice(ts.j_bar.as_slice()),
        coupling: ts.coupling,
        v: ts.v,
        min_eigenvalue: ts.min_eigenvalue,
        singular: ts.singular,
    }
}

/// Largest speed-up of a DMP (the upper limit of `Params.max_speedup`).
const MAX_SPEEDUP: f64 = core::params::MAX_SPEEDUP;

fn core_check_dt(py: Python<'_>, dt: f64) -> PyResult<()> {
    core::error::check_dt(dt).map_err(|e| to_py(py, e))
}

fn check_pose(py: Python<'_>, p: &Vector3<f64>, q: &Quat) -> PyResult<()> {
    core::error::check_finite("p0", p.as_slice()).map_err(|e| to_py(py, e))?;
    core::quaternion::check_unit("q0", q).map_err(|e| to_py(py, e))
}

// ---------------------------------------------------------------- step record

/// Names and lengths of the signals written by ``Controller.record_into`` (in order).
const SIGNALS: &[(&str, usize)] = &[
    ("f_tau", 6),
    ("mode", 1),
    ("segment", 1),
    ("cycle", 1),
    ("gripper_closed", 1),
    ("phase", 1),
    ("tau", 1),
    ("tau_s", 1),
    ("xi", 1),
    ("x_t", 1),
    ("kappa", 1),
    ("zeta", 1),
    ("u", 1),
    ("f_v", 6),
    ("beta_r", 1),
    ("x_err", 6),
    ("eta_e", 1),
    ("v_err", 6),
    ("p_d", 3),
    ("q_d", 4),
    ("v_d", 6),
    ("v_pd", 6),
    ("a_pd", 6),
    ("feedforward", 6),
    ("power", 1),
    ("dissipation", 1),
    ("storage", 1),
    ("observer_debit", 1),
    ("d_min_eig", 1),
    ("f_h", 6),
    ("segment_ended", 1),
    ("autonomy_entered", 1),
    ("autonomy_left", 1),
    ("fit_pending", 1),
    ("recording_full", 1),
    ("fit_dropped", 1),
    ("singular", 1),
];

fn signal_len() -> usize {
    SIGNALS.iter().map(|s| s.1).sum()
}

fn flag(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// Writes every signal of `o` into `buf` in the order of [`SIGNALS`].
fn pack(o: &Output, singular: bool, buf: &mut [f64]) {
    let mut i = 0;
    let mut put = |v: &[f64]| {
        buf[i..i + v.len()].copy_from_slice(v);
        i += v.len();
    };
    put(o.f_tau.as_slice());
    put(&[
        f64::from(o.mode.code()),
        o.segment as f64,
        o.cycle as f64,
        flag(o.gripper_closed),
    ]);
    put(&[o.phase, o.tau, o.tau_s, o.xi, o.x_t, o.kappa, o.zeta, o.u]);
    put(o.f_v.as_slice());
    put(&[o.beta_r]);
    put(o.x_err.as_slice());
    put(&[o.eta_e]);
    put(o.v_err.as_slice());
    put(o.p_d.as_slice());
    put(o.q_d.as_slice());
    put(o.v_d.as_slice());
    put(o.v_pd.as_slice());
    put(o.a_pd.as_slice());
    put(o.feedforward.as_slice());
    put(&[
        o.power,
        o.dissipation,
        o.storage,
        o.observer_debit,
        o.d_min_eig,
    ]);
    put(o.f_h.as_slice());
    put(&[
        flag(o.segment_ended),
        flag(o.autonomy_entered),
        flag(o.autonomy_left),
        flag(o.fit_pending),
        flag(o.recording_full),
        flag(o.fit_dropped),
        flag(singular),
    ]);
}

fn mode_name(m: Mode) -> &'static str {
    m.name()
}

/// Every signal of one control cycle. Arrays are fresh copies (they never share memory
/// with the controller).
#[pyclass(module = "progauto._core", name = "StepRecord", frozen)]
struct PyStepRecord {
    o: Output,
    singular: bool,
}

macro_rules! record_vec {
    ($( $name:ident : $doc:literal ),* $(,)?) => {
        #[pymethods]
        impl PyStepRecord {
            $(
                #[doc = $doc]
                #[getter]
                fn $name<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                    arr1(py, self.o.$name.as_slice())
                }
            )*
        }
    };
}

macro_rules! record_f64 {
    ($( $name:ident : $doc:literal ),* $(,)?) => {
        #[pymethods]
        impl PyStepRecord {
            $(
                #[doc = $doc]
                #[getter]
                fn $name(&self) -> f64 {
                    self.o.$name
                }
            )*
        }
    };
}

macro_rules! record_bool {
    ($( $name:ident : $doc:literal ),* $(,)?) => {
        #[pymethods]
        impl PyStepRecord {
            $(
                #[doc = $doc]
                #[getter]
                fn $name(&self) -> bool {
                    self.o.$name
                }
            )*
        }
    };
}

record_vec!(
    f_tau: "Commanded task-space wrench F_tau of (30) (6,), N and N m.",
    f_v: "Fixture force F_v of (23) (6,), N and N m.",
    x_err: "Tracking error x~ = [p~; eps_e] of (9) (6,).",
    v_err: "Velocity error v~ = v - v'_d (6,).",
    p_d: "Reference position p_d (3,), m.",
    q_d: "Reference orientation Q_d (4,), [w, x, y, z].",
    v_d: "DMP velocity v_d = [p_d-dot; omega_d] (6,).",
    v_pd: "v'_d of Sec. 2.2 (6,).",
    a_pd: "Time derivative of v'_d (6,).",
    feedforward: "Lambda_x v'_d-dot + C_x v'_d (6,), N and N m.",
    f_h: "Human wrench after the payload tare (6,), N and N m.",
);

record_f64!(
    phase: "Phase x of (6).",
    tau: "Temporal scaling tau of (7), s.",
    tau_s: "Duration tau_s of the demonstration of this segment, s.",
    xi: "xi of (8).",
    x_t: "Tank level x_t, J.",
    kappa: "Progressive-automation level kappa of (25).",
    zeta: "Fixture distance zeta of (12).",
    u: "Fixture potential U of (17).",
    beta_r: "beta_r of (A6).",
    eta_e: "Scalar part of the orientation error, >= 0.",
    power: "Stiffness power v of (34), W.",
    dissipation: "Dissipated power v~^T D v~, W.",
    storage: "Storage V of (38) at the start of the cycle, J (after the observer's debit).",
    observer_debit: "Energy the passivity observer took from the tank in this cycle, J (Params.passivity_observer).",
    d_min_eig: "Lower bound of the smallest eigenvalue of D in use.",
);

record_bool!(
    gripper_closed: "Gripper command (True = closed).",
    segment_ended: "A segment ended in this cycle (autonomous convergence).",
    autonomy_entered: "Autonomy was entered in this cycle.",
    autonomy_left: "Autonomy was left in this cycle.",
    fit_pending: "A finished segment waits for Controller.fit_pending().",
    recording_full: "The demonstration buffer is full.",
    fit_dropped: "A pending fit was dropped because it was not run in time.",
);

#[pymethods]
impl PyStepRecord {
    /// Supervisor state: ``"Idle"``, ``"Free"``, ``"Guided"``, ``"Autonomous"``, ``"Dwell"``
    /// or ``"Stopped"``.
    #[getter]
    fn mode(&self) -> &'static str {
        mode_name(self.o.mode)
    }

    /// Segment index in the task cycle.
    #[getter]
    fn segment(&self) -> usize {
        self.o.segment
    }

    /// Task cycles completed.
    #[getter]
    fn cycle(&self) -> usize {
        self.o.cycle
    }

    /// True when the task-space inverse was damped near a singularity (``step_robot`` only).
    #[getter]
    fn singular(&self) -> bool {
        self.singular
    }

    /// Every signal as a dict of floats, bools, strings and numpy arrays.
    fn to_dict<'py>(slf: &Bound<'py, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, _) in SIGNALS {
            d.set_item(*name, slf.getattr(*name)?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "StepRecord(mode={}, segment={}, cycle={}, kappa={:.4}, x_t={:.4}, phase={:.4})",
            mode_name(self.o.mode),
            self.o.segment,
            self.o.cycle,
            self.o.kappa,
            self.o.x_t,
            self.o.phase
        )
    }
}

// ---------------------------------------------------------------- task space

/// Task-space quantities of one configuration (28)-(29).
#[pyclass(module = "progauto._core", name = "TaskSpace", frozen)]
struct PyTaskSpace {
    lambda: Matrix6<f64>,
    c_x: Matrix6<f64>,
    j_bar: Vec<f64>,
    n: usize,
    coupling: Vector6<f64>,
    v: Vector6<f64>,
    min_eigenvalue: f64,
    singular: bool,
}

#[pymethods]
impl PyTaskSpace {
    /// ``Lambda_x`` of (28) (6, 6).
    #[getter]
    fn lambda_x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        arr2(py, 6, 6, self.lambda.as_slice())
    }

    /// ``C_x`` of (29) (6, 6).
    #[getter]
    fn c_x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        arr2(py, 6, 6, self.c_x.as_slice())
    }

    /// Dynamically consistent inverse ``J_bar`` (n, 6).
    #[getter]
    fn j_bar<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        arr2(py, self.n, 6, &self.j_bar)
    }

    /// Null-space coupling force ``mu_N`` (6,), compensated in the joint torque.
    #[getter]
    fn coupling<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.coupling.as_slice())
    }

    /// Task-space velocity ``v = J q-dot`` (6,).
    #[getter]
    fn v<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.v.as_slice())
    }

    /// Smallest eigenvalue of ``J M^-1 J^T`` before flooring.
    #[getter]
    fn min_eigenvalue(&self) -> f64 {
        self.min_eigenvalue
    }

    /// True when the inverse was damped (near a singularity).
    #[getter]
    fn singular(&self) -> bool {
        self.singular
    }
}

struct JointInputs<const N: usize> {
    m: SMatrix<f64, N, N>,
    c: SMatrix<f64, N, N>,
    j: SMatrix<f64, 6, N>,
    jd: SMatrix<f64, 6, N>,
    qd: SVector<f64, N>,
}

impl<const N: usize> JointInputs<N> {
    fn zeros() -> Self {
        Self {
            m: SMatrix::zeros(),
            c: SMatrix::zeros(),
            j: SMatrix::zeros(),
            jd: SMatrix::zeros(),
            qd: SVector::zeros(),
        }
    }
}

fn read_joint<const N: usize>(
    py: Python<'_>,
    m: &Bound<'_, PyAny>,
    c: &Bound<'_, PyAny>,
    j: &Bound<'_, PyAny>,
    jd: &Bound<'_, PyAny>,
    qd: &Bound<'_, PyAny>,
) -> PyResult<JointInputs<N>> {
    let mut x = JointInputs::<N>::zeros();
    read_mat(py, m, "M", N, N, x.m.as_mut_slice())?;
    read_mat(py, c, "C", N, N, x.c.as_mut_slice())?;
    read_mat(py, j, "J", 6, N, x.j.as_mut_slice())?;
    read_mat(py, jd, "J_dot", 6, N, x.jd.as_mut_slice())?;
    read_vec(py, qd, "q_dot", x.qd.as_mut_slice())?;
    Ok(x)
}

/// The optional joint positions of `step_robot` (`q_joint`), N entries.
fn read_joint_positions<const N: usize>(
    py: Python<'_>,
    q_joint: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<SVector<f64, N>>> {
    let Some(obj) = q_joint else {
        return Ok(None);
    };
    let mut v = SVector::<f64, N>::zeros();
    read_vec(py, obj, "q_joint", v.as_mut_slice())?;
    Ok(Some(v))
}

fn dof_of(py: Python<'_>, qd: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n = qd.len().map_err(|_| {
        shape_error(
            py,
            format!("`q_dot` must be a 1-D array, got {}", type_name(qd)),
        )
    })?;
    if n != 6 && n != 7 {
        return Err(shape_error(
            py,
            format!("`q_dot` must have 6 or 7 entries (arms of 6 or 7 joints), got {n}"),
        ));
    }
    Ok(n)
}

fn wrap_ts<const N: usize>(
    py: Python<'_>,
    ts: &core::taskspace::TaskSpace<N>,
) -> PyResult<PyTaskSpace> {
    let finite = ts.lambda.iter().all(|v| v.is_finite())
        && ts.c_x.iter().all(|v| v.is_finite())
        && ts.j_bar.iter().all(|v| v.is_finite())
        && ts.coupling.iter().all(|v| v.is_finite())
        && ts.v.iter().all(|v| v.is_finite())
        && ts.min_eigenvalue.is_finite();
    if !finite {
        return Err(overflow(py, "task_space", "M, C, J, J_dot, q_dot"));
    }
    Ok(PyTaskSpace {
        lambda: ts.lambda,
        c_x: ts.c_x,
        j_bar: ts.j_bar.as_slice().to_vec(),
        n: N,
        coupling: ts.coupling,
        v: ts.v,
        min_eigenvalue: ts.min_eigenvalue,
        singular: ts.singular,
    })
}

/// Task-space mapping (28)-(29) from Pinocchio's ``M``, ``C``, ``J``, ``J_dot``
/// (LOCAL_WORLD_ALIGNED at the tool point) and ``q_dot``, for arms of 6 or 7 joints.
#[pyfunction]
#[pyo3(signature = (m, c, j, j_dot, q_dot, params=None))]
fn task_space(
    py: Python<'_>,
    m: &Bound<'_, PyAny>,
    c: &Bound<'_, PyAny>,
    j: &Bound<'_, PyAny>,
    j_dot: &Bound<'_, PyAny>,
    q_dot: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyTaskSpace> {
    let p = params_or_default(params, py)?;
    match dof_of(py, q_dot)? {
        6 => {
            let x = read_joint::<6>(py, m, c, j, j_dot, q_dot)?;
            let ts = core::taskspace::task_space(&x.m, &x.c, &x.j, &x.jd, &x.qd, &p)
                .map_err(|e| to_py(py, e))?;
            wrap_ts(py, &ts)
        }
        _ => {
            let x = read_joint::<7>(py, m, c, j, j_dot, q_dot)?;
            let ts = core::taskspace::task_space(&x.m, &x.c, &x.j, &x.jd, &x.qd, &p)
                .map_err(|e| to_py(py, e))?;
            wrap_ts(py, &ts)
        }
    }
}

// ---------------------------------------------------------------- Controller

/// The progressive-automation controller (all state of a teaching session).
///
/// Call ``step(...)`` once per control cycle (1 kHz), ``cue()`` at the end of a segment
/// while kappa < 1, and ``fit_pending()`` between cycles whenever a record says
/// ``fit_pending``. A call that raises leaves the controller's state unchanged.
#[pyclass(module = "progauto._core", name = "Controller")]
struct PyController {
    inner: Controller,
    singular: bool,
    scratch: Vec<f64>,
    /// The task-space quantities of the last `step_robot` (6 or 7 joints), for
    /// `task_force`.
    last_ts6: Option<core::taskspace::TaskSpace<6>>,
    last_ts7: Option<core::taskspace::TaskSpace<7>>,
    limiter6: Option<core::taskspace::TorqueLimiter<6>>,
    limiter7: Option<core::taskspace::TorqueLimiter<7>>,
    /// `J_bar^T (tau_applied - tau_commanded)` of the last `step_robot`.
    last_clip: Vector6<f64>,
    last_clipped: bool,
    /// Null-space rest posture (n entries used), if set.
    posture: Option<([f64; 7], usize)>,
    /// `M`, `C`, `q-dot` and the applied torque of the last `step_robot`, column-major,
    /// `n` entries used (0 before the first), for `unmodelled_wrench`.
    last_joint: LastJoint,
}

/// The joint-space inputs and output of the last `step_robot` (7 joints at most).
#[derive(Clone, Copy)]
struct LastJoint {
    n: usize,
    m: [f64; 49],
    c: [f64; 49],
    qd: [f64; 7],
    tau: [f64; 7],
}

impl LastJoint {
    const EMPTY: LastJoint = LastJoint {
        n: 0,
        m: [0.0; 49],
        c: [0.0; 49],
        qd: [0.0; 7],
        tau: [0.0; 7],
    };

    fn set<const N: usize>(&mut self, x: &JointInputs<N>, tau: &SVector<f64, N>) {
        self.n = N;
        self.m[..N * N].copy_from_slice(x.m.as_slice());
        self.c[..N * N].copy_from_slice(x.c.as_slice());
        self.qd[..N].copy_from_slice(x.qd.as_slice());
        self.tau[..N].copy_from_slice(tau.as_slice());
    }

    /// `model_residual` at the stored step, with the caller's further generalised forces.
    fn residual<const N: usize>(
        &self,
        qd_next: &[f64],
        dt: f64,
        other: &[[f64; 7]; 2],
    ) -> SVector<f64, N> {
        let m = SMatrix::<f64, N, N>::from_column_slice(&self.m[..N * N]);
        let c = SMatrix::<f64, N, N>::from_column_slice(&self.c[..N * N]);
        let qd = SVector::<f64, N>::from_column_slice(&self.qd[..N]);
        let qn = SVector::<f64, N>::from_column_slice(&qd_next[..N]);
        let tau = SVector::<f64, N>::from_column_slice(&self.tau[..N]);
        let other = other.map(|o| SVector::<f64, N>::from_column_slice(&o[..N]));
        core::taskspace::model_residual(&m, &c, &qd, &qn, dt, &tau, &other)
    }
}

impl PyController {
    fn measurement(
        &self,
        py: Python<'_>,
        p: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        v: &Bound<'_, PyAny>,
        f_h: &Bound<'_, PyAny>,
        lambda_x: &Bound<'_, PyAny>,
        c_x: &Bound<'_, PyAny>,
    ) -> PyResult<Measurement> {
        Ok(Measurement {
            p: vec3(py, p, "p")?,
            q: vec4(py, q, "q")?,
            v: vec6(py, v, "v")?,
            f_h: vec6(py, f_h, "f_h")?,
            lambda: mat6(py, lambda_x, "lambda_x")?,
            c_x: mat6(py, c_x, "c_x")?,
        })
    }

    fn run(&mut self, py: Python<'_>, dt: f64, m: &Measurement) -> PyResult<()> {
        self.inner.step(dt, m).map_err(|e| to_py(py, e))?;
        Ok(())
    }

    fn robot_step<const N: usize>(
        &mut self,
        py: Python<'_>,
        dt: f64,
        p: Vector3<f64>,
        q: Quat,
        f_h: Vector6<f64>,
        x: &JointInputs<N>,
        q_joint: Option<&SVector<f64, N>>,
        tau_out: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        // Check the output array before the state changes.
        let mut rw = out_array(py, tau_out, "tau_out", N)?;
        let applied = self.robot_step_torque(py, dt, p, q, f_h, x, q_joint)?;
        fill(&mut rw, applied.as_slice());
        Ok(())
    }

    /// `J_bar^T tau` with the task space of the last `step_robot` (`task_force`); zero
    /// before the first, or when `N` is not that step's number of joints.
    fn task_force_of<const N: usize>(&self, tau: &SVector<f64, N>) -> Vector6<f64> {
        match (N, &self.last_ts6, &self.last_ts7) {
            (6, Some(ts), _) => {
                ts.task_force(&SVector::<f64, 6>::from_column_slice(tau.as_slice()))
            }
            (7, None, Some(ts)) => {
                ts.task_force(&SVector::<f64, 7>::from_column_slice(tau.as_slice()))
            }
            _ => Vector6::zeros(),
        }
    }

    /// `unmodelled_wrench` of finite inputs (`q_dot_next` 7 entries, n used); zero before
    /// the first `step_robot`.
    fn unmodelled_of(&self, qn: &[f64; 7], dt: f64, other: &[[f64; 7]; 2]) -> Vector6<f64> {
        let lj = &self.last_joint;
        match (&self.last_ts6, &self.last_ts7) {
            (Some(ts), _) => ts.task_force(&lj.residual::<6>(qn, dt, other)),
            (None, Some(ts)) => ts.task_force(&lj.residual::<7>(qn, dt, other)),
            (None, None) => Vector6::zeros(),
        }
    }

    /// `step_robot` without its output array: the applied joint torque (after the torque
    /// limits, gravity compensation excluded). Also the step of `loop_kernel`.
    #[allow(clippy::too_many_arguments)]
    fn robot_step_torque<const N: usize>(
        &mut self,
        py: Python<'_>,
        dt: f64,
        p: Vector3<f64>,
        q: Quat,
        f_h: Vector6<f64>,
        x: &JointInputs<N>,
        q_joint: Option<&SVector<f64, N>>,
    ) -> PyResult<SVector<f64, N>> {
        let ts = core::taskspace::task_space(&x.m, &x.c, &x.j, &x.jd, &x.qd, self.inner.params())
            .map_err(|e| to_py(py, e))?;
        let m = Measurement {
            p,
            q,
            v: ts.v,
            f_h,
            lambda: ts.lambda,
            c_x: ts.c_x,
        };
        core::controller::check_measurement(dt, &m).map_err(|e| to_py(py, e))?;
        let out = *self.inner.step(dt, &m).map_err(|e| to_py(py, e))?;
        let rest = match (self.posture, q_joint) {
            (Some((r, n)), Some(_)) if n == N => {
                Some(SVector::<f64, N>::from_column_slice(&r[..N]))
            }
            _ => None,
        };
        let posture = match (q_joint, rest.as_ref()) {
            (Some(qj), Some(r)) => Some((qj, r)),
            _ => None,
        };
        let tau = core::taskspace::joint_torque_with_posture(
            &ts,
            &x.j,
            &out.f_tau,
            &x.qd,
            posture,
            self.inner.params(),
        );
        let mut applied = tau;
        let clipped = match N {
            6 => self.limiter6.as_mut().map(|l| {
                let mut t6 = SVector::<f64, 6>::from_column_slice(&applied.as_slice()[..6]);
                let c = l.apply(&mut t6, dt);
                applied.as_mut_slice()[..6].copy_from_slice(t6.as_slice());
                c
            }),
            _ => self.limiter7.as_mut().map(|l| {
                let mut t7 = SVector::<f64, 7>::from_column_slice(&applied.as_slice()[..7.min(N)]);
                let c = l.apply(&mut t7, dt);
                applied.as_mut_slice()[..7.min(N)].copy_from_slice(t7.as_slice());
                c
            }),
        }
        .unwrap_or(false);
        self.last_clipped = clipped;
        self.last_clip = ts.task_force(&(applied - tau));
        self.singular = ts.singular;
        // Kept for task_force; N is 6 or 7 (dof_of), so one of the two is set.
        if N == 6 {
            self.last_ts6 = Some(with_dofs::<N, 6>(&ts));
            self.last_ts7 = None;
        } else {
            self.last_ts7 = Some(with_dofs::<N, 7>(&ts));
            self.last_ts6 = None;
        }
        self.last_joint.set(x, &applied);
        Ok(applied)
    }
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (params=None))]
    fn new(py: Python<'_>, params: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let p = params_or_default(params, py)?;
        let inner = Controller::new(p).map_err(|e| to_py(py, e))?;
        Ok(Self {
            inner,
            singular: false,
            scratch: vec![0.0; signal_len()],
            last_ts6: None,
            last_ts7: None,
            limiter6: None,
            limiter7: None,
            last_clip: Vector6::zeros(),
            last_clipped: false,
            posture: None,
            last_joint: LastJoint::EMPTY,
        })
    }

    /// One control cycle. ``p`` (3,) m, ``q`` (4,) ``[w, x, y, z]``, ``v`` (6,) twist
    /// ``[p-dot; omega]`` (world), ``f_h`` (6,) human wrench, ``lambda_x`` and ``c_x``
    /// (6, 6) in either memory order. Returns a :class:`StepRecord`.
    fn step(
        &mut self,
        py: Python<'_>,
        #[pyo3(from_py_with = dt_from_py)] dt: f64,
        p: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        v: &Bound<'_, PyAny>,
        f_h: &Bound<'_, PyAny>,
        lambda_x: &Bound<'_, PyAny>,
        c_x: &Bound<'_, PyAny>,
    ) -> PyResult<PyStepRecord> {
        let m = self.measurement(py, p, q, v, f_h, lambda_x, c_x)?;
        self.run(py, dt, &m)?;
        self.singular = false;
        Ok(PyStepRecord {
            o: *self.inner.last_output(),
            singular: false,
        })
    }

    /// As :meth:`step`, but writes ``F_tau`` into the caller-owned float64 array
    /// ``f_tau_out`` (6,) and returns nothing (the fast path; read the full record with
    /// :meth:`last_record` or :meth:`record_into` when needed).
    fn step_into(
        &mut self,
        py: Python<'_>,
        #[pyo3(from_py_with = dt_from_py)] dt: f64,
        p: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        v: &Bound<'_, PyAny>,
        f_h: &Bound<'_, PyAny>,
        lambda_x: &Bound<'_, PyAny>,
        c_x: &Bound<'_, PyAny>,
        f_tau_out: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let m = self.measurement(py, p, q, v, f_h, lambda_x, c_x)?;
        // Check the output array before the state changes.
        let mut rw = out_array(py, f_tau_out, "f_tau_out", 6)?;
        self.run(py, dt, &m)?;
        self.singular = false;
        let f = self.inner.last_output().f_tau;
        fill(&mut rw, f.as_slice());
        Ok(())
    }

    /// One cycle from joint-space dynamics (Pinocchio's arrays, 6 or 7 joints): the core
    /// maps them to ``Lambda_x``, ``C_x`` and ``v = J q_dot``, runs the step, and writes
    /// ``tau = J^T (F_tau + mu_N) + null-space damping`` into ``tau_out`` (gravity is the
    /// caller's).
    #[pyo3(signature = (dt, p, q, f_h, m, c, j, j_dot, q_dot, tau_out, q_joint=None))]
    fn step_robot(
        &mut self,
        py: Python<'_>,
        #[pyo3(from_py_with = dt_from_py)] dt: f64,
        p: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        f_h: &Bound<'_, PyAny>,
        m: &Bound<'_, PyAny>,
        c: &Bound<'_, PyAny>,
        j: &Bound<'_, PyAny>,
        j_dot: &Bound<'_, PyAny>,
        q_dot: &Bound<'_, PyAny>,
        tau_out: &Bound<'_, PyAny>,
        q_joint: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let pv = vec3(py, p, "p")?;
        let qv = vec4(py, q, "q")?;
        let fv = vec6(py, f_h, "f_h")?;
        match dof_of(py, q_dot)? {
            6 => {
                let x = read_joint::<6>(py, m, c, j, j_dot, q_dot)?;
                let qj = read_joint_positions::<6>(py, q_joint)?;
                self.robot_step::<6>(py, dt, pv, qv, fv, &x, qj.as_ref(), tau_out)
            }
            _ => {
                let x = read_joint::<7>(py, m, c, j, j_dot, q_dot)?;
                let qj = read_joint_positions::<7>(py, q_joint)?;
                self.robot_step::<7>(py, dt, pv, qv, fv, &x, qj.as_ref(), tau_out)
            }
        }
    }

    /// Rest posture (n,) rad for the null-space spring of :meth:`step_robot` (stiffness
    /// ``Params.null_space_stiffness``); used when ``step_robot`` gets ``q_joint``.
    /// ``None`` removes it.
    #[pyo3(signature = (q_rest=None))]
    fn set_null_space_posture(
        &mut self,
        py: Python<'_>,
        q_rest: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let Some(obj) = q_rest else {
            self.posture = None;
            return Ok(());
        };
        let n = obj.len().map_err(|_| {
            shape_error(
                py,
                format!(
                    "`q_rest` must be a 1-D array of 6 or 7 values, got {}",
                    type_name(obj)
                ),
            )
        })?;
        if n != 6 && n != 7 {
            return Err(shape_error(
                py,
                format!("`q_rest` must have 6 or 7 entries, got {n}"),
            ));
        }
        let mut a = [0.0; 7];
        read_vec(py, obj, "q_rest", &mut a[..n])?;
        if let Some((i, v)) = a[..n]
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && v.abs() <= 100.0))
        {
            return Err(to_py(
                py,
                core::Error::NonFinite {
                    argument: "q_rest",
                    index: i,
                    value: *v,
                },
            ));
        }
        self.posture = Some((a, n));
        Ok(())
    }

    /// Per-joint torque and torque-rate limits applied by :meth:`step_robot` (off by
    /// default): ``max_torque`` (n,) N m and ``max_rate`` (n,) N m/s, e.g. 1000 N m/s at
    /// 1 kHz as on common torque-controlled arms; ``inf`` switches a bound off. ``None``
    /// for both removes the limits. ``n`` must be 6 or 7 (the arm's joints).
    #[pyo3(signature = (max_torque=None, max_rate=None))]
    fn set_torque_limits(
        &mut self,
        py: Python<'_>,
        max_torque: Option<&Bound<'_, PyAny>>,
        max_rate: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let (Some(mt), Some(mr)) = (max_torque, max_rate) else {
            if max_torque.is_none() && max_rate.is_none() {
                self.limiter6 = None;
                self.limiter7 = None;
                return Ok(());
            }
            return Err(raise(
                py,
                "InvalidArgumentError",
                "give both `max_torque` and `max_rate` (or neither)".into(),
            ));
        };
        let n = mt.len().map_err(|_| {
            shape_error(
                py,
                format!(
                    "`max_torque` must be a 1-D array of 6 or 7 values, got {}",
                    type_name(mt)
                ),
            )
        })?;
        match n {
            6 => {
                let mut a = [0.0; 6];
                let mut b = [0.0; 6];
                read_vec(py, mt, "max_torque", &mut a)?;
                read_vec(py, mr, "max_rate", &mut b)?;
                self.limiter6 = Some(
                    core::taskspace::TorqueLimiter::new(SVector::from(a), SVector::from(b))
                        .map_err(|e| to_py(py, e))?,
                );
                self.limiter7 = None;
            }
            7 => {
                let mut a = [0.0; 7];
                let mut b = [0.0; 7];
                read_vec(py, mt, "max_torque", &mut a)?;
                read_vec(py, mr, "max_rate", &mut b)?;
                self.limiter7 = Some(
                    core::taskspace::TorqueLimiter::new(SVector::from(a), SVector::from(b))
                        .map_err(|e| to_py(py, e))?,
                );
                self.limiter6 = None;
            }
            _ => {
                return Err(shape_error(
                    py,
                    format!("`max_torque` must have 6 or 7 entries, got {n}"),
                ))
            }
        }
        Ok(())
    }

    /// True when the last :meth:`step_robot` clipped a torque.
    #[getter]
    fn torque_clipped(&self) -> bool {
        self.last_clipped
    }

    /// ``J_bar^T (tau_applied - tau_commanded)`` (6,) of the last :meth:`step_robot`: the
    /// task-space wrench the torque limits removed (zero without clipping).
    #[getter]
    fn clip_wrench<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.last_clip.as_slice())
    }

    /// ``J_bar^T tau`` (6,) with the ``J_bar`` of the last :meth:`step_robot`: the
    /// task-space wrench equivalent to the joint torque ``tau`` (n,). With ``out`` (a
    /// writable float64 (6,) array) the wrench is written there and ``None`` returned.
    #[pyo3(signature = (tau, out=None))]
    fn task_force<'py>(
        &self,
        py: Python<'py>,
        tau: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let f: Vector6<f64> = match (&self.last_ts6, &self.last_ts7) {
            (Some(_), _) => {
                let mut t = SVector::<f64, 6>::zeros();
                read_vec(py, tau, "tau", t.as_mut_slice())?;
                self.task_force_of(&t)
            }
            (None, Some(_)) => {
                let mut t = SVector::<f64, 7>::zeros();
                read_vec(py, tau, "tau", t.as_mut_slice())?;
                self.task_force_of(&t)
            }
            (None, None) => {
                return Err(raise(
                    py,
                    "StateError",
                    "`task_force` needs a previous step_robot() call".into(),
                ));
            }
        };
        match out {
            Some(o) => {
                write_out(py, o, "out", f.as_slice())?;
                Ok(None)
            }
            None => Ok(Some(arr1(py, f.as_slice()))),
        }
    }

    /// The task-space wrench the dynamics model of the last :meth:`step_robot` does not
    /// explain over the plant's step that followed it (the closed loop's energy
    /// bookkeeping; ``progauto.sim``):
    ///
    /// ``F_u = J_bar^T (M (q_dot_next - q_dot) / dt + C q_dot - tau - applied - constraint)``
    ///
    /// with ``M``, ``C``, ``q_dot`` and the applied torque ``tau`` (after the torque
    /// limits; gravity compensation excluded, as it cancels against the model's ``g``)
    /// those :meth:`step_robot` used, ``q_dot_next`` (n,) the velocity after the plant's
    /// step, ``dt`` the step's length, ``applied`` and ``constraint`` (n,) optional further
    /// generalised forces the plant applied (e.g. MuJoCo's ``qfrc_applied`` and
    /// ``qfrc_constraint`` of the arm's dofs). Written into ``out`` (6,) when given, else
    /// returned. Valid for a plant step driven by that step_robot's ``tau_out`` plus the
    /// model's own gravity torque (then ``g`` cancels); ``dt`` is that plant step's
    /// length (after lost cycles it differs from the ``dt`` step_robot got). Like
    /// :meth:`task_force`, it refers to the last step_robot, also across :meth:`reset`.
    #[pyo3(signature = (q_dot_next, dt, applied=None, constraint=None, out=None))]
    fn unmodelled_wrench<'py>(
        &self,
        py: Python<'py>,
        q_dot_next: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = dt_from_py)] dt: f64,
        applied: Option<&Bound<'py, PyAny>>,
        constraint: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        core_check_dt(py, dt)?;
        let lj = &self.last_joint;
        let no_step = || {
            raise(
                py,
                "StateError",
                "`unmodelled_wrench` needs a previous step_robot() call".into(),
            )
        };
        // `robot_step` sets the task space and `last_joint` together: N from the former.
        let n = match (&self.last_ts6, &self.last_ts7) {
            (Some(_), _) => 6,
            (None, Some(_)) => 7,
            (None, None) => return Err(no_step()),
        };
        debug_assert_eq!(lj.n, n);
        let mut qn = [0.0; 7];
        read_vec(py, q_dot_next, "q_dot_next", &mut qn[..n])?;
        core::error::check_finite("q_dot_next", &qn[..n]).map_err(|e| to_py(py, e))?;
        // A force not given is zero.
        let mut other = [[0.0; 7]; 2];
        for ((arg, name), dst) in [(applied, "applied"), (constraint, "constraint")]
            .into_iter()
            .zip(other.iter_mut())
        {
            if let Some(a) = arg {
                read_vec(py, a, name, &mut dst[..n])?;
                core::error::check_finite(name, &dst[..n]).map_err(|e| to_py(py, e))?;
            }
        }
        let f = self.unmodelled_of(&qn, dt, &other);
        match out {
            Some(o) => {
                write_out(py, o, "out", f.as_slice())?;
                Ok(None)
            }
            None => Ok(Some(arr1(py, f.as_slice()))),
        }
    }

    /// The record of the last step (fresh arrays).
    fn last_record(&self) -> PyStepRecord {
        PyStepRecord {
            o: *self.inner.last_output(),
            singular: self.singular,
        }
    }

    /// Writes every signal of the last step into the caller-owned float64 array ``buf``
    /// of length ``signal_length()``, in the order of ``SIGNALS``.
    fn record_into(&mut self, py: Python<'_>, buf: &Bound<'_, PyAny>) -> PyResult<()> {
        let o = *self.inner.last_output();
        let mut scratch = std::mem::take(&mut self.scratch);
        pack(&o, self.singular, &mut scratch);
        let r = write_out(py, buf, "buf", &scratch);
        self.scratch = scratch;
        r
    }

    /// Starts teaching a task cycle of ``n_segments`` segments.
    #[pyo3(signature = (n_segments, gripper_closed=false))]
    fn start_teaching(
        &mut self,
        py: Python<'_>,
        #[pyo3(from_py_with = n_segments_from_py)] n_segments: usize,
        #[pyo3(from_py_with = gripper_from_py)] gripper_closed: bool,
    ) -> PyResult<()> {
        self.inner
            .start_teaching(n_segments, gripper_closed)
            .map_err(|e| to_py(py, e))
    }

    /// Starts autonomous execution of a loaded skill.
    fn start_autonomous(&mut self, py: Python<'_>) -> PyResult<()> {
        self.inner.start_autonomous().map_err(|e| to_py(py, e))
    }

    /// The person's cue: ends the current segment and toggles the gripper.
    fn cue(&mut self, py: Python<'_>) -> PyResult<()> {
        self.inner.cue().map_err(|e| to_py(py, e))
    }

    /// Throws away the demonstration in progress (the segment restarts here).
    fn discard(&mut self, py: Python<'_>) -> PyResult<()> {
        self.inner.discard().map_err(|e| to_py(py, e))
    }

    /// Holds the current reference pose.
    fn stop(&mut self, py: Python<'_>) -> PyResult<()> {
        self.inner.stop().map_err(|e| to_py(py, e))
    }

    /// Continues after :meth:`stop`.
    fn resume(&mut self, py: Python<'_>) -> PyResult<()> {
        self.inner.resume().map_err(|e| to_py(py, e))
    }

    /// Back to Idle, forgetting the skill, kappa and the tank.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Fits the pending demonstration (between cycles; releases the GIL). Returns the
    /// segment index fitted, or None.
    fn fit_pending(&mut self, py: Python<'_>) -> PyResult<Option<usize>> {
        let inner = &mut self.inner;
        py.detach(|| inner.fit_pending()).map_err(|e| to_py(py, e))
    }

    /// Sets the payload tare subtracted from every ``f_h`` (6,).
    fn set_payload_tare(&mut self, py: Python<'_>, tare: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = vec6(py, tare, "tare")?;
        self.inner.set_payload_tare(&t).map_err(|e| to_py(py, e))
    }

    /// The payload tare (6,).
    #[getter]
    fn payload_tare<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.inner.payload_tare().as_slice())
    }

    /// The learned skill as JSON text.
    fn skill_json(&self) -> String {
        self.inner.skill().to_json()
    }

    /// Loads a skill from JSON text (only in Idle).
    fn load_skill_json(
        &mut self,
        py: Python<'_>,
        #[pyo3(from_py_with = text_from_py)] text: String,
    ) -> PyResult<()> {
        let skill = core::Skill::from_json(&text).map_err(|e| to_py(py, e))?;
        self.inner.load_skill(skill).map_err(|e| to_py(py, e))
    }

    /// Saves the learned skill to a JSON file at ``path``.
    fn save_skill(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = path_from_py)] path: std::path::PathBuf,
    ) -> PyResult<()> {
        std::fs::write(&path, self.inner.skill().to_json()).map_err(|e| {
            raise(
                py,
                "SkillFileError",
                format!("cannot write skill file {}: {e}", path.display()),
            )
        })
    }

    /// Loads a skill from a JSON file (only in Idle).
    fn load_skill(
        &mut self,
        py: Python<'_>,
        #[pyo3(from_py_with = path_from_py)] path: std::path::PathBuf,
    ) -> PyResult<()> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            raise(
                py,
                "SkillFileError",
                format!("cannot read skill file {}: {e}", path.display()),
            )
        })?;
        let skill = core::Skill::from_json(&text).map_err(|e| to_py(py, e))?;
        self.inner.load_skill(skill).map_err(|e| to_py(py, e))
    }

    /// The DMP of segment ``index``, or None if not fitted yet.
    fn segment_dmp(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = index_from_py)] index: usize,
    ) -> PyResult<Option<PyDmp>> {
        let skill = self.inner.skill();
        let seg = skill.segments.get(index).ok_or_else(|| {
            to_py(
                py,
                core::Error::SegmentOutOfRange {
                    index,
                    count: skill.segments.len(),
                },
            )
        })?;
        Ok(seg.dmp.clone().map(|dmp| {
            let state = dmp.start_state(Vector3::from(dmp.start_p), Vector4::from(dmp.start_q));
            PyDmp { dmp, state }
        }))
    }

    /// The parameters.
    #[getter]
    fn params(&self) -> PyParams {
        PyParams {
            inner: self.inner.params().clone(),
        }
    }

    /// Supervisor state name.
    #[getter]
    fn mode(&self) -> &'static str {
        mode_name(self.inner.mode())
    }

    /// kappa.
    #[getter]
    fn kappa(&self) -> f64 {
        self.inner.kappa()
    }

    /// Tank level x_t, J.
    #[getter]
    fn tank_level(&self) -> f64 {
        self.inner.tank_level()
    }

    /// Gripper command (True = closed).
    #[getter]
    fn gripper_closed(&self) -> bool {
        self.inner.gripper_closed()
    }

    /// A finished segment waits for :meth:`fit_pending`.
    #[getter]
    fn has_pending_fit(&self) -> bool {
        self.inner.last_output().fit_pending
    }

    /// Current segment index.
    #[getter]
    fn segment(&self) -> usize {
        self.inner.last_output().segment
    }

    /// Task cycles completed since teaching started.
    #[getter]
    fn cycle(&self) -> usize {
        self.inner.last_output().cycle
    }

    /// The robot moves by itself (mode Autonomous or Dwell): the light a person sees.
    #[getter]
    fn autonomous(&self) -> bool {
        matches!(self.inner.mode(), Mode::Autonomous | Mode::Dwell)
    }

    /// Number of segments in the task cycle.
    #[getter]
    fn n_segments(&self) -> usize {
        self.inner.n_segments()
    }

    /// A text fingerprint of the whole internal state (for tests that a rejected call
    /// changed nothing).
    fn state_fingerprint(&self) -> String {
        format!("{:?}", self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(mode={}, kappa={:.4}, tank_level={:.4})",
            mode_name(self.inner.mode()),
            self.inner.kappa(),
            self.inner.tank_level()
        )
    }
}

// ---------------------------------------------------------------- core functions

/// Theorem 1 terms at a state, from the core's own law: returns a dict with ``storage``,
/// ``dv_dt``, ``bound``, ``kinetic``, ``potential``, ``tank``, ``beta_r`` and ``f_tau``.
#[pyfunction]
#[pyo3(signature = (*, lambda_x, c_x, x_err, q_e, v_err, kappa, x_t, f_h, v_pd, a_pd, params=None))]
#[allow(clippy::too_many_arguments)]
fn storage_rate<'py>(
    py: Python<'py>,
    lambda_x: &Bound<'py, PyAny>,
    c_x: &Bound<'py, PyAny>,
    x_err: &Bound<'py, PyAny>,
    q_e: &Bound<'py, PyAny>,
    v_err: &Bound<'py, PyAny>,
    kappa: &Bound<'py, PyAny>,
    x_t: &Bound<'py, PyAny>,
    f_h: &Bound<'py, PyAny>,
    v_pd: &Bound<'py, PyAny>,
    a_pd: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_or_default(params, py)?;
    let lambda = mat6(py, lambda_x, "lambda_x")?;
    let c = mat6(py, c_x, "c_x")?;
    let x_err = vec6(py, x_err, "x_err")?;
    let q_e = vec4(py, q_e, "q_e")?;
    let v_err = vec6(py, v_err, "v_err")?;
    let kappa = f64_arg(py, kappa, "kappa")?;
    let x_t = f64_arg(py, x_t, "x_t")?;
    let f_h = vec6(py, f_h, "f_h")?;
    let v_pd = vec6(py, v_pd, "v_pd")?;
    let a_pd = vec6(py, a_pd, "a_pd")?;
    // The same checks as the controller's measurement (finite, Lambda_x symmetric positive
    // definite; the core names them `lambda`, `c_x`) and the state's invariants.
    let m = Measurement {
        p: Vector3::zeros(),
        q: core::quaternion::identity(),
        v: Vector6::zeros(),
        f_h: Vector6::zeros(),
        lambda,
        c_x: c,
    };
    core::controller::check_measurement(1e-3, &m).map_err(|e| to_py(py, e))?;
    check_finite_arg(py, "x_err", x_err.as_slice())?;
    core::quaternion::check_unit("q_e", &q_e).map_err(|e| to_py(py, e))?;
    check_finite_arg(py, "v_err", v_err.as_slice())?;
    check_finite_arg(py, "f_h", f_h.as_slice())?;
    check_finite_arg(py, "v_pd", v_pd.as_slice())?;
    check_finite_arg(py, "a_pd", a_pd.as_slice())?;
    check_finite_arg(py, "kappa", &[kappa])?;
    check_finite_arg(py, "x_t", &[x_t])?;
    if !(0.0..=1.0).contains(&kappa) {
        return Err(raise(
            py,
            "InvalidArgumentError",
            format!("`kappa` must be in [0, 1], got {kappa}"),
        ));
    }
    if !(0.0..=p.x_bar).contains(&x_t) {
        return Err(raise(
            py,
            "InvalidArgumentError",
            format!("`x_t` must be in [0, x_bar = {}], got {x_t}", p.x_bar),
        ));
    }
    let r = core::passivity::storage_rate(
        &p, &lambda, &c, &x_err, &q_e, &v_err, kappa, x_t, &f_h, &v_pd, &a_pd,
    );
    let scalars = [r.storage, r.dv_dt, r.bound, r.kinetic];
    let more = [r.potential, r.tank, r.beta_r];
    if !all_finite(&[&scalars[..], &more[..], r.f_tau.as_slice()]) {
        return Err(overflow(
            py,
            "storage_rate",
            "lambda_x, c_x, x_err, v_err, f_h, v_pd, a_pd",
        ));
    }
    let d = PyDict::new(py);
    d.set_item("storage", r.storage)?;
    d.set_item("dv_dt", r.dv_dt)?;
    d.set_item("bound", r.bound)?;
    d.set_item("kinetic", r.kinetic)?;
    d.set_item("potential", r.potential)?;
    d.set_item("tank", r.tank)?;
    d.set_item("beta_r", r.beta_r)?;
    d.set_item("f_tau", arr1(py, r.f_tau.as_slice()))?;
    Ok(d)
}

/// Orientation error (10)-(11) ``Q * Q_d^-1`` with ``eta_e >= 0``.
#[pyfunction]
fn quaternion_error<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    q_d: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let a = vec4(py, q, "q")?;
    let b = vec4(py, q_d, "q_d")?;
    core::quaternion::check_unit("q", &a).map_err(|e| to_py(py, e))?;
    core::quaternion::check_unit("q_d", &b).map_err(|e| to_py(py, e))?;
    Ok(arr1(py, core::quaternion::error(&a, &b).as_slice()))
}

/// Total length of the array written by ``Controller.record_into``.
#[pyfunction]
fn signal_length() -> usize {
    signal_len()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<PyDmp>()?;
    m.add_class::<PyController>()?;
    m.add_class::<PyStepRecord>()?;
    m.add_class::<PyTaskSpace>()?;
    m.add_class::<native_dynamics::PyPinocchioTerms>()?;
    m.add_class::<loop_kernel::PyLoopKernel>()?;
    m.add_class::<person::PyHandImpedance>()?;
    m.add_class::<person::PyPathSampler>()?;
    m.add_class::<person::PyOperatorCore>()?;
    m.add_function(wrap_pyfunction!(person::_set_blas_dgemv, m)?)?;
    m.add_function(wrap_pyfunction!(person::_blas_dgemv_set, m)?)?;
    m.add_function(wrap_pyfunction!(person::_gemv, m)?)?;
    m.add("NATIVE_DYNAMICS", native_dynamics::NATIVE_DYNAMICS)?;
    m.add_function(wrap_pyfunction!(task_space, m)?)?;
    m.add_function(wrap_pyfunction!(loop_kernel::wrist_wrench, m)?)?;
    m.add_function(wrap_pyfunction!(storage_rate, m)?)?;
    m.add_function(wrap_pyfunction!(quaternion_error, m)?)?;
    m.add_function(wrap_pyfunction!(signal_length, m)?)?;
    let signals: Vec<(&str, usize)> = SIGNALS.to_vec();
    m.add("SIGNALS", signals)?;
    m.add(
        "MODES",
        vec!["Idle", "Free", "Guided", "Autonomous", "Dwell", "Stopped"],
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
