//! Incremental updates: after any sequence of edits the path store equals a full retrace
//! of the edited scene, ray for ray and bit for bit, and the ray map answers like a fresh
//! one.

use std::collections::BTreeSet;
use std::path::Path;

use proptest::prelude::*;
use raymap::color::Rgb;
use raymap::engine::{Engine, EngineSettings, MeshSource, NewObject, ObjectRef};
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Aabb, Affine3A, Vec3};
use raymap::photon::{PhotonSettings, trace_photons};
use raymap::raymap::{KnnQuery, KnnState, Metric, QueryScratch, RayMap};
use raymap::sampling::{CounterRng, Domain};
use raymap::scene::{Light, Material, Scene};
use raymap::shading::PreparedScene;
use raymap::{Error, dynamic::UpdateStats};

fn bundled(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    load_scene(&path, &LoadOptions::default()).expect("bundled scene")
}

fn cornell() -> Scene {
    bundled("cornell-box.gltf")
}

/// The Cornell box with a point, a spot and a directional light added, so punctual lights
/// can be edited too.
fn cornell_with_lamps() -> Scene {
    let mut scene = cornell();
    scene.punctual_lights.push(Light::Point {
        name: "bulb".into(),
        position: Vec3::new(0.1, 0.4, -0.3),
        intensity: Rgb::new(0.05, 0.04, 0.03),
    });
    scene.punctual_lights.push(Light::Spot {
        name: "spot".into(),
        position: Vec3::new(-0.1, 0.5, -0.2),
        direction: Vec3::NEG_Y,
        intensity: Rgb::splat(0.1),
        cos_inner: 0.95,
        cos_outer: 0.85,
    });
    // Through the open front: its power and photon origins follow the scene bounds.
    scene.punctual_lights.push(Light::Directional {
        name: "sun".into(),
        direction: Vec3::new(0.1, -0.4, -1.0).normalize(),
        irradiance: Rgb::splat(0.2),
    });
    scene
}

fn settings(photons: u32, seed: u64) -> EngineSettings {
    EngineSettings {
        photons: PhotonSettings {
            photons,
            seed,
            max_depth: 8,
            rr_depth: 2,
        },
        cross_check: true,
        ..EngineSettings::default()
    }
}

/// The store equals a full retrace of the current scene (fresh BVHs and light set) in
/// path order, light and every bit of every ray.
fn assert_equals_full_retrace(engine: &Engine) {
    let fresh = PreparedScene::new(engine.scene().clone());
    let full = trace_photons(&fresh, &engine.settings().photons);
    if let Some(d) = engine.store().first_difference(&full) {
        panic!("the store differs from a full retrace: {d}");
    }
}

/// The engine's ray map is valid and answers kNN and box queries at random points exactly
/// as a map built afresh over the same store and root box.
fn assert_map_like_fresh(engine: &mut Engine, seed: u64) {
    let (store, map) = engine.store_and_ray_map();
    map.validate(store).expect("valid ray map");
    let mut fresh = RayMap::new(store, map.bounds(), *map.settings());
    let root = map.bounds();
    let mut rng = CounterRng::new(Domain::Misc, seed, 0, 0);
    let point = |rng: &mut CounterRng| {
        root.min + (root.max - root.min) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32())
    };
    let (mut state, mut scratch) = (KnnState::new(), QueryScratch::new());
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for q in 0..12 {
        let metric = if q % 2 == 0 {
            Metric::Segment
        } else {
            Metric::Line
        };
        let query = KnnQuery::free(point(&mut rng), metric, 10);
        map.knn(store, &query, &mut state, &mut a);
        fresh.knn(store, &query, &mut state, &mut b);
        assert_eq!(a, b, "kNN answers differ");
        let c = point(&mut rng);
        let h = Vec3::splat(0.02 + 0.1 * rng.next_f32());
        let aabb = Aabb::new(c - h, c + h);
        let (mut ka, mut kb) = (Vec::new(), Vec::new());
        map.rays_in_box(store, aabb, &mut scratch, &mut ka);
        fresh.rays_in_box(store, aabb, &mut scratch, &mut kb);
        let (sa, sb): (BTreeSet<_>, BTreeSet<_>) =
            (ka.into_iter().collect(), kb.into_iter().collect());
        assert_eq!(sa, sb, "box answers differ");
    }
}

