//! `ln x` of four `f64` at once, for the point likelihood's `log(1 + e²/s²)` (one per joint and
//! view, 76 000 a frame: libm's `log` was a tenth of a `pt-points` frame's time, one call per
//! value).
//!
//! The algorithm is fdlibm's `__ieee754_log` as musl writes it, without its branches:
//! `x = 2ᵏ · (1 + f)` with `1 + f ∈ [√2/2, √2)`, `s = f / (2 + f)`,
//! `ln(1 + f) = f − f²/2 + s (f²/2 + R(s²))`, `R` a polynomial of degree 7 in `s²`, and
//! `ln x = k ln 2 + ln(1 + f)` with `ln 2` split in two. fdlibm bounds its error below 1 ulp.
//! The AVX2 path does the same operations in the same order (no fused multiply-adds), so it
//! gives the portable path's bits, and the result depends on no C library.
//!
//! # Pitfalls
//! - Only for `x` positive and normal, `+∞` or NaN (both passed through). Zero, negatives and
//!   subnormals give garbage: the likelihood's arguments are `≥ 1`.
//! - Not libm's `ln` bit for bit: they differ in the last bit for some inputs.

// fdlibm's constants by their bits (its comments give them so): `ln 2` in two parts, the high
// one with trailing zeros so that `k · LN2_HI` is exact, and the polynomial's coefficients.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593);
const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04);
const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359);
const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af);
const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de);
const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f);
const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244);

/// `2⁵²`: added to a small integer in a mantissa's low bits, it is that integer as an `f64`.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// Moves `x`'s mantissa to `[√2/2, √2)`: the high word's offset (musl's `0x3ff00000 − 0x3fe6a09e`).
const HIGH_OFFSET: u64 = 0x3ff0_0000 - 0x3fe6_a09e;

/// `ln` of each of four values (see the module's docs for which values).
pub fn ln4(x: [f64; 4]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        return unsafe { ln4_with::<true>(x) };
    }
    ln4_portable(x)
}

/// [`ln4`] for a caller that has checked the CPU once: in AVX2 registers if `AVX2`, else
/// portable. A caller compiled for AVX2 gets it inlined; called across a function boundary,
/// the call cost (measured) more than the four logarithms.
///
/// # Safety
/// `AVX2` only on a CPU that has AVX2.
#[inline(always)]
pub unsafe fn ln4_with<const AVX2: bool>(x: [f64; 4]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: the caller's promise.
        return unsafe { ln4_avx2(x) };
    }
    ln4_portable(x)
}

/// [`ln4`] on any CPU.
#[inline(always)]
pub fn ln4_portable(x: [f64; 4]) -> [f64; 4] {
    x.map(ln_one)
}

/// One lane of [`ln4`].
#[inline(always)]
fn ln_one(x: f64) -> f64 {
    let bits = x.to_bits();
    let high = (bits >> 32) + HIGH_OFFSET;
    // k + 2⁵² + 0x3ff, exactly, then k.
    let k = f64::from_bits(TWO_52.to_bits() | (high >> 20)) - (TWO_52 + 1023.0);
    let reduced = f64::from_bits((((high & 0x000f_ffff) + 0x3fe6_a09e) << 32) | (bits & 0xffff_ffff));
    let f = reduced - 1.0;
    let half_f2 = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let value = s * (half_f2 + r) + k * LN2_LO - half_f2 + f + k * LN2_HI;
    if x < f64::INFINITY {
        value
    } else {
        x
    }
}

