//! The ray map: a lazily built kd-tree over the rays of a [`PathStore`] that answers
//! ray-proximity queries (range queries over discs, half-balls, balls and boxes; k-nearest
//! queries under the tangent-plane, segment and supporting-line metrics).
//!
//! The tree never sees scene types. Its leaves store [`RayKey`]s with a copy of each ray's
//! indexed segment (see `leaf_ray.rs`) and check keys against the `&PathStore` passed to
//! every call, so the store must be the one the map indexes.
//!
//! # What is indexed
//! Ray `o + t·d` (unit `d`, metres) is indexed over its *indexed interval*: `[0, length +
//! extension]` clipped to the root box (`bounds` of [`RayMap::new`]), see
//! [`RayMap::indexed_interval`]. Escaping rays (length ∞) are thereby cut where they leave
//! the scene, and parts of rays outside the root box are not indexed. Every query is
//! defined on that interval, so the map answers exactly what a brute-force scan over the
//! indexed intervals answers.
//!
//! A ray is referenced by every leaf whose box, grown by a small padding
//! ([`RayMap::padding`], ≈ 2·10⁻⁵ of the scene size), its indexed segment meets. The padding
//! makes the references a superset of the exactly overlapping leaves, which keeps box
//! pruning valid under rounding; rays are never clipped in storage.
//!
//! # Lazy construction, directional splits, memory budget
//! See `build.rs` and `budget.rs`; in short: the root starts as one leaf with every ray; a
//! leaf is split when a `&mut` query reaches it and it holds more than
//! [`RayMapSettings::max_leaf_rays`] references, unless every split would leave a child
//! with nearly all of them ([`RayMapSettings::max_child_fraction`]); least-recently-used
//! subtrees are collapsed back into leaves when a split would exceed the budget, which by
//! default is [`DEFAULT_BUDGET_FACTOR`] times the root leaf's bytes, at least
//! [`DEFAULT_BUDGET_FLOOR_BYTES`] ([`RayMap::memory_budget_bytes`]). Answers never depend
//! on the tree's shape.
//!
//! # Two query modes
//! `&mut self` methods ([`RayMap::range`], [`RayMap::knn`], [`RayMap::knn_coherent`])
//! refine the tree and keep the LRU clock; `&self` "frozen" methods
//! ([`RayMap::range_frozen`], [`RayMap::knn_frozen`], [`RayMap::knn_coherent_frozen`]) treat
//! unsplit leaves as leaves and never mutate, so parallel callers can share one map (each
//! with its own [`QueryScratch`] / [`KnnState`]). Both give the same answers.

mod box_query;
mod brute_force;
mod budget;
mod build;
pub(crate) mod geometry;
mod key_set;
pub(crate) mod knn;
mod leaf_ray;
mod node;
mod patch;
mod range;
mod refine;
mod scratch;
mod update;
mod validate;
mod walk;

pub use budget::{DEFAULT_BUDGET_FACTOR, DEFAULT_BUDGET_FLOOR_BYTES, NODE_BYTES, REF_BYTES};
pub use knn::{CandidateSet, KnnQuery, KnnState, Metric};
pub use patch::PatchStats;
pub use range::{Domain, RangeQuery};
pub use scratch::{QueryScratch, QueryStats};

use crate::math::{Aabb, Vec3};
use crate::paths::{PathStore, RayKey, StoredRay};
use geometry::{Seg, clip_interval};
use node::{Arena, Node, dir_bounds};