/// The search found every ray the exact test marks when applied to every stored ray.
fn assert_no_ray_missed(stats: &UpdateStats) {
    let check = stats.cross_check.expect("cross-check on");
    assert_eq!(check.missed_rays, 0, "{stats:?}");
}

#[test]
fn settings_an_engine_cannot_hold_are_refused_before_tracing() {
    let too_many = settings(raymap::photon::MAX_PHOTONS + 1, 1);
    match Engine::new(cornell(), too_many) {
        Err(Error::InvalidSetting(m)) => assert!(m.contains("photon paths"), "{m}"),
        other => panic!("expected an invalid setting, got {:?}", other.map(|_| ())),
    }
    let mut nan_extension = settings(100, 1);
    nan_extension.ray_map.extension = f32::NAN;
    assert!(matches!(
        Engine::new(cornell(), nan_extension),
        Err(Error::InvalidSetting(_))
    ));
}

fn translated(engine: &Engine, name: &str, by: Vec3) -> Affine3A {
    let i = engine.object_index(name).unwrap();
    Affine3A::from_translation(by) * engine.scene().instances[i].world_from_object
}

#[test]
fn moving_the_short_block_reshoots_only_the_paths_it_touches() {
    let mut engine = Engine::new(cornell(), settings(3000, 7)).unwrap();
    let paths = engine.store().path_count() as u64;
    for step in 0..3 {
        let xf = translated(&engine, "short_block", Vec3::new(0.02, 0.0, -0.01));
        engine.set_transform("short_block", xf).unwrap();
        assert!(engine.has_pending_edits());
        let stats = engine.update().unwrap();
        assert_no_ray_missed(&stats);
        assert!(
            stats.affected_paths > 0 && stats.affected_paths < paths / 2,
            "{stats:?}"
        );
        assert!(stats.candidates >= stats.affected_rays);
        assert_eq!(
            stats.cross_check.unwrap().affected_rays,
            stats.affected_rays
        );
        assert_eq!((stats.scan_fallbacks, stats.map_rebuilt), (0, false));
        assert!(stats.rays_removed > 0 && stats.rays_added > 0);
        assert_eq!(stats.emission_checked_paths, 0, "no light changed");
        assert_equals_full_retrace(&engine);
        assert_map_like_fresh(&mut engine, step);
    }
    // Nothing to do without edits.
    let idle = engine.update().unwrap();
    assert_eq!(
        (idle.candidates, idle.affected_paths, idle.rays_added),
        (0, 0, 0)
    );
}

#[test]
fn an_edit_touching_most_rays_traces_every_path_afresh() {
    // The short block lifted to just under the light and back: most paths start by
    // hitting it (or stop doing so), so every path is traced afresh, and then a small
    // move is cut and reshot again over the fresh store and map.
    let mut engine = Engine::new(cornell(), settings(2000, 5)).unwrap();
    let lifted = translated(&engine, "short_block", Vec3::new(-0.092, 0.36, -0.11));
    for (xf, retraced_all) in [
        (lifted, true),
        (translated(&engine, "short_block", Vec3::ZERO), true),
        (
            translated(&engine, "short_block", Vec3::new(0.01, 0.0, 0.0)),
            false,
        ),
    ] {
        engine.set_transform("short_block", xf).unwrap();
        let stats = engine.update().unwrap();
        assert_eq!(stats.retraced_all, retraced_all, "{stats:?}");
        assert_eq!(stats.map_rebuilt, retraced_all, "{stats:?}");
        assert!(stats.affected_paths < engine.store().path_count() as u64);
        assert_no_ray_missed(&stats);
        assert_equals_full_retrace(&engine);
        assert_map_like_fresh(&mut engine, 2);
    }
}

