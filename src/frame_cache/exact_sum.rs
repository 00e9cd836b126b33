//! Sums of ray contributions whose value does not depend on the order of the terms.
//!
//! A density estimate updated frame by frame adds the contributions of new rays and
//! subtracts those of removed ones. In floating point the result would depend on the order
//! of the operations and drift from a from-scratch sum; in integers it cannot. Each
//! contribution is rounded once to a whole number of *units* (a power-of-two fraction of a
//! watt), and units are added with wrapping two's-complement arithmetic, which is
//! associative and commutative even through overflow: any sequence of additions and
//! subtractions that leaves the same set of rays gives the same bits as adding that set
//! from scratch.

use std::sync::atomic::{AtomicI64, Ordering};

use crate::color::Rgb;

/// Units per path power, as a power of two: a ray carrying one photon path's emitted
/// power is 2⁴⁰ units, so a contribution is kept to about 10⁻¹² of a path's power, and a
/// sum holds 2²³ (8 million) path powers before it wraps.
const UNITS_PER_PATH_POWER_LOG2: i32 = 40;

/// The size of one unit of an [`ExactSum`], watts (a power of two).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantum {
    watts_per_unit: f64,
    /// `1 / watts_per_unit`, exact (a power of two).
    units_per_watt: f64,
}

impl Quantum {
    /// The quantum for photon paths that each carry `watts` (the lights' total power over
    /// the path count, mean channel): the largest power of two at most `watts` · 2⁻⁴⁰.
    /// A non-positive or non-finite power gives the quantum of 1 W.
    #[must_use]
    pub fn for_path_power(watts: f64) -> Self {
        let w = if watts.is_finite() && watts > 0.0 {
            watts
        } else {
            1.0
        };
        let e = (w.log2().floor() as i32 - UNITS_PER_PATH_POWER_LOG2).clamp(-1000, 1000);
        Quantum {
            watts_per_unit: 2f64.powi(e),
            units_per_watt: 2f64.powi(-e),
        }
    }

    /// `watts` rounded to whole units (saturating far outside the range).
    #[inline]
    #[must_use]
    pub fn units(self, watts: f32) -> i64 {
        (f64::from(watts) * self.units_per_watt).round() as i64
    }

    /// The watts of `units` units.
    #[inline]
    #[must_use]
    pub fn watts(self, units: i64) -> f64 {
        units as f64 * self.watts_per_unit
    }

    /// Each channel of `power` (W) in units.
    #[inline]
    #[must_use]
    pub fn rgb_units(self, power: Rgb) -> [i64; 3] {
        power.0.map(|c| self.units(c))
    }
}

/// An RGB sum in units of a [`Quantum`], updated atomically so that threads may add to one
/// sum at once; the result does not depend on their order.
#[derive(Debug, Default)]
pub struct ExactSum([AtomicI64; 3]);

impl ExactSum {
    /// A sum holding `units`.
    #[must_use]
    pub fn new(units: [i64; 3]) -> Self {
        ExactSum(units.map(AtomicI64::new))
    }

    /// Adds `units` (wrapping).
    #[inline]
    pub fn add(&self, units: [i64; 3]) {
        for (a, u) in self.0.iter().zip(units) {
            a.fetch_add(u, Ordering::Relaxed);
        }
    }

    /// Subtracts `units` (wrapping).
    #[inline]
    pub fn sub(&self, units: [i64; 3]) {
        for (a, u) in self.0.iter().zip(units) {
            a.fetch_sub(u, Ordering::Relaxed);
        }
    }

    /// Replaces the sum.
    pub fn set(&self, units: [i64; 3]) {
        for (a, u) in self.0.iter().zip(units) {
            a.store(u, Ordering::Relaxed);
        }
    }

    /// The sum, units.
    #[must_use]
    pub fn get(&self) -> [i64; 3] {
        self.0.each_ref().map(|a| a.load(Ordering::Relaxed))
    }

    /// The sum in watts times `scale`, per channel.
    #[must_use]
    pub fn to_rgb(&self, quantum: Quantum, scale: f64) -> Rgb {
        Rgb(self.get().map(|u| (quantum.watts(u) * scale) as f32))
    }
}

/// Adds `b` to `a` channel by channel (wrapping).
#[inline]
#[must_use]
pub fn add_units(a: [i64; 3], b: [i64; 3]) -> [i64; 3] {
    [
        a[0].wrapping_add(b[0]),
        a[1].wrapping_add(b[1]),
        a[2].wrapping_add(b[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_path_power_is_two_to_the_forty_units() {
        let q = Quantum::for_path_power(0.37);
        // 0.37 lies in [0.25, 0.5): the quantum is 2^-2 · 2^-40.
        assert_eq!(q.watts(1), 2f64.powi(-42));
        assert_eq!(q.units(0.25), 1 << 40);
        assert_eq!(
            Quantum::for_path_power(f64::NAN),
            Quantum::for_path_power(1.0)
        );
    }

    proptest! {
        /// Adding a set of contributions in one order, or adding a superset in another and
        /// subtracting the extra ones in a third, gives the same bits (including through
        /// wrapping: the powers go up to 10^30 W against a quantum for 10^-3 W paths).
        #[test]
        fn sums_do_not_depend_on_order(
            kept in prop::collection::vec((-1e30f32..1e30, 0.0f32..1e3, 1e-12f32..1e-3), 0..60),
            extra in prop::collection::vec((-1e3f32..1e3, 0.0f32..1e3, 0.0f32..1.0), 0..60),
            seed in any::<u64>(),
        ) {
            let q = Quantum::for_path_power(1e-3);
            let units = |c: &(f32, f32, f32)| q.rgb_units(Rgb([c.0, c.1, c.2]));
            let direct = ExactSum::default();
            for c in &kept {
                direct.add(units(c));
            }
            // The superset, shuffled by the seed, then the extra terms taken out in reverse.
            let mut all: Vec<&(f32, f32, f32)> = kept.iter().chain(&extra).collect();
            let mut state = seed | 1;
            for i in (1..all.len()).rev() {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                all.swap(i, (state % (i as u64 + 1)) as usize);
            }
            let updated = ExactSum::default();
            for c in &all {
                updated.add(units(c));
            }
            for c in extra.iter().rev() {
                updated.sub(units(c));
            }
            prop_assert_eq!(direct.get(), updated.get());
            let folded = kept.iter().fold([0; 3], |a, c| add_units(a, units(c)));
            prop_assert_eq!(folded, direct.get());
        }
    }
}