/// Build and query settings of a [`RayMap`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayMapSettings {
    /// A leaf with more references than this is split when a query reaches it (default 64:
    /// leaves scan their segment copies contiguously, so fewer, larger leaves beat a deeper
    /// tree; 16 and 32 were slower on `raymap bench queries`, 128 about as fast).
    pub max_leaf_rays: usize,
    /// Leaves at this depth are never split (default 30).
    pub max_depth: u32,
    /// Leaves whose box diagonal is at most this fraction of the root diagonal are never
    /// split (default 1e-3).
    pub min_extent_fraction: f32,
    /// A spatial split is refused when one of its children would keep more than this
    /// fraction of the leaf's references (default 0.875; must lie in (0.5, 1]). Long rays
    /// straddling the plane go to both children, and a split that barely separates them
    /// adds up to one reference per ray without making any leaf much smaller to scan:
    /// taken level after level, such splits grow the references exponentially with depth.
    /// A leaf that no split passes is split by direction or settles.
    pub max_child_fraction: f32,
    /// Upper bound of [`RayMap::memory_bytes`] in bytes. `None` (the default) bounds the
    /// map by [`DEFAULT_BUDGET_FACTOR`] times the bytes of its root leaf when it is built
    /// (one node plus [`REF_BYTES`] per indexed ray), and by at least
    /// [`DEFAULT_BUDGET_FLOOR_BYTES`]; `Some(usize::MAX)` for no limit. A budget below the
    /// root leaf means no splits. [`RayMap::memory_budget_bytes`] gives the bound in force.
    pub memory_budget_bytes: Option<usize>,
    /// Metres each ray is indexed beyond its end point (default 0), so queries also count
    /// plane crossings and near passes past the end (used for concave corners; it can leak
    /// light through thin walls). Must be finite and ≥ 0.
    pub extension: f32,
    /// Allow directional split nodes (default true).
    pub enable_directional_splits: bool,
    /// A directional split replaces the best spatial split when that split's expected
    /// relative query cost `(n_l·V_l + n_r·V_r) / (n·V)` exceeds this value (default 0.85;
    /// a sign split costs ≈ 5/6 for front-side queries with axis-aligned normals).
    pub directional_split_cost: f32,
    /// Leaves holding at most this many references prefer a directional split (default
    /// 128, twice `max_leaf_rays`), so the last level above the leaves culls by direction.
    pub directional_below_refs: usize,
    /// The kNN candidate set (default [`CandidateSet::Heap`]).
    pub candidate_set: CandidateSet,
    /// Let [`RayMap::patch`] leave removed rays in large leaves as stale references for a
    /// while instead of filtering those leaves at once (default false). Range and box
    /// queries skip stale keys with the store lookup they make anyway, but a kNN answer
    /// holding one is computed again, so this suits maps that answer box queries (the
    /// engine's invalidation map), not maps for density estimates.
    pub defer_large_leaf_removals: bool,
    /// Let [`RayMap::patch`] leave a leaf's removed rays in it as stale references until
    /// they would reach 1/[`LAZY_STALE_FRACTION`] of its references, when the leaf is
    /// filtered against the store's live keys (default false; ignored with
    /// `defer_large_leaf_removals`). A patch then reads about that many references per
    /// removed reference (one per leaf a removed ray reaches), where filtering at once
    /// reads every reference of every leaf a removed ray reaches (in a refined map most of
    /// the map). Range queries skip stale keys with
    /// the store lookup they make anyway, but a kNN answer holding one is computed again:
    /// this suits maps that answer range queries (the rest-radius estimate's indirect
    /// map); [`RayMap::set_lazy_leaf_removals`] turns it off and drops the stale keys.
    pub lazy_leaf_removals: bool,
    /// Give the children of a spatial split room for 1/[`LEAF_GROWTH_FRACTION`] more
    /// references than they get (default false), so that the first patches adding rays to
    /// them write in place. Without it every leaf a patch adds to is moved to a larger
    /// allocation: in a map refined for a 10⁶-path frame, the first patch moved most of
    /// its references (gigabytes, into fresh pages). For maps kept and patched between
    /// frames; a map built for one render would only hold the room unused.
    pub reserve_leaf_growth: bool,
}

/// See [`RayMapSettings::lazy_leaf_removals`]: stale references a leaf may hold, as a
/// fraction of its references (1/16).
pub const LAZY_STALE_FRACTION: usize = 16;

/// How much a leaf grows when a patch fills it, and the room a split leaves with
/// [`RayMapSettings::reserve_leaf_growth`]: 1/8 of its references.
pub const LEAF_GROWTH_FRACTION: usize = 8;

