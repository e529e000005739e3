//! Floating-point helpers that reproduce the official tool's arithmetic bit for bit.
//!
//! pycocoevalcap averages per-image scores with `numpy.mean`, which sums by numpy's
//! pairwise summation (blocks of 128 unrolled by 8), not left to right; the last bits of
//! a corpus score depend on it. It also calls `pow` where `x * x` or `exp` would differ
//! in the last bit, so `pow` here always goes to the C library at run time.

use std::hint::black_box;

/// `x ** y` as CPython and numpy compute it for floats: the C library's `pow`.
///
/// `black_box` keeps LLVM from rewriting `pow(x, 2.0)` as `x * x` or `pow(x, 0.5)` as
/// `sqrt(x)`, which differ from the library `pow` in the last bit now and then.
#[inline]
pub fn c_pow(x: f64, y: f64) -> f64 {
    x.powf(black_box(y))
}

/// numpy's pairwise sum of a contiguous float64 array (`numpy.add.reduce`).
pub fn numpy_sum(values: &[f64]) -> f64 {
    const BLOCK: usize = 128;
    let n = values.len();
    if n < 8 {
        let mut sum = 0.0;
        for &v in values {
            sum += v;
        }
        sum
    } else if n <= BLOCK {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&values[..8]);
        let mut i = 8;
        while i < n - n % 8 {
            for (j, acc) in r.iter_mut().enumerate() {
                *acc += values[i + j];
            }
            i += 8;
        }
        let mut sum = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &v in &values[i..] {
            sum += v;
        }
        sum
    } else {
        // Halve, keeping the first half a multiple of the unroll factor.
        let half = n / 2;
        let half = half - half % 8;
        numpy_sum(&values[..half]) + numpy_sum(&values[half..])
    }
}

/// `numpy.mean` of a float64 array; NaN for an empty one, as numpy gives.
pub fn numpy_mean(values: &[f64]) -> f64 {
    numpy_sum(values) / values.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_arrays_sum_left_to_right() {
        let v = [1e16, 1.0, -1e16, 1.0];
        assert_eq!(numpy_sum(&v), ((1e16 + 1.0) + -1e16) + 1.0);
    }

    #[test]
    fn eight_or_more_use_eight_accumulators() {
        // With 8 accumulators 1e16 and -1e16 sit in different lanes and the ones survive.
        let mut v = vec![1.0; 16];
        v[0] = 1e16;
        v[8] = -1e16;
        let pairwise = numpy_sum(&v);
        let left_to_right: f64 = v.iter().sum();
        assert_eq!(pairwise, 14.0);
        assert_ne!(pairwise, left_to_right);
    }

    #[test]
    fn mean_of_empty_is_nan() {
        assert!(numpy_mean(&[]).is_nan());
    }
}