#[test]
fn updates_do_not_depend_on_the_thread_count() {
    // Small moves (cut and reshot, the map patched) and large ones (traced afresh): the
    // store's rays and the keys each path lists are the same with 1, 2 and 3 threads.
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut engine = Engine::new(cornell(), settings(40_000, 9)).unwrap();
            let mut retraced_all = Vec::new();
            for by in [
                Vec3::new(0.02, 0.0, -0.01),
                Vec3::new(-0.092, 0.36, -0.11),
                Vec3::new(0.0, -0.2, 0.0),
                Vec3::new(0.01, 0.0, 0.0),
            ] {
                let xf = translated(&engine, "short_block", by);
                engine.set_transform("short_block", xf).unwrap();
                retraced_all.push(engine.update().unwrap().retraced_all);
            }
            // Both ways of updating ran (several reshoot batches for the small moves).
            assert_eq!(retraced_all, [false, true, true, false]);
            let keys: Vec<_> = engine
                .store()
                .paths()
                .iter()
                .map(|p| p.rays.clone())
                .collect();
            (engine.store().clone(), keys)
        })
    };
    let (store, keys) = run(1);
    for threads in [2, 3] {
        let (other, other_keys) = run(threads);
        assert_eq!(other.first_difference(&store), None, "{threads} threads");
        assert!(other_keys == keys, "{threads} threads: keys differ");
    }
}

#[test]
fn leaving_the_root_box_scans_the_store_and_rebuilds_the_map() {
    let mut engine = Engine::new(cornell(), settings(1500, 3)).unwrap();
    let xf = translated(&engine, "tall_block", Vec3::new(0.0, 0.0, 2.0));
    engine.set_transform("tall_block", xf).unwrap();
    let rays = engine.store().ray_count() as u64;
    let stats = engine.update().unwrap();
    assert_eq!(stats.scan_fallbacks, 1);
    assert!(stats.map_rebuilt);
    assert_eq!(stats.candidates, rays, "every ray is a candidate");
    assert_no_ray_missed(&stats);
    assert_equals_full_retrace(&engine);
    assert_map_like_fresh(&mut engine, 1);
    let (root, scene) = (engine.ray_map().bounds(), engine.scene().bounds());
    assert!(root.contains(scene.min) && root.contains(scene.max) && scene.max.z > 1.5);
}

#[test]
fn light_power_changes_recheck_every_emission() {
    let mut engine = Engine::new(cornell_with_lamps(), settings(1500, 5)).unwrap();
    let paths = engine.store().path_count() as u64;
    // The area light's material: brighter, so every path's selection probability moves.
    let m = engine
        .scene()
        .materials
        .iter()
        .position(|m| m.is_emissive())
        .unwrap();
    let mut light = engine.scene().materials[m].clone();
    light.emission *= 1.5;
    engine.set_material(m, light).unwrap();
    let stats = engine.update().unwrap();
    // Every path's light selection moved, so every path is traced again (without first
    // evaluating each emission, which could only confirm it).
    assert_eq!(stats.emission_changed_paths, paths, "{stats:?}");
    assert_eq!(stats.affected_paths, paths, "{stats:?}");
    assert!(stats.map_rebuilt);
    assert_equals_full_retrace(&engine);
    // Moving the point light without changing its power touches only its own paths.
    let bulb = Light::Point {
        name: "bulb".into(),
        position: Vec3::new(-0.1, 0.3, -0.25),
        intensity: Rgb::new(0.05, 0.04, 0.03),
    };
    engine.set_light(0, bulb).unwrap();
    let stats = engine.update().unwrap();
    let bulb_paths = engine
        .store()
        .paths()
        .iter()
        .filter(|p| p.light == 0)
        .count() as u64;
    assert_eq!(stats.emission_checked_paths, bulb_paths);
    assert_eq!(stats.emission_changed_paths, bulb_paths);
    assert_equals_full_retrace(&engine);
    assert_map_like_fresh(&mut engine, 2);
}

