//! The ray cache of Lastra, Ureña, Revelles & Montes (2002): a bounded LRU list of bounding
//! spheres, each holding the keys of the rays whose indexed segment meets it.
//!
//! # Creating a sphere (the slow part, as in the original)
//! A sphere (centre `c`, radius `R`, metres) is filled by a full scan over the store: a ray
//! is listed if its indexed segment (see [`RayCacheSettings`]) comes within `R` of `c`
//! (plus a rounding pad of ≈1e-5 of the coordinates, which only adds candidates).
//!
//! # Disc queries
//! A disc `(x, n, r)` lies inside a cached sphere when `|x − c| + r ≤ R`: every ray that
//! crosses the disc then passes through the sphere, so only that sphere's rays are tested
//! (among several such spheres, the one listing the fewest rays). Otherwise a new sphere
//! centred at `x` with `R = max(r, cache_radius)·(1 + margin)` is created, evicting the
//! least recently used one when the list is full.
//!
//! # kNN queries
//! Each metric ([`Metric`](crate::raymap::Metric)) is realised at a point of the indexed segment (the plane
//! crossing, the closest point, the perpendicular foot), so a ray at metric distance
//! `m ≤ R − |x − c|` from `x` passes through the sphere. The query gathers the rays of the
//! sphere with the largest such slack (preferring the smallest sphere whose slack reaches
//! the previous query's k-th distance), selects the k nearest, and accepts them when the
//! k-th distance (or the distance limit, if fewer than k were found) is at most the
//! slack, or when the sphere lists every indexed ray. Otherwise it grows: a new sphere
//! centred at `x` with `R = max(d_k, cache_radius)·(1 + margin)` — valid at once, since
//! the k rays found bound the true k-th distance — or, when fewer than k rays were found
//! and there is no distance limit, twice the current radius; and it retries.
//!
//! # Semantics
//! Answers equal a brute-force scan over the indexed segments: identical sets for range
//! queries, and the k smallest by `(distance, key)` for kNN, as the ray map defines them.
//! The cache assumes a fixed store: call [`RayCache::clear`] after adding rays (removed
//! rays are skipped, their keys being stale).

use crate::math::{Aabb, Vec3};
use crate::paths::{PathStore, RayKey};
use crate::raymap::geometry::{Seg, back_facing};
use crate::raymap::knn::{Cand, knn_score_seg, tie_key};
use crate::raymap::{KnnQuery, Neighbor};

/// Settings of a [`RayCache`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayCacheSettings {
    /// Maximum number of cached spheres (default 64); at least 1.
    pub capacity: usize,
    /// Smallest radius of a new sphere before the margin, metres (default 0.25).
    pub cache_radius: f32,
    /// Relative enlargement of a new sphere beyond what the query needs (default 0.5, so
    /// `R = 1.5 · max(r, cache_radius)`); ≥ 0.
    pub margin: f32,
    /// Metres each ray is indexed beyond its end point (default 0), as the ray map's
    /// `RayMapSettings::extension`; finite and ≥ 0.
    pub extension: f32,
    /// When set, rays are indexed only inside this box (escaping rays are cut where they
    /// leave it), as the ray map indexes them inside its root box. `None` (default): the
    /// whole segment, `[0, ∞)` for escaping rays.
    pub clip: Option<Aabb>,
}

impl RayCacheSettings {
    /// 64 spheres, 0.25 m minimum radius, 50 % margin, no extension, no clip box.
    pub const DEFAULT: RayCacheSettings = RayCacheSettings {
        capacity: 64,
        cache_radius: 0.25,
        margin: 0.5,
        extension: 0.0,
        clip: None,
    };
}

