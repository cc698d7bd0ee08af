//! The simulated person's hand: the per-step arithmetic of the impedance with yielding and
//! pace ([`crate::operator`] calls it each step), operation for operation the Python
//! `Operator._impedance` it replaced (no fused multiply-add; `sqrt`, `sin`, `cos`, `atan2`
//! from the same libm as CPython's `math`), so the person's wrench is the same to the last
//! bit (tests/test_operator.py compares it with that Python at arbitrary states). The
//! model and its parameters are documented in python/progauto/operator.py.
//!
//! Translation: the yield target `y` follows `g P (p - p_i)` with the time constant
//! `T_y` (`P = (s2e I - v_i v_i^T) / (|v_i|^2 + v_ref^2)`, `s2e = |v_i|^2 + h_c v_ref^2`,
//! `h_c` the rest yield); the hand target is `p_h = p_i + P y` and
//! `F = K (p_h - p) + D (r v_i + P y' - p')`. Rotation: the same with the rotation vector
//! of `Q_i Q^-1` and `Q_h = exp(P_w y_r) Q_i`. The pace `r` relaxes toward
//! `1 - F.v_i / (|v_i| F_pace)`, clamped.

/// The hand's constants (OperatorParams).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandConstants {
    /// Translational stiffness K (N/m) and damping D (N s/m).
    pub k: f64,
    pub d: f64,
    /// Rotational stiffness (N m/rad) and damping (N m s/rad).
    pub kr: f64,
    pub dr: f64,
    /// Yield time constant T_y (s).
    pub ty: f64,
    /// Squared reference speeds of the yield projectors, (m/s)^2 and (rad/s)^2.
    pub vref2: f64,
    pub wref2: f64,
    /// The yield added at interior rests (h_c at full rest).
    pub rest_yield: f64,
    /// 1 / pace force (1/N); 0 when the pace is fixed.
    pub inv_pace_f: f64,
    /// Pace bounds.
    pub pace_lo: f64,
    pub pace_hi: f64,
}

/// The step's inputs besides the constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandInput {
    /// The intended trajectory at path time `s`:
    /// `(pix, piy, piz, aw, ax, ay, az, vix, viy, viz, wix, wiy, wiz)`.
    pub sample: [f64; 13],
    pub s: f64,
    /// The interior rest's window: full rest yield up to `rest_t1`, none from `rest_t2`.
    pub rest_t1: f64,
    pub rest_t2: f64,
    /// Yield gain (0 while the person insists).
    pub g: f64,
    /// Filter coefficients of the yield (`1 - exp(-dt / T_y)`) and of the pace.
    pub al: f64,
    pub alpha_p: f64,
    /// Pace and whether it adapts this step.
    pub r: f64,
    pub adapt_pace: bool,
    /// The yield filters' states (translation, rotation).
    pub yp: [f64; 3],
    pub yr: [f64; 3],
    /// The robot's pose `p`, `Q = [w, x, y, z]` and twist `[v; omega]`.
    pub p: [f64; 3],
    pub q: [f64; 4],
    pub v: [f64; 6],
}

/// `operator._smooth01`: the quintic smoothstep on [0, 1], 0 below, 1 above.
pub(crate) fn smooth01(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    }
}

/// Rotation vector of a unit quaternion `(w, a, b, c)` after the sign choice `w >= 0`;
/// also the sign-chosen quaternion.
#[allow(clippy::type_complexity)]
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

