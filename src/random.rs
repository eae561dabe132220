//! The one conversion from random bits to uniform numbers, shared by every module that
//! draws (each with its own seeded ChaCha8 stream: the same seed gives the same output).

use rand_core::RngCore;

/// A uniform number in [0, 1) from the top 53 bits of one draw.
pub fn unit_f64(rng: &mut impl RngCore) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A uniform number in [0, 1) from the top 24 bits of one draw (f32's mantissa).
pub fn unit_f32(rng: &mut impl RngCore) -> f32 {
    (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32
}

/// A uniform number in [0, 1) from the top 24 bits of one 32-bit draw: the stream the
/// fit's refinement moves and the bench's poses were first drawn with (kept so that a
/// seed still gives the results it gave).
pub fn unit_f32_of_u32(rng: &mut impl RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

/// A uniform number in [lo, hi) (f32).
pub fn between_f32(rng: &mut impl RngCore, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * unit_f32(rng)
}

/// Systematic resampling: how many of `n` draws each weight gets (one uniform offset, `n`
/// evenly spaced pointers into the cumulative weights, so each gets within one of `n`
/// times its share).
pub fn systematic_counts(weights: &[f64], n: usize, rng: &mut impl RngCore) -> Vec<usize> {
    let mut counts = vec![0usize; weights.len()];
    if weights.is_empty() || n == 0 {
        return counts;
    }
    let total: f64 = weights.iter().sum();
    let offset = unit_f64(rng) / n as f64;
    let (mut acc, mut j) = (0.0, 0);
    for (i, w) in weights.iter().enumerate() {
        acc += w / total;
        while j < n && offset + j as f64 / n as f64 <= acc {
            counts[i] += 1;
            j += 1;
        }
    }
    // Rounding may leave the last pointers past the sum: they fall on the last weight.
    counts[weights.len() - 1] += n - j;
    counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    #[test]
    fn draws_stay_in_the_unit_interval_and_follow_the_seed() {
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut b = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let xs: Vec<f64> = (0..1000).map(|_| unit_f64(&mut a)).collect();
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = xs.iter().sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.05, "mean {mean}");
        assert_eq!(xs[0], unit_f64(&mut b));
        let y = between_f32(&mut a, 2.0, 3.0);
        assert!((2.0..3.0).contains(&y));
    }
}