#[test]
fn material_changes_reshoot_from_the_next_bounce() {
    let mut engine = Engine::new(cornell(), settings(1500, 11)).unwrap();
    let red = engine
        .scene()
        .materials
        .iter()
        .position(|m| m.name == "red")
        .unwrap();
    let mut mirror = engine.scene().materials[red].clone();
    mirror.metallic = 1.0;
    engine.set_material(red, mirror).unwrap();
    let stats = engine.update().unwrap();
    assert!(stats.material_candidates > 0);
    assert_eq!(
        stats.affected_rays, stats.material_candidates,
        "one material per wall"
    );
    assert_eq!(stats.emission_checked_paths, 0, "not emissive");
    assert_equals_full_retrace(&engine);
    assert_map_like_fresh(&mut engine, 3);
}

#[test]
fn removal_renumbers_and_ids_survive() {
    let mut engine = Engine::new(cornell(), settings(1500, 13)).unwrap();
    let block = engine.object_id("tall_block").unwrap();
    let copy = engine
        .add_object(NewObject {
            name: "third_block".into(),
            mesh: MeshSource::Existing(engine.scene().instances[6].mesh),
            material: Some(Material::diffuse("blue", Rgb::new(0.1, 0.1, 0.6))),
            world_from_object: Affine3A::from_translation(Vec3::new(0.0, 0.3, 0.0))
                * engine.scene().instances[6].world_from_object,
        })
        .unwrap();
    let stats = engine.update().unwrap();
    assert_no_ray_missed(&stats);
    assert_equals_full_retrace(&engine);
    // Removing the floor shifts every later index down.
    engine.remove_object("floor").unwrap();
    let stats = engine.update().unwrap();
    assert_no_ray_missed(&stats);
    assert!(stats.affected_paths > 0);
    assert_equals_full_retrace(&engine);
    assert_map_like_fresh(&mut engine, 4);
    // The node hierarchy still names the right instances (the Cornell box's nodes are all
    // identity transforms, so compare names), and still places them.
    let scene = engine.scene();
    for node in &scene.graph.nodes {
        for &i in &node.instances {
            assert_eq!(scene.instances[i].name, node.name);
        }
    }
    assert!(
        scene
            .graph
            .nodes
            .iter()
            .any(|n| n.name == "floor" && n.instances.is_empty())
    );
    let mut replaced = scene.clone();
    replaced.update_world_transforms();
    for (a, b) in replaced.instances.iter().zip(&scene.instances) {
        assert_eq!(a.world_from_object, b.world_from_object, "{}", a.name);
    }
    assert_eq!(
        engine.object_index(block).unwrap(),
        engine.object_index("tall_block").unwrap()
    );
    engine.remove_object(copy).unwrap();
    assert!(engine.object_index(copy).is_err(), "a removed id is stale");
    engine.update().unwrap();
    assert_equals_full_retrace(&engine);
}

