//! The time of tracing an update's cut suffixes alone, for `raymap bench update`: the
//! bound an incremental update is measured against: the "suffix-only" time.
//!
//! An update cuts each affected path at its first affected ray and reshoots the rest; the
//! search, exact tests, store edits and map patch come on top of that tracing. Which
//! suffixes it reshot is read off the store: a reshoot removes a path's rays from the cut
//! on and appends new ones, whose keys are new (a reused slot gets a new version), so a
//! path's first key that changed is its cut. (A path cut past its last ray, whose
//! material changed, to which the reshoot appended nothing, is not found: its suffix
//! traced one scattering that was absorbed.)

use std::time::Instant;

use rayon::prelude::*;

use raymap::paths::{PathStore, RayKey};
use raymap::photon::{PathStart, PhotonSettings, trace_batch_into};
use raymap::shading::PreparedScene;

/// Paths per parallel task, as the update's reshoot traces them.
const PATHS_PER_TASK: usize = 128;

/// Every path's ray keys, in path order (a snapshot taken before an update).
pub struct PathKeys {
    /// Per path, the end of its keys in `keys`.
    ends: Vec<usize>,
    keys: Vec<RayKey>,
}

impl PathKeys {
    /// The keys of every path of `store`.
    pub fn of(store: &PathStore) -> Self {
        let mut ends = Vec::with_capacity(store.path_count());
        let mut keys = Vec::with_capacity(store.ray_count());
        for p in store.paths() {
            keys.extend_from_slice(&p.rays);
            ends.push(keys.len());
        }
        PathKeys { ends, keys }
    }

    /// The keys path `i` had.
    fn path(&self, i: usize) -> &[RayKey] {
        let start = i.checked_sub(1).map_or(0, |j| self.ends[j]);
        &self.keys[start..self.ends[i]]
    }
}

/// The (path, first bounce reshot) of every path whose keys differ between `before` and
/// `after`; with `all`, every path of `after` from bounce 0 (the store was traced afresh,
/// and a fresh store's keys may repeat old ones).
pub fn cut_suffixes(before: &PathKeys, after: &PathStore, all: bool) -> Vec<(u32, u32)> {
    (0..after.path_count() as u32)
        .filter_map(|p| {
            if all || p as usize >= before.ends.len() {
                return Some((p, 0));
            }
            let (old, new) = (before.path(p as usize), &after.path(p).rays);
            let same = old.iter().zip(new).take_while(|(a, b)| a == b).count();
            (same < old.len().max(new.len())).then_some((p, same as u32))
        })
        .collect()
}

/// Milliseconds to trace the suffixes `cuts` of `store`'s paths in `scene` alone, in
/// parallel tasks as the update's reshoot does (each resumed from its kept ray), the rays
/// traced and dropped. The continuation rays are read before the clock starts.
pub fn time_suffixes(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    store: &PathStore,
    cuts: &[(u32, u32)],
) -> f64 {
    let starts: Vec<PathStart> = cuts
        .iter()
        .map(|&(path, cut)| {
            let prefix = cut
                .checked_sub(1)
                .and_then(|b| store.path(path).rays.get(b as usize))
                .and_then(|&k| store.ray(k));
            match prefix {
                Some(&prefix) => PathStart::Resume {
                    index: path,
                    from_bounce: cut,
                    prefix,
                },
                None => PathStart::Emit(path),
            }
        })
        .collect();
    let t = Instant::now();
    let rays: usize = starts
        .par_chunks(PATHS_PER_TASK)
        .map(|task| {
            let mut ends = Vec::with_capacity(task.len());
            let mut rays = Vec::with_capacity(task.len() * 4);
            trace_batch_into(scene, settings, task, &mut ends, &mut rays);
            rays.len()
        })
        .sum();
    std::hint::black_box(rays);
    t.elapsed().as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    use super::*;
    use raymap::color::Rgb;
    use raymap::math::Vec3;
    use raymap::paths::StoredRay;

    fn ray(x: f32) -> StoredRay {
        StoredRay::new(Vec3::new(x, 0.0, 0.0), Vec3::Y, 1.0, Rgb::WHITE)
    }

    #[test]
    fn a_path_cut_and_reshot_is_found_at_its_cut() {
        let mut store = PathStore::default();
        for p in 0..4 {
            store.push_path(0, (0..3).map(|b| ray((p * 3 + b) as f32)));
        }
        let before = PathKeys::of(&store);
        let mut out = Vec::new();
        // Path 1 reshot from bounce 1 (the same values: new keys all the same), path 3
        // from bounce 2 with one ray more, path 2 only shortened.
        store.truncate_path_into(1, 1, &mut out);
        store.append_rays(1, [ray(4.0), ray(5.0)]);
        store.truncate_path_into(3, 2, &mut out);
        store.append_rays(3, [ray(9.0), ray(10.0)]);
        store.truncate_path_into(2, 2, &mut out);
        assert_eq!(
            cut_suffixes(&before, &store, false),
            vec![(1, 1), (2, 2), (3, 2)]
        );
        assert_eq!(
            cut_suffixes(&before, &store, true),
            vec![(0, 0), (1, 0), (2, 0), (3, 0)]
        );
        assert!(cut_suffixes(&PathKeys::of(&store), &store, false).is_empty());
    }
}
