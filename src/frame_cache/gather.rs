//! The two density estimates of a kept sample, defined ray by ray so that an update can
//! apply exactly the change a from-scratch estimate would see.
//!
//! - **Indirect (updatable):** the rays whose score under the render's metric (as the ray
//!   map's kNN ranks them, [`RayMap::knn_score`]) is *below* the sample's radius, each
//!   contributing its power times the estimator's per-ray weight (1 for the disc,
//!   2cos/(1+cos) for the half-ball, cos for the line), summed exactly
//!   ([`super::exact_sum`]) and divided by π r². At rest, with the rest-pose radius, the
//!   rays counted are the k − 1 that the classic kNN estimate sums (where fewer than k
//!   rest rays lie within the radius cap, every ray below the cap).
//! - **Caustic (per-frame kNN, capped):** the classic estimate over the k nearest caustic
//!   rays, but no farther than the indirect radius; with fewer than k within it, the rays
//!   within it over that disc. A changed caustic ray changes the answer only if it scores
//!   at most the estimate's reach, which is what makes its dirty test exact.

use std::f32::consts::PI;

use super::exact_sum::{Quantum, add_units};
use crate::color::Rgb;
use crate::estimate::{Estimator, Kernel, irradiance};
use crate::math::Vec3;
use crate::paths::{PathStore, StoredRay};
use crate::raymap::geometry::Seg;
use crate::raymap::{
    Domain, KnnQuery, KnnState, Metric, Neighbor, QueryScratch, RangeQuery, RayMap,
};

/// How a frame's density estimates are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GatherRule {
    pub metric: Metric,
    pub estimator: Estimator,
    /// k of the rest radius.
    pub k: usize,
    /// k of the caustic estimate.
    pub caustic_k: usize,
    /// Rays count their extension only as far as the estimate's own radius.
    pub radius_extension: bool,
}

impl GatherRule {
    /// The surface query at `p` with normal `n` for `k` neighbours.
    pub fn query(&self, p: Vec3, n: Vec3, k: usize) -> KnnQuery {
        KnnQuery {
            radius_extension: self.radius_extension,
            ..KnnQuery::surface(p, n, self.metric, k)
        }
    }

    /// A range query whose answer holds every ray scoring at most `r` for `q` (each score
    /// is at least the distance its domain measures).
    pub fn superset(&self, q: &KnnQuery, r: f32) -> RangeQuery {
        let (x, n) = (q.point, q.normal);
        RangeQuery::front(match self.metric {
            Metric::TangentPlane => Domain::Disc { x, n, r },
            Metric::Segment => Domain::Hemisphere { x, n, r },
            Metric::Line => Domain::Sphere { x, r },
        })
    }

    /// The ray's per-ray weight at normal `n` (before 1/(π r²)), if it arrives from the
    /// front.
    #[inline]
    fn ray_weight(&self, ray: &StoredRay, n: Vec3) -> Option<f32> {
        let cos = -ray.dir.dot(n);
        if cos <= 0.0 {
            return None;
        }
        Some(match self.estimator {
            Estimator::Disc => 1.0,
            Estimator::HalfBall => 2.0 * cos / (1.0 + cos),
            Estimator::Line => cos,
        })
    }

    /// What `ray` adds to the indirect sum of the sample with query `q` and radius `r`,
    /// units; `None` when it is not counted. `map` is the map the ray is indexed in.
    #[inline]
    pub fn contribution(
        &self,
        map: &RayMap,
        ray: &StoredRay,
        q: &KnnQuery,
        r: f32,
        quantum: Quantum,
    ) -> Option<[i64; 3]> {
        self.contribution_of_seg(map, &map.seg(ray)?, ray, q, r, quantum)
    }

    /// [`GatherRule::contribution`] of a ray given with its indexed segment in `map`.
    #[inline]
    pub fn contribution_of_seg(
        &self,
        map: &RayMap,
        seg: &Seg,
        ray: &StoredRay,
        q: &KnnQuery,
        r: f32,
        quantum: Quantum,
    ) -> Option<[i64; 3]> {
        let score = map.knn_score_of_seg(seg, q)?;
        if score >= r {
            return None;
        }
        let w = self.ray_weight(ray, q.normal)?;
        Some(quantum.rgb_units(ray.power * w))
    }

    /// The indirect sum from scratch: every ray of `map` counted for (`q`, `r`), units.
    #[allow(clippy::too_many_arguments)]
    pub fn indirect_sum(
        &self,
        map: &RayMap,
        store: &PathStore,
        q: &KnnQuery,
        r: f32,
        quantum: Quantum,
        scratch: &mut QueryScratch,
        found: &mut Vec<Neighbor>,
    ) -> [i64; 3] {
        if r <= 0.0 || store.ray_count() == 0 {
            return [0; 3];
        }
        map.range_frozen(store, &self.superset(q, r), scratch, found);
        found
            .iter()
            .filter_map(|nb| store.ray(nb.key))
            .filter_map(|ray| self.contribution(map, ray, q, r, quantum))
            .fold([0; 3], add_units)
    }

    /// Irradiance of an indirect sum of `units` over radius `r`, W·m⁻².
    pub fn indirect_irradiance(units: [i64; 3], r: f32, quantum: Quantum) -> Rgb {
        if r <= 0.0 {
            return Rgb::BLACK;
        }
        let area = f64::from(PI) * f64::from(r) * f64::from(r);
        Rgb(units.map(|u| (quantum.watts(u) / area) as f32))
    }

    /// The caustic estimate for query `q` (`q.k` = the caustic k) capped at `cap` metres:
    /// (irradiance W·m⁻², reach m).
    pub fn caustic(
        &self,
        map: &RayMap,
        store: &PathStore,
        q: &KnnQuery,
        cap: f32,
        state: &mut KnnState,
        found: &mut Vec<Neighbor>,
    ) -> (Rgb, f32) {
        if cap <= 0.0 || store.ray_count() == 0 {
            return (Rgb::BLACK, cap.max(0.0));
        }
        let q = KnnQuery {
            max_distance: cap,
            ..*q
        };
        // Coherent: `state` (of this map's queries only) warm-starts from the previous
        // answer; the answer is that of a cold query.
        map.knn_coherent_frozen(store, &q, state, found);
        let r = if found.len() >= q.k {
            // The k-th ray sets the radius and is left out of the sum, as in the classic
            // estimate.
            match found.pop() {
                Some(nb) if nb.distance > 0.0 => nb.distance,
                Some(nb) => return (Rgb::BLACK, nb.distance),
                None => return (Rgb::BLACK, cap),
            }
        } else {
            cap
        };
        let rays = found
            .iter()
            .filter_map(|nb| store.ray(nb.key).map(|ray| (ray, nb.distance)));
        let e = irradiance(rays, q.point, q.normal, r, self.estimator, Kernel::Box);
        (e, r)
    }

    /// True when the changed caustic ray with indexed segment `seg` may change the caustic estimate of reach
    /// `reach` at query `q`.
    #[inline]
    pub fn reaches_caustic(map: &RayMap, seg: &Seg, q: &KnnQuery, reach: f32) -> bool {
        map.knn_score_of_seg(seg, q).is_some_and(|s| s <= reach)
    }
}