/// [`ln4_portable`] in AVX2 registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn ln4_avx2(x: [f64; 4]) -> [f64; 4] {
    use std::arch::x86_64::*;
    let splat = _mm256_set1_pd;
    let splat_bits = |v: u64| _mm256_set1_epi64x(v as i64);
    // SAFETY: `x` is four f64 (an unaligned load).
    let xv = unsafe { _mm256_loadu_pd(x.as_ptr()) };
    let bits = _mm256_castpd_si256(xv);
    let high = _mm256_add_epi64(_mm256_srli_epi64::<32>(bits), splat_bits(HIGH_OFFSET));
    let k = _mm256_sub_pd(
        _mm256_castsi256_pd(_mm256_or_si256(
            splat_bits(TWO_52.to_bits()),
            _mm256_srli_epi64::<20>(high),
        )),
        splat(TWO_52 + 1023.0),
    );
    let reduced_high = _mm256_add_epi64(_mm256_and_si256(high, splat_bits(0x000f_ffff)), splat_bits(0x3fe6_a09e));
    let reduced = _mm256_castsi256_pd(_mm256_or_si256(
        _mm256_slli_epi64::<32>(reduced_high),
        _mm256_and_si256(bits, splat_bits(0xffff_ffff)),
    ));
    let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
    let f = sub(reduced, splat(1.0));
    let half_f2 = mul(mul(splat(0.5), f), f);
    let s = _mm256_div_pd(f, add(splat(2.0), f));
    let z = mul(s, s);
    let w = mul(z, z);
    let t1 = mul(w, add(splat(LG2), mul(w, add(splat(LG4), mul(w, splat(LG6))))));
    let t2 = mul(
        z,
        add(
            splat(LG1),
            mul(w, add(splat(LG3), mul(w, add(splat(LG5), mul(w, splat(LG7)))))),
        ),
    );
    let r = add(t2, t1);
    let value = add(
        add(sub(add(mul(s, add(half_f2, r)), mul(k, splat(LN2_LO))), half_f2), f),
        mul(k, splat(LN2_HI)),
    );
    // `x < ∞`, false for NaN: there `x` itself.
    let finite = _mm256_cmp_pd::<_CMP_LT_OQ>(xv, splat(f64::INFINITY));
    let mut lanes = [0.0; 4];
    // SAFETY: `lanes` is four f64 (an unaligned store).
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), _mm256_blendv_pd(xv, value, finite)) };
    lanes
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Distance in units in the last place between two finite positive values.
    fn ulps(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn four_lanes_are_within_one_ulp_of_libm_and_the_same_on_every_path() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut values: Vec<f64> = (0..200_000)
            .map(|i| match i % 4 {
                // Near 1 (the likelihood's small errors), up to 10⁴ (its outliers), anywhere.
                0 => 1.0 + rng.random::<f64>() * 1e-6,
                1 => 1.0 + rng.random::<f64>() * 3.0,
                2 => 1.0 + rng.random::<f64>() * 1e4,
                _ => f64::from_bits(rng.random_range(0x0010_0000_0000_0000..0x7fef_ffff_ffff_ffffu64)),
            })
            .collect();
        // Powers of two and the ends of the reduced range, where a wrong k or shift shows.
        values.extend([
            1.0,
            2.0,
            0.5,
            1024.0,
            std::f64::consts::SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
        ]);
        values.extend([f64::MIN_POSITIVE, f64::MAX, 1.0 + f64::EPSILON]);
        let mut worst = 0;
        for chunk in values.chunks_exact(4) {
            let x = [chunk[0], chunk[1], chunk[2], chunk[3]];
            let lanes = ln4(x);
            assert_eq!(lanes.map(f64::to_bits), ln4_portable(x).map(f64::to_bits), "{x:?}");
            for (v, l) in x.iter().zip(lanes) {
                let exact = v.ln();
                if exact == 0.0 {
                    assert_eq!(l, 0.0, "ln {v}");
                } else {
                    assert_eq!(exact.signum(), l.signum(), "ln {v}");
                    worst = worst.max(ulps(exact, l));
                }
            }
        }
        assert!(worst <= 1, "worst {worst} ulps from libm");
    }

    #[test]
    fn infinity_and_nan_pass_through() {
        for path in [ln4, ln4_portable] {
            let lanes = path([f64::INFINITY, f64::NAN, 1.0, std::f64::consts::E]);
            assert_eq!(lanes[0], f64::INFINITY);
            assert!(lanes[1].is_nan());
            assert_eq!(lanes[2], 0.0);
            assert!((lanes[3] - 1.0).abs() <= f64::EPSILON);
        }
    }
}
