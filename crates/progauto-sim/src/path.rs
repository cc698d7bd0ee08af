//! The simulated person's intended trajectory at one instant
//! (`progauto.trajectory.MinJerkPath.sample`): the minimum-jerk path's quintic pieces,
//! evaluated per step in plain floats.
//!
//! A path of `n` intervals keeps, per interval `k`, a (12, 6) row-major matrix `M_k` that
//! maps the powers `(1, tau, tau^2, ..., tau^5)` of the time into the interval to the six
//! channels (position, rotation vector `phi` relative to the interval's base orientation
//! `B_k`) and their first derivatives, the base `B_k`, and the via times. The pose is
//! `Q = exp(phi) B_k`; the angular velocity `omega = phi' + a (phi x phi') + b phi x (phi
//! x phi')` with `a = (1 - cos th) / th^2`, `b = (th - sin th) / th^3` (the left Jacobian
//! of SO(3)), their series below `th = 1e-4`. Outside `[t0, t1]` the end poses hold with
//! zero twist.
//!
//! The matrix-vector product is the caller's ([`Gemv`]): python/progauto passes numpy's
//! own BLAS `dgemv`, so the sample is the one numpy's `M_k.dot` gives, to the last bit; the
//! rest is the Python it replaced, operation for operation (no fused multiply-add; `sqrt`,
//! `sin`, `cos` from the same libm as CPython's `math`).

/// `y = M x` for a row-major `(rows, cols)` matrix `M`.
pub trait Gemv {
    fn gemv(&self, rows: usize, cols: usize, m: &[f64], x: &[f64], y: &mut [f64]);
}

/// Plain row-by-row sums, left to right: the same values as any BLAS up to rounding.
pub struct PlainGemv;

impl Gemv for PlainGemv {
    fn gemv(&self, rows: usize, cols: usize, m: &[f64], x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(rows) {
            let mut s = 0.0;
            for j in 0..cols {
                s += m[i * cols + j] * x[j];
            }
            *yi = s;
        }
    }
}

/// One instant: `(px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz)`.
pub type Sample = [f64; 13];

/// A minimum-jerk path's pieces (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Path {
    times: Vec<f64>,
    mats: Vec<[f64; 72]>,
    bases: Vec<[f64; 4]>,
    start: Sample,
    end: Sample,
    end_position: [f64; 3],
    stop_at_via: bool,
    last_k: usize,
}

/// Why a path's arrays were refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PathError(pub String);

impl Path {
    /// A path from its via times (`n + 1`, strictly increasing), the `n` row-major (12, 6)
    /// matrices (`72 n` numbers), the `n` base quaternions `[w, x, y, z]` (`4 n`), the last
    /// via position and whether the path stops at its vias (`MinJerkPath.stop_at_via`).
    pub fn new<G: Gemv>(
        times: &[f64],
        mats: &[f64],
        bases: &[f64],
        end_position: [f64; 3],
        stop_at_via: bool,
        gemv: &G,
    ) -> Result<Self, PathError> {
        let mut p = Self::default();
        p.set(times, mats, bases, end_position, stop_at_via, gemv)?;
        Ok(p)
    }