#[test]
fn bad_edits_are_refused_with_clear_errors() {
    let mut engine = Engine::new(cornell(), settings(200, 1)).unwrap();
    let msg = |e: Error| e.to_string();
    let unknown = msg(engine
        .set_transform("teapot", Affine3A::IDENTITY)
        .unwrap_err());
    assert!(
        unknown.contains("teapot") && unknown.contains("short_block"),
        "{unknown}"
    );
    let flat = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
    assert!(msg(engine.set_transform(0, flat).unwrap_err()).contains("singular"));
    let nan = Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0));
    assert!(msg(engine.set_transform(ObjectRef::Index(0), nan).unwrap_err()).contains("finite"));
    assert!(msg(engine.set_transform(99, Affine3A::IDENTITY).unwrap_err()).contains("99"));
    // Finite and invertible, but it carries the mesh beyond what f32 arithmetic holds.
    let far = Affine3A::from_translation(Vec3::new(3e38, 0.0, 0.0));
    assert!(msg(engine.set_transform(0, far).unwrap_err()).contains("beyond"));
    assert!(engine.set_material(99, Material::default()).is_err());
    let bad = Material {
        transmission: 2.0,
        ..Material::default()
    };
    assert!(engine.set_material(0, bad).is_err());
    assert!(
        engine
            .set_light(
                0,
                Light::Point {
                    name: "p".into(),
                    position: Vec3::ZERO,
                    intensity: Rgb::WHITE,
                }
            )
            .is_err(),
        "the Cornell box has no punctual light"
    );
    assert!(
        engine
            .add_object(NewObject {
                name: "ghost".into(),
                mesh: MeshSource::Existing(99),
                material: None,
                world_from_object: Affine3A::IDENTITY,
            })
            .is_err()
    );
    // A second "floor" makes the name ambiguous.
    engine
        .add_object(NewObject {
            name: "floor".into(),
            mesh: MeshSource::Existing(0),
            material: None,
            world_from_object: Affine3A::from_translation(Vec3::Y * 0.1),
        })
        .unwrap();
    assert!(msg(engine.object_index("floor").unwrap_err()).contains("2 objects"));
    // Refused edits changed nothing but the one accepted addition.
    assert_eq!(engine.scene().instances.len(), 9);
    assert!(
        engine
            .render(&engine.scene().cameras[0], &render_options())
            .is_err(),
        "pending edits"
    );
    engine.update().unwrap();
    assert_equals_full_retrace(&engine);
}

fn render_options() -> raymap::engine::RenderOptions {
    raymap::engine::RenderOptions {
        image: raymap::render::RenderSettings {
            width: 8,
            height: 8,
            spp: 1,
            ..Default::default()
        },
        source: raymap::render::DensitySource::RayMap(Metric::Segment),
        neighbourhood: raymap::render::Neighbourhood::nearest(8),
        final_gather: 0,
        radius_extension: false,
        estimate: raymap::engine::Estimate::Knn,
    }
}

#[test]
fn render_uses_the_engine_photons() {
    let engine = Engine::new(cornell(), settings(500, 2)).unwrap();
    let image = engine
        .render(&engine.scene().cameras[0], &render_options())
        .unwrap()
        .image;
    assert_eq!((image.width, image.height), (8, 8));
    let lit = (0..8)
        .flat_map(|y| (0..8).map(move |x| (x, y)))
        .filter(|&(x, y)| image.get(x, y)[0] > 0.0);
    assert!(lit.count() > 32, "most of the box is lit");
}

