//! The wrist force/torque sensor's model without noise or filter
//! (`progauto.plant.Plant.wrist_wrench`, whose docstring states the model):
//!
//! `w = w_P + w_obj - w_tare`, with `w_obj = [m g; (c - p) x m g]` the held object's
//! weight (mass m, centre of mass c, tool point p) and `w_tare` the same for the tared
//! payload (mass m_t, centre of mass `R c_ee` from the tool point at the current pose).
//!
//! The same arithmetic in the same order as the Python (progauto.sim's native loop must
//! give the Python loop's numbers to the last bit; tests/test_native_loop.py).

/// The payload the sensor sees: the held object (centre of mass in world axes and mass),
/// if any, and the tare (mass and centre of mass in the tool frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Payload {
    pub held: Option<([f64; 3], f64)>,
    pub tare_mass: f64,
    pub tare_com_tool: [f64; 3],
}

/// The sensor's reading `[f (N); m (N m)]` at the tool point, world axes: the person's
/// wrench `w_person`, the tool point `p`, the tool's rotation `r` (row-major 3 x 3, tool
/// to world) and gravity `g`.
pub fn wrench(
    w_person: &[f64; 6],
    p: &[f64; 3],
    r: &[f64; 9],
    g: &[f64; 3],
    load: &Payload,
) -> [f64; 6] {
    let tare = load.tare_mass;
    if load.held.is_none() && tare == 0.0 {
        return *w_person;
    }
    let [px, py, pz] = *p;
    let [gx, gy, gz] = *g;
    let mut m_held = 0.0;
    let (mut rx, mut ry, mut rz) = (0.0, 0.0, 0.0);
    if let Some((c, mass)) = load.held {
        m_held = mass;
        rx = c[0] - px;
        ry = c[1] - py;
        rz = c[2] - pz;
    }
    // The held object's weight at r, less the tared payload's at R c_ee: one force
    // (m_held - m_tare) g and the moment of each about the tool point.
    let (mut mx, mut my, mut mz) = (m_held * rx, m_held * ry, m_held * rz);
    if tare != 0.0 {
        let [ex, ey, ez] = load.tare_com_tool;
        mx -= tare * (r[0] * ex + r[1] * ey + r[2] * ez);
        my -= tare * (r[3] * ex + r[4] * ey + r[5] * ez);
        mz -= tare * (r[6] * ex + r[7] * ey + r[8] * ez);
    }
    let dm = m_held - tare;
    // sum of m_i (r_i x g) = (sum m_i r_i) x g
    let (f0, f1, f2) = (dm * gx, dm * gy, dm * gz);
    let (t0, t1, t2) = (my * gz - mz * gy, mz * gx - mx * gz, mx * gy - my * gx);
    let a = w_person;
    [
        a[0] + f0,
        a[1] + f1,
        a[2] + f2,
        a[3] + t0,
        a[4] + t1,
        a[5] + t2,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: [f64; 3] = [0.0, 0.0, -9.81];

    #[test]
    fn without_a_payload_it_reads_the_person() {
        let w = [1.0, -2.0, 3.0, 0.1, 0.2, -0.3];
        let none = Payload {
            held: None,
            tare_mass: 0.0,
            tare_com_tool: [0.0; 3],
        };
        assert_eq!(
            wrench(
                &w,
                &[0.5, 0.0, 0.3],
                &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                &G,
                &none
            ),
            w
        );
    }

    #[test]
    fn a_held_object_weighs_and_its_tare_cancels_it() {
        let p = [0.5, 0.1, 0.3];
        // Tool rotated 90 deg about z; the object 2 cm along the tool's x, 0.1 kg.
        let r = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let c = [p[0], p[1] + 0.02, p[2]];
        let held = Payload {
            held: Some((c, 0.1)),
            tare_mass: 0.0,
            tare_com_tool: [0.0; 3],
        };
        let w = wrench(&[0.0; 6], &p, &r, &G, &held);
        assert!((w[2] + 0.981).abs() < 1e-12);
        // moment (c - p) x m g = (0, 0.02, 0) x (0, 0, -0.981) = (-0.01962, 0, 0)
        assert!(
            (w[3] + 0.01962).abs() < 1e-12 && w[4].abs() < 1e-12 && w[5].abs() < 1e-12,
            "{w:?}"
        );
        let tared = Payload {
            tare_mass: 0.1,
            tare_com_tool: [0.02, 0.0, 0.0],
            ..held
        };
        let w = wrench(&[0.0; 6], &p, &r, &G, &tared);
        assert!(w.iter().all(|v| v.abs() < 1e-12), "{w:?}");
    }
}
