/// Separates the random streams of different consumers that share one scene seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Domain {
    /// Camera samples of a pixel (stream = pixel index, bounce = sample index).
    Pixel = 0x5049_5845_4c00_0001,
    /// Photon paths (stream = path index, bounce = bounce index).
    Photon = 0x5048_4f54_4f4e_0002,
    /// Anything else (tests, generators).
    Misc = 0x4d49_5343_0000_0003,
}

/// A counter-based random number generator: draw `i` of the stream keyed by
/// (domain, seed, stream, bounce) is a fixed hash of the key and `i`.
///
/// Two generators with the same key give the same sequence; the cost of creating one is a
/// few multiplications, so a new one is made per path segment or per pixel sample.
#[derive(Clone, Debug)]
pub struct CounterRng {
    key: u64,
    counter: u64,
}

/// SplitMix64's finaliser: a bijective 64-bit mixer with full avalanche.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

impl CounterRng {
    /// The stream for (`domain`, `seed`, `stream`, `bounce`), positioned at its first draw.
    #[must_use]
    pub fn new(domain: Domain, seed: u64, stream: u64, bounce: u32) -> Self {
        let mut k = mix64(seed ^ domain as u64);
        k = mix64(k ^ stream.wrapping_mul(GOLDEN));
        k = mix64(k ^ (u64::from(bounce) << 32 | 0x9e37));
        CounterRng { key: k, counter: 0 }
    }

    /// How many draws of 64 bits were taken so far (each `next_f32` takes one).
    #[must_use]
    pub fn position(&self) -> u64 {
        self.counter
    }

    /// The stream for (`domain`, `seed`, `stream`, `bounce`) after `position` draws: it
    /// continues exactly where a generator with that key and [`CounterRng::position`]
    /// left off.
    #[must_use]
    pub fn at_position(domain: Domain, seed: u64, stream: u64, bounce: u32, position: u64) -> Self {
        CounterRng {
            counter: position,
            ..Self::new(domain, seed, stream, bounce)
        }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.counter += 1;
        mix64(self.key.wrapping_add(self.counter.wrapping_mul(GOLDEN)))
    }

    /// A uniform float in [0, 1) with 24 bits of resolution.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Two uniform floats in [0, 1).
    #[inline]
    pub fn next_2d(&mut self) -> glam::Vec2 {
        glam::Vec2::new(self.next_f32(), self.next_f32())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_sequence_and_keys_differ() {
        let mut a = CounterRng::new(Domain::Photon, 7, 3, 2);
        let mut b = CounterRng::new(Domain::Photon, 7, 3, 2);
        let mut c = CounterRng::new(Domain::Photon, 7, 3, 1);
        let mut d = CounterRng::new(Domain::Pixel, 7, 3, 2);
        let sa: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let sb: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        let sc: Vec<u64> = (0..8).map(|_| c.next_u64()).collect();
        let sd: Vec<u64> = (0..8).map(|_| d.next_u64()).collect();
        assert_eq!(sa, sb);
        assert_ne!(sa, sc);
        assert_ne!(sa, sd);
    }

    #[test]
    fn a_stream_resumes_at_its_position() {
        let mut a = CounterRng::new(Domain::Pixel, 3, 11, 2);
        let _ = (a.next_f32(), a.next_2d());
        let mut b = CounterRng::at_position(Domain::Pixel, 3, 11, 2, a.position());
        assert_eq!(a.position(), 3);
        let (sa, sb): (Vec<u64>, Vec<u64>) = (0..5).map(|_| (a.next_u64(), b.next_u64())).unzip();
        assert_eq!(sa, sb);
    }

    #[test]
    fn uniform_moments() {
        // Mean 1/2 and variance 1/12 within 5 standard errors over 200k draws.
        let mut r = CounterRng::new(Domain::Misc, 1, 0, 0);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| f64::from(r.next_f32())).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 5.0 * (1.0 / 12.0f64 / n as f64).sqrt());
        assert!((var - 1.0 / 12.0).abs() < 2e-3);
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
    }

    #[test]
    fn neighbouring_streams_are_uncorrelated() {
        // Correlation between the first draws of streams i and i+1 must be near zero.
        let n = 50_000u64;
        let first = |s: u64| f64::from(CounterRng::new(Domain::Photon, 0, s, 0).next_f32());
        let (mut sxy, mut sx, mut sy, mut sxx, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (x, y) = (first(i), first(i + 1));
            sxy += x * y;
            sx += x;
            sy += y;
            sxx += x * x;
            syy += y * y;
        }
        let nf = n as f64;
        let cov = sxy / nf - sx * sy / nf / nf;
        let corr = cov / ((sxx / nf - (sx / nf).powi(2)) * (syy / nf - (sy / nf).powi(2))).sqrt();
        assert!(corr.abs() < 0.02, "corr {corr}");
    }
}
