//! `_HandImpedance`: the per-step arithmetic of the simulated person's hand
//! (`progauto.operator.Operator._impedance`), natively. Not the method (that is
//! progauto-core); a speed kernel of the simulation's person, private to
//! `progauto.operator`, which documents the model (OperatorParams, DESIGN.md) and keeps
//! every piece of the person's state. This is its only implementation: the Python side
//! samples the intended trajectory (a numpy dot) and the filter coefficients, and passes
//! the state in and takes the new state back.
//!
//! The arithmetic is the Python code's, operation for operation (no fused multiply-add;
//! `sqrt`, `sin`, `cos`, `atan2` from the same libm as CPython's `math`), so the person's
//! wrench is the same to the last bit as before the port: tests/test_operator.py checks
//! it against the Python it replaced at arbitrary states, and five whole runs were equal
//! when it was written (the README's tables were measured with the Python arithmetic).
//! Where the Python raised ZeroDivisionError (a zero `yield_time_s` or reference speed,
//! which OperatorParams rejects), this gives inf or NaN.

use pyo3::prelude::*;

fn smooth01(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    }
}

/// Rotation vector of a unit quaternion `(w, a, b, c)`, `w >= 0` after the sign choice.
fn rotvec(w: f64, a: f64, b: f64, c: f64) -> (f64, f64, f64, f64, f64, f64, f64) {
    let (w, a, b, c) = if w < 0.0 {
        (-w, -a, -b, -c)
    } else {
        (w, a, b, c)
    };
    let n = (a * a + b * b + c * c).sqrt();
    let k = if n < 1e-9 {
        2.0 / w
    } else {
        2.0 * n.atan2(w) / n
    };
    (k * a, k * b, k * c, w, a, b, c)
}