impl RayMapSettings {
    /// The defaults: 64 rays per leaf, depth 30, extent 1e-3, children of at most 7/8 of
    /// the references, the proportional budget, no extension, directional splits on,
    /// max-heap candidates, removals filtered at once.
    pub const DEFAULT: RayMapSettings = RayMapSettings {
        max_leaf_rays: 64,
        max_depth: 30,
        min_extent_fraction: 1e-3,
        max_child_fraction: 0.875,
        memory_budget_bytes: None,
        extension: 0.0,
        enable_directional_splits: true,
        directional_split_cost: 0.85,
        directional_below_refs: 128,
        candidate_set: CandidateSet::Heap,
        defer_large_leaf_removals: false,
        lazy_leaf_removals: false,
        reserve_leaf_growth: false,
    };
}

impl Default for RayMapSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One query result: a ray and its distance under the query's metric, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbor {
    /// The ray.
    pub key: RayKey,
    /// Metric distance from the query point, metres (0 for box queries).
    pub distance: f32,
}

/// Tree-wide counters (cumulative since construction).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MapStats {
    /// Spatial splits performed.
    pub spatial_splits: u64,
    /// Directional splits performed.
    pub directional_splits: u64,
    /// Subtrees collapsed back into leaves by the memory budget.
    pub collapses: u64,
    /// Splits refused because the budget could not make room.
    pub budget_refusals: u64,
}

/// A lazily built kd-tree over the rays of a [`PathStore`]; see the module docs.
#[derive(Clone, Debug)]
pub struct RayMap {
    settings: RayMapSettings,
    /// Upper bound of [`RayMap::memory_bytes`], bytes (the settings' budget or the default
    /// rule's, fixed when the map is built).
    budget: usize,
    bounds: Aabb,
    pad: f32,
    min_diagonal: f32,
    arena: Arena,
    ref_total: usize,
    epoch: u32,
    exhausted_epoch: Option<u32>,
    stats: MapStats,
    /// Memory of the leaf split in progress (splits made one at a time).
    split: build::SplitScratch,
    /// Node stack reused by insert and remove walks (no allocation per ray).
    walk_stack: Vec<walk::WalkEntry>,
    /// The nodes one insert or remove walk reached (reused likewise).
    walk_nodes: Vec<u32>,
    /// Keys of removed rays still referenced as stale by large leaves (see `patch.rs`).
    deferred: patch::RemovedSet,
    /// Upper bound of the stale references those keys hold.
    deferred_refs: usize,
    /// [`PathStore::removals`] when the map was built: while the store still reports it,
    /// no key of the map can be stale.
    built_at_removals: u64,
}

impl RayMap {
    /// A map over every live ray of `store`: one root leaf with box `bounds` (the scene
    /// bounds, metres, finite) referencing every ray whose indexed interval is non-empty.
    #[must_use]
    pub fn new(store: &PathStore, bounds: Aabb, settings: RayMapSettings) -> Self {
        Self::new_filtered(store, bounds, settings, |_| true)
    }

    /// Like [`RayMap::new`] over only the rays of `store` for which `keep` is true (the
    /// rays one density estimate gathers, say). The map then holds and answers only those;
    /// patches must add only such rays. [`RayMap::validate`] checks maps over every ray.
    #[must_use]
    pub fn new_filtered(
        store: &PathStore,
        bounds: Aabb,
        settings: RayMapSettings,
        keep: impl Fn(&StoredRay) -> bool,
    ) -> Self {
        debug_assert!(bounds.min.is_finite() && bounds.max.is_finite() && !bounds.is_empty());
        debug_assert!(settings.extension.is_finite() && settings.extension >= 0.0);
        debug_assert!(settings.max_child_fraction > 0.5 && settings.max_child_fraction <= 1.0);
        let diag = bounds.diagonal();
        let scale = diag + bounds.min.abs().max(bounds.max.abs()).max_element();
        let mut map = RayMap {
            settings,
            budget: usize::MAX,
            bounds,
            pad: 2e-5 * scale,
            min_diagonal: settings.min_extent_fraction * diag,
            arena: Arena::default(),
            ref_total: 0,
            epoch: 0,
            exhausted_epoch: None,
            stats: MapStats::default(),
            split: build::SplitScratch::default(),
            walk_stack: Vec::new(),
            walk_nodes: Vec::new(),
            deferred: patch::RemovedSet::default(),
            deferred_refs: 0,
            built_at_removals: store.removals(),
        };
        // Reference every indexed ray from the root leaf.
        let mut refs = Vec::new();
        crate::math::reserve_exact_huge(&mut refs, store.ray_count());
        let mut dirs = Vec::with_capacity(store.ray_count());
        for (key, ray) in store.rays().filter(|(_, r)| keep(r)) {
            if let Some(seg) = map.seg(ray) {
                refs.push(leaf_ray::LeafRay { seg, key });
                dirs.push(ray.dir);
            }
        }
        map.ref_total = refs.len();
        map.budget = settings
            .memory_budget_bytes
            .unwrap_or_else(|| budget::default_budget_bytes(refs.len()));
        let root = Node::leaf(bounds, dir_bounds(dirs), refs, 0, 0);
        map.arena = Arena::with_root(root);
        map
    }

