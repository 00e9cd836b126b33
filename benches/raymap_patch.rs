//! Patching a ray map with the rays an update replaced: one batch through
//! [`RayMap::patch`] against one [`RayMap::remove`] and one [`RayMap::insert`] per ray, side
//! by side on the same fully refined map (the state a render leaves).
//!
//! The photon paths of `scenes/cornell-box.gltf` (30,000 paths, ≈ 100,000 rays); every
//! seventh path (≈ 14 %, what the sliding block touches) loses its rays from bounce 1 on and
//! gets the same rays back under new keys. Each iteration starts from a copy of the map and
//! store (the copy is not timed).
//!
//! `cargo bench --bench raymap_patch -- --warm-up-time 1 --measurement-time 5`

use std::path::Path;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};

use raymap::load::{LoadOptions, load_scene};
use raymap::paths::{PathStore, RayKey, StoredRay};
use raymap::photon::{PhotonSettings, trace_photons};
use raymap::raymap::{RayMap, RayMapSettings};
use raymap::shading::PreparedScene;

const PATHS: u32 = 30_000;
const EVERY: usize = 7;

/// The store and a fully refined map over it.
fn setup() -> (PathStore, RayMap) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
    let scene = load_scene(&path, &LoadOptions::default()).expect("scenes/cornell-box.gltf");
    let prepared = PreparedScene::new(scene);
    let settings = PhotonSettings {
        photons: PATHS,
        ..PhotonSettings::default()
    };
    let store = trace_photons(&prepared, &settings);
    let root = RayMap::root_box_for(prepared.scene.bounds(), 0.01);
    let map_settings = RayMapSettings {
        extension: 0.01,
        ..RayMapSettings::DEFAULT
    };
    let map = RayMap::build_eager(&store, root, map_settings);
    (store, map)
}

/// Replaces the rays of every `EVERY`-th path from bounce 1 on by copies (new keys):
/// returns the removed rays and the added keys.
fn replace(store: &mut PathStore) -> (Vec<(RayKey, StoredRay)>, Vec<RayKey>) {
    let mut removed = Vec::new();
    let mut added = Vec::new();
    for p in (0..store.path_count()).step_by(EVERY) {
        let gone = store.truncate_path(p as u32, 1);
        let again: Vec<StoredRay> = gone.iter().map(|(_, r)| *r).collect();
        added.extend(store.append_rays(p as u32, again));
        removed.extend(gone);
    }
    (removed, added)
}

fn patch(c: &mut Criterion) {
    let (store, map) = setup();
    let mut probe = store.clone();
    let (removed, _) = replace(&mut probe);
    eprintln!(
        "{} rays, {} references, {} nodes; {} rays replaced",
        store.ray_count(),
        map.reference_count(),
        map.node_count(),
        removed.len()
    );
    let mut group = c.benchmark_group("raymap_patch");
    group.throughput(Throughput::Elements(removed.len() as u64));
    group.sample_size(10);
    let state = || {
        let mut s = store.clone();
        let delta = replace(&mut s);
        (s, map.clone(), delta)
    };
    group.bench_function("batch_patch", |b| {
        b.iter_batched(
            state,
            |(s, mut m, (removed, added))| {
                m.patch(&s, &removed, &added);
                m
            },
            BatchSize::LargeInput,
        );
    });
    group.bench_function("one_by_one", |b| {
        b.iter_batched(
            state,
            |(s, mut m, (removed, added))| {
                for (k, r) in &removed {
                    m.remove(r, *k);
                }
                for &k in &added {
                    m.insert(&s, k);
                }
                m
            },
            BatchSize::LargeInput,
        );
    });
    group.finish();
}

criterion_group!(benches, patch);
criterion_main!(benches);
