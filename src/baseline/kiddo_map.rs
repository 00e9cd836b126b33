//! The photon map on `kiddo`'s immutable kd-tree.
//!
//! kiddo's `nearest_n_within` has no predicate hook, so the front-side rule cannot be
//! tested inside its traversal. The search therefore fetches the `m` nearest photons
//! (any side), keeps the front-side ones, and is done when k of them are strictly closer
//! than the m-th fetched photon (no unfetched photon can beat them) or when kiddo returned
//! fewer than `m` (everything within the distance limit was seen). Otherwise `m` grows
//! (by the observed front-side fraction, at least doubling the surplus) and the query is
//! repeated. The answer is always k front-side photons (or all of them), never "k minus
//! the back-facing ones". The starting `m` adapts to the previous query's front-side
//! fraction (kept in [`PhotonScratch`]).
//!
//! Distances are recomputed from the stored positions with the same formula as the Jensen
//! map (`(p − x)·(p − x)`, then `sqrt`), so both variants give bit-identical answers.
//! kiddo's own distances are squared (SquaredEuclidean), and so is the radius it takes.

use std::num::NonZero;

use kiddo::SquaredEuclidean;
use kiddo::immutable::float::kdtree::ImmutableKdTree;

use super::jensen::Entry;
use super::photon_map::{Photon, PhotonScratch, squared_cap};
use crate::math::Vec3;
use crate::raymap::geometry::dot3;
use crate::raymap::{KnnQuery, Neighbor};

/// Bucket size of the kiddo tree (photons per leaf).
const BUCKET: usize = 32;

/// A photon map on `kiddo::ImmutableKdTree` (f32, 3-D, item = photon index); see the
/// module docs for the front-side search.
#[derive(Clone, Debug, Default)]
pub struct KiddoPhotonMap {
    /// `None` when there are no photons (kiddo needs at least one).
    tree: Option<ImmutableKdTree<f32, u32, 3, BUCKET>>,
    photons: Vec<Photon>,
}

/// kiddo's squared radius for our exact squared cap: a little larger, so that rounding
/// differences between kiddo's distance and ours never drop a photon (ours decides).
#[inline]
fn kiddo_radius2(cap2: f32) -> f32 {
    if cap2.is_finite() {
        cap2 * (1.0 + 1e-5) + f32::MIN_POSITIVE
    } else {
        f32::INFINITY
    }
}

impl KiddoPhotonMap {
    /// Builds the tree over `photons` (their order defines the photon indices).
    #[must_use]
    pub fn new(photons: Vec<Photon>) -> Self {
        debug_assert!(photons.iter().all(|p| p.position.is_finite()));
        debug_assert!(photons.len() < u32::MAX as usize);
        let points: Vec<[f32; 3]> = photons.iter().map(|p| p.position.to_array()).collect();
        let tree = (!points.is_empty()).then(|| ImmutableKdTree::new_from_slice(&points));
        KiddoPhotonMap { tree, photons }
    }

    /// Number of photons.
    #[must_use]
    pub fn len(&self) -> usize {
        self.photons.len()
    }

    /// True when the map holds no photon.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }

    /// The photons, by index.
    #[must_use]
    pub fn photons(&self) -> &[Photon] {
        &self.photons
    }