    /// The root box to give a map over the rays of a scene with bounds `scene` when rays
    /// are extended by `extension` metres: the scene bounds grown by 1e-3 of their diagonal
    /// plus the extension. Rays end exactly on the scene's outermost surfaces (the walls
    /// of a room), and clipping their indexed interval to the unpadded box would cut their
    /// end point — and every plane crossing there — away by rounding. An empty scene
    /// gets the cube from −1 m to 1 m.
    #[must_use]
    pub fn root_box_for(scene: Aabb, extension: f32) -> Aabb {
        // A scene without triangles has no rays to hold: any finite box does.
        if scene.is_empty() {
            return Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        }
        let pad = Vec3::splat(1e-3 * scene.diagonal() + extension);
        Aabb::new(scene.min - pad, scene.max + pad)
    }

    /// A map like [`RayMap::new`] but refined up front wherever the termination rules
    /// (and the budget) allow; for tests and comparisons.
    #[must_use]
    pub fn build_eager(store: &PathStore, bounds: Aabb, settings: RayMapSettings) -> Self {
        let mut map = Self::new(store, bounds, settings);
        map.refine_all(store);
        map
    }

    /// The settings the map was built with.
    #[must_use]
    pub fn settings(&self) -> &RayMapSettings {
        &self.settings
    }

    /// The root box, metres.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Metres by which node boxes are grown for reference and pruning tests.
    #[must_use]
    pub fn padding(&self) -> f32 {
        self.pad
    }

    /// Sets the candidate set used by later kNN queries (it does not change answers).
    pub fn set_candidate_set(&mut self, c: CandidateSet) {
        self.settings.candidate_set = c;
    }

    /// The indexed interval `[t0, t1]` of `ray` (metres along its direction): `[0, length
    /// + extension]` clipped to the root box; `None` when the ray is not indexed. When both
    /// `origin` and the extended end point lie in the root box it is exactly
    /// `[0, length + extension]`.
    #[must_use]
    pub fn indexed_interval(&self, ray: &StoredRay) -> Option<(f32, f32)> {
        let end = ray.length + self.settings.extension;
        if end.is_finite()
            && self.bounds.contains(ray.origin)
            && self.bounds.contains(ray.origin + ray.dir * end)
        {
            return Some((0.0, end));
        }
        clip_interval(ray.origin, ray.dir, 0.0, end, &self.bounds)
    }

    /// True when `store` may have removed rays this map still references (it has removed
    /// some since the map was built); false means every key of the map is live.
    #[inline]
    pub(crate) fn may_hold_stale_keys(&self, store: &PathStore) -> bool {
        store.removals() != self.built_at_removals
    }

    /// The ray as an indexed segment.
    #[inline]
    pub(crate) fn seg(&self, ray: &StoredRay) -> Option<Seg> {
        debug_assert!(ray.origin.is_finite() && ray.dir.is_finite());
        debug_assert!((ray.dir.length() - 1.0).abs() < 1e-3, "unit direction");
        self.indexed_interval(ray).map(|(t0, t1)| Seg {
            o: ray.origin,
            d: ray.dir,
            t0,
            t1,
        })
    }

    /// Number of live nodes (leaves and interior).
    #[must_use]
    pub fn node_count(&self) -> usize {
        self.arena.live
    }

    /// Number of leaves.
    #[must_use]
    pub fn leaf_count(&self) -> usize {
        // A full binary tree has one more leaf than interior nodes.
        self.arena.live.div_ceil(2)
    }

