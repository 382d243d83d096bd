//! Special functions the tests need and `std` lacks: the complementary error function and the
//! standard normal tail built on it.

use std::f64::consts::FRAC_1_SQRT_2;

/// The complementary error function erfc(x) = 1 − erf(x) (`libm`'s, with full relative precision
/// in the far tail, where `1.0 - erf(x)` would lose every digit). `NaN` in, `NaN` out.
pub fn erfc(x: f64) -> f64 {
    libm::erfc(x)
}

/// The two-sided tail of the standard normal distribution, P(|Z| ≥ |z|) = erfc(|z|/√2).
pub fn normal_two_sided_p(z: f64) -> f64 {
    erfc(z.abs() * FRAC_1_SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn erfc_matches_reference_values() {
        // Reference values from a correctly rounded libm (Python's `math.erfc`).
        let cases = [
            (0.0, 1.0),
            (0.1, 0.8875370839817152),
            (0.5, 0.4795001221869535),
            (1.0, 0.15729920705028513),
            (0.999, 0.15771472979350307),
            (1.5, 0.033894853524689274),
            (1.999, 0.004698443348629488),
            (2.0, 0.004677734981047265),
            (2.5, 0.0004069520174449589),
            (3.0, 2.2090496998585438e-05),
            (5.0, 1.5374597944280351e-12),
            (10.0, 2.088487583762545e-45),
            (26.0, 5.663192408856143e-296),
            (-1.0, 1.842700792949715),
            (-3.0, 1.9999779095030015),
        ];
        for (x, want) in cases {
            let got = erfc(x);
            assert!(
                close(got, want, 1e-13),
                "erfc({x}) = {got:e}, want {want:e}"
            );
        }
        assert_eq!(erfc(30.0), 0.0);
        assert_eq!(erfc(f64::INFINITY), 0.0);
        assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
        assert!(erfc(f64::NAN).is_nan());
    }

    #[test]
    fn two_sided_normal_tail() {
        // P(|Z| ≥ 1.959963984540054) = 0.05.
        assert!(close(
            normal_two_sided_p(1.959_963_984_540_054),
            0.05,
            1e-13
        ));
        assert!(close(
            normal_two_sided_p(-1.959_963_984_540_054),
            0.05,
            1e-13
        ));
        assert_eq!(normal_two_sided_p(0.0), 1.0);
    }
}
