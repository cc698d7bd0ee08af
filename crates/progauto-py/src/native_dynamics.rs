//! `PinocchioTerms`: the controller's dynamics terms from Pinocchio's C++ API
//! (`cpp/pinocchio_terms.cpp`, compiled by build.rs), one call per step. The model is
//! described by `progauto.dynamics` from Pinocchio's Python model; no formulas here.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::{check_finite_arg, raise, read_vec, shape_error};

/// Whether this build has the native path (the C++ headers were found by build.rs).
pub const NATIVE_DYNAMICS: bool = cfg!(native_dynamics);

#[cfg(native_dynamics)]
mod ffi {
    use std::os::raw::{c_char, c_void};

    extern "C" {
        #[allow(clippy::too_many_arguments)]
        pub fn pa_pin_new(
            njoints: i32,
            parents: *const i32,
            kinds: *const i32,
            axes: *const f64,
            placements: *const f64,
            inertias: *const f64,
            armature: *const f64,
            frame_joint: i32,
            frame_placement: *const f64,
            gravity: *const f64,
            err: *mut c_char,
            errlen: usize,
        ) -> *mut c_void;
        pub fn pa_pin_free(handle: *mut c_void);
        pub fn pa_pin_nv(handle: *const c_void) -> i32;
        #[allow(clippy::too_many_arguments)]
        pub fn pa_pin_compute(
            handle: *mut c_void,
            q: *const f64,
            qd: *const f64,
            m: *mut f64,
            c: *mut f64,
            g: *mut f64,
            j: *mut f64,
            jdot: *mut f64,
            p: *mut f64,
            quat: *mut f64,
        );
        pub fn pa_pin_reset_sign(handle: *mut c_void);
    }
}

/// The C++ object (Pinocchio's Model and Data). Owned by one `PinocchioTerms`, used only
/// through `&mut self` with the GIL held; it has no thread affinity.
struct Handle(*mut std::os::raw::c_void);

// SAFETY: the C++ object is plain data (Model, Data, two matrices) with no thread-local
// state; PyO3 gives `&mut` access to one thread at a time.
unsafe impl Send for Handle {}
unsafe impl Sync for Handle {}

impl Drop for Handle {
    fn drop(&mut self) {
        #[cfg(native_dynamics)]
        if !self.0.is_null() {
            // SAFETY: a handle from pa_pin_new, freed once.
            unsafe { ffi::pa_pin_free(self.0) };
        }
    }
}

/// Pinocchio's rigid-body terms of a serial arm of 1-DoF joints, computed by Pinocchio's
/// C++ algorithms in one call (``progauto.dynamics.Dynamics`` builds it from its Pinocchio
/// model and checks that both agree; use that class).
///
/// Args (per joint i = 1..n, Pinocchio's order): ``parents`` (n,) the parent joint (0 the
/// universe); ``kinds`` (n,) 0-2 RX/RY/RZ, 3 RevoluteUnaligned, 4-6 PX/PY/PZ, 7
/// PrismaticUnaligned; ``axes`` (3 n,) the axis of the unaligned kinds (ignored for the
/// others); ``placements`` (12 n,) each joint's placement in its parent, the rotation
/// row-major then the translation (m); ``inertias`` (13 n,) mass (kg), centre of mass (3,
/// m) and rotational inertia about it (9, row-major, kg m^2); ``armature`` (n,) (kg m^2);
/// ``frame_joint`` the tool frame's joint; ``frame_placement`` (12,) its placement in that
/// joint; ``gravity`` (6,) the spatial gravity ``[linear (m/s^2); angular]``.
///
/// :meth:`compute` fills the arrays ``M``, ``C``, ``g``, ``J``, ``Jdot``, ``p``, ``quat``
/// (the same objects on every call), as :class:`progauto.dynamics.DynamicsTerms` defines
/// them.
#[pyclass(module = "progauto._core", name = "PinocchioTerms")]
pub struct PyPinocchioTerms {
    handle: Handle,
    n: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    m: Py<PyArray2<f64>>,
    c: Py<PyArray2<f64>>,
    g: Py<PyArray1<f64>>,
    j: Py<PyArray2<f64>>,
    jdot: Py<PyArray2<f64>>,
    p: Py<PyArray1<f64>>,
    quat: Py<PyArray1<f64>>,
}

fn read_n(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let mut v = vec![0.0; n];
    read_vec(py, obj, name, &mut v)?;
    Ok(v)
}

