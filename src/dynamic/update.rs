//! One incremental update: accelerator, search, exact tests, reshooting, ray-map patch.

use std::collections::HashSet;
use std::time::Instant;

use crate::dynamic::changes::SceneChanges;
use crate::dynamic::cuts::Cuts;
use crate::dynamic::emission::{EmissionInputs, emission_check};
use crate::dynamic::reshoot::{Reshot, reshoot};
use crate::dynamic::search::{brute_force, candidates, exact_test, material_test, swept_box};
use crate::dynamic::stats::{CrossCheck, UpdateStats};
use crate::math::Aabb;
use crate::paths::PathStore;
use crate::photon::{PhotonSettings, trace_photons};
use crate::raymap::{QueryScratch, RayMap};
use crate::scene::LightSet;
use crate::shading::PreparedScene;

/// The ray map is started afresh instead of patched when the rays replaced (removed plus
/// added) are more than this fraction of the rays stored after the update. A patch
/// filters the leaves the removed rays reach and appends the new references, a fresh map
/// copies every ray's segment out of the store; where most rays are replaced the
/// box-query map's leaves are mostly reached, and on the Cornell box it is one or two
/// leaves (see `raymap/box_query.rs`), filtered whole. Measured on the block lift (frames
/// 20–61, two runs each, 100,000 paths): the
/// map phase at 22–30 % of the paths affected took 7.8 ms patched against 12.2 ms
/// started afresh, at 30–40 % 9.2 against 12.7 ms, at 40–50 % 13.0 against 12.7 ms and at
/// 50–62 % 13.6 against 12.5 ms; replacing 4/5 of the rays is about 38 % of its paths.
const REBUILD_NUMERATOR: usize = 4;
/// See [`REBUILD_NUMERATOR`].
const REBUILD_DENOMINATOR: usize = 5;

/// Every path is traced afresh instead of cut and reshot when the cut suffixes hold more
/// than this fraction of the stored rays. Measured on the Cornell box (block lift, 100,000
/// paths, 2 threads): reshooting 72 % of the rays took 69 ms and 83 % took 73 ms, against
/// 80 and 74 ms for tracing all of them.
const RETRACE_NUMERATOR: usize = 3;
/// See [`RETRACE_NUMERATOR`].
const RETRACE_DENOMINATOR: usize = 4;

/// A root box grown to hold the scene bounds `scene` (metres), or `None` when `map`'s
/// root box holds them already (rays outside the root box are not indexed).
fn root_box_holding(map: &RayMap, scene: Aabb) -> Option<Aabb> {
    let root = map.bounds();
    let holds = scene.is_empty() || (root.contains(scene.min) && root.contains(scene.max));
    (!holds).then(|| RayMap::root_box_for(scene.union(root), map.settings().extension))
}

/// Starts `map` afresh over `store`: a lazy root leaf over `root`, not refined ahead as
/// `Engine::new` refines its map. A restart follows an update that replaced most rays;
/// refining ahead here cost more than the rest of such an update (the turning light, which
/// retraces every path each frame, at 10⁶ paths: 2.7 s against 1.4 s for the retrace). The
/// engine's next update scans the fresh map; the one after refines where its boxes are. Freeing the
/// old map, and `garbage` (the old store after a full retrace: 100,000s of allocations,
/// 2–7 ms on the Cornell box), overlaps the new root's build.
fn restart_map(map: &mut RayMap, store: &PathStore, root: Aabb, garbage: impl Send) {
    let settings = *map.settings();
    let old = std::mem::replace(map, RayMap::new(&PathStore::default(), root, settings));
    let (fresh, ()) = rayon::join(
        || RayMap::new(store, root, settings),
        move || drop((old, garbage)),
    );
    *map = fresh;
}

/// Milliseconds since `t`.
fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The state an update works on: the prepared scene (its `scene` already edited, its
/// accelerator and light set still those the store was traced with), the store and its
/// ray map.
pub struct UpdateTarget<'a> {
    /// The scene; `accel` and `lights` are brought up to date by the update.
    pub prepared: &'a mut PreparedScene,
    /// The photon paths, traced in the scene before the edits.
    pub store: &'a mut PathStore,
    /// The ray map over `store`.
    pub map: &'a mut RayMap,
    /// Query memory for the box queries.
    pub scratch: &'a mut QueryScratch,
    /// Let the box queries refine the map. Refining pays off over many edits; a map that
    /// the previous update started afresh is likely to be started afresh again, and is
    /// scanned instead.
    pub refine_search: bool,
}

