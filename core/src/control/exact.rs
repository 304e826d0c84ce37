//! Cheaper ways to get the *same bits* as the libm calls on the per-UAV path of the tick: a
//! Taylor cosine for small tilt angles, used only to bracket a thrust that is rounded to an
//! integer ([`super::command::thrust_pwm`] falls back to libm's `cos` when the bracket is
//! ambiguous), an inline round-half-away-from-zero to `u16`, and an `rem_euclid(τ)` that skips the
//! `fmod` call where it is exact. Each returns exactly what the code it replaces returned; the
//! tests below and in `command` check that.

/// Largest |x| \[rad\] [`cos_taylor`] is used for: tilts are clipped to ≤ 45° = 0.785 rad.
pub const COS_TAYLOR_MAX_RAD: f64 = 0.8;

/// Relative error bound claimed for [`cos_taylor`] against any libm `cos` on
/// |x| ≤ [`COS_TAYLOR_MAX_RAD`]. The real errors are far smaller: the truncated Taylor term is
/// x¹⁸/18! < 3e-18, the Horner evaluation a few ulp (< 2e-15 relative, cos x ≥ 0.69), and a libm
/// `cos` is within 1 ulp (glibc) of the true value; 1e-12 leaves a margin of > 500×.
pub const COS_TAYLOR_REL_TOL: f64 = 1e-12;

/// (−1)ᵏ/(2k)! for k = 0..=8: the Taylor coefficients of cos in x².
const COS_COEFFS: [f64; 9] = [
    1.0,
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// (cos a, cos b) to within [`COS_TAYLOR_REL_TOL`] (relative) when both |a|, |b| ≤
/// [`COS_TAYLOR_MAX_RAD`]; `None` otherwise (and for NaN). Not bit-equal to libm: only for
/// brackets. The pair is evaluated side by side (the compiler packs the two lanes) by Estrin's
/// scheme (a short dependency chain).
#[inline]
pub fn cos_taylor_pair(a: f64, b: f64) -> Option<(f64, f64)> {
    let [c0, c1, c2, c3, c4, c5, c6, c7, c8] = COS_COEFFS;
    let in_range = a.abs() <= COS_TAYLOR_MAX_RAD && b.abs() <= COS_TAYLOR_MAX_RAD;
    in_range.then(|| {
        let z = [a * a, b * b];
        let [p0, p1] = z.map(|z| {
            let (z2, z4) = (z * z, z * z * (z * z));
            let low = (c0 + c1 * z) + z2 * (c2 + c3 * z);
            let high = (c4 + c5 * z) + z2 * (c6 + c7 * z);
            low + z4 * (high + z4 * c8)
        });
        (p0, p1)
    })
}

/// Exactly `x.round() as u16` (round half away from zero, then the saturating cast: NaN and
/// negatives give 0, ≥ 65535 gives 65535) without the libm `round` call.
#[inline]
pub fn round_u16(x: f64) -> u16 {
    if x.is_nan() || x <= 0.0 {
        // NaN, negatives (−0.5 rounds to −1, which the cast saturates to 0) and zeros.
        return 0;
    }
    if x >= 65_535.0 {
        return u16::MAX;
    }
    // 0 < x < 65535: the cast truncates exactly and x − t is exact (t ≤ x < t + 1), so the
    // fraction decides the half-away rounding.
    let t = x as u32;
    let up = x - f64::from(t) >= 0.5;
    u16::try_from(t + u32::from(up)).unwrap_or(u16::MAX)
}

/// Exactly `a.rem_euclid(TAU)`; for −τ < a < τ (where `fmod` returns a unchanged) without the
/// `fmod` call.
#[inline]
pub fn rem_euclid_tau(a: f64) -> f64 {
    use std::f64::consts::TAU;
    if (0.0..TAU).contains(&a) {
        a
    } else if a < 0.0 && a > -TAU {
        a + TAU
    } else {
        a.rem_euclid(TAU)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream of f64 in [−0.5, 0.5).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn cos_taylor_within_tolerance() {
        let mut s = 1;
        for k in 0..200_000 {
            let (a, b) = if k < 1000 {
                let x = COS_TAYLOR_MAX_RAD * f64::from(k) / 1000.0;
                (x, -x)
            } else {
                (
                    2.0 * COS_TAYLOR_MAX_RAD * lcg(&mut s),
                    2.0 * COS_TAYLOR_MAX_RAD * lcg(&mut s),
                )
            };
            let Some((ca, cb)) = cos_taylor_pair(a, b) else {
                panic!("no value at {a}, {b}");
            };
            for (x, c) in [(a, ca), (b, cb)] {
                assert!((c - x.cos()).abs() <= 1e-14 * x.cos(), "x = {x}: {c}");
            }
        }
        assert_eq!(cos_taylor_pair(0.81, 0.0), None);
        assert_eq!(cos_taylor_pair(0.0, -0.81), None);
        assert_eq!(cos_taylor_pair(f64::NAN, 0.0), None);
        assert_eq!(cos_taylor_pair(0.0, 0.0), Some((1.0, 1.0)));
    }

    #[test]
    fn round_u16_is_round_as_u16() {
        let special = [
            65534.49999999999,
            65534.99999999999,
            1e-320,
            -1e-320,
            0.0,
            -0.0,
            0.5,
            0.49999999999999994,
            1.5,
            2.5,
            65534.5,
            65535.0,
            65535.5,
            1e300,
            -0.4,
            -0.5,
            -3.7,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            4503599627370495.5,
            9007199254740993.0,
        ];
        for x in special {
            assert_eq!(round_u16(x), x.round() as u16, "x = {x}");
        }
        let mut s = 2;
        for _ in 0..200_000 {
            let x = 140_000.0 * lcg(&mut s);
            assert_eq!(round_u16(x), x.round() as u16, "x = {x}");
            let h = x.trunc() + 0.5;
            assert_eq!(round_u16(h), h.round() as u16, "x = {h}");
        }
    }

    #[test]
    fn rem_euclid_tau_is_rem_euclid() {
        use std::f64::consts::{PI, TAU};
        let special = [
            0.0,
            -0.0,
            PI,
            -PI,
            TAU,
            -TAU,
            TAU - 1e-16,
            -TAU + 1e-15,
            1e-300,
            -1e-300,
            f64::NAN,
            f64::INFINITY,
            100.0,
            -100.0,
        ];
        for a in special {
            let (g, w) = (rem_euclid_tau(a), a.rem_euclid(TAU));
            assert!(
                g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan()),
                "a = {a}"
            );
        }
        let mut s = 3;
        for _ in 0..200_000 {
            let a = 30.0 * lcg(&mut s);
            assert_eq!(
                rem_euclid_tau(a).to_bits(),
                a.rem_euclid(TAU).to_bits(),
                "a = {a}"
            );
        }
    }
}
