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

/// A uniform number in [lo, hi) (f32).
pub fn between_f32(rng: &mut impl RngCore, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * unit_f32(rng)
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
