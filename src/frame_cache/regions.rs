//! The reverse query: which kept samples' gather regions a changed ray meets.
//!
//! A frame's changed rays are a few per cent of all; finding, for each, the samples whose
//! estimate it enters costs what those rays touch instead of a query per pixel. Samples
//! are stored in tile order, so runs of them lie close together on screen and, mostly, in
//! space: leaves of [`LEAF`] consecutive samples get the box around their gather balls
//! (point ± radius), and each level above joins [`FANOUT`] consecutive boxes. A changed
//! ray's indexed segment descends the boxes it meets and offers every sample of the leaves
//! it reaches to an exact test. Building the hierarchy is one parallel pass over the
//! samples, so it is rebuilt for every frame that has changed rays.

use rayon::prelude::*;

use crate::math::{Aabb, Vec3};
use crate::raymap::geometry::{Seg, clip_interval};

/// Samples per leaf.
const LEAF: usize = 8;
/// Boxes joined per level.
const FANOUT: usize = 8;

/// Boxes over the gather balls of a run of samples, level by level.
pub(crate) struct BallHierarchy {
    /// `levels[0]` holds a box per leaf; each later level a box per `FANOUT` boxes below.
    levels: Vec<Vec<Aabb>>,
    samples: usize,
}

impl BallHierarchy {
    /// The hierarchy over `count` samples whose balls `ball(i)` gives (`None`: the sample
    /// gathers nothing and is never offered).
    pub fn build(count: usize, ball: impl Fn(usize) -> Option<(Vec3, f32)> + Sync) -> Self {
        let leaves: Vec<Aabb> = (0..count.div_ceil(LEAF))
            .into_par_iter()
            .map(|l| {
                (l * LEAF..((l + 1) * LEAF).min(count))
                    .filter_map(&ball)
                    .fold(Aabb::EMPTY, |b, (p, r)| {
                        b.union(Aabb::new(p - Vec3::splat(r), p + Vec3::splat(r)))
                    })
            })
            .collect();
        let mut levels = vec![leaves];
        while levels.last().is_some_and(|l| l.len() > FANOUT) {
            let below = levels.last().map_or(&[][..], Vec::as_slice);
            let up: Vec<Aabb> = below
                .chunks(FANOUT)
                .map(|c| c.iter().fold(Aabb::EMPTY, |a, &b| a.union(b)))
                .collect();
            levels.push(up);
        }
        BallHierarchy {
            levels,
            samples: count,
        }
    }

    /// Calls `offer(i)` for every sample in a leaf whose box the segment `s` meets
    /// (a superset of the samples whose ball it meets). Returns the leaves visited.
    pub fn for_each_near(
        &self,
        s: &Seg,
        stack: &mut Vec<(u8, u32)>,
        mut offer: impl FnMut(usize),
    ) -> u32 {
        let meets = |b: &Aabb| !b.is_empty() && clip_interval(s.o, s.d, s.t0, s.t1, b).is_some();
        let Some(top) = self.levels.len().checked_sub(1) else {
            return 0;
        };
        let mut leaves = 0;
        stack.clear();
        for (i, b) in self.levels[top].iter().enumerate() {
            if meets(b) {
                stack.push((top as u8, i as u32));
            }
        }
        while let Some((level, i)) = stack.pop() {
            let i = i as usize;
            if level == 0 {
                leaves += 1;
                for sample in i * LEAF..((i + 1) * LEAF).min(self.samples) {
                    offer(sample);
                }
                continue;
            }
            let below = &self.levels[level as usize - 1];
            let first = i * FANOUT;
            let children = &below[first..(first + FANOUT).min(below.len())];
            for (c, b) in children.iter().enumerate() {
                if meets(b) {
                    stack.push((level - 1, (first + c) as u32));
                }
            }
        }
        leaves
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{CounterRng, Domain};

    /// Every sample whose ball the segment meets is offered (checked against all samples
    /// on random balls and segments), and each once.
    #[test]
    fn offers_every_ball_a_segment_meets() {
        let mut rng = CounterRng::new(Domain::Misc, 9, 0, 0);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let balls: Vec<(Vec3, f32)> = (0..3000)
            .map(|i| (v(), 0.01 + 0.05 * ((i % 7) as f32 / 7.0)))
            .collect();
        let h = BallHierarchy::build(balls.len(), |i| (i % 5 != 0).then_some(balls[i]));
        let mut stack = Vec::new();
        for _ in 0..200 {
            let (o, d) = (v(), (v() - Vec3::splat(0.5)).normalize());
            let s = Seg {
                o,
                d,
                t0: 0.0,
                t1: 0.7,
            };
            let mut offered = vec![0u32; balls.len()];
            h.for_each_near(&s, &mut stack, |i| offered[i] += 1);
            for (i, &(p, r)) in balls.iter().enumerate() {
                assert!(offered[i] <= 1);
                if i % 5 != 0 && s.segment_distance(p) <= r {
                    assert_eq!(offered[i], 1, "ball {i} missed");
                }
            }
        }
    }
}
