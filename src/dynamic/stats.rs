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

/// The tail of a run of frame times (milliseconds): nearest-rank percentiles, so each is
/// a time some frame took. A game feels its worst frame, and a median hides it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FrameTimeTails {
    /// Frames summarised.
    pub frames: usize,
    /// Median (nearest rank), ms.
    pub p50_ms: f64,
    /// 95th percentile, ms.
    pub p95_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Slowest frame, ms.
    pub max_ms: f64,
}

impl FrameTimeTails {
    /// The tails of `times_ms`, or `None` when it is empty. Times are ordered by
    /// [`f64::total_cmp`]: a (positive) NaN sorts last and shows as the maximum.
    #[must_use]
    pub fn of(times_ms: &[f64]) -> Option<Self> {
        if times_ms.is_empty() {
            return None;
        }
        let mut sorted = times_ms.to_vec();
        sorted.sort_by(f64::total_cmp);
        // Nearest rank: the smallest time with at least p % of the frames at or below it.
        let rank = |p: f64| {
            let r = (p / 100.0 * sorted.len() as f64).ceil() as usize;
            sorted[r.clamp(1, sorted.len()) - 1]
        };
        Some(FrameTimeTails {
            frames: sorted.len(),
            p50_ms: rank(50.0),
            p95_ms: rank(95.0),
            p99_ms: rank(99.0),
            max_ms: sorted[sorted.len() - 1],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::FrameTimeTails;

    proptest::proptest! {
        /// Each percentile is the smallest time with at least p % of the times at or
        /// below it (checked by counting), and the maximum is the largest.
        #[test]
        fn tails_are_nearest_rank_percentiles(times in proptest::collection::vec(0.0f64..1e4, 1..300)) {
            let t = FrameTimeTails::of(&times).unwrap();
            proptest::prop_assert_eq!(t.frames, times.len());
            for (p, v) in [(50.0, t.p50_ms), (95.0, t.p95_ms), (99.0, t.p99_ms)] {
                let at_or_below = times.iter().filter(|&&x| x <= v).count() as f64;
                proptest::prop_assert!(at_or_below >= p / 100.0 * times.len() as f64);
                proptest::prop_assert!(times.contains(&v));
                // No smaller time qualifies.
                for &x in times.iter().filter(|&&x| x < v) {
                    let n = times.iter().filter(|&&y| y <= x).count() as f64;
                    proptest::prop_assert!(n < p / 100.0 * times.len() as f64);
                }
            }
            proptest::prop_assert_eq!(t.max_ms, times.iter().copied().fold(f64::MIN, f64::max));
        }
    }

    #[test]
    fn empty_runs_have_no_tails_and_one_frame_is_all_of_them() {
        assert_eq!(FrameTimeTails::of(&[]), None);
        let t = FrameTimeTails::of(&[7.0]).unwrap();
        assert_eq!(
            (t.p50_ms, t.p95_ms, t.p99_ms, t.max_ms),
            (7.0, 7.0, 7.0, 7.0)
        );
        let t = FrameTimeTails::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((t.p50_ms, t.p95_ms, t.max_ms), (2.0, 4.0, 4.0));
    }
}