/// The hand's constants (OperatorParams), fixed for an operator.
#[pyclass(module = "progauto._core", name = "_HandImpedance", frozen)]
pub struct PyHandImpedance {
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
        }
    }

    /// One step: the sample `S` of the intended trajectory at path time `s`
    /// (`(pix, piy, piz, aw, ax, ay, az, vix, viy, viz, wix, wiy, wiz)`), the rest window
    /// `(rest_t1, rest_t2)`, the yield gain `g`, the filter coefficients `al` and
    /// `alpha_p`, the pace `r`, `adapt_pace` (guiding with the pace on), the yield
    /// filters' states `yp` and `yr`, and the robot's pose and twist. Returns
    /// `(F (3), tau (3), yp (3), yr (3), r, o (3), Y (3))`: the wrench, the new filter
    /// states and pace, and the hand target's offsets (`Operator.hand_target`).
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
        yp: (f64, f64, f64),
        yr: (f64, f64, f64),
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
        let [pix, piy, piz, aw, ax, ay, az, vix, viy, viz, wix, wiy, wiz] = sample;
        let ty = self.ty;

        // Interior rests (rest_yield): h c added to the projectors' identity share at rest.
        let hc = if s <= rest_t1 {
            self.rest_yield
        } else if s < rest_t2 {
            self.rest_yield * (1.0 - smooth01((s - rest_t1) / (rest_t2 - rest_t1)))
        } else {
            0.0
        };

        // --- translation: yield across the intended velocity,
        // P = (s2e I - v v^T) / (s2 + v_ref^2) with s2e = s2 + h c v_ref^2
        let (ex, ey, ez) = (px - pix, py - piy, pz - piz);
        let s2 = vix * vix + viy * viy + viz * viz;
        let den = 1.0 / (s2 + self.vref2);
        let s2e = s2 + hc * self.vref2;
        let d = (vix * ex + viy * ey + viz * ez) * g;
        let tx = (s2e * g * ex - vix * d) * den;
        let ty_ = (s2e * g * ey - viy * d) * den;
        let tz = (s2e * g * ez - viz * d) * den;
        let (mut yx, mut yy, mut yz) = yp;
        yx += al * (tx - yx);
        yy += al * (ty_ - yy);
        yz += al * (tz - yz);
        let yp_new = (yx, yy, yz);
        let d = vix * yx + viy * yy + viz * yz;
        let ox = (s2e * yx - vix * d) * den;
        let oy = (s2e * yy - viy * d) * den;
        let oz = (s2e * yz - viz * d) * den;
        let (ux, uy, uz) = ((tx - yx) / ty, (ty_ - yy) / ty, (tz - yz) / ty); // dy/dt
        let d = vix * ux + viy * uy + viz * uz;
        let (k, dd) = (self.k, self.d);
        let fx = k * (pix + ox - px) + dd * (r * vix + (s2e * ux - vix * d) * den - vx);
        let fy = k * (piy + oy - py) + dd * (r * viy + (s2e * uy - viy * d) * den - vy);
        let fz = k * (piz + oz - pz) + dd * (r * viz + (s2e * uz - viz * d) * den - vz);
        let mut r_new = r;
        if adapt_pace {
            // Pace target from the force the robot exerts on the hand (-F) along the
            // intended velocity (1 at intended speeds below v_ref).
            let rt = if s2 > self.vref2 {
                let rt = 1.0 - (fx * vix + fy * viy + fz * viz) * self.inv_pace_f / s2.sqrt();
                if rt < self.pace_lo {
                    self.pace_lo
                } else if rt > self.pace_hi {
                    self.pace_hi
                } else {
                    rt
                }
            } else {
                1.0
            };
            r_new = r + alpha_p * (rt - r);
        }

        // --- orientation: q_e = Q_i * Q^-1 (w >= 0), r_e = rotvec(q_e) = -(deviation)
        let ew = aw * qw + ax * qx + ay * qy + az * qz;
        let ea = -aw * qx + ax * qw - ay * qz + az * qy;
        let eb = -aw * qy + ax * qz + ay * qw - az * qx;
        let ec = -aw * qz - ax * qy + ay * qx + az * qw;
        let (mut rx, mut ry, mut rz, ew, ea, eb, ec) = rotvec(ew, ea, eb, ec);
        let w2 = wix * wix + wiy * wiy + wiz * wiz;
        let rden = 1.0 / (w2 + self.wref2);
        let w2e = w2 + hc * self.wref2;
        // yield target g * P_omega * (-r_e); P_omega = (w2e I - w w^T) / (|w|^2 + w_ref^2)
        let d = (wix * rx + wiy * ry + wiz * rz) * g;
        let w2g = w2e * g;
        let tx = (wix * d - w2g * rx) * rden;
        let ty_ = (wiy * d - w2g * ry) * rden;
        let tz = (wiz * d - w2g * rz) * rden;
        let (mut yx, mut yy, mut yz) = yr;
        yx += al * (tx - yx);
        yy += al * (ty_ - yy);
        yz += al * (tz - yz);
        let yr_new = (yx, yy, yz);
        let d = wix * yx + wiy * yy + wiz * yz;
        let big_yx = (w2e * yx - wix * d) * rden;
        let big_yy = (w2e * yy - wiy * d) * rden;
        let big_yz = (w2e * yz - wiz * d) * rden;
        let th2 = big_yx * big_yx + big_yy * big_yy + big_yz * big_yz;
        if th2 > 1e-18 {
            // Q_h * Q^-1 = exp(Y) * q_e
            let th = th2.sqrt();
            let cw = (0.5 * th).cos();
            let sk = (0.5 * th).sin() / th;
            let (bx, by, bz) = (sk * big_yx, sk * big_yy, sk * big_yz);
            let hw = cw * ew - bx * ea - by * eb - bz * ec;
            let ha = cw * ea + bx * ew + by * ec - bz * eb;
            let hb = cw * eb - bx * ec + by * ew + bz * ea;
            let hq = cw * ec + bx * eb - by * ea + bz * ew;
            let (a, b, c, ..) = rotvec(hw, ha, hb, hq);
            rx = a;
            ry = b;
            rz = c;
        }
        let (ux, uy, uz) = ((tx - yx) / ty, (ty_ - yy) / ty, (tz - yz) / ty);
        let d = wix * ux + wiy * uy + wiz * uz;
        let (kr, dr) = (self.kr, self.dr);
        let t_x = kr * rx + dr * (r * wix + (w2e * ux - wix * d) * rden - wx);
        let t_y = kr * ry + dr * (r * wiy + (w2e * uy - wiy * d) * rden - wy);
        let t_z = kr * rz + dr * (r * wiz + (w2e * uz - wiz * d) * rden - wz);
        [
            fx, fy, fz, t_x, t_y, t_z, yp_new.0, yp_new.1, yp_new.2, yr_new.0, yr_new.1, yr_new.2,
            r_new, ox, oy, oz, big_yx, big_yy, big_yz,
        ]
    }
}