#[pymethods]
impl PyPinocchioTerms {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        parents: Vec<i32>,
        kinds: Vec<i32>,
        axes: &Bound<'_, PyAny>,
        placements: &Bound<'_, PyAny>,
        inertias: &Bound<'_, PyAny>,
        armature: &Bound<'_, PyAny>,
        frame_joint: i32,
        frame_placement: &Bound<'_, PyAny>,
        gravity: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let n = parents.len();
        if n == 0 || kinds.len() != n {
            return Err(shape_error(
                py,
                format!(
                    "`parents` and `kinds` must have the same length n >= 1, got {} and {}",
                    n,
                    kinds.len()
                ),
            ));
        }
        let axes = read_n(py, axes, "axes", 3 * n)?;
        let placements = read_n(py, placements, "placements", 12 * n)?;
        let inertias = read_n(py, inertias, "inertias", 13 * n)?;
        let armature = read_n(py, armature, "armature", n)?;
        let frame_placement = read_n(py, frame_placement, "frame_placement", 12)?;
        let gravity = read_n(py, gravity, "gravity", 6)?;
        let handle = Self::make(
            py,
            &parents,
            &kinds,
            &axes,
            &placements,
            &inertias,
            &armature,
            frame_joint,
            &frame_placement,
            &gravity,
        )?;
        Ok(Self {
            handle,
            n,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            m: PyArray2::zeros(py, [n, n], false).unbind(),
            c: PyArray2::zeros(py, [n, n], false).unbind(),
            g: PyArray1::zeros(py, n, false).unbind(),
            j: PyArray2::zeros(py, [6, n], false).unbind(),
            jdot: PyArray2::zeros(py, [6, n], false).unbind(),
            p: PyArray1::zeros(py, 3, false).unbind(),
            quat: PyArray1::from_slice(py, &[1.0, 0.0, 0.0, 0.0]).unbind(),
        })
    }

    /// Number of joints (velocities).
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// Updates every term at ``(q, qd)`` (rad, rad/s; (n,) each): one pass of
    /// ``computeJointJacobiansTimeVariation``, ``updateFramePlacement``, ``crba``,
    /// ``computeCoriolisMatrix``, ``computeGeneralizedGravity`` and the frame Jacobians in
    /// ``LOCAL_WORLD_ALIGNED``. Writes the arrays in place; returns None.
    fn compute(
        &mut self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        read_vec(py, q, "q", &mut self.q)?;
        read_vec(py, qd, "qd", &mut self.qd)?;
        check_finite_arg(py, "q", &self.q)?;
        check_finite_arg(py, "qd", &self.qd)?;
        self.run(py)
    }

    /// Forgets the quaternion's sign preference: the next :meth:`compute` takes Eigen's
    /// sign, later ones stay continuous with it.
    fn reset_sign(&mut self) {
        #[cfg(native_dynamics)]
        // SAFETY: a live handle.
        unsafe {
            ffi::pa_pin_reset_sign(self.handle.0)
        };
    }

    /// Joint-space inertia incl. armature (n, n), symmetric.
    #[getter(M)]
    fn m_arr<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.m.bind(py).clone()
    }
    /// Coriolis/centrifugal matrix (n, n).
    #[getter(C)]
    fn c_arr<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.c.bind(py).clone()
    }
    /// Gravity torque (n,).
    #[getter]
    fn g<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.g.bind(py).clone()
    }
    /// Tool-point Jacobian (6, n), ``[linear; angular]``, world-aligned.
    #[getter(J)]
    fn j_arr<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.j.bind(py).clone()
    }
    /// Its time derivative along ``qd`` (6, n).
    #[getter(Jdot)]
    fn jdot_arr<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.jdot.bind(py).clone()
    }
    /// Tool-point position (3,), m.
    #[getter]
    fn p<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.p.bind(py).clone()
    }
    /// Tool orientation ``[w, x, y, z]`` (4,).
    #[getter]
    fn quat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.quat.bind(py).clone()
    }
}

/// Read-only views of a `PinocchioTerms`' outputs (row-major), for `loop_kernel`.
pub(crate) struct TermsView<'a> {
    pub m: &'a [f64],
    pub c: &'a [f64],
    pub g: &'a [f64],
    pub j: &'a [f64],
    pub jdot: &'a [f64],
    pub p: &'a [f64],
    pub quat: &'a [f64],
}

impl PyPinocchioTerms {
    /// Number of joints.
    pub(crate) fn joints(&self) -> usize {
        self.n
    }

    /// `compute` from slices of n numbers (the loop kernel's MuJoCo state).
    pub(crate) fn compute_slices(&mut self, py: Python<'_>, q: &[f64], qd: &[f64]) -> PyResult<()> {
        self.q.copy_from_slice(&q[..self.n]);
        self.qd.copy_from_slice(&qd[..self.n]);
        check_finite_arg(py, "q", &self.q)?;
        check_finite_arg(py, "qd", &self.qd)?;
        self.run(py)
    }

    /// The outputs of the last `compute`, checked intact as in `run`.
    pub(crate) fn arrays<'a>(&'a self, py: Python<'a>) -> PyResult<TermsView<'a>> {
        self.check_intact(py)?;
        // SAFETY: the GIL is held while the views live (`py`); the arrays are this
        // object's, C-contiguous float64 of the lengths just checked, and nothing writes
        // them while `&self` is borrowed (`run` needs `&mut self`).
        unsafe {
            Ok(TermsView {
                m: self.m.bind(py).as_slice()?,
                c: self.c.bind(py).as_slice()?,
                g: self.g.bind(py).as_slice()?,
                j: self.j.bind(py).as_slice()?,
                jdot: self.jdot.bind(py).as_slice()?,
                p: self.p.bind(py).as_slice()?,
                quat: self.quat.bind(py).as_slice()?,
            })
        }
    }

