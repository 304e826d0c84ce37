//! Unit quaternions ([`Quat`], x/y/z/w order as the firmware's `quaternion_t`) and the
//! firmware's 32-bit "smallest three" compression ([`CompressedQuat`], `quatcompress.h`),
//! used by full-state setpoints and packed external poses.

/// A quaternion in the firmware's order q0..q3 = x, y, z, w (w is the scalar part).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    /// x (i) component.
    pub x: f32,
    /// y (j) component.
    pub y: f32,
    /// z (k) component.
    pub z: f32,
    /// w (scalar) component.
    pub w: f32,
}

impl Quat {
    /// The identity rotation (0, 0, 0, 1).
    pub const IDENTITY: Quat = Quat {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// A pure yaw rotation about +z (counter-clockwise-positive, radians).
    pub fn from_yaw_rad(yaw_rad: f32) -> Quat {
        let h = 0.5 * yaw_rad;
        Quat {
            x: 0.0,
            y: 0.0,
            z: h.sin(),
            w: h.cos(),
        }
    }

    fn to_array(self) -> [f32; 4] {
        [self.x, self.y, self.z, self.w]
    }
}

/// Full scale of each of the three small components: 1/√2.
const SMALL_MAX: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// A quaternion packed into 32 bits: bits 31-30 = index of the dropped largest component,
/// then three {sign, 9-bit magnitude} fields for the others in increasing index order
/// (first remaining component in bits 29-20). The wire is this `u32`, little-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CompressedQuat(pub u32);

impl CompressedQuat {
    /// The identity, `0xC0000000`.
    pub const IDENTITY: CompressedQuat = CompressedQuat(0xC000_0000);

    /// Compress `q` exactly as §4.6.4: normalise first (as cflib does; the firmware assumes
    /// unit input), largest |component| dropped (ties to the lower index), the sign of the
    /// whole quaternion flipped if that component is negative, magnitudes rounded half up.
    /// A zero or non-finite input is encoded without normalising (never panics).
    pub fn compress(q: Quat) -> CompressedQuat {
        let mut v = q.to_array().map(f64::from);
        let norm = v.iter().map(|c| c * c).sum::<f64>().sqrt();
        if norm.is_finite() && norm > 0.0 {
            v = v.map(|c| c / norm);
        }
        let mut largest = 0usize;
        let mut largest_abs = f64::NEG_INFINITY;
        for (i, c) in v.iter().enumerate() {
            if c.abs() > largest_abs {
                largest = i;
                largest_abs = c.abs();
            }
        }
        let negate = v.get(largest).is_some_and(|&c| c < 0.0);
        let mut comp = largest as u32;
        for (i, &c) in v.iter().enumerate() {
            if i == largest {
                continue;
            }
            let negbit = u32::from((c < 0.0) ^ negate);
            let mag = (511.0 * c.abs() / SMALL_MAX + 0.5)
                .floor()
                .clamp(0.0, 511.0) as u32;
            comp = (comp << 10) | (negbit << 9) | mag;
        }
        CompressedQuat(comp)
    }

    /// Decompress as the firmware does: magnitudes mag/511·(1/√2), the dropped component
    /// recovered as √(1 − Σ others²) (clamped at 0), always non-negative.
    pub fn decompress(self) -> Quat {
        let largest = (self.0 >> 30) as usize;
        let mut q = [0f32; 4];
        let mut bits = self.0;
        let mut sum_sq = 0f32;
        for (i, slot) in q.iter_mut().enumerate().rev() {
            if i == largest {
                continue;
            }
            let mag = (bits & 0x1FF) as f32;
            let neg = (bits >> 9) & 1 == 1;
            bits >>= 10;
            let val = mag * (SMALL_MAX as f32) / 511.0;
            *slot = if neg { -val } else { val };
            sum_sq += val * val;
        }
        if let Some(slot) = q.get_mut(largest) {
            *slot = (1.0 - sum_sq).max(0.0).sqrt();
        }
        let [x, y, z, w] = q;
        Quat { x, y, z, w }
    }
}

/// The identity.
impl Default for CompressedQuat {
    fn default() -> Self {
        CompressedQuat::IDENTITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doc_examples() {
        // §4.6.4 examples, computed with cflib 0.1.34's compress_quaternion.
        assert_eq!(CompressedQuat::compress(Quat::IDENTITY).0, 0xC000_0000);
        // Yaw +90°: cflib's f64 cos(π/4) is one ulp above sin(π/4), so w is the largest.
        // With an exact f32 tie the lower index (z) wins instead: 0x800001FF, same rotation.
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let w = f32::from_bits(s.to_bits() + 1);
        let c = |z, w| {
            CompressedQuat::compress(Quat {
                x: 0.0,
                y: 0.0,
                z,
                w,
            })
            .0
        };
        assert_eq!(c(s, w), 0xC000_01FF);
        assert_eq!(c(s, s), 0x8000_01FF);
        let q = Quat {
            x: 0.0,
            y: 0.0,
            z: -0.382_683_4,
            w: 0.923_879_5,
        };
        assert_eq!(CompressedQuat::compress(q).0, 0xC000_0315);
        let q = Quat {
            x: 0.1,
            y: -0.2,
            z: 0.3,
            w: 0.9,
        };
        assert_eq!(CompressedQuat::compress(q).0, 0xC4AA_50DE);
    }

    #[test]
    fn decompress_close() {
        let q = Quat {
            x: 0.1,
            y: -0.2,
            z: 0.3,
            w: 0.9,
        };
        let n = (0.01f32 + 0.04 + 0.09 + 0.81).sqrt();
        let d = CompressedQuat::compress(q).decompress();
        for (a, b) in [
            (d.x, 0.1 / n),
            (d.y, -0.2 / n),
            (d.z, 0.3 / n),
            (d.w, 0.9 / n),
        ] {
            assert!((a - b).abs() < 2e-3, "{a} vs {b}");
        }
        // Negative largest component: sent as -q.
        let d = CompressedQuat::compress(Quat {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: -1.0,
        })
        .decompress();
        assert_eq!(d, Quat::IDENTITY);
    }
}