/// The density maps an engine keeps between renders, patched by its updates, give the
/// image that maps built afresh over a full retrace give (the renderer's own path through
/// subset stores), bit for bit — here with a glass sphere, so the caustic map is not empty
/// and the two maps share the engine's store.
#[test]
fn renders_from_patched_density_maps_equal_fresh_ones() {
    use raymap::render::{DensityMaps, DensitySettings, render_density};
    let mut options = render_options();
    options.image.width = 32;
    options.image.height = 32;
    options.neighbourhood = raymap::render::Neighbourhood::nearest(12);
    // Rays extended by each estimate's radius, up to 2 cm: the reach is measured from the
    // ends of the patched maps' segment copies too.
    options.radius_extension = true;
    let mut settings = settings(6000, 6);
    settings.ray_map.extension = 0.02;
    let mut engine = Engine::new(bundled("cornell-glass.gltf"), settings).unwrap();
    let camera = engine.scene().cameras[0].clone();
    let bits = |img: &raymap::image::Image| -> Vec<u32> {
        (0..img.height)
            .flat_map(|y| (0..img.width).map(move |x| (x, y)))
            .flat_map(|(x, y)| img.get(x, y).map(f32::to_bits))
            .collect()
    };
    engine.render(&camera, &options).unwrap();
    // Small moves patch the cached maps; larger ones replace more than half of the rays
    // (the cached maps are dropped, the box-query map is still patched); the last lifts
    // the sphere out of the room's bounds (the box-query map is restarted over a larger
    // root box, the cached maps dropped).
    let moves = [0.02, 0.02, 0.02, 0.12, 0.2, -0.3, 0.35].map(|y| Vec3::new(0.0, y, 0.0));
    // Updates that kept the cached maps, dropped them, restarted the box-query map.
    let mut kinds = [0; 3];
    for (step, by) in moves.into_iter().enumerate() {
        let xf = translated(&engine, "glass_sphere", by);
        engine.set_transform("glass_sphere", xf).unwrap();
        let stats = engine.update().unwrap();
        let churn =
            (stats.rays_removed + stats.rays_added) as f64 / engine.store().ray_count() as f64;
        assert!(stats.affected_paths > 0 && !stats.retraced_all, "{stats:?}");
        kinds[usize::from(churn > 0.5) + usize::from(stats.map_rebuilt)] += 1;
        let patched = engine.render(&camera, &options).unwrap().image;
        // Fresh: retrace the posed scene, build the maps from that store.
        let prepared = PreparedScene::new(engine.scene().clone());
        let store = trace_photons(&prepared, &settings.photons);
        let density = DensitySettings {
            photons: settings.photons,
            source: options.source,
            neighbourhood: options.neighbourhood,
            extension: settings.ray_map.extension,
            radius_extension: options.radius_extension,
            final_gather: 0,
        };
        let mut maps =
            DensityMaps::from_store(&prepared, &store, &density, &camera, &options.image);
        assert!(maps.stats().caustic_rays > 0, "the test wants caustic rays");
        let want = render_density(&prepared, &mut maps, &camera, &options.image, &|_| {});
        let (a, b) = (bits(&patched), bits(&want));
        let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
        assert!(
            differ == 0,
            "step {step}: {differ} of {} values differ",
            a.len()
        );
    }
    assert!(kinds.iter().all(|&n| n > 0), "{kinds:?}");
}

/// One random edit, drawn from numbers in [0, 1).
#[derive(Clone, Debug)]
enum Edit {
    Move {
        object: usize,
        by: [f32; 3],
        turn: f32,
    },
    Add {
        mesh: usize,
        material: Option<[f32; 3]>,
        by: [f32; 3],
    },
    Remove {
        object: usize,
    },
    Material {
        index: usize,
        albedo: f32,
        metallic: f32,
        transmission: f32,
        emission: f32,
    },
    Light {
        index: usize,
        by: [f32; 3],
        scale: f32,
    },
    Update,
}

fn edit() -> impl Strategy<Value = Edit> {
    let v3 = || prop::array::uniform3(-0.3f32..0.3);
    prop_oneof![
        3 => (0usize..16, v3(), -0.5f32..0.5).prop_map(|(object, by, turn)| Edit::Move { object, by, turn }),
        1 => (0usize..16, prop::option::of(prop::array::uniform3(0.0f32..1.0)), v3())
            .prop_map(|(mesh, material, by)| Edit::Add { mesh, material, by }),
        1 => (0usize..16).prop_map(|object| Edit::Remove { object }),
        2 => (0usize..16, 0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0).prop_map(
            |(index, albedo, metallic, transmission, emission)| Edit::Material {
                index, albedo, metallic, transmission, emission
            }),
        1 => (0usize..3, v3(), 0.0f32..2.0).prop_map(|(index, by, scale)| Edit::Light { index, by, scale }),
        1 => Just(Edit::Update),
    ]
}