/// One step. Returns `(F (3), tau (3), yp (3), yr (3), r, o (3), Y (3))`: the wrench on
/// the robot, the new filter states and pace, and the hand target's offsets.
pub fn wrench(c: &HandConstants, x: &HandInput) -> [f64; 19] {
    let HandInput {
        sample,
        s,
        rest_t1,
        rest_t2,
        g,
        al,
        alpha_p,
        r,
        adapt_pace,
        ..
    } = *x;
    let (yp, yr) = ((x.yp[0], x.yp[1], x.yp[2]), (x.yr[0], x.yr[1], x.yr[2]));
    let [px, py, pz] = x.p;
    let [qw, qx, qy, qz] = x.q;
    let [vx, vy, vz, wx, wy, wz] = x.v;
    let [pix, piy, piz, aw, ax, ay, az, vix, viy, viz, wix, wiy, wiz] = sample;
    let ty = c.ty;

    // Interior rests (rest_yield): h c added to the projectors' identity share at rest.
    let hc = if s <= rest_t1 {
        c.rest_yield
    } else if s < rest_t2 {
        c.rest_yield * (1.0 - smooth01((s - rest_t1) / (rest_t2 - rest_t1)))
    } else {
        0.0
    };

    // --- translation: yield across the intended velocity,
    // P = (s2e I - v v^T) / (s2 + v_ref^2) with s2e = s2 + h c v_ref^2
    let (ex, ey, ez) = (px - pix, py - piy, pz - piz);
    let s2 = vix * vix + viy * viy + viz * viz;
    let den = 1.0 / (s2 + c.vref2);
    let s2e = s2 + hc * c.vref2;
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
    let (k, dd) = (c.k, c.d);
    let fx = k * (pix + ox - px) + dd * (r * vix + (s2e * ux - vix * d) * den - vx);
    let fy = k * (piy + oy - py) + dd * (r * viy + (s2e * uy - viy * d) * den - vy);
    let fz = k * (piz + oz - pz) + dd * (r * viz + (s2e * uz - viz * d) * den - vz);
    let mut r_new = r;
    if adapt_pace {
        // Pace target from the force the robot exerts on the hand (-F) along the
        // intended velocity (1 at intended speeds below v_ref).
        let rt = if s2 > c.vref2 {
            let rt = 1.0 - (fx * vix + fy * viy + fz * viz) * c.inv_pace_f / s2.sqrt();
            if rt < c.pace_lo {
                c.pace_lo
            } else if rt > c.pace_hi {
                c.pace_hi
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
    let rden = 1.0 / (w2 + c.wref2);
    let w2e = w2 + hc * c.wref2;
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
    let (kr, dr) = (c.kr, c.dr);
    let t_x = kr * rx + dr * (r * wix + (w2e * ux - wix * d) * rden - wx);
    let t_y = kr * ry + dr * (r * wiy + (w2e * uy - wiy * d) * rden - wy);
    let t_z = kr * rz + dr * (r * wiz + (w2e * uz - wiz * d) * rden - wz);
    [
        fx, fy, fz, t_x, t_y, t_z, yp_new.0, yp_new.1, yp_new.2, yr_new.0, yr_new.1, yr_new.2,
        r_new, ox, oy, oz, big_yx, big_yy, big_yz,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn constants() -> HandConstants {
        HandConstants {
            k: 200.0,
            d: 25.0,
            kr: 3.0,
            dr: 0.2,
            ty: 0.2,
            vref2: 0.05 * 0.05,
            wref2: 0.2 * 0.2,
            rest_yield: 0.0,
            inv_pace_f: 0.0,
            pace_lo: 0.5,
            pace_hi: 1.5,
        }
    }

    fn at_rest(p: [f64; 3], q: [f64; 4]) -> HandInput {
        HandInput {
            sample: [
                p[0], p[1], p[2], q[0], q[1], q[2], q[3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            ],
            s: 1.0,
            rest_t1: f64::NEG_INFINITY,
            rest_t2: f64::NEG_INFINITY,
            g: 0.0,
            al: 0.005,
            alpha_p: 0.0,
            r: 1.0,
            adapt_pace: false,
            yp: [0.0; 3],
            yr: [0.0; 3],
            p,
            q,
            v: [0.0; 6],
        }
    }

    #[test]
    fn on_the_intended_pose_at_rest_the_hand_pushes_nothing() {
        let q = [0.0, 0.0, 1.0, 0.0];
        let out = wrench(&constants(), &at_rest([0.5, -0.2, 0.3], q));
        assert!(out[..6].iter().all(|f| *f == 0.0), "{out:?}");
        assert_eq!(out[12], 1.0);
    }

    #[test]
    fn without_yield_it_is_a_spring_and_a_damper() {
        let c = constants();
        let q = [1.0, 0.0, 0.0, 0.0];
        let mut x = at_rest([0.0; 3], q);
        x.p = [0.01, -0.02, 0.005];
        x.v = [0.1, 0.0, 0.0, 0.0, 0.0, 0.2];
        let out = wrench(&c, &x);
        for i in 0..3 {
            let want = -c.k * x.p[i] - c.d * x.v[i];
            assert!((out[i] - want).abs() < 1e-12, "{i}: {} {want}", out[i]);
        }
        // Rotation: only the damper (no orientation error); q and -q alike.
        assert!((out[5] + c.dr * 0.2).abs() < 1e-12);
        x.q = [-1.0, 0.0, 0.0, 0.0];
        assert_eq!(wrench(&c, &x)[..6], out[..6]);
    }

    #[test]
    fn the_rest_window_fades_smoothly() {
        assert_eq!(smooth01(-1.0), 0.0);
        assert_eq!(smooth01(0.0), 0.0);
        assert_eq!(smooth01(1.0), 1.0);
        assert_eq!(smooth01(0.5), 0.5);
    }
}
