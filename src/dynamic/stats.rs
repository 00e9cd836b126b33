//! What one update did, for logs and benchmarks (JSON field names carry their units).

/// Counts and timings of one [`crate::engine::Engine::update`].
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct UpdateStats {
    /// Objects whose geometry changed (moved, added or removed).
    pub objects_changed: u32,
    /// Materials whose value changed.
    pub materials_changed: u32,
    /// Punctual lights whose value changed.
    pub lights_changed: u32,
    /// Rays returned by the swept-box queries (and scans), summed over changed objects;
    /// a box query may also return rays whose removal its map has deferred.
    pub candidates: u64,
    /// Changed objects searched by a scan of every stored ray instead of a ray-map box
    /// query, because their swept box left the map's root box (rays outside it are not
    /// indexed).
    pub scan_fallbacks: u32,
    /// Rays that ended on an instance using a changed material (tested for the triangle).
    pub material_candidates: u64,
    /// Paths whose emission was evaluated again because the light set changed.
    pub emission_checked_paths: u64,
    /// Of those, paths whose emitted ray (or light) differs and which were reshot whole.
    pub emission_changed_paths: u64,
    /// Rays found affected by the exact tests (geometry, material, emission).
    pub affected_rays: u64,
    /// Paths cut and reshot.
    pub affected_paths: u64,
    /// Rays removed from the store and the ray map.
    pub rays_removed: u64,
    /// Rays added to the store and the ray map.
    pub rays_added: u64,
    /// True when every path was traced afresh instead of cut and reshot (every path's
    /// emission changed, or the cut suffixes held most of the rays).
    pub retraced_all: bool,
    /// True when the ray map was started afresh (most rays replaced, or the scene grew
    /// out of its root box) instead of patched.
    pub map_rebuilt: bool,
    /// Updating the acceleration structure and the light set, milliseconds.
    pub accel_ms: f64,
    /// Box queries and scans for candidate rays, milliseconds.
    pub search_ms: f64,
    /// Exact tests of the candidates and the emission check, milliseconds.
    pub exact_ms: f64,
    /// Cutting and reshooting the affected paths, milliseconds.
    pub retrace_ms: f64,
    /// Removing and inserting rays in the ray map (or rebuilding it), milliseconds.
    pub map_ms: f64,
    /// The whole update, milliseconds.
    pub total_ms: f64,
    /// The brute-force check of the search, when
    /// [`crate::engine::EngineSettings::cross_check`] is on.
    pub cross_check: Option<CrossCheck>,
}

/// The search checked against the exact geometric test applied to every stored ray.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CrossCheck {
    /// Rays the exact test marks affected when applied to every stored ray.
    pub affected_rays: u64,
    /// Of those, rays the swept-box search did not return (0 when the search is sound).
    pub missed_rays: u64,
}
