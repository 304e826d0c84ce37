//! Rotation conversions at the wire boundary: Vicon Euler XYZ (R = Rx·Ry·Rz) and row-major 3×3
//! matrices to and from [`Quat`]. Pure functions, no allocation.

use crate::body::Quat;

/// Largest deviation from orthonormality (max |RᵀR − I| entry, or |det − 1|) a wire rotation matrix
/// may have before it is refused.
pub const ORTHO_TOL: f64 = 1e-4;

/// Quaternion of R = Rx(rx)·Ry(ry)·Rz(rz), angles in radians (Vicon Tracker "Euler XYZ").
pub fn quat_from_euler_xyz(rx: f64, ry: f64, rz: f64) -> Quat {
    let (sx, cx) = (rx * 0.5).sin_cos();
    let (sy, cy) = (ry * 0.5).sin_cos();
    let (sz, cz) = (rz * 0.5).sin_cos();
    let qx = Quat {
        w: cx,
        x: sx,
        y: 0.0,
        z: 0.0,
    };
    let qy = Quat {
        w: cy,
        x: 0.0,
        y: sy,
        z: 0.0,
    };
    let qz = Quat {
        w: cz,
        x: 0.0,
        y: 0.0,
        z: sz,
    };
    qx.compose(qy).compose(qz).normalized()
}

/// Euler XYZ angles (rx, ry, rz) with R = Rx·Ry·Rz; ry in [−π/2, π/2]. Inverse of
/// [`quat_from_euler_xyz`] away from gimbal lock.
pub fn euler_xyz_from_quat(q: Quat) -> [f64; 3] {
    let m = matrix_from_quat(q);
    let [r00, r01, r02, _r10, _r11, r12, _r20, _r21, r22] = m;
    let ry = r02.clamp(-1.0, 1.0).asin();
    let rx = (-r12).atan2(r22);
    let rz = (-r01).atan2(r00);
    [rx, ry, rz]
}

/// Row-major rotation matrix of a unit quaternion.
pub fn matrix_from_quat(q: Quat) -> [f64; 9] {
    let Quat { w, x, y, z } = q;
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

/// Quaternion of a row-major rotation matrix (Shoemake's method); `None` when an entry is not
/// finite or the matrix is not orthonormal with determinant +1 within [`ORTHO_TOL`].
pub fn quat_from_matrix(m: &[f64; 9]) -> Option<Quat> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let [a, b, c, d, e, f, g, h, i] = *m;
    // Orthonormality: rows unit length and mutually orthogonal, det = +1.
    let r0 = [a, b, c];
    let r1 = [d, e, f];
    let r2 = [g, h, i];
    let dot = |p: [f64; 3], q: [f64; 3]| p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
    let checks = [
        dot(r0, r0) - 1.0,
        dot(r1, r1) - 1.0,
        dot(r2, r2) - 1.0,
        dot(r0, r1),
        dot(r0, r2),
        dot(r1, r2),
        a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) - 1.0,
    ];
    if checks.iter().any(|v| v.abs() > ORTHO_TOL) {
        return None;
    }
    let tr = a + e + i;
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        Quat {
            w: 0.25 * s,
            x: (h - f) / s,
            y: (c - g) / s,
            z: (d - b) / s,
        }
    } else if a > e && a > i {
        let s = (1.0 + a - e - i).sqrt() * 2.0;
        Quat {
            w: (h - f) / s,
            x: 0.25 * s,
            y: (b + d) / s,
            z: (c + g) / s,
        }
    } else if e > i {
        let s = (1.0 + e - a - i).sqrt() * 2.0;
        Quat {
            w: (c - g) / s,
            x: (b + d) / s,
            y: 0.25 * s,
            z: (f + h) / s,
        }
    } else {
        let s = (1.0 + i - a - e).sqrt() * 2.0;
        Quat {
            w: (d - b) / s,
            x: (c + g) / s,
            y: (f + h) / s,
            z: 0.25 * s,
        }
    };
    Some(q.normalized())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn yaw_90_about_z() {
        let q = quat_from_euler_xyz(0.0, 0.0, FRAC_PI_2);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q.w - h).abs() < 1e-12 && (q.z - h).abs() < 1e-12);
        // R maps body x to world y.
        let m = matrix_from_quat(q);
        assert!((m[3] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn xyz_order_is_rx_ry_rz() {
        // Compare against explicit matrix product Rx·Ry·Rz.
        let (a, b, c) = (0.3_f64, -0.4_f64, 1.1_f64);
        let rx = [1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos()];
        let ry = [b.cos(), 0.0, b.sin(), 0.0, 1.0, 0.0, -b.sin(), 0.0, b.cos()];
        let rz = [c.cos(), -c.sin(), 0.0, c.sin(), c.cos(), 0.0, 0.0, 0.0, 1.0];
        let mm = |p: [f64; 9], q: [f64; 9]| {
            let mut r = [0.0; 9];
            for i in 0..3 {
                for j in 0..3 {
                    r[i * 3 + j] = (0..3).map(|k| p[i * 3 + k] * q[k * 3 + j]).sum();
                }
            }
            r
        };
        let m = mm(mm(rx, ry), rz);
        let q1 = quat_from_euler_xyz(a, b, c);
        let q2 = quat_from_matrix(&m).unwrap();
        assert!(q1.angle_to(q2) < 1e-9);
        let e = euler_xyz_from_quat(q1);
        assert!((e[0] - a).abs() < 1e-9 && (e[1] - b).abs() < 1e-9 && (e[2] - c).abs() < 1e-9);
    }

    #[test]
    fn non_orthonormal_refused() {
        let m = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.1];
        assert!(quat_from_matrix(&m).is_none());
        let refl = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0];
        assert!(quat_from_matrix(&refl).is_none());
        assert!(quat_from_matrix(&[f64::NAN; 9]).is_none());
    }
}