    /// Approximate bytes held: photon records plus the tree's leaf points and items
    /// (16 bytes per photon) and one split value per bucket.
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        let n = self.photons.len();
        n * std::mem::size_of::<Photon>() + n * 16 + n.div_ceil(BUCKET) * 4
    }

    #[inline]
    fn entry(&self, i: u32, x: Vec3) -> Entry {
        let p = &self.photons[i as usize];
        Entry {
            d2: (p.position - x).length_squared(),
            id: slotmap::Key::data(&p.key).as_ffi(),
            node: i,
        }
    }

    /// The k photons nearest to `q.point` by Euclidean distance (metres), ascending by
    /// `(d², key)`, into `out` (cleared); front-side only (`dir·q.normal < 0`) when
    /// `q.front_side`, none farther than `q.max_distance`. `q.metric` is ignored. The same
    /// answer as [`super::JensenPhotonMap::knn`].
    pub fn knn(&self, q: &KnnQuery, scratch: &mut PhotonScratch, out: &mut Vec<Neighbor>) {
        out.clear();
        debug_assert!(q.point.is_finite() && !q.max_distance.is_nan());
        let Some(tree) = &self.tree else {
            return;
        };
        if q.k == 0 {
            return;
        }
        let n = self.photons.len();
        let cap2 = squared_cap(q.max_distance);
        let radius2 = kiddo_radius2(cap2);
        let x = q.point;
        let want = q.k.min(n);
        // Start from the previous query's front-side fraction.
        let mut m = if q.front_side {
            ((want + 1) as f32 * scratch.fetch_factor).ceil() as usize
        } else {
            want + 1
        }
        .clamp(1, n);
        loop {
            // Fetch the m nearest, keep the counted ones.
            let found = tree.nearest_n_within::<SquaredEuclidean>(
                &x.to_array(),
                radius2,
                NonZero::new(m).unwrap_or(NonZero::<usize>::MIN),
                true,
            );
            let cands = &mut scratch.cands;
            cands.clear();
            cands.extend(
                found
                    .iter()
                    .filter(|nb| {
                        !(q.front_side && dot3(self.photons[nb.item as usize].dir, q.normal) >= 0.0)
                    })
                    .map(|nb| self.entry(nb.item, x))
                    .filter(|e| e.d2 <= cap2),
            );
            let counted = cands.len();
            if counted > want {
                cands.select_nth_unstable(want - 1);
                cands.truncate(want);
            }
            // Done if nothing unfetched can beat the k-th counted photon.
            let exhausted = found.len() < m || m == n;
            let far = found.last().map_or(f32::INFINITY, |nb| nb.distance);
            let kth = cands.iter().max().map(|e| e.d2);
            let complete = counted >= want && kth.is_some_and(|d2| d2 < far * (1.0 - 1e-6));
            if exhausted || complete {
                if q.front_side {
                    let needed = m as f32 / (want + 1) as f32;
                    scratch.fetch_factor = needed.clamp(1.0, 64.0);
                    if complete && counted > 2 * want {
                        // Over-fetched: let the factor shrink again.
                        scratch.fetch_factor = (scratch.fetch_factor * 0.8).max(1.0);
                    }
                }
                break;
            }
            // Grow m by the observed counted fraction (at least doubling the fetch).
            let est = (m as f32 * (want + 1) as f32 * 1.25 / counted.max(1) as f32).ceil();
            m = (est as usize).max(2 * m).min(n);
        }
        let cands = &mut scratch.cands;
        cands.sort_unstable();
        out.extend(cands.iter().map(|e| Neighbor {
            key: self.photons[e.node as usize].key,
            distance: e.d2.sqrt(),
        }));
    }

    /// Every photon within `r` metres of `x` (the ball), front-side only (`dir·n < 0`)
    /// when `front_side`, with its distance, into `out` (cleared; unordered).
    pub fn range(&self, x: Vec3, n: Vec3, r: f32, front_side: bool, out: &mut Vec<Neighbor>) {
        out.clear();
        debug_assert!(x.is_finite() && !r.is_nan());
        let Some(tree) = &self.tree else {
            return;
        };
        let cap2 = squared_cap(r);
        let found = tree.within_unsorted::<SquaredEuclidean>(&x.to_array(), kiddo_radius2(cap2));
        for nb in found {
            let p = &self.photons[nb.item as usize];
            if front_side && dot3(p.dir, n) >= 0.0 {
                continue;
            }
            let d2 = (p.position - x).length_squared();
            if d2 <= cap2 {
                out.push(Neighbor {
                    key: p.key,
                    distance: d2.sqrt(),
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::JensenPhotonMap;
    use crate::color::Rgb;
    use crate::paths::RayKey;
    use crate::raymap::Metric;
    use slotmap::KeyData;

    fn key(i: usize) -> RayKey {
        RayKey::from(KeyData::from_ffi((1 << 32) | (i as u64 + 1)))
    }

    #[test]
    fn refetches_past_back_facing_photons_and_breaks_ties_by_key() {
        // Half the photons face away; 300 share one position (exact ties).
        let mut ph: Vec<Photon> = (0..2000)
            .map(|i| {
                let t = i as f32 * 0.618_034;
                Photon {
                    position: Vec3::new(t.fract() * 2.0, 0.0, (t * 0.37).fract() * 2.0),
                    dir: if i % 2 == 0 { -Vec3::Y } else { Vec3::Y },
                    power: Rgb::WHITE,
                    key: key(i),
                }
            })
            .collect();
        for (i, p) in ph.iter_mut().enumerate().take(300) {
            p.position = Vec3::new(1.0, 0.0, 1.0);
            p.dir = if i % 3 == 0 { Vec3::Y } else { -Vec3::Y };
        }
        let kiddo = KiddoPhotonMap::new(ph.clone());
        let jensen = JensenPhotonMap::new(ph);
        let mut s = PhotonScratch::new();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (x, k) in [
            (Vec3::new(1.0, 0.0, 1.0), 50),
            (Vec3::new(0.3, 0.2, 1.7), 50),
        ] {
            for q in [
                KnnQuery::surface(x, Vec3::Y, Metric::TangentPlane, k),
                KnnQuery::surface(x, -Vec3::Y, Metric::TangentPlane, k),
            ] {
                kiddo.knn(&q, &mut s, &mut a);
                jensen.knn(&q, &mut s, &mut b);
                assert_eq!(a.len(), k);
                assert_eq!(a, b);
            }
        }
    }
}
