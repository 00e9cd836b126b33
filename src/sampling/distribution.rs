/// A discrete distribution over `0..n` proportional to non-negative weights, sampled by
/// binary search over the cumulative sums.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Distribution1D {
    cdf: Vec<f64>,
    total: f64,
}

impl Distribution1D {
    /// Builds the distribution; negative or non-finite weights count as zero.
    #[must_use]
    pub fn new(weights: impl IntoIterator<Item = f64>) -> Self {
        let mut cdf = Vec::new();
        let mut total = 0.0;
        for w in weights {
            total += if w.is_finite() && w > 0.0 { w } else { 0.0 };
            cdf.push(total);
        }
        Distribution1D { cdf, total }
    }

    /// Number of entries.
    #[must_use]
    pub fn len(&self) -> usize {
        self.cdf.len()
    }

    /// True when there are no entries.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// Sum of the weights.
    #[must_use]
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Probability of entry `i`.
    #[must_use]
    pub fn pmf(&self, i: usize) -> f64 {
        if self.total <= 0.0 || i >= self.cdf.len() {
            return 0.0;
        }
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        (self.cdf[i] - lo) / self.total
    }

    /// The entry for uniform `u` in [0, 1) and its probability; `None` when every weight is
    /// zero.
    #[must_use]
    pub fn sample(&self, u: f32) -> Option<(usize, f64)> {
        if self.total <= 0.0 {
            return None;
        }
        let target = f64::from(u) * self.total;
        let i = self
            .cdf
            .partition_point(|&c| c <= target)
            .min(self.cdf.len() - 1);
        // Skip zero-weight entries that share the cumulative value.
        let p = self.pmf(i);
        if p > 0.0 {
            Some((i, p))
        } else {
            let j = (i..self.cdf.len()).find(|&j| self.pmf(j) > 0.0)?;
            Some((j, self.pmf(j)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_follow_weights() {
        let d = Distribution1D::new([1.0, 0.0, 3.0, 0.0]);
        let mut counts = [0usize; 4];
        for i in 0..10_000 {
            let (k, p) = d.sample((i as f32 + 0.5) / 10_000.0).unwrap();
            assert!((p - d.pmf(k)).abs() < 1e-12);
            counts[k] += 1;
        }
        assert_eq!(counts[1], 0);
        assert_eq!(counts[3], 0);
        assert!((counts[0] as f64 / 10_000.0 - 0.25).abs() < 1e-3);
        assert!(Distribution1D::new([0.0, 0.0]).sample(0.5).is_none());
    }
}