impl Default for RayCacheSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Cumulative counters of a [`RayCache`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCacheStats {
    /// Queries answered (range and kNN).
    pub queries: u64,
    /// Queries answered from a sphere that was cached before the query began.
    pub hits: u64,
    /// Spheres created (each one a full scan over the store).
    pub spheres_created: u64,
    /// kNN retries with a bigger sphere (included in `spheres_created`).
    pub grows: u64,
    /// Spheres evicted (least recently used first).
    pub evictions: u64,
    /// Rays examined by full scans.
    pub rays_scanned: u64,
    /// Sphere entries tested by queries.
    pub rays_tested: u64,
}

impl RayCacheStats {
    /// `hits / queries` (0 before the first query).
    #[must_use]
    pub fn hit_rate(&self) -> f64 {
        if self.queries == 0 {
            0.0
        } else {
            self.hits as f64 / self.queries as f64
        }
    }
}

/// One cached bounding sphere.
#[derive(Clone, Debug)]
struct Sphere {
    /// Centre, metres.
    centre: Vec3,
    /// Radius, metres.
    radius: f32,
    /// Rays whose indexed segment meets the (padded) sphere.
    keys: Vec<RayKey>,
    /// True when `keys` holds every ray indexed at creation time.
    complete: bool,
    /// LRU stamp.
    last_used: u64,
}

/// The Lastra et al. ray cache; see the module docs.
#[derive(Clone, Debug)]
pub struct RayCache {
    settings: RayCacheSettings,
    spheres: Vec<Sphere>,
    clock: u64,
    stats: RayCacheStats,
    cands: Vec<Cand>,
    spare: Vec<Vec<RayKey>>,
    /// The previous kNN answer's k-th distance, metres (sphere choice and first radius).
    kth_hint: f32,
}

impl Default for RayCache {
    fn default() -> Self {
        Self::new(RayCacheSettings::default())
    }
}

impl RayCache {
    /// An empty cache.
    #[must_use]
    pub fn new(settings: RayCacheSettings) -> Self {
        debug_assert!(settings.capacity >= 1);
        debug_assert!(settings.cache_radius.is_finite() && settings.cache_radius >= 0.0);
        debug_assert!(settings.margin.is_finite() && settings.margin >= 0.0);
        debug_assert!(settings.extension.is_finite() && settings.extension >= 0.0);
        RayCache {
            settings,
            spheres: Vec::with_capacity(settings.capacity.max(1)),
            clock: 0,
            stats: RayCacheStats::default(),
            cands: Vec::new(),
            spare: Vec::new(),
            kth_hint: 0.0,
        }
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &RayCacheSettings {
        &self.settings
    }

    /// Cumulative counters.
    #[must_use]
    pub fn stats(&self) -> RayCacheStats {
        self.stats
    }

    /// Zeroes the counters.
    pub fn reset_stats(&mut self) {
        self.stats = RayCacheStats::default();
    }

    /// Drops every cached sphere (keeping their memory for reuse); needed after rays were
    /// added to the store.
    pub fn clear(&mut self) {
        for s in self.spheres.drain(..) {
            self.spare.push(s.keys);
        }
        self.kth_hint = 0.0;
    }

    /// Number of cached spheres (at most `capacity`).
    #[must_use]
    pub fn sphere_count(&self) -> usize {
        self.spheres.len()
    }

    /// The cached spheres as `(centre, radius, listed rays)`, metres.
    pub fn spheres(&self) -> impl Iterator<Item = (Vec3, f32, usize)> + '_ {
        self.spheres
            .iter()
            .map(|s| (s.centre, s.radius, s.keys.len()))
    }

    /// Bytes held by the cached spheres (headers and key capacity).
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        self.spheres
            .iter()
            .map(|s| {
                std::mem::size_of::<Sphere>() + s.keys.capacity() * std::mem::size_of::<RayKey>()
            })
            .sum()
    }

    /// The ray's indexed segment under the settings.
    #[inline]
    fn seg(&self, ray: &crate::paths::StoredRay) -> Option<Seg> {
        Seg::of(ray, self.settings.extension, self.settings.clip.as_ref())
    }

    /// Creates a sphere by a full scan over `store`, evicting the least recently used one
    /// if the list is full; returns its index.
    fn create(&mut self, store: &PathStore, centre: Vec3, radius: f32) -> usize {
        debug_assert!(centre.is_finite() && radius >= 0.0);
        let radius = radius.min(f32::MAX);
        // Scan every ray against the padded sphere.
        let mut keys = self.spare.pop().unwrap_or_default();
        keys.clear();
        let pad = 1e-5 * (radius + centre.abs().max_element()) + 1e-6;
        let lim2 = (radius + pad) * (radius + pad);
        let mut indexed = 0usize;
        for (key, ray) in store.rays() {
            let Some(s) = self.seg(ray) else {
                continue;
            };
            indexed += 1;
            let t = (centre - s.o).dot(s.d).clamp(s.t0, s.t1);
            if (s.at(t) - centre).length_squared() <= lim2 {
                keys.push(key);
            }
        }
        self.stats.rays_scanned += store.ray_count() as u64;
        self.stats.spheres_created += 1;
        // Evict the least recently used sphere if full.
        if self.spheres.len() >= self.settings.capacity.max(1)
            && let Some((i, _)) = self
                .spheres
                .iter()
                .enumerate()
                .min_by_key(|(_, s)| s.last_used)
        {
            let old = self.spheres.swap_remove(i);
            self.spare.push(old.keys);
            self.stats.evictions += 1;
        }
        self.clock += 1;
        self.spheres.push(Sphere {
            centre,
            radius,
            complete: keys.len() == indexed,
            keys,
            last_used: self.clock,
        });
        self.spheres.len() - 1
    }

    /// Marks sphere `i` as used now.
    #[inline]
    fn touch(&mut self, i: usize) {
        self.clock += 1;
        self.spheres[i].last_used = self.clock;
    }

    /// Every ray crossing the disc of radius `r` (metres) around `x` in the plane with
    /// unit normal `n`, at a parameter on its indexed segment, with `|p* − x|` as the
    /// distance, into `out` (cleared; unordered). Front-side only (`d·n < 0`) when
    /// `front_side`.
    pub fn range_disc(
        &mut self,
        store: &PathStore,
        x: Vec3,
        n: Vec3,
        r: f32,
        front_side: bool,
        out: &mut Vec<Neighbor>,
    ) {
        debug_assert!(x.is_finite() && r.is_finite() && r >= 0.0);
        debug_assert!((n.length() - 1.0).abs() < 1e-3, "unit normal");
        out.clear();
        self.stats.queries += 1;
        // Use the smallest cached sphere holding the disc's ball, else create one.
        let cached = self
            .spheres
            .iter()
            .enumerate()
            .filter(|(_, s)| (x - s.centre).length() + r <= s.radius)
            .min_by_key(|(_, s)| s.keys.len())
            .map(|(i, _)| i);
        let i = match cached {
            Some(i) => {
                self.stats.hits += 1;
                self.touch(i);
                i
            }
            None => {
                let radius = r.max(self.settings.cache_radius) * (1.0 + self.settings.margin);
                self.create(store, x, radius)
            }
        };
        // Test the sphere's rays.
        let sphere = &self.spheres[i];
        self.stats.rays_tested += sphere.keys.len() as u64;
        for &key in &sphere.keys {
            let Some(ray) = store.ray(key) else {
                continue;
            };
            if front_side && back_facing(ray.dir, n) {
                continue;
            }
            if let Some(distance) = self.seg(ray).and_then(|s| s.plane_distance(x, n))
                && distance <= r
            {
                out.push(Neighbor { key, distance });
            }
        }
    }

    /// The cached sphere a kNN query at `x` should try first, if any contains `x`.
    fn pick_knn(&self, x: Vec3) -> Option<usize> {
        let slack = |s: &Sphere| s.radius - (x - s.centre).length();
        let hint = self.kth_hint;
        let likely = self
            .spheres
            .iter()
            .enumerate()
            .filter(|(_, s)| slack(s) > 0.0 && slack(s) >= hint)
            .min_by_key(|(_, s)| s.keys.len())
            .map(|(i, _)| i);
        likely.or_else(|| {
            self.spheres
                .iter()
                .enumerate()
                .filter(|(_, s)| slack(s) > 0.0)
                .max_by(|a, b| slack(a.1).total_cmp(&slack(b.1)))
                .map(|(i, _)| i)
        })
    }

    /// The k nearest rays to `q.point` under `q.metric` (the ray map's definitions, on the
    /// indexed segments), ascending by `(distance, key)`, into `out` (cleared);
    /// front-side only (`d·q.normal < 0`) when `q.front_side`, measured on the front part
    /// only when `q.half_space`, with rays extended by their score when
    /// `q.radius_extension` (up to the cache's extension), none farther than
    /// `q.max_distance` metres.
    pub fn knn(&mut self, store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>) {
        debug_assert!(q.point.is_finite() && !q.max_distance.is_nan());
        out.clear();
        self.stats.queries += 1;
        if q.k == 0 {
            self.stats.hits += 1;
            return;
        }
        let x = q.point;
        let grow = 1.0 + self.settings.margin;
        let mut created = false;
        let mut next = self.pick_knn(x);
        let mut radius = self.kth_hint.max(self.settings.cache_radius) * grow;
        loop {
            // Take the chosen sphere, or create one centred at the query point.
            let i = match next {
                Some(i) => {
                    self.touch(i);
                    i
                }
                None => {
                    created = true;
                    self.create(store, x, radius)
                }
            };
            // Gather its rays and select the k nearest.
            let sphere = &self.spheres[i];
            let slack = sphere.radius - (x - sphere.centre).length();
            self.stats.rays_tested += sphere.keys.len() as u64;
            self.cands.clear();
            for &key in &sphere.keys {
                let Some(ray) = store.ray(key) else {
                    continue;
                };
                if let Some(d) = Seg::of(ray, self.settings.extension, self.settings.clip.as_ref())
                    .and_then(|s| knn_score_seg(&s, q, self.settings.extension))
                    && d <= q.max_distance
                {
                    self.cands
                        .push(Cand::new(d, tie_key(ray.origin, ray.dir), key));
                }
            }
            if self.cands.len() > q.k {
                self.cands.select_nth_unstable(q.k - 1);
                self.cands.truncate(q.k);
            }
            // Accept if no ray outside the sphere can be nearer than the k-th.
            let need = if self.cands.len() == q.k {
                self.cands.iter().map(Cand::d).fold(0.0, f32::max)
            } else {
                q.max_distance
            };
            if need <= slack || sphere.complete {
                if need.is_finite() {
                    self.kth_hint = need;
                }
                break;
            }
            // Grow: a sphere at x that surely holds the k nearest, or twice as big.
            radius = if need.is_finite() {
                need.max(self.settings.cache_radius) * grow
            } else {
                2.0 * sphere.radius.max(slack).max(self.settings.cache_radius)
            };
            if created {
                self.stats.grows += 1;
            }
            next = None;
        }
        if !created {
            self.stats.hits += 1;
        }
        self.cands.sort_unstable();
        out.extend(self.cands.iter().map(|c| Neighbor {
            key: c.key(),
            distance: c.d(),
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::paths::StoredRay;
    use crate::raymap::Metric;

    fn store_of_vertical_rays() -> PathStore {
        // A 21 × 21 grid of rays falling onto the floor y = 0, 0.1 m apart.
        let mut store = PathStore::default();
        for i in 0..21 {
            for j in 0..21 {
                let o = Vec3::new(i as f32 * 0.1, 1.0, j as f32 * 0.1);
                store.push_path(0, [StoredRay::new(o, -Vec3::Y, 1.0, Rgb::WHITE)]);
            }
        }
        store
    }

    #[test]
    fn disc_inside_a_sphere_is_a_hit_and_lru_evicts() {
        let store = store_of_vertical_rays();
        let mut cache = RayCache::new(RayCacheSettings {
            capacity: 2,
            cache_radius: 0.3,
            ..RayCacheSettings::default()
        });
        let mut out = Vec::new();
        let x = Vec3::new(1.0, 0.0, 1.0);
        cache.range_disc(&store, x, Vec3::Y, 0.12, true, &mut out);
        assert_eq!(out.len(), 5, "centre and its four neighbours 0.1 m away");
        assert_eq!(cache.stats().hits, 0);
        cache.range_disc(&store, x + Vec3::X * 0.05, Vec3::Y, 0.12, true, &mut out);
        assert_eq!(cache.stats().hits, 1);
        // Two far queries fill the list; the first sphere is the least recently used.
        cache.range_disc(&store, Vec3::ZERO, Vec3::Y, 0.05, true, &mut out);
        cache.range_disc(&store, Vec3::splat(2.0), Vec3::Y, 0.05, true, &mut out);
        assert_eq!(cache.sphere_count(), 2);
        assert_eq!(cache.stats().evictions, 1);
        // From below nothing arrives from the front.
        cache.range_disc(&store, x, -Vec3::Y, 0.12, true, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn knn_grows_until_the_answer_is_certain() {
        let store = store_of_vertical_rays();
        let mut cache = RayCache::new(RayCacheSettings {
            cache_radius: 0.05,
            margin: 0.0,
            ..RayCacheSettings::default()
        });
        let mut out = Vec::new();
        let q = KnnQuery::surface(Vec3::new(1.0, 0.0, 1.0), Vec3::Y, Metric::TangentPlane, 9);
        cache.knn(&store, &q, &mut out);
        assert_eq!(out.len(), 9);
        let far = out.last().unwrap().distance;
        assert!(
            (far - 0.1 * 2f32.sqrt()).abs() < 1e-5,
            "the 3 × 3 block, {far}"
        );
        assert!(cache.stats().grows >= 1);
        // Fewer rays than k: the sphere grows until it lists every ray.
        let q = KnnQuery::surface(Vec3::ZERO, Vec3::Y, Metric::Segment, 1000);
        cache.knn(&store, &q, &mut out);
        assert_eq!(out.len(), 441);
        let q = KnnQuery::surface(Vec3::ZERO, Vec3::Y, Metric::Segment, usize::MAX);
        cache.knn(&store, &q, &mut out);
        assert_eq!(out.len(), 441);
    }
}