    fn check_intact(&self, py: Python<'_>) -> PyResult<()> {
        let n = self.n;
        let intact = [
            (self.m.bind(py).as_untyped(), n * n),
            (self.c.bind(py).as_untyped(), n * n),
            (self.g.bind(py).as_untyped(), n),
            (self.j.bind(py).as_untyped(), 6 * n),
            (self.jdot.bind(py).as_untyped(), 6 * n),
            (self.p.bind(py).as_untyped(), 3),
            (self.quat.bind(py).as_untyped(), 4),
        ]
        .iter()
        .all(|(a, len)| a.len() == *len && a.is_c_contiguous());
        if !intact {
            return Err(raise(
                py,
                "StateError",
                "PinocchioTerms: an output array was resized or replaced by a view".into(),
            ));
        }
        Ok(())
    }

    #[cfg(native_dynamics)]
    #[allow(clippy::too_many_arguments)]
    fn make(
        py: Python<'_>,
        parents: &[i32],
        kinds: &[i32],
        axes: &[f64],
        placements: &[f64],
        inertias: &[f64],
        armature: &[f64],
        frame_joint: i32,
        frame_placement: &[f64],
        gravity: &[f64],
    ) -> PyResult<Handle> {
        let mut err = [0 as std::os::raw::c_char; 512];
        // SAFETY: every slice has the length pa_pin_new reads (checked by read_n above);
        // err is writable for its length.
        let h = unsafe {
            ffi::pa_pin_new(
                parents.len() as i32,
                parents.as_ptr(),
                kinds.as_ptr(),
                axes.as_ptr(),
                placements.as_ptr(),
                inertias.as_ptr(),
                armature.as_ptr(),
                frame_joint,
                frame_placement.as_ptr(),
                gravity.as_ptr(),
                err.as_mut_ptr(),
                err.len(),
            )
        };
        if h.is_null() {
            // SAFETY: pa_pin_new wrote a NUL-terminated message (snprintf).
            let msg = unsafe { std::ffi::CStr::from_ptr(err.as_ptr()) }
                .to_string_lossy()
                .into_owned();
            return Err(raise(
                py,
                "InvalidArgumentError",
                format!("PinocchioTerms: {msg}"),
            ));
        }
        // SAFETY: a live handle.
        let nv = unsafe { ffi::pa_pin_nv(h) } as usize;
        let handle = Handle(h);
        if nv != parents.len() {
            return Err(raise(
                py,
                "InvalidArgumentError",
                format!(
                    "PinocchioTerms: model has {nv} velocities for {} joints",
                    parents.len()
                ),
            ));
        }
        Ok(handle)
    }

    #[cfg(not(native_dynamics))]
    #[allow(clippy::too_many_arguments)]
    fn make(
        py: Python<'_>,
        _parents: &[i32],
        _kinds: &[i32],
        _axes: &[f64],
        _placements: &[f64],
        _inertias: &[f64],
        _armature: &[f64],
        _frame_joint: i32,
        _frame_placement: &[f64],
        _gravity: &[f64],
    ) -> PyResult<Handle> {
        Err(raise(
            py,
            "StateError",
            "PinocchioTerms: this build has no native dynamics path (Pinocchio's C++ headers \
             were not found at build time; see crates/progauto-py/build.rs)"
                .into(),
        ))
    }

    #[cfg(native_dynamics)]
    fn run(&mut self, py: Python<'_>) -> PyResult<()> {
        let (m, c, g, j, jdot, p, quat) = (
            self.m.bind(py),
            self.c.bind(py),
            self.g.bind(py),
            self.j.bind(py),
            self.jdot.bind(py),
            self.p.bind(py),
            self.quat.bind(py),
        );
        // The arrays are this object's, but a caller can still resize one in place
        // (`ndarray.resize(refcheck=False)`): checked on every call, a few ns each.
        self.check_intact(py)?;
        // SAFETY: the GIL is held for the whole call; the seven arrays are C-contiguous
        // float64 of the lengths checked above, and pa_pin_compute writes exactly n n,
        // n n, n, 6 n, 6 n, 3 and 4 numbers into them and reads n from q and qd.
        unsafe {
            ffi::pa_pin_compute(
                self.handle.0,
                self.q.as_ptr(),
                self.qd.as_ptr(),
                m.data(),
                c.data(),
                g.data(),
                j.data(),
                jdot.data(),
                p.data(),
                quat.data(),
            );
        }
        Ok(())
    }

    #[cfg(not(native_dynamics))]
    fn run(&mut self, _py: Python<'_>) -> PyResult<()> {
        Ok(())
    }
}