    /// Number of ray references held by all leaves (a ray crossing several leaves counts
    /// once per leaf; stale keys count until dropped).
    #[must_use]
    pub fn reference_count(&self) -> usize {
        self.ref_total
    }

    /// Cumulative split / collapse counters.
    #[must_use]
    pub fn stats(&self) -> MapStats {
        self.stats
    }

    /// The box of `b` grown by the padding.
    #[inline]
    pub(crate) fn padded(&self, b: &Aabb) -> Aabb {
        geometry::padded(b, self.pad)
    }

    /// Starts a new `&mut` query: advances the LRU clock.
    pub(crate) fn begin_epoch(&mut self) {
        if self.epoch == u32::MAX {
            // Renumber on wrap-around: every node becomes "old" at once.
            for n in &mut self.arena.nodes {
                n.last_visit = 0;
            }
            self.epoch = 0;
            self.exhausted_epoch = None;
        }
        self.epoch += 1;
    }

    /// True when a front-side query with unit normal `n` can skip node `i`.
    #[inline]
    pub(crate) fn all_back(&self, i: u32, n: Vec3) -> bool {
        let node = &self.arena.nodes[i as usize];
        geometry::dir_box_all_back(n, node.dir_min, node.dir_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;

    fn ray(o: Vec3, d: Vec3, length: f32) -> StoredRay {
        StoredRay::new(o, d.normalize(), length, Rgb::WHITE)
    }

    #[test]
    fn root_box_keeps_rays_ending_on_the_scene_bounds_whole() {
        // A ray ending exactly on the scene's outermost face keeps its end (and extension)
        // on the indexed interval only with the padded root box.
        let scene = Aabb::new(Vec3::ZERO, Vec3::new(0.556, 0.5488, 0.5592));
        let store = PathStore::default();
        let end = Vec3::new(0.3, 0.2, 0.5592);
        let o = Vec3::new(0.1, 0.4, 0.1);
        let r = ray(o, end - o, (end - o).length());
        let ext = 1e-4;
        let s = RayMapSettings {
            extension: ext,
            ..RayMapSettings::DEFAULT
        };
        let map = RayMap::new(&store, RayMap::root_box_for(scene, ext), s);
        let (_, t1) = map.indexed_interval(&r).unwrap();
        assert!(t1 >= r.length + ext * 0.999, "{t1} vs {}", r.length + ext);
    }

    #[test]
    fn indexed_interval_clips_escaping_and_extends_finite_rays() {
        let store = PathStore::default();
        let b = Aabb::new(Vec3::ZERO, Vec3::splat(2.0));
        let map = RayMap::new(&store, b, RayMapSettings::default());
        let escaping = ray(Vec3::splat(1.0), Vec3::X, f32::INFINITY);
        assert_eq!(map.indexed_interval(&escaping), Some((0.0, 1.0)));
        let inside = ray(Vec3::splat(0.5), Vec3::Y, 0.5);
        assert_eq!(map.indexed_interval(&inside), Some((0.0, 0.5)));
        let outside = ray(Vec3::splat(3.0), Vec3::X, 1.0);
        assert_eq!(map.indexed_interval(&outside), None);
        let ext = RayMap::new(
            &store,
            b,
            RayMapSettings {
                extension: 0.25,
                ..RayMapSettings::default()
            },
        );
        assert_eq!(ext.indexed_interval(&inside), Some((0.0, 0.75)));
        let near_wall = ray(Vec3::new(1.0, 1.0, 1.5), Vec3::Z, 0.4);
        assert_eq!(ext.indexed_interval(&near_wall), Some((0.0, 0.5)));
    }

    #[test]
    fn key_slot_index_is_the_low_half_of_as_ffi() {
        // The dedupe stamps rely on slotmap 1.1 putting the slot index in the low 32 bits.
        let mut store = PathStore::default();
        let r = ray(Vec3::ZERO, Vec3::X, 1.0);
        store.push_path(0, [r, r, r]);
        let idx: Vec<u64> = store
            .rays()
            .map(|(k, _)| slotmap::Key::data(&k).as_ffi() & 0xffff_ffff)
            .collect();
        assert_eq!(idx, vec![1, 2, 3]);
    }
}
