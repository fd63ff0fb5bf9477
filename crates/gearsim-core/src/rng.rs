//! Seeded pseudo-random numbers, the one source of randomness in gearsim: splitmix64 for
//! seeding (case seeds, per-signal streams, design points), xoshiro256** for long streams and
//! Marsaglia's polar method for Gaussian deviates.
//!
//! Written by hand rather than pulled from `rand` so that the noise of a dataset is pinned by
//! this file alone: a dependency upgrade can never change the bytes of a published sweep.
//! A stream is keyed by `(case seed, signal name)` ([`stream_seed`]), so the noise on
//! `gear1_alpha` does not change when another signal is added to or removed from a case.

/// One step of splitmix64 (Steele, Lea and Flood 2014; the reference seeding generator of
/// xoshiro): advances `state` and returns a well-mixed 64-bit value.
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The splitmix64 output for state `z` (one step from `z`, without keeping the state): a
/// bijective 64-bit mix, used to derive seeds (`case_seed = mix64(master ^ mix64(index))`).
pub fn mix64(z: u64) -> u64 {
    let mut s = z;
    splitmix64(&mut s)
}

/// A splitmix64 stream: small and fast, for placing design points (not for long noise
/// streams, see [`Xoshiro256StarStar`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        splitmix64(&mut self.0)
    }

    /// A uniform deviate in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// 64-bit FNV-1a hash of a byte string: a stable, dependency-free way to turn a signal name
/// into seed material (std's `DefaultHasher` is not guaranteed stable across Rust releases).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// The seed of the noise stream of signal `name` in the case seeded `case_seed`.
pub fn stream_seed(case_seed: u64, name: &str) -> u64 {
    // Mix the case seed first so that nearby case seeds (0, 1, 2, ...) and the name hash do not
    // cancel in the xor.
    let mut s = case_seed;
    let mixed = splitmix64(&mut s);
    let mut t = mixed ^ fnv1a64(name.as_bytes());
    splitmix64(&mut t)
}

/// xoshiro256** 1.0 (Blackman and Vigna 2018): a fast generator with a 2^256 - 1 period and no
/// known statistical weakness at the sizes used here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256StarStar {
    s: [u64; 4],
}

impl Xoshiro256StarStar {
    /// A generator whose state is filled by splitmix64 from `seed`, as the authors recommend.
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = seed;
        let mut s = [0u64; 4];
        for word in &mut s {
            *word = splitmix64(&mut sm);
        }
        // The all-zero state is the one fixed point; splitmix64 cannot produce four zeros in a
        // row, but keep the guard so the invariant does not rest on that argument alone.
        if s == [0; 4] {
            s[0] = 1;
        }
        Self { s }
    }

    /// A generator with an explicit state (for reference test vectors). The all-zero state is
    /// replaced by `\[1, 0, 0, 0\]`.
    pub fn from_state(mut s: [u64; 4]) -> Self {
        if s == [0; 4] {
            s[0] = 1;
        }
        Self { s }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// A uniform deviate in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Standard normal deviates by Marsaglia's polar method (no trigonometric calls; each accepted
/// pair yields two deviates, the second kept for the next call).
#[derive(Debug, Clone)]
pub struct GaussianRng {
    rng: Xoshiro256StarStar,
    spare: Option<f64>,
}

impl GaussianRng {
    /// A generator seeded with `seed` (see [`stream_seed`] for per-signal seeds).
    pub fn new(seed: u64) -> Self {
        Self { rng: Xoshiro256StarStar::seed_from_u64(seed), spare: None }
    }

    /// The next N(0, 1) deviate.
    pub fn next_gaussian(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.rng.next_f64() - 1.0;
            let v = 2.0 * self.rng.next_f64() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * f);
                return u * f;
            }
        }
    }

    /// Fills `out` with N(0, `sigma`^2) deviates.
    pub fn fill(&mut self, sigma: f64, out: &mut [f64]) {
        for o in out {
            *o = sigma * self.next_gaussian();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_xoshiro_matches_reference_vector() {
        // First outputs of the reference C implementation from state {1, 2, 3, 4}.
        let mut g = Xoshiro256StarStar::from_state([1, 2, 3, 4]);
        let got: Vec<u64> = (0..4).map(|_| g.next_u64()).collect();
        assert_eq!(got, vec![11520, 0, 1509978240, 1215971899390074240]);
    }

    #[test]
    fn rng_splitmix_matches_reference_vector() {
        // Published splitmix64 outputs for seed 1234567.
        let mut s = 1234567u64;
        let got: Vec<u64> = (0..3).map(|_| splitmix64(&mut s)).collect();
        assert_eq!(got, vec![6457827717110365317, 3203168211198807973, 9817491932198370423]);
    }

    #[test]
    fn rng_streams_are_keyed_by_case_and_name() {
        let a = stream_seed(7, "gear1_alpha");
        assert_eq!(a, stream_seed(7, "gear1_alpha"));
        assert_ne!(a, stream_seed(8, "gear1_alpha"));
        assert_ne!(a, stream_seed(7, "gear2_alpha"));
        let mut g1 = GaussianRng::new(a);
        let mut g2 = GaussianRng::new(a);
        for _ in 0..100 {
            assert_eq!(g1.next_gaussian().to_bits(), g2.next_gaussian().to_bits());
        }
    }

    #[test]
    fn rng_uniform_mean_and_variance() {
        // Uniform [0,1): mean 1/2, variance 1/12; standard errors sqrt(1/12/n) and ~sqrt(1/180/n).
        let n = 1_000_000;
        let mut g = Xoshiro256StarStar::seed_from_u64(42);
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let u = g.next_f64();
            assert!((0.0..1.0).contains(&u));
            s1 += u;
            s2 += u * u;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 4.0 * (1.0 / 12.0 / n as f64).sqrt(), "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 4.0 * (1.0 / 180.0 / n as f64).sqrt(), "var {var}");
    }
}