/// The rays an update replaced, for patching other indexes over the store.
#[derive(Debug)]
pub enum StoreDelta {
    /// These rays were removed (keys with their values) and these added.
    Replaced(Reshot),
    /// The store was traced afresh, or the scene grew out of the ray map's root box:
    /// rebuild what indexes it.
    Restarted,
}

/// Brings `target` up to date with `changes` (see the module docs for the algorithm and
/// its guarantee). `cross_check` also applies the exact test to every stored ray and
/// reports what the search missed.
pub fn update(
    target: UpdateTarget<'_>,
    changes: &SceneChanges,
    settings: &PhotonSettings,
    cross_check: bool,
) -> (UpdateStats, StoreDelta) {
    let start = Instant::now();
    let UpdateTarget {
        prepared,
        store,
        map,
        scratch,
        refine_search,
    } = target;
    let mut stats = UpdateStats {
        objects_changed: changes.objects.len() as u32,
        materials_changed: changes.materials.len() as u32,
        lights_changed: changes.lights.len() as u32,
        ..Default::default()
    };
    if changes.is_empty() {
        stats.cross_check = cross_check.then(CrossCheck::default);
        stats.total_ms = ms(start);
        return (stats, StoreDelta::Replaced(Reshot::default()));
    }

    // Accelerator and light set of the edited scene.
    let t = Instant::now();
    if changes.instances_changed {
        for m in prepared.accel.mesh_count()..prepared.scene.meshes.len() {
            let mesh = &prepared.scene.meshes[m];
            prepared.accel.push_mesh(&mesh.positions, &mesh.triangles);
        }
        prepared.accel.set_instances(
            prepared
                .scene
                .instances
                .iter()
                .map(|i| (i.mesh, i.world_from_object)),
        );
    } else {
        for new in changes.objects.iter().filter_map(|c| c.new) {
            let xf = prepared.scene.instances[new as usize].world_from_object;
            prepared.accel.set_instance_transform(new as usize, xf);
        }
    }
    let old_lights = std::mem::replace(&mut prepared.lights, LightSet::new(&prepared.scene));
    stats.accel_ms = ms(t);

    // Emission first: when every path's emitted ray changed (the one light turned), every
    // path is reshot whole and searching for the rays an object touches is pointless.
    let t = Instant::now();
    let changed_materials: HashSet<u32> = changes.materials.iter().copied().collect();
    let changed_lights: HashSet<u32> = changes.lights.iter().copied().collect();
    let changed_instances: HashSet<u32> = changes.objects.iter().filter_map(|c| c.new).collect();
    let emission = emission_check(
        prepared,
        store,
        settings,
        &EmissionInputs {
            old_lights: &old_lights,
            lights: &changed_lights,
            instances: &changed_instances,
            materials: &changed_materials,
        },
    );
    let every_path = emission.every_path || emission.reshoot.len() == store.path_count();
    let mut exact_ms = ms(t);

    // Candidate rays of every changed object: swept-box query, or a scan off the map.
    let t = Instant::now();
    let root = map.bounds();
    let found: Vec<_> = changes
        .objects
        .iter()
        .filter(|_| !every_path)
        .map(|c| {
            let swept = swept_box(c, &prepared.accel, &root);
            candidates(map, store, swept, scratch, refine_search)
        })
        .collect();
    stats.candidates = found.iter().map(|c| c.keys.len() as u64).sum();
    stats.scan_fallbacks = found.iter().filter(|c| c.scanned).count() as u32;
    stats.search_ms = ms(t);

    // Exact tests: geometry, then materials; then the emission verdicts.
    let t = Instant::now();
    let mut cuts = Cuts::new(store.path_count());
    for (c, f) in changes.objects.iter().zip(&found) {
        let hits = exact_test(store, &f.keys, c, &prepared.accel);
        stats.affected_rays += hits.len() as u64;
        for (path, bounce) in hits {
            cuts.cut_at(path, bounce);
        }
    }
    if cross_check {
        let mut check = CrossCheck::default();
        for (i, c) in changes.objects.iter().enumerate() {
            let all = brute_force(store, c, &prepared.accel);
            check.affected_rays += all.len() as u64;
            // With every path reshot whole nothing can be missed.
            if let Some(f) = found.get(i) {
                let searched: HashSet<_> = f.keys.iter().copied().collect();
                check.missed_rays += all.iter().filter(|k| !searched.contains(k)).count() as u64;
            }
        }
        stats.cross_check = Some(check);
    }
    if !changed_materials.is_empty() && !every_path {
        let skip: HashSet<u32> = changes
            .objects
            .iter()
            .filter_map(|c| c.old.map(|(i, _)| i))
            .collect();
        let (candidates, hits) = material_test(
            store,
            &prepared.scene,
            &prepared.accel,
            &changed_materials,
            &changes.renumber,
            &skip,
        );
        stats.material_candidates = candidates;
        stats.affected_rays += hits.len() as u64;
        for (path, bounce) in hits {
            cuts.cut_at(path, bounce);
        }
    }
    stats.emission_checked_paths = emission.checked;
    stats.emission_changed_paths = if emission.every_path {
        store.path_count() as u64
    } else {
        emission.reshoot.len() as u64
    };
    stats.affected_rays += stats.emission_changed_paths;
    for &path in &emission.reshoot {
        cuts.cut_at(path, 0);
    }
    exact_ms += ms(t);
    stats.exact_ms = exact_ms;

    // Cut and reshoot; when every path is reshot whole, or the cut suffixes hold most of
    // the rays, trace every path afresh instead: the same rays (a path's random numbers
    // depend only on its index and bounce), without cutting and appending path by path.
    let t = Instant::now();
    let suffix_rays: usize = cuts
        .iter()
        .map(|(path, cut)| store.path(path).rays.len().saturating_sub(cut as usize))
        .sum();
    if every_path || suffix_rays * RETRACE_DENOMINATOR > store.ray_count() * RETRACE_NUMERATOR {
        let old_rays = store.ray_count() as u64;
        let old_store = std::mem::replace(store, trace_photons(prepared, settings));
        stats.affected_paths = if every_path {
            store.path_count() as u64
        } else {
            cuts.len() as u64
        };
        stats.rays_removed = old_rays;
        stats.rays_added = store.ray_count() as u64;
        stats.retraced_all = true;
        stats.retrace_ms = ms(t);
        let t = Instant::now();
        let root = root_box_holding(map, prepared.scene.bounds()).unwrap_or(map.bounds());
        restart_map(map, store, root, old_store);
        stats.map_rebuilt = true;
        stats.map_ms = ms(t);
        stats.total_ms = ms(start);
        return (stats, StoreDelta::Restarted);
    }
    let reshot = reshoot(prepared, settings, store, &cuts, &changes.renumber);
    for &(path, light) in &emission.relabel {
        store.set_light(path, light);
    }
    stats.affected_paths = cuts.len() as u64;
    stats.rays_removed = reshot.removed.len() as u64;
    stats.rays_added = reshot.added.len() as u64;
    stats.retrace_ms = ms(t);

    // Patch the ray map; or start it afresh (a lazy root leaf, refined again by later
    // queries) when the edit replaced most of the rays (see REBUILD_NUMERATOR), or when the
    // scene grew out of its root box (rays outside it are not indexed).
    let t = Instant::now();
    let grown = root_box_holding(map, prepared.scene.bounds());
    let replaced = reshot.replaced();
    if grown.is_none() && replaced * REBUILD_DENOMINATOR <= store.ray_count() * REBUILD_NUMERATOR {
        map.patch_rays(store, &reshot.removed, &reshot.added);
    } else {
        let root = grown.unwrap_or(map.bounds());
        restart_map(map, store, root, ());
        stats.map_rebuilt = true;
    }
    stats.map_ms = ms(t);
    stats.total_ms = ms(start);
    let delta = if grown.is_some() {
        StoreDelta::Restarted
    } else {
        StoreDelta::Replaced(reshot)
    };
    (stats, delta)
}