fn apply(engine: &mut Engine, e: &Edit) {
    let scene = engine.scene();
    let objects = scene.instances.len();
    match *e {
        Edit::Move { object, by, turn } if objects > 0 => {
            let i = object % objects;
            let xf = Affine3A::from_translation(Vec3::from(by))
                * scene.instances[i].world_from_object
                * Affine3A::from_rotation_y(turn);
            engine.set_transform(i, xf).unwrap();
        }
        Edit::Add { mesh, material, by } => {
            let mesh = (mesh % scene.meshes.len()) as u32;
            let material = material.map(|[a, m, t]| Material {
                metallic: m * m,
                transmission: if t > 0.7 { 1.0 } else { 0.0 },
                ..Material::diffuse("added", Rgb::splat(a))
            });
            engine
                .add_object(NewObject {
                    name: format!("added_{mesh}"),
                    mesh: MeshSource::Existing(mesh),
                    material,
                    world_from_object: Affine3A::from_translation(Vec3::from(by) * 0.5)
                        * Affine3A::from_scale(Vec3::splat(0.5)),
                })
                .unwrap();
        }
        Edit::Remove { object } if objects > 1 => engine.remove_object(object % objects).unwrap(),
        Edit::Material {
            index,
            albedo,
            metallic,
            transmission,
            emission,
        } => {
            let index = index % scene.materials.len();
            let mut m = scene.materials[index].clone();
            m.base_color = Rgb::new(albedo, 0.5 * albedo, 0.8);
            m.metallic = if metallic > 0.6 { metallic } else { 0.0 };
            m.transmission = if transmission > 0.8 { 1.0 } else { 0.0 };
            // Sometimes make it (or keep it) emissive, sometimes switch emission off.
            if emission > 0.85 || (m.is_emissive() && emission > 0.3) {
                m.emission = Rgb::new(4.0, 3.0, 2.0) * (emission * 4.0);
            } else if emission < 0.1 {
                m.emission = Rgb::BLACK;
            }
            engine.set_material(index, m).unwrap();
        }
        Edit::Light { index, by, scale } => {
            let light = match scene.punctual_lights[index].clone() {
                Light::Point {
                    name,
                    position,
                    intensity,
                } => Light::Point {
                    name,
                    position: position + Vec3::from(by) * 0.3,
                    intensity: intensity * scale,
                },
                Light::Spot {
                    name,
                    position,
                    direction,
                    intensity,
                    cos_inner,
                    cos_outer,
                } => Light::Spot {
                    name,
                    position: position + Vec3::from(by) * 0.3,
                    direction: (direction + Vec3::from(by)).normalize(),
                    intensity: intensity * scale,
                    cos_inner,
                    cos_outer,
                },
                Light::Directional {
                    name,
                    direction,
                    irradiance,
                } => Light::Directional {
                    name,
                    direction: (direction + Vec3::from(by)).normalize(),
                    irradiance: irradiance * scale,
                },
            };
            engine.set_light(index, light).unwrap();
        }
        Edit::Update => {
            let stats = engine.update().unwrap();
            assert_no_ray_missed(&stats);
            assert_equals_full_retrace(engine);
        }
        _ => {}
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Any sequence of moves, additions, removals, material and light changes ends in the
    /// store of a full retrace and a ray map that answers like a fresh one.
    #[test]
    fn any_edit_sequence_equals_a_full_retrace(
        edits in prop::collection::vec(edit(), 1..8),
        seed in 0u64..1000,
    ) {
        let mut engine = Engine::new(cornell_with_lamps(), settings(600, seed)).unwrap();
        for e in &edits {
            apply(&mut engine, e);
        }
        let stats = engine.update().unwrap();
        assert_no_ray_missed(&stats);
        assert_equals_full_retrace(&engine);
        assert_map_like_fresh(&mut engine, seed);
    }

    /// The same with a mirror and a glass sphere: specular chains, caustic flags and
    /// refraction through moved and edited objects.
    #[test]
    fn edits_with_mirror_and_glass_equal_a_full_retrace(
        edits in prop::collection::vec(edit(), 1..6),
        seed in 0u64..1000,
    ) {
        let mut scene = bundled("cornell-glass.gltf");
        scene.punctual_lights.extend(cornell_with_lamps().punctual_lights);
        let mut engine = Engine::new(scene, settings(400, seed)).unwrap();
        for e in &edits {
            apply(&mut engine, e);
        }
        let stats = engine.update().unwrap();
        assert_no_ray_missed(&stats);
        assert_equals_full_retrace(&engine);
        assert_map_like_fresh(&mut engine, seed);
    }
}