    /// As [`Path::new`], into this path's buffers.
    pub fn set<G: Gemv>(
        &mut self,
        times: &[f64],
        mats: &[f64],
        bases: &[f64],
        end_position: [f64; 3],
        stop_at_via: bool,
        gemv: &G,
    ) -> Result<(), PathError> {
        let n1 = times.len();
        if n1 < 2 {
            return Err(PathError(format!("times: need at least 2, got {n1}")));
        }
        let n = n1 - 1;
        if mats.len() != 72 * n || bases.len() != 4 * n {
            return Err(PathError(format!(
                "expected {} matrix and {} base entries for {n} intervals, got {} and {}",
                72 * n,
                4 * n,
                mats.len(),
                bases.len()
            )));
        }
        if times
            .windows(2)
            .any(|w| w[0] >= w[1] || w[0].is_nan() || w[1].is_nan())
            || !times.iter().all(|t| t.is_finite())
        {
            return Err(PathError(
                "times: must be finite and strictly increasing".into(),
            ));
        }
        if !mats.iter().chain(bases).all(|x| x.is_finite()) {
            return Err(PathError("matrices and bases must be finite".into()));
        }
        self.times.clear();
        self.times.extend_from_slice(times);
        self.mats.clear();
        self.mats.extend(
            mats.chunks_exact(72)
                .map(|c| <[f64; 72]>::try_from(c).unwrap_or([0.0; 72])),
        );
        self.bases.clear();
        self.bases
            .extend(bases.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]));
        self.last_k = 0;
        self.end_position = end_position;
        self.stop_at_via = stop_at_via;
        let mut end = self.piece(n - 1, times[n] - times[n - 1], gemv);
        end[7..].fill(0.0);
        let mut start = self.piece(0, 0.0, gemv);
        start[7..].fill(0.0);
        self.end = end;
        self.start = start;
        Ok(())
    }

    /// Start and end times (s).
    pub fn t0(&self) -> f64 {
        self.times.first().copied().unwrap_or(0.0)
    }
    pub fn t1(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }
    /// The via times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }
    /// The last via position (m), as given.
    pub fn end_position(&self) -> [f64; 3] {
        self.end_position
    }
    pub fn stop_at_via(&self) -> bool {
        self.stop_at_via
    }

    /// The path at time `t` (s).
    pub fn sample<G: Gemv>(&mut self, t: f64, gemv: &G) -> Sample {
        let times = &self.times;
        if times.len() < 2 || t >= self.t1() {
            return self.end;
        }
        if t < times[0] {
            return self.start;
        }
        let mut k = self.last_k;
        if !(times[k] <= t && t < times[k + 1]) {
            // bisect.bisect_right(times, t) - 1; kept in range for a NaN t (whose sample
            // is NaN: the binding refuses it).
            k = times
                .partition_point(|&x| x <= t)
                .saturating_sub(1)
                .min(times.len() - 2);
            self.last_k = k;
        }
        self.piece(k, t - times[k], gemv)
    }

    fn piece<G: Gemv>(&self, k: usize, tau: f64, gemv: &G) -> Sample {
        let t2 = tau * tau;
        let x = [1.0, tau, t2, t2 * tau, t2 * t2, t2 * t2 * tau];
        let mut y = [0.0; 12];
        gemv.gemv(12, 6, &self.mats[k], &x, &mut y);
        let [px, py, pz, f0, f1, f2, vx, vy, vz, g0, g1, g2] = y;
        let [bw, bx, by, bz] = self.bases[k];
        let th2 = f0 * f0 + f1 * f1 + f2 * f2;
        if th2 == 0.0 && g0 == 0.0 && g1 == 0.0 && g2 == 0.0 {
            return [px, py, pz, bw, bx, by, bz, vx, vy, vz, 0.0, 0.0, 0.0];
        }
        let th = th2.sqrt();
        let (kq, cw, a, b);
        if th < 1e-4 {
            kq = 0.5 - th2 / 48.0;
            cw = 1.0 - th2 / 8.0;
            a = 0.5 - th2 / 24.0;
            b = 1.0 / 6.0 - th2 / 120.0;
        } else {
            kq = (0.5 * th).sin() / th;
            cw = (0.5 * th).cos();
            a = (1.0 - th.cos()) / th2;
            b = (th - th.sin()) / (th2 * th);
        }
        let (ew, ex, ey, ez) = (cw, kq * f0, kq * f1, kq * f2);
        let qw = ew * bw - ex * bx - ey * by - ez * bz;
        let qx = ew * bx + ex * bw + ey * bz - ez * by;
        let qy = ew * by - ex * bz + ey * bw + ez * bx;
        let qz = ew * bz + ex * by - ey * bx + ez * bw;
        let c1x = f1 * g2 - f2 * g1;
        let c1y = f2 * g0 - f0 * g2;
        let c1z = f0 * g1 - f1 * g0;
        let c2x = f1 * c1z - f2 * c1y;
        let c2y = f2 * c1x - f0 * c1z;
        let c2z = f0 * c1y - f1 * c1x;
        [
            px,
            py,
            pz,
            qw,
            qx,
            qy,
            qz,
            vx,
            vy,
            vz,
            g0 + a * c1x + b * c2x,
            g1 + a * c1y + b * c2y,
            g2 + a * c1z + b * c2z,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight 1 m move along x in 1 s (p = tau^3 (10 - 15 tau + 6 tau^2)) with a
    /// rotation about z by 0.5 rad on the same profile.
    fn line() -> Path {
        let mut m = [0.0; 72];
        let prof = [0.0, 0.0, 0.0, 10.0, -15.0, 6.0];
        for j in 0..6 {
            m[j] = prof[j]; // px
            m[5 * 6 + j] = 0.5 * prof[j]; // phi_z
        }
        for j in 0..5 {
            m[6 * 6 + j] = prof[j + 1] * (j + 1) as f64; // vx
            m[11 * 6 + j] = 0.5 * prof[j + 1] * (j + 1) as f64; // phi_z'
        }
        Path::new(
            &[0.0, 1.0],
            &m,
            &[1.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            false,
            &PlainGemv,
        )
        .expect("valid")
    }

    #[test]
    fn ends_hold_and_midpoint_is_the_profile() {
        let mut p = line();
        let s = p.sample(0.5, &PlainGemv);
        assert!((s[0] - 0.5).abs() < 1e-15);
        // Rotation about z by 0.25 rad: Q = (cos 0.125, 0, 0, sin 0.125).
        assert!((s[3] - 0.125f64.cos()).abs() < 1e-15 && (s[6] - 0.125f64.sin()).abs() < 1e-15);
        // Peak speed of the profile, 1.875 m/s; omega_z = phi_z' (phi parallel to phi').
        assert!((s[7] - 1.875).abs() < 1e-12 && (s[12] - 0.5 * 1.875).abs() < 1e-12);
        let e = p.sample(2.0, &PlainGemv);
        assert!((e[0] - 1.0).abs() < 1e-15 && e[7..].iter().all(|&x| x == 0.0));
        let b = p.sample(-1.0, &PlainGemv);
        assert_eq!(&b[..7], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        assert!(b[7..].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn quaternion_stays_unit_and_bad_arrays_are_refused() {
        let mut p = line();
        for i in 0..=100 {
            let s = p.sample(i as f64 * 0.01, &PlainGemv);
            let n = s[3] * s[3] + s[4] * s[4] + s[5] * s[5] + s[6] * s[6];
            assert!((n - 1.0).abs() < 1e-12, "{n}");
        }
        assert!(Path::new(&[0.0], &[], &[], [0.0; 3], false, &PlainGemv).is_err());
        assert!(Path::new(
            &[0.0, 1.0],
            &[0.0; 71],
            &[1.0, 0.0, 0.0, 0.0],
            [0.0; 3],
            false,
            &PlainGemv
        )
        .is_err());
        assert!(Path::new(
            &[1.0, 1.0],
            &[0.0; 72],
            &[1.0, 0.0, 0.0, 0.0],
            [0.0; 3],
            false,
            &PlainGemv
        )
        .is_err());
    }
}
