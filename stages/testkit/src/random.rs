//! Reproducible pseudo-random numbers for tests: a linear congruential
//! generator (Knuth's MMIX constants), so a failing case is the same on
//! every run and machine.

/// The next number of the sequence `seed` is at, uniform in [0, 1).
pub fn uniform(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_numbers_are_in_the_unit_interval_and_repeat_from_a_seed() {
        let (mut a, mut b) = (42u64, 42u64);
        let first: Vec<f64> = (0..1000).map(|_| uniform(&mut a)).collect();
        assert!(first.iter().all(|x| (0.0..1.0).contains(x)));
        assert!(first.iter().any(|&x| x < 0.1) && first.iter().any(|&x| x > 0.9));
        assert!(first.iter().all(|&x| x == uniform(&mut b)));
    }
}
